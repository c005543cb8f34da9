"""``PredictionWriter``: writes ``predict`` results as ``.npy`` and ``.csv`` (joint names, where each cloud came from)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import torch
from lightning.pytorch.callbacks import BasePredictionWriter
from pytorch_kinematics.transforms import matrix_to_quaternion


class PredictionWriter(BasePredictionWriter):
    """Writes the predicted joints (radians) of all clouds of a ``predict`` run.

    Args:
        output: file stem; default: the input's path (a file, a folder or a bag) with
            ``.joints`` appended, giving ``clouds.joints.npy`` (``(N, J)`` float32) and
            ``clouds.joints.csv``: a header, then one row per cloud: where it came from
            (``cloud``: ``file``, ``file[i]`` or ``bag:topic[i]``), its ``time`` (a message's
            stamp or a file's modification time, seconds since the epoch; empty for the clouds
            of one array), the finite ``points`` it had, the ``nan_dropped`` ones, then the
            joints under their URDF names. For an any-frame model also ``clouds.poses.npy``
            (``(N, 4, 4)``: the root frame's pose in each cloud's frame, metres) and the CSV
            columns ``x y z`` (metres) and ``qw qx qy qz`` (its rotation as a unit quaternion).
    """

    COLUMNS = ["cloud", "time", "points", "nan_dropped"]
    POSE_COLUMNS = ["x", "y", "z", "qw", "qx", "qy", "qz"]

    def __init__(self, output: str | None = None):
        super().__init__(write_interval="epoch")
        self.output = output
        self.written: list[Path] = []

    def write_on_epoch_end(self, trainer, pl_module, predictions, batch_indices) -> None:
        joints = torch.cat([p["joints"].cpu() for p in predictions]).numpy()
        clamped = sum(p["clamped"].cpu() for p in predictions)
        poses = torch.cat([p["pose"].cpu() for p in predictions]) if "pose" in predictions[0] else None
        frames = trainer.datamodule.frames
        stem = Path(self.output) if self.output else Path(trainer.datamodule.path).with_suffix(".joints")
        stem.parent.mkdir(parents=True, exist_ok=True)
        npy, csv_path = stem.with_name(stem.name + ".npy"), stem.with_name(stem.name + ".csv")
        np.save(npy, joints.astype(np.float32))
        self.written = [npy, csv_path]
        pose_columns, pose_rows = [], [[] for _ in joints]
        if poses is not None:
            poses_npy = stem.with_name(stem.name.removesuffix(".joints") + ".poses.npy")
            np.save(poses_npy, poses.numpy().astype(np.float32))
            self.written.append(poses_npy)
            quaternion = matrix_to_quaternion(poses[:, :3, :3].double())
            pose_columns = self.POSE_COLUMNS
            pose_rows = torch.cat([poses[:, :3, 3].double(), quaternion], 1).tolist()
        with csv_path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(self.COLUMNS + list(pl_module.gripper.joint_names) + pose_columns)
            for frame, q, pose in zip(frames, joints.tolist(), pose_rows):
                time = "" if frame.time is None else f"{frame.time:.9f}"
                writer.writerow([frame.label, time, len(frame.points), frame.dropped, *q, *pose])
        print(f"gripper-cvae: wrote {len(joints)} joint configurations (radians) to {npy} and {csv_path}"
              + (f", and their poses to {self.written[-1]}" if poses is not None else ""))
        print(f"gripper-cvae: {input_report(frames, pl_module.hparams.num_points)}")
        print(f"gripper-cvae: {clamping_report(clamped, pl_module.gripper.joint_names)}")


def input_report(frames, n: int) -> str:
    """One line: how many clouds were resampled to the model's ``n`` points and how many NaN points were dropped."""
    other = [len(f.points) for f in frames if len(f.points) != n]
    dropped = [f.dropped for f in frames if f.dropped]
    parts = [f"resampled {len(other)} cloud(s) of {min(other)}-{max(other)} points to the model's {n}"
             if other else f"every cloud had the model's {n} points"]
    if dropped:
        parts.append(f"dropped {sum(dropped)} NaN or infinite point(s) from {len(dropped)} cloud(s)")
    return "; ".join(parts)


def clamping_report(clamped: torch.Tensor, names: list[str]) -> str:
    """One line: how many predicted values of each joint were clamped onto the URDF limits, ``(J,)`` counts."""
    total = int(clamped.sum())
    if not total:
        return "no predicted value lay outside the URDF joint limits"
    worst = ", ".join(f"{names[j]} {int(clamped[j])}" for j in clamped.argsort(descending=True)[:5] if clamped[j])
    return f"clamped {total} predicted value(s) onto the URDF joint limits (most: {worst})"
