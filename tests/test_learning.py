"""Slow learning checks (marked slow; CI runs them): a short fit of every built-in gripper on
dense clouds, a longer Allegro fit for the other cloud kinds and for sensor-like dense
clouds (the validation clouds are then sensor-like too), and an any-frame Allegro fit.

Budgets are training steps with a fixed seed, so a loaded machine trains the same model more
slowly instead of a worse one; ``max_time`` is only a cap. The fits run in fp32: bf16 autocast
takes other kernels on CPUs with and without bf16 units (AMX, AVX512-BF16), and a short fit is
chaotic enough that they ended far apart (the Ability hand's ratio 0.191 on one CI machine,
0.313 on another). Each fit is scored by its best validation, the checkpoint a user keeps,
rather than by its last, which one late Adam spike can move. Each bar is the ratio of that
error to the mid-range guess's, the larger of seed 0's and seed 1's (``fit_and_compare``'s
``seed``; the tests run seed 0) on the machines named beside it, printed by ``python -m pytest
-m slow tests/test_learning.py -s``, times 1.25.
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


def fit_and_compare(tmp_path: Path, gripper: str, cloud: str, steps: int, *extra: str,
                    seed: int = 0) -> tuple[float, float, dict[str, str]]:
    """Train with configs/default.yaml in fp32 through the CLI for ``steps`` steps (weights seeded
    with ``seed``, the run under ``tmp_path/seed-<seed>``); returns the best held-out
    ``val/joint_rad`` of its four validations, the mid-range guess's error on the same
    configurations, and that validation's row of ``metrics.csv``."""
    save_dir = tmp_path / f"seed-{seed}" / "outputs"
    args = ["fit", "--config", str(CONFIGS / "default.yaml"), *extra, "--gripper", gripper, "--data.cloud", cloud,
            "--data.val_size", "1000", "--trainer.max_steps", str(steps), "--trainer.max_time", "00:00:20:00",
            "--trainer.precision", "32-true",
            "--seed_everything", str(seed), "--trainer.val_check_interval", str(steps // 4),
            "--trainer.logger", "lightning.pytorch.loggers.CSVLogger", "--trainer.logger.save_dir", str(save_dir),
            "--data.batches_per_epoch", str(steps)]
    assert main(args) == 0
    rows = [r for r in csv.DictReader((save_dir / "version_0/metrics.csv").open()) if r["val/joint_rad"]]
    assert int(rows[-1]["step"]) == steps - 1, "the step budget, not the time cap, ended the run"
    best = min(rows, key=lambda r: float(r["val/joint_rad"]))
    error = float(best["val/joint_rad"])
    # the same held-out configurations (a sensor changes the clouds only), answered with mid-range
    dm = GripperDataModule(gripper, cloud=cloud, val_size=1000, batch_size=256)
    dm.setup("fit")
    k = dm.gripper.kinematics
    mid = ((k.lower + k.upper) / 2 - dm._val["joints"]).abs().mean().item()
    assert torch.isfinite(torch.tensor(error))
    return error, mid, best


SHORT_STEPS = 600
# measured ratios, seed 0 / seed 1: ability 0.266 / 0.232, allegro 0.562 / 0.590, barrett 0.096 / 0.132,
# ezgripper 0.226 / 0.263, inspire 0.289 / 0.238, leap 0.722 / 0.749, robotiq_2f85 0.053 / 0.104 (on an AMD
# EPYC with AVX2, where the rest passed their bars: 0.134 / 0.102), robotiq_3f 0.546 / 0.544, shadow 0.709 / 0.718
# (the LEAP-type hand's thumb roll and the Shadow's coupled distal joints are what the clouds leave most ambiguous)
SHORT_BARS = {"ability": 0.34, "allegro": 0.74, "barrett": 0.17, "ezgripper": 0.33, "inspire": 0.37, "leap": 0.94,
              "robotiq_2f85": 0.17, "robotiq_3f": 0.69, "shadow": 0.90}
"""Error / mid-range bars after SHORT_STEPS dense steps: the larger measured ratio x 1.25, rounded up."""


@pytest.mark.parametrize("gripper", sorted(discover()))
def test_a_short_fit_of_every_built_in_gripper_beats_the_mid_range_guess(gripper, tmp_path, monkeypatch):
    """Each gripper folder, trained on dense clouds for SHORT_STEPS steps."""
    monkeypatch.chdir(tmp_path)
    error, mid, _ = fit_and_compare(tmp_path, gripper, "dense", SHORT_STEPS)
    print(f"{gripper}: held-out joint error {error:.3f} rad after {SHORT_STEPS} steps, mid-range guess {mid:.3f} "
          f"rad, ratio {error / mid:.3f}")
    # a built-in folder added without a measured bar must at least clearly beat mid-range
    assert error < SHORT_BARS.get(gripper, 0.9) * mid


LONG_STEPS = 1500
# measured ratios, seed 0 / seed 1: handprint 0.523 / 0.522, cluster 0.478 / 0.444, dense, sensor.yaml 0.581 / 0.582
LONG_BARS = {"handprint": 0.66, "cluster": 0.60, "dense, sensor.yaml": 0.73}
"""Error / mid-range bars of the Allegro's other kinds after LONG_STEPS steps: the larger measured ratio x 1.25."""


@pytest.mark.parametrize("cloud, sensor", [("handprint", None), ("cluster", None), ("dense", "sensor.yaml")])
def test_a_longer_fit_of_other_cloud_kinds_beats_the_mid_range_guess(cloud, sensor, tmp_path, monkeypatch):
    """The Allegro's other cloud kinds, and dense clouds as one camera sees them (one view, 1 mm noise)."""
    monkeypatch.chdir(tmp_path)
    extra = ["--config", str(CONFIGS / sensor)] if sensor else []
    error, mid, _ = fit_and_compare(tmp_path, "allegro", cloud, LONG_STEPS, *extra)
    name = f"{cloud}, {sensor}" if sensor else cloud
    print(f"{name}: held-out joint error {error:.3f} rad after {LONG_STEPS} steps, mid-range guess {mid:.3f} rad, "
          f"ratio {error / mid:.3f}")
    assert error < LONG_BARS[name] * mid


ANY_FRAME_STEPS = 1500
# measured at the best validation, seed 0 / seed 1: rotation error 17.43 / 11.19 degrees, 67.6% / 77.7% of
# clouds within 10 degrees, joint error ratio 0.804 / 0.758 on an Intel Xeon with AVX-512; 55.10 / 12.25
# degrees, 27.4% / 73.2%, 1.022 / 0.762 on an AMD EPYC with AVX2 (seed 2 there: 16.51 degrees, 66.1%, 0.788)
ANY_FRAME_BARS = {"rotation_deg": 15.3, "converged_pct": 58.5, "ratio": 0.92}
"""Bars of the better of two any-frame Allegro fits (seeds 0 and 1; complete clouds in a camera's
frame, the rotation uniform over SO(3)) after ANY_FRAME_STEPS steps: the larger of the two
machines' better rotation errors x 1.25, the smaller of their better shares of converged clouds /
1.25, and a joint ratio clearly under the mid-range guess's. Two fits, because the pose's first
descent is a race that one fit in five lost within the budget (seed 0 on the AMD machine, at 55
degrees); a change that breaks the pose's learning fails both."""


def test_an_any_frame_fit_learns_the_pose_and_the_joints(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fits = []
    for seed in (0, 1):
        error, mid, best = fit_and_compare(tmp_path, "allegro", "dense", ANY_FRAME_STEPS, "--model.pose", "true",
                                           "--data.sensor.camera", "true", seed=seed)
        rotation, converged = float(best["val/rotation_deg"]), float(best["val/converged_pct"])
        print(f"any frame, seed {seed}: rotation error {rotation:.2f} degrees, {converged:.1f}% within 10 degrees, "
              f"joint error {error:.3f} rad after {ANY_FRAME_STEPS} steps, mid-range guess {mid:.3f} rad, ratio "
              f"{error / mid:.3f}")
        fits.append((rotation, converged, error / mid))
    rotation, converged, ratio = min(fits)
    assert rotation < ANY_FRAME_BARS["rotation_deg"] and converged > ANY_FRAME_BARS["converged_pct"]
    assert ratio < ANY_FRAME_BARS["ratio"]
