"""``PredictionWriter``: writes ``predict`` results as ``.npy`` and ``.csv`` (joint names, where each cloud came from)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import torch
from lightning.pytorch.callbacks import BasePredictionWriter
from pytorch_kinematics.transforms import matrix_to_quaternion

from gripper_cvae.data.cloud_files import files_in
from gripper_cvae.data.preparation import STEPS
from gripper_cvae.errors import GripperError
from gripper_cvae.grasps.layouts import WRITERS, write_grasps
from gripper_cvae.inference.answer import Answer
from gripper_cvae.outputs import check_outputs, staged


class PredictionWriter(BasePredictionWriter):
    """Writes the :class:`~gripper_cvae.inference.answer.Answer` s of all clouds of a ``predict`` run.

    Args:
        output: file stem; default: the input's path (a file, a folder or a bag) with
            ``.joints`` appended, giving ``clouds.joints.npy`` (``(N, J)`` float32) and
            ``clouds.joints.csv``: a header, then one row per cloud: where it came from
            (``cloud``: ``file``, ``file[i]`` or ``bag:topic[i]``), its ``time`` (a message's
            stamp or a file's modification time, seconds since the epoch; empty for the clouds
            of one array), the finite ``points`` it had, the ``nan_dropped`` ones, ``fit_mm``
            (the mean distance of 64 of its points from the answered hand's surface) and ``fit``
            (``poor`` beyond the model's limit, else ``ok``: :meth:`~gripper_cvae.inference.Predictor.fit_limit`),
            then the joints under their URDF names. Where the answers estimate the pose (a model that
            reads any frame) also ``clouds.poses.npy`` (``(N, 4, 4)``: the root frame's pose in each
            cloud's frame, metres) and the CSV columns ``x y z`` (metres) and ``qw qx qy qz`` (its
            rotation as a unit quaternion). With ``--predictor.track true`` also the column ``track``:
            ``tracked`` (answered from the frame before), ``first`` or ``reinitialised`` (answered in
            full: the stream's first frame, or the track was lost).
        layout: also write the answers in a grasp dataset's layout (``dexgraspnet``: ``clouds.dexgraspnet.npy``;
            ``multidex``, ``cmap``: ``clouds.multidex.pt``, ``clouds.cmap.pt``;
            :func:`~gripper_cvae.grasps.layouts.write_grasps`), the gripper's joint map turning joints and
            pose into that layout's, each cloud's name as the object's.
    """

    COLUMNS = ["cloud", "time", "points", "nan_dropped", "fit_mm", "fit"]
    POSE_COLUMNS = ["x", "y", "z", "qw", "qx", "qy", "qz"]

    def __init__(self, output: str | None = None, layout: str | None = None):
        super().__init__(write_interval="epoch")
        if layout is not None and layout not in WRITERS:
            raise GripperError(f"answers are written in the layouts {sorted(WRITERS)}, not '{layout}'",
                               field="predictions.layout")
        self.output = output
        self.layout = layout
        self.inputs: list[Path] = []
        """Files this run reads besides the clouds and ``--ckpt_path`` (a joint model's checkpoint):
        an output never replaces one of them."""
        self.written: list[Path] = []

    def files(self, trainer, pose: bool) -> list[Path]:
        """``pose``: the answers estimate the pose (:attr:`Answer.estimated_pose`)."""
        # the .npy and .csv (and .poses.npy) this run writes
        stem = Path(self.output) if self.output else _default_stem(Path(trainer.datamodule.path))
        files = [stem.with_name(stem.name + ".npy"), stem.with_name(stem.name + ".csv")]
        if pose:
            files.append(stem.with_name(stem.name.removesuffix(".joints") + ".poses.npy"))
        if self.layout:
            files.append(stem.with_name(f"{stem.name.removesuffix('.joints')}.{self.layout}{WRITERS[self.layout]}"))
        return files

    def read(self, trainer) -> list[Path]:
        """Every file this run reads: the clouds (each file of a folder), the checkpoints."""
        path = Path(trainer.datamodule.path)
        return [path, *files_in(path), *([Path(trainer.ckpt_path)] if trainer.ckpt_path else []), *self.inputs]

    def on_predict_start(self, trainer, pl_module) -> None:
        """Refuse an output that is an input before any cloud is answered."""
        check_outputs(self.files(trainer, pose=True), self.read(trainer))  # every file it may write

    def write_on_epoch_end(self, trainer, pl_module, predictions, batch_indices) -> None:
        answer = Answer.cat([p.cpu() for p in predictions])
        joints, clamped = answer.joints.numpy(), answer.clamped
        fit, poor = answer.score.tolist(), answer.poor_fit.tolist()
        poses = answer.pose if answer.estimated_pose else None
        frames = trainer.datamodule.frames
        files = self.files(trainer, answer.estimated_pose)
        pose_columns, pose_rows = [], [[] for _ in joints]
        track = track_labels(answer.tracked)
        if poses is not None:
            quaternion = matrix_to_quaternion(poses[:, :3, :3].double())
            pose_columns = self.POSE_COLUMNS
            pose_rows = torch.cat([poses[:, :3, 3].double(), quaternion], 1).tolist()
        # every file whole or none: a failure leaves an earlier run's outputs as they were
        with staged(files, self.read(trainer)) as partial:
            with partial[0].open("wb") as fh:
                np.save(fh, joints.astype(np.float32))
            if poses is not None:
                with partial[2].open("wb") as fh:
                    np.save(fh, poses.numpy().astype(np.float32))
            if self.layout:
                write_grasps(partial[-1], self.layout, pl_module.gripper, answer.joints, answer.pose,
                             [frame.label for frame in frames])
            with partial[1].open("w", newline="", encoding="utf-8") as fh:
                writer = csv.writer(fh)
                writer.writerow(self.COLUMNS + (["track"] if track else []) + list(pl_module.gripper.joint_names)
                                + pose_columns)
                for i, (frame, q, pose, mm, bad) in enumerate(zip(frames, joints.tolist(), pose_rows, fit, poor)):
                    time = "" if frame.time is None else f"{frame.time:.9f}"
                    writer.writerow([frame.label, time, len(frame.points), frame.dropped, f"{mm:.2f}",
                                     "poor" if bad else "ok", *track[i:i + 1], *q, *pose])
        self.written = files
        npy, csv_path = files[:2]
        print(f"gripper-cvae: wrote {len(joints)} joint configurations (radians) to {npy} and {csv_path}"
              + (f", and their poses to {files[2]}" if poses is not None else "")
              + (f", and in the {self.layout} layout to {files[-1]}" if self.layout else ""))
        print(f"gripper-cvae: {input_report(frames, pl_module.hparams.num_points)}")
        print(f"gripper-cvae: {clamping_report(clamped, pl_module.gripper.joint_names)}")
        if track:
            again = [f.label for f, t in zip(frames, track) if t == "reinitialised"]
            print(f"gripper-cvae: tracked {track.count('tracked')} of {len(track)} frames from the frame before; "
                  + (f"the track was lost and the frame answered in full at {len(again)}: {', '.join(again[:5])}"
                     if again else "the track was never lost"))
        if any(poor):
            labels = [f.label for f, bad in zip(frames, poor) if bad]
            print(f"gripper-cvae: warning: {len(labels)} cloud(s) lie farther from their answered hand than clouds "
                  f"like the model's training ones ({answer.fit_limit:.1f} mm; column fit = poor), e.g. "
                  f"{', '.join(labels[:3])}: they are probably not this hand, or not in the frame the model reads; "
                  f"--predictor.strict true refuses them")


def _default_stem(path: Path) -> Path:
    """``clouds.npy`` -> ``clouds.joints``; a folder or a bag ``scans`` -> ``scans.joints``."""
    return path.with_suffix(".joints") if path.is_file() else path.with_name(path.name + ".joints")


def track_labels(tracked: torch.Tensor | None) -> list[str]:
    """The CSV's ``track`` column of a stream's :attr:`Answer.tracked` (empty when the clouds were not tracked).

    >>> track_labels(torch.tensor([False, True, False, True]))
    ['first', 'tracked', 'reinitialised', 'tracked']
    """
    if tracked is None:
        return []
    return ["tracked" if t else "first" if i == 0 else "reinitialised" for i, t in enumerate(tracked.tolist())]


def input_report(frames, n: int) -> str:
    """One line: how many clouds were resampled to the model's ``n`` points, how many NaN points were dropped
    and how many points each scene-preparation step removed (``--data.scene.*``)."""
    other = [len(f.points) for f in frames if len(f.points) != n]
    dropped = [f.dropped for f in frames if f.dropped]
    parts = [f"resampled {len(other)} cloud(s) of {min(other)}-{max(other)} points to the model's {n}"
             if other else f"every cloud had the model's {n} points"]
    if dropped:
        parts.append(f"dropped {sum(dropped)} NaN or infinite point(s) from {len(dropped)} cloud(s)")
    steps = {step: [f.removed[step] for f in frames if f.removed.get(step)] for step in STEPS}
    prepared = [f"{step} {sum(counts)} from {len(counts)} cloud(s)" for step, counts in steps.items() if counts]
    if any(f.removed for f in frames):
        parts.append("scene preparation removed " + (", ".join(prepared) or "nothing"))
    return "; ".join(parts)


def clamping_report(clamped: torch.Tensor, names: list[str]) -> str:
    """One line: how many predicted values of each joint were clamped onto the URDF limits, ``(J,)`` counts."""
    total = int(clamped.sum())
    if not total:
        return "no predicted value lay outside the URDF joint limits"
    worst = ", ".join(f"{names[j]} {int(clamped[j])}" for j in clamped.argsort(descending=True)[:5] if clamped[j])
    return f"clamped {total} predicted value(s) onto the URDF joint limits (most: {worst})"
