"""Slow learning checks (marked slow; CI runs them): a short fit of every built-in gripper on
dense clouds, and 2 minutes of Allegro training for the other cloud kinds and for sensor-like
dense clouds (the validation clouds are then sensor-like too)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import torch

from gripper_cvae.cli.main import main
from gripper_cvae.data.datamodule import GripperDataModule
from gripper_cvae.gripper.registry import discover

pytestmark = pytest.mark.slow

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def fit_and_compare(tmp_path: Path, gripper: str, cloud: str, duration: str, *extra: str) -> tuple[float, float]:
    """Train with configs/default.yaml through the CLI for ``duration`` (DD:HH:MM:SS); returns the
    last held-out ``val/joint_rad`` and the mid-range guess's error on the same configurations."""
    args = ["fit", "--config", str(CONFIGS / "default.yaml"), *extra, "--gripper", gripper, "--data.cloud", cloud,
            "--data.val_size", "1000", "--trainer.max_time", duration,
            "--trainer.logger", "lightning.pytorch.loggers.CSVLogger", "--trainer.logger.save_dir", "outputs",
            "--data.batches_per_epoch", "25"]
    assert main(args) == 0
    rows = [r for r in csv.DictReader((tmp_path / "outputs/version_0/metrics.csv").open()) if r["val/joint_rad"]]
    error = float(rows[-1]["val/joint_rad"])
    # the same held-out configurations (a sensor changes the clouds only), answered with mid-range
    dm = GripperDataModule(gripper, cloud=cloud, val_size=1000, batch_size=256)
    dm.setup("fit")
    k = dm.gripper.kinematics
    mid = ((k.lower + k.upper) / 2 - dm._val["joints"]).abs().mean().item()
    assert torch.isfinite(torch.tensor(error))
    return error, mid


@pytest.mark.parametrize("gripper", sorted(discover()))
def test_a_short_fit_of_every_built_in_gripper_beats_the_mid_range_guess(gripper, tmp_path, monkeypatch):
    """Each gripper folder, trained on dense clouds for 75 seconds. The bar is the slowest
    learner's: the LEAP-type hand, whose thumb roll the clouds leave ambiguous, measured at 70%
    of the mid-range error after 75 s; the others at 4-62% (the all-grippers table's margins
    after 2 minutes: docs/grippers.md)."""
    monkeypatch.chdir(tmp_path)
    error, mid = fit_and_compare(tmp_path, gripper, "dense", "00:00:01:15")
    print(f"{gripper}: held-out joint error {error:.3f} rad after 75 s, mid-range guess {mid:.3f} rad")
    assert error < 0.8 * mid


@pytest.mark.parametrize("cloud, sensor", [("handprint", None), ("cluster", None), ("dense", "sensor.yaml")])
def test_two_minutes_of_training_beat_the_mid_range_guess(cloud, sensor, tmp_path, monkeypatch):
    """The Allegro's other cloud kinds, and dense clouds as one camera sees them (one view, 1 mm noise)."""
    monkeypatch.chdir(tmp_path)
    extra = ["--config", str(CONFIGS / sensor)] if sensor else []
    error, mid = fit_and_compare(tmp_path, "allegro", cloud, "00:00:02:00", *extra)
    name = f"{cloud}, {sensor}" if sensor else cloud
    print(f"{name}: held-out joint error {error:.3f} rad after 2 min, mid-range guess {mid:.3f} rad")
    assert error < 0.7 * mid
