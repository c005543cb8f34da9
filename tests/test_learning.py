"""Slow learning checks (marked slow; CI runs them): 2 minutes of CPU training per cloud kind,
and for sensor-like dense clouds (the validation clouds are then sensor-like too)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import torch

from gripper_cvae.cli import main
from gripper_cvae.datamodule import GripperDataModule

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("cloud, sensor", [("dense", None), ("handprint", None), ("cluster", None),
                                           ("dense", "sensor.yaml")])
def test_two_minutes_of_training_beat_the_mid_range_guess(cloud, sensor, tmp_path, monkeypatch):
    """Each cloud kind, and dense clouds as one camera sees them (one view, 1 mm noise)."""
    monkeypatch.chdir(tmp_path)
    configs = Path(__file__).resolve().parents[1] / "configs"
    extra = ["--config", str(configs / sensor)] if sensor else []
    args = ["fit", "--config", str(configs / "default.yaml"), *extra, "--data.cloud", cloud, "--data.val_size", "1000",
            "--trainer.max_time", "00:00:02:00", "--trainer.logger", "lightning.pytorch.loggers.CSVLogger",
            "--trainer.logger.save_dir", "outputs", "--data.batches_per_epoch", "25"]
    assert main(args) == 0
    rows = [r for r in csv.DictReader((tmp_path / "outputs/version_0/metrics.csv").open()) if r["val/joint_rad"]]
    error = float(rows[-1]["val/joint_rad"])
    # the same held-out configurations (a sensor changes the clouds only), answered with mid-range
    dm = GripperDataModule("allegro", cloud=cloud, val_size=1000, batch_size=256)
    dm.setup("fit")
    k = dm.gripper.kinematics
    mid = ((k.lower + k.upper) / 2 - dm._val["joints"]).abs().mean().item()
    name = f"{cloud}, {sensor}" if sensor else cloud
    print(f"{name}: held-out joint error {error:.3f} rad after 2 min, mid-range guess {mid:.3f} rad")
    assert error < 0.7 * mid
    assert torch.isfinite(torch.tensor(error))
