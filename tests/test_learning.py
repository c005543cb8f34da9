"""Slow learning checks (marked slow; CI runs them): a short fit of every built-in gripper on
dense clouds, a longer Allegro fit for the other cloud kinds and for sensor-like dense
clouds (the validation clouds are then sensor-like too), and an any-frame Allegro fit.

Budgets are training steps with a fixed seed, so a loaded machine trains the same model more
slowly instead of a worse one; ``max_time`` is only a cap. Each bar is the ratio of the
held-out joint error to the mid-range guess's, measured with these budgets and printed by
``python -m pytest -m slow tests/test_learning.py -s``, times 1.25: a 25% regression fails.
"""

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


def fit_and_compare(tmp_path: Path, gripper: str, cloud: str, steps: int, *extra: str) -> tuple[float, float]:
    """Train with configs/default.yaml through the CLI for ``steps`` steps (seed 0); returns the
    last held-out ``val/joint_rad`` and the mid-range guess's error on the same configurations."""
    args = ["fit", "--config", str(CONFIGS / "default.yaml"), *extra, "--gripper", gripper, "--data.cloud", cloud,
            "--data.val_size", "1000", "--trainer.max_steps", str(steps), "--trainer.max_time", "00:00:20:00",
            "--seed_everything", "0", "--trainer.val_check_interval", str(steps // 4),
            "--trainer.logger", "lightning.pytorch.loggers.CSVLogger", "--trainer.logger.save_dir", "outputs",
            "--data.batches_per_epoch", str(steps)]
    assert main(args) == 0
    rows = [r for r in csv.DictReader((tmp_path / "outputs/version_0/metrics.csv").open()) if r["val/joint_rad"]]
    assert int(rows[-1]["step"]) == steps - 1, "the step budget, not the time cap, ended the run"
    error = float(rows[-1]["val/joint_rad"])
    # the same held-out configurations (a sensor changes the clouds only), answered with mid-range
    dm = GripperDataModule(gripper, cloud=cloud, val_size=1000, batch_size=256)
    dm.setup("fit")
    k = dm.gripper.kinematics
    mid = ((k.lower + k.upper) / 2 - dm._val["joints"]).abs().mean().item()
    assert torch.isfinite(torch.tensor(error))
    return error, mid


SHORT_STEPS = 600
# measured ratios: ability 0.191, allegro 0.595, barrett 0.128, ezgripper 0.274, inspire 0.242, leap 0.729,
# robotiq_2f85 0.126, robotiq_3f 0.522, shadow 0.724 (the LEAP-type hand's thumb roll and the Shadow's
# coupled distal joints are what the clouds leave most ambiguous)
SHORT_BARS = {"ability": 0.24, "allegro": 0.75, "barrett": 0.16, "ezgripper": 0.35, "inspire": 0.31, "leap": 0.92,
              "robotiq_2f85": 0.16, "robotiq_3f": 0.66, "shadow": 0.91}
"""Error / mid-range bars after SHORT_STEPS dense steps: measured ratio x 1.25."""


@pytest.mark.parametrize("gripper", sorted(discover()))
def test_a_short_fit_of_every_built_in_gripper_beats_the_mid_range_guess(gripper, tmp_path, monkeypatch):
    """Each gripper folder, trained on dense clouds for SHORT_STEPS steps."""
    monkeypatch.chdir(tmp_path)
    error, mid = fit_and_compare(tmp_path, gripper, "dense", SHORT_STEPS)
    print(f"{gripper}: held-out joint error {error:.3f} rad after {SHORT_STEPS} steps, mid-range guess {mid:.3f} "
          f"rad, ratio {error / mid:.3f}")
    # a built-in folder added without a measured bar must at least clearly beat mid-range
    assert error < SHORT_BARS.get(gripper, 0.9) * mid


LONG_STEPS = 1500
# measured ratios: handprint 0.517, cluster 0.453, dense, sensor.yaml 0.583
LONG_BARS = {"handprint": 0.65, "cluster": 0.57, "dense, sensor.yaml": 0.73}
"""Error / mid-range bars of the Allegro's other kinds after LONG_STEPS steps: measured ratio x 1.25."""


@pytest.mark.parametrize("cloud, sensor", [("handprint", None), ("cluster", None), ("dense", "sensor.yaml")])
def test_a_longer_fit_of_other_cloud_kinds_beats_the_mid_range_guess(cloud, sensor, tmp_path, monkeypatch):
    """The Allegro's other cloud kinds, and dense clouds as one camera sees them (one view, 1 mm noise)."""
    monkeypatch.chdir(tmp_path)
    extra = ["--config", str(CONFIGS / sensor)] if sensor else []
    error, mid = fit_and_compare(tmp_path, "allegro", cloud, LONG_STEPS, *extra)
    name = f"{cloud}, {sensor}" if sensor else cloud
    print(f"{name}: held-out joint error {error:.3f} rad after {LONG_STEPS} steps, mid-range guess {mid:.3f} rad, "
          f"ratio {error / mid:.3f}")
    assert error < LONG_BARS[name] * mid


ANY_FRAME_STEPS = 1500
# measured: rotation error 11.42 degrees, 77.3% of clouds within 10 degrees, joint error ratio 0.734
ANY_FRAME_BARS = {"rotation_deg": 14.3, "converged_pct": 61.8, "ratio": 0.92}
"""Bars of an any-frame Allegro fit (complete clouds in a camera's frame, the rotation uniform over
SO(3)) after ANY_FRAME_STEPS steps: the measured rotation error and joint ratio x 1.25, the share of
converged clouds / 1.25."""


def test_an_any_frame_fit_learns_the_pose_and_the_joints(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    error, mid = fit_and_compare(tmp_path, "allegro", "dense", ANY_FRAME_STEPS, "--model.pose", "true",
                                 "--data.sensor.camera", "true")
    rows = [r for r in csv.DictReader((tmp_path / "outputs/version_0/metrics.csv").open()) if r["val/rotation_deg"]]
    rotation, converged = float(rows[-1]["val/rotation_deg"]), float(rows[-1]["val/converged_pct"])
    print(f"any frame: rotation error {rotation:.2f} degrees, {converged:.1f}% within 10 degrees, joint error "
          f"{error:.3f} rad after {ANY_FRAME_STEPS} steps, mid-range guess {mid:.3f} rad, ratio {error / mid:.3f}")
    assert rotation < ANY_FRAME_BARS["rotation_deg"] and converged > ANY_FRAME_BARS["converged_pct"]
    assert error < ANY_FRAME_BARS["ratio"] * mid
