"""What tests share besides fixtures: the two-finger test gripper, tiny CLI runs, data helpers.

Fixtures live in ``conftest.py`` (``pincer``: this gripper written to a temporary folder).
"""

from __future__ import annotations

import os
import select
import subprocess
import sys
import time
from pathlib import Path

import lightning as L
import numpy as np
import torch

from gripper_cvae.data.datamodule import GripperDataModule

FINGER = """
  <link name="{f}_prox"><visual><origin xyz="0 0 0.02"/><geometry><box size="0.015 0.015 0.04"/></geometry></visual></link>
  <link name="{f}_dist"><visual><origin xyz="0 0 0.015"/><geometry><cylinder radius="0.007" length="0.03"/></geometry></visual></link>
  <joint name="{f}_base" type="revolute">
    <parent link="palm"/><child link="{f}_prox"/><origin xyz="{x} 0 0.04"/><axis xyz="-1 0 0"/>
    <limit lower="-0.3" upper="1.2" effort="1" velocity="1"/>
  </joint>
  <joint name="{f}_tip" type="revolute">
    <parent link="{f}_prox"/><child link="{f}_dist"/><origin xyz="0 0 0.04"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="1.5" effort="1" velocity="1"/>{mimic}
  </joint>"""

MIMIC = '\n    <mimic joint="left_tip" multiplier="0.5" offset="0.1"/>'


def pincer_urdf(palm_geometry: str = '<box size="0.08 0.02 0.08"/>') -> str:
    fingers = FINGER.format(f="left", x=-0.025, mimic="") + FINGER.format(f="right", x=0.025, mimic=MIMIC)
    return (f'<?xml version="1.0"?>\n<robot name="pincer">\n  <link name="palm"><visual><geometry>{palm_geometry}'
            f'</geometry></visual></link>{fingers}\n</robot>\n')


MANIFEST = """\
description: two-finger test gripper
model:
  urdf: pincer.urdf
palm:
  normal: [0, 1, 0]
collision:
  delta: 0.02
clouds:
  surface_points: 3000
  min_points_per_link: 200
"""


def write_gripper(folder: Path, manifest: str = MANIFEST, urdf: str | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "gripper.yaml").write_text(manifest)
    (folder / "pincer.urdf").write_text(pincer_urdf() if urdf is None else urdf)
    return folder


# ---- the command line on the test gripper ------------------------------------------------
def tiny(pincer, *extra: str, precision: str | None = "32-true") -> list[str]:
    """A small model of the test gripper on the command line. In float32 unless ``precision`` says
    otherwise (``None``: unset, so the hardware's rule: ``gripper_cvae.precision``), so that the
    small learning checks built on it answer alike on CPUs with and without bf16 units."""
    pinned = ["--trainer.precision", precision] if precision else []
    return ["--gripper", str(pincer), "--model.point_widths", "[16, 32]", "--model.joint_widths", "[32]",
            "--model.decoder_widths", "[64]", "--model.latent_dim", "4", "--model.best_of", "4",
            "--data.num_points", "64", "--data.batch_size", "32", "--data.batches_per_epoch", "4",
            "--data.val_size", "64", "--data.test_size", "64", "--trainer.enable_model_summary", "false",
            "--trainer.log_every_n_steps", "1", *pinned, *extra]


def pincer_clouds(pincer, n: int, seed: int = 1) -> torch.Tensor:
    """``(n, 64, 3)`` clouds of the test gripper at random collision-free configurations."""
    from gripper_cvae import load_gripper
    from gripper_cvae.data.sampling import PairSampler, seeded_generator

    sampler = PairSampler(load_gripper(pincer, log=lambda *_: None), num_points=64)
    return sampler.sample(n, seeded_generator(seed))["points"]


TINY = dict(point_widths=(16, 32), joint_widths=(32,), decoder_widths=(64,), latent_dim=4, best_of=4, num_points=64)
"""A model small enough for unit tests (``GripperCVAE(gripper, **TINY)``): what it learns is not the point."""

CSV = ["--trainer.logger", "lightning.pytorch.loggers.CSVLogger", "--trainer.logger.save_dir", "outputs"]


def run_cli(args: list[str], cwd: Path, **kw) -> subprocess.CompletedProcess:
    # not the W&B service of a run this process started (wandb.init sets WANDB_SERVICE): the command's own
    inherited = {k: v for k, v in os.environ.items() if k != "WANDB_SERVICE"}
    env = {**inherited, "WANDB_SILENT": "true", **kw.pop("env", {})}
    return subprocess.run([sys.executable, "-m", "gripper_cvae", *args], cwd=cwd, capture_output=True,
                          text=True, env=env, **kw)


# ---- data ------------------------------------------------------------------------------
def fingerprint(batch) -> float:
    return round(float(batch["joints"].sum()) + float(batch["points"].sum()), 4)


def make_dm(pincer, **kw):
    args = dict(gripper=pincer, cloud="dense", num_points=64, batch_size=16, batches_per_epoch=4, val_size=40,
                test_size=24, seed=3)
    args.update(kw)
    return GripperDataModule(**args)


class Recorder(L.LightningModule):
    """A real module with one parameter; it records the batches it trains on."""

    def __init__(self):
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(3))
        self.seen = []

    def training_step(self, batch, batch_idx):
        self.seen.append(fingerprint(batch))
        return ((batch["joints"] - self.w) ** 2).mean()

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


# ---- ROS bags -------------------------------------------------------------------------------
def pointcloud2(typestore, points: np.ndarray, stamp: float, big_endian: bool = False, pad: int = 4):
    """A sensor_msgs/PointCloud2 with x y z float32 and an extra intensity field, ``pad`` padding bytes a point."""
    t = typestore.types
    order = ">" if big_endian else "<"
    step = 16 + pad
    dtype = np.dtype({"names": ["x", "y", "z", "i"], "formats": [order + "f4"] * 4, "offsets": [0, 4, 8, 12],
                      "itemsize": step})
    data = np.zeros(len(points), dtype=dtype)
    data["x"], data["y"], data["z"], data["i"] = points[:, 0], points[:, 1], points[:, 2], 1.0
    field = t["sensor_msgs/msg/PointField"]
    fields = [field(name=n, offset=o, datatype=7, count=1) for n, o in zip("xyzi", (0, 4, 8, 12))]
    header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=int(stamp),
                                                                              nanosec=int(stamp % 1 * 1e9)),
                                      frame_id="camera")
    return t["sensor_msgs/msg/PointCloud2"](header=header, height=1, width=len(points), fields=fields,
                                            is_bigendian=big_endian, point_step=step, row_step=step * len(points),
                                            data=np.frombuffer(data.tobytes(), np.uint8), is_dense=False)


def write_bag(path: Path, clouds: list[np.ndarray], stamps: list[float], ros: int = 2) -> Path:
    """A ROS 1 ``.bag`` (``ros=1``, with a second, non-cloud topic) or ROS 2 bag folder of PointCloud2
    messages on ``/camera/points``, written by rosbags; every other message big-endian."""
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_HUMBLE)
    msgtype = "sensor_msgs/msg/PointCloud2"
    if ros == 1:
        from rosbags.rosbag1 import Writer

        with Writer(path) as writer:
            conn = writer.add_connection("/camera/points", msgtype, typestore=typestore)
            other = writer.add_connection("/joint_states", "std_msgs/msg/String", typestore=typestore)
            for i, (c, s) in enumerate(zip(clouds, stamps)):
                writer.write(conn, int(s * 1e9), typestore.serialize_ros1(pointcloud2(typestore, c, s, i % 2 == 1),
                                                                            msgtype))
            writer.write(other, int(stamps[0] * 1e9), typestore.serialize_ros1(
                typestore.types["std_msgs/msg/String"](data="x"), "std_msgs/msg/String"))
    else:
        from rosbags.rosbag2 import Writer

        with Writer(path, version=9) as writer:
            conn = writer.add_connection("/camera/points", msgtype, typestore=typestore)
            for i, (c, s) in enumerate(zip(clouds, stamps)):
                writer.write(conn, int(s * 1e9), typestore.serialize_cdr(pointcloud2(typestore, c, s, i % 2 == 1),
                                                                           msgtype))
    return path


# ---- a second process on a file lock -------------------------------------------------------
LOCK_LOG = ("import logging, sys; logging.basicConfig(stream=sys.stderr); "
            "logging.getLogger('filelock').setLevel(logging.DEBUG); ")
"""Python code that makes a child process log filelock's waits on its stderr (``python -c LOCK_LOG + code``)."""


def wait_until_blocked(proc: subprocess.Popen, lock_file: Path, timeout: float = 120.0) -> None:
    """Return once ``proc`` (run with :data:`LOCK_LOG`, ``stderr=PIPE``, text) logs that it waits on
    ``lock_file`` (filelock: "Lock ... not acquired on FILE, waiting ..."); fail if it exits first or
    says nothing of it within ``timeout`` seconds. No sleep: the child itself says it is blocked."""
    deadline, said = time.monotonic() + timeout, ""
    while time.monotonic() < deadline:
        if select.select([proc.stderr], [], [], 0.5)[0]:
            line = proc.stderr.readline()
            said += line
            if "not acquired on" in line and str(lock_file) in line:
                return
            if not line:  # end of file: the child is gone
                break
        elif proc.poll() is not None:
            break
    raise AssertionError(f"the child never waited on {lock_file} (exit {proc.poll()}); it said: {said[-2000:]}")


# ---- W&B -------------------------------------------------------------------------------
WANDB_BLOCK, WANDB_HEADER = 32768, 7
"""The ``.wandb`` file's framing (LevelDB's log format): 32 KiB blocks of records, each with a
7-byte header (CRC, length, type: 1 whole, 2 first, 3 middle, 4 last part); the file opens with a
7-byte ``:W&B`` header."""


def wandb_records(path: Path) -> list:
    """The records of an offline run's ``.wandb`` file, parsed with W&B's own protobuf schema
    (``wandb.proto.wandb_internal_pb2.Record``): wandb 0.32 ships no Python reader of the file."""
    from wandb.proto.wandb_internal_pb2 import Record

    data = Path(path).read_bytes()
    assert data[:4] == b":W&B", f"{path} is not a W&B run file"
    records, parts, offset = [], b"", WANDB_HEADER
    while offset + WANDB_HEADER <= len(data):
        left = WANDB_BLOCK - offset % WANDB_BLOCK
        if left < WANDB_HEADER:  # a block's tail too short for a header is padding
            offset += left
            continue
        length, kind = int.from_bytes(data[offset + 4:offset + 6], "little"), data[offset + 6]
        if length == 0 and kind == 0:
            break
        parts += data[offset + WANDB_HEADER:offset + WANDB_HEADER + length]
        offset += WANDB_HEADER + length
        if kind in (1, 4):  # a whole record, or a record's last part
            record = Record()
            record.ParseFromString(parts)
            records.append(record)
            parts = b""
    return records
