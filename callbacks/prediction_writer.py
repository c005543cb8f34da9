"""``PredictionWriter``: writes ``predict`` results as ``.npy`` and ``.csv`` with joint names."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import torch
from lightning.pytorch.callbacks import BasePredictionWriter


class PredictionWriter(BasePredictionWriter):
    """Writes the predicted joints (radians) of all clouds of a ``predict`` run.

    Args:
        output: file stem; default: the input cloud file's path with ``.joints`` appended,
            giving ``clouds.joints.npy`` (``(N, J)`` float32) and ``clouds.joints.csv``
            (a header of joint names, then one row per cloud).
    """

    def __init__(self, output: str | None = None):
        super().__init__(write_interval="epoch")
        self.output = output
        self.written: list[Path] = []

    def write_on_epoch_end(self, trainer, pl_module, predictions, batch_indices) -> None:
        joints = torch.cat([p["joints"].cpu() for p in predictions]).numpy()
        clamped = sum(p["clamped"].cpu() for p in predictions)
        stem = Path(self.output) if self.output else Path(trainer.datamodule.path).with_suffix(".joints")
        stem.parent.mkdir(parents=True, exist_ok=True)
        npy, csv_path = stem.with_name(stem.name + ".npy"), stem.with_name(stem.name + ".csv")
        np.save(npy, joints.astype(np.float32))
        with csv_path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(pl_module.gripper.joint_names)
            writer.writerows(joints.tolist())
        self.written = [npy, csv_path]
        print(f"gripper-cvae: wrote {len(joints)} joint configurations (radians) to {npy} and {csv_path}")
        print(f"gripper-cvae: {clamping_report(clamped, pl_module.gripper.joint_names)}")


def clamping_report(clamped: torch.Tensor, names: list[str]) -> str:
    """One line: how many predicted values of each joint were clamped onto the URDF limits, ``(J,)`` counts."""
    total = int(clamped.sum())
    if not total:
        return "no predicted value lay outside the URDF joint limits"
    worst = ", ".join(f"{names[j]} {int(clamped[j])}" for j in clamped.argsort(descending=True)[:5] if clamped[j])
    return f"clamped {total} predicted value(s) onto the URDF joint limits (most: {worst})"
