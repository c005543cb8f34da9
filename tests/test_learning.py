"""Slow learning checks (marked slow; CI runs them): a short fit of every built-in gripper on
dense clouds, a longer Allegro fit for the other cloud kinds and for sensor-like dense
clouds (the validation clouds are then sensor-like too), and an any-frame Allegro fit.

Budgets are training steps with a fixed seed, and every fit runs on one intra-op thread, so that a
machine trains the same model bit for bit however loaded it is: the fit is then a function of the
kernels alone. A short fit is chaotic enough that other kernels end far apart (the Robotiq 2F-85's
ratio after 600 steps read 0.132 on one thread of an AMD EPYC and 0.087 on two threads of the same
machine, 0.090 on one thread of an Intel Xeon with AVX-512), so each bar is held per machine family (:func:`machine_family`:
the CPU's vendor, torch's SIMD dispatch level and the precision trained in) at 1.3x the ratio
measured there (:data:`MEASURED`). On a family not measured yet, the bar is 1.3x the largest
ratio this check has read on any machine, seed or thread count (:data:`WIDEST`), and the test says
so. Each fit is scored by its best validation, the checkpoint a user keeps, rather than by its
last, which one late Adam spike can move. The ratio is that error over the mid-range guess's.
``python -m pytest -m slow tests/test_learning.py -s`` prints each fit's ratio and family; a new
family's ratios go into :data:`MEASURED`, and the table in docs/grippers.md lists them.

The fits train in float32 but one: the Allegro's short fit trains at the precision the default
config trains at on this machine (``gripper_cvae.precision``: bf16 autocast on bf16 hardware),
so the precision users train with learns here too.
"""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import torch

from gripper_cvae.cli.main import main
from gripper_cvae.data.datamodule import GripperDataModule
from gripper_cvae.gripper.registry import discover
from gripper_cvae.precision import fastest_precision
from gripper_cvae.timing import threads

pytestmark = pytest.mark.slow

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def fit_and_compare(tmp_path: Path, gripper: str, cloud: str, steps: int, *extra: str, seed: int = 0,
                    precision: str | None = "32-true") -> tuple[float, float, dict[str, str]]:
    """Train with configs/default.yaml through the CLI for ``steps`` steps on one thread, at ``precision``
    (``None``: the config's, so the hardware's rule), the weights seeded with ``seed``, the run under
    ``tmp_path/seed-<seed>``; returns the best held-out
    ``val/joint_rad`` of its four validations, the mid-range guess's error on the same
    configurations, and that validation's row of ``metrics.csv``."""
    save_dir = tmp_path / f"seed-{seed}" / "outputs"
    args = ["fit", "--config", str(CONFIGS / "default.yaml"), *extra, "--gripper", gripper, "--data.cloud", cloud,
            "--data.val_size", "1000", "--trainer.max_steps", str(steps), "--trainer.max_time", "00:00:20:00",
            "--seed_everything", str(seed), "--trainer.val_check_interval", str(steps // 4),
            "--trainer.logger", "lightning.pytorch.loggers.CSVLogger", "--trainer.logger.save_dir", str(save_dir),
            "--data.batches_per_epoch", str(steps), *(["--trainer.precision", precision] if precision else [])]
    with threads(1):  # one thread on every machine: the kernels' summation order is then the family's alone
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


def machine_family(precision: str) -> str:
    """The family of kernels a fit runs on: ``"AuthenticAMD AVX2 32-true"`` (the CPU's vendor as
    /proc/cpuinfo names it, torch's SIMD dispatch level, the precision)."""
    vendor = next((line.split(":", 1)[1].strip() for line in _cpuinfo().splitlines()
                   if line.startswith("vendor_id")), "unknown")
    return f"{vendor} {torch.backends.cpu.get_cpu_capability()} {precision}"


def _cpuinfo() -> str:
    try:
        return Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""


MEASURED = {
    # seed 0, one thread, 2026-12-18, on an AMD EPYC (2 cores, no bf16 units; the model zoo training
    # on the other core): `python -m pytest -m slow tests/test_learning.py -s`
    "AuthenticAMD AVX2 32-true": {
        "ability": 0.220, "allegro": 0.580, "barrett": 0.129, "ezgripper": 0.249, "inspire": 0.288, "leap": 0.731,
        "robotiq_2f85": 0.132, "robotiq_3f": 0.527, "shadow": 0.717,
        "handprint": 0.516, "cluster": 0.493, "dense, sensor.yaml": 0.587,
        "any frame: rotation_deg": 15.92, "any frame: converged_pct": 66.5, "any frame": 0.805,
    },
    # seed 0, one thread, 2026-12-19, on an Intel Xeon at 2.0 GHz with AVX-512 (2 cores, no bf16 units; the
    # model zoo training on the other core): the same command
    "GenuineIntel AVX512 32-true": {
        "ability": 0.221, "allegro": 0.580, "barrett": 0.147, "ezgripper": 0.234, "inspire": 0.323, "leap": 0.730,
        "robotiq_2f85": 0.090, "robotiq_3f": 0.503, "shadow": 0.725,
        "handprint": 0.510, "cluster": 0.505, "dense, sensor.yaml": 0.589,
        "any frame: rotation_deg": 14.65, "any frame: converged_pct": 72.4, "any frame": 0.783,
    },
}
"""Family -> check -> its measured value: a ratio of errors, or for the any-frame fit its rotation error
(degrees) and its share of clouds within 10 degrees (%)."""

WIDEST = {
    # the largest ratio each check read anywhere: seeds 0 and 1 on an Intel Xeon with AVX-512 and on
    # AMD EPYCs with AVX2, on one thread and on two (the ratios before the fits were held to one
    # thread, and the measurements above)
    "ability": 0.266, "allegro": 0.590, "barrett": 0.147, "ezgripper": 0.263, "inspire": 0.323, "leap": 0.749,
    "robotiq_2f85": 0.134, "robotiq_3f": 0.546, "shadow": 0.725,
    "handprint": 0.523, "cluster": 0.505, "dense, sensor.yaml": 0.589,
    # the any-frame fit's worst: a fit that lost the pose's first descent (seed 0 on two threads of an
    # AMD EPYC; one fit in five or six on each family measured, with or without a learning-rate warm-up)
    "any frame: rotation_deg": 55.10, "any frame: converged_pct": 26.7, "any frame": 1.022,
}
"""Check -> the worst value it read on any machine: the bars of a family not in :data:`MEASURED`."""

MARGIN = 1.3
"""A bar is the measured value x 1.3 (a share of converged clouds: / 1.3; a measured ratio's bar at most
1, the mid-range guess itself): a 1.3x regression fails."""


def bar_of(check: str, family: str) -> float:
    """The bar of ``check`` on machines of ``family``: :data:`MARGIN` times its measurement there, or
    times the widest value read anywhere where that family is not measured."""
    known = check in MEASURED.get(family, {})
    measured = MEASURED[family][check] if known else WIDEST[check]
    if check.endswith("converged_pct"):
        return measured / MARGIN
    if check.endswith("rotation_deg") or not known:
        return measured * MARGIN
    return min(measured * MARGIN, 1.0)  # a measured ratio's bar never passes a fit no better than mid-range


def bar(check: str, precision: str = "32-true") -> float:
    """The bar of ``check`` on this machine, trained at ``precision`` (said when its family is not measured)."""
    family = machine_family(precision)
    if check not in MEASURED.get(family, {}):
        print(f"{check}: family {family} not measured: the bar is {MARGIN} x the widest value read anywhere")
    return bar_of(check, family)


SHORT_STEPS = 600
# (the LEAP-type hand's thumb roll and the Shadow's coupled distal joints are what the clouds leave most ambiguous)
DEFAULT_PRECISION_FIT = "allegro"
"""The short fit that trains at the default config's precision on this machine, not in float32."""


@pytest.mark.parametrize("gripper", sorted(discover()))
def test_a_short_fit_of_every_built_in_gripper_beats_the_mid_range_guess(gripper, tmp_path, monkeypatch):
    """Each gripper folder, trained on dense clouds for SHORT_STEPS steps."""
    monkeypatch.chdir(tmp_path)
    precision = fastest_precision()[0] if gripper == DEFAULT_PRECISION_FIT else "32-true"
    error, mid, _ = fit_and_compare(tmp_path, gripper, "dense", SHORT_STEPS, precision=precision)
    print(f"{gripper}: held-out joint error {error:.3f} rad after {SHORT_STEPS} steps, mid-range guess {mid:.3f} "
          f"rad, ratio {error / mid:.3f} ({machine_family(precision)})")
    # a built-in folder added without a measured ratio must at least clearly beat mid-range
    limit = bar(gripper, precision) if gripper in WIDEST else 0.9
    assert error < limit * mid


LONG_STEPS = 1500


@pytest.mark.parametrize("cloud, sensor", [("handprint", None), ("cluster", None), ("dense", "sensor.yaml")])
def test_a_longer_fit_of_other_cloud_kinds_beats_the_mid_range_guess(cloud, sensor, tmp_path, monkeypatch):
    """The Allegro's other cloud kinds, and dense clouds as one camera sees them (one view, 1 mm noise)."""
    monkeypatch.chdir(tmp_path)
    extra = ["--config", str(CONFIGS / sensor)] if sensor else []
    error, mid, _ = fit_and_compare(tmp_path, "allegro", cloud, LONG_STEPS, *extra)
    name = f"{cloud}, {sensor}" if sensor else cloud
    print(f"{name}: held-out joint error {error:.3f} rad after {LONG_STEPS} steps, mid-range guess {mid:.3f} rad, "
          f"ratio {error / mid:.3f} ({machine_family('32-true')})")
    assert error < bar(name) * mid


ANY_FRAME_STEPS = 1500


def test_an_any_frame_fit_learns_the_pose_and_the_joints(tmp_path, monkeypatch):
    """Complete clouds in a camera's frame, the rotation uniform over SO(3): one fit, seed 0."""
    monkeypatch.chdir(tmp_path)
    error, mid, best = fit_and_compare(tmp_path, "allegro", "dense", ANY_FRAME_STEPS, "--model.pose", "true",
                                       "--data.sensor.camera", "true")
    rotation, converged = float(best["val/rotation_deg"]), float(best["val/converged_pct"])
    print(f"any frame: rotation error {rotation:.2f} degrees, {converged:.1f}% within 10 degrees, joint error "
          f"{error:.3f} rad after {ANY_FRAME_STEPS} steps, mid-range guess {mid:.3f} rad, ratio {error / mid:.3f} "
          f"({machine_family('32-true')})")
    assert rotation < bar("any frame: rotation_deg") and converged > bar("any frame: converged_pct")
    assert error < bar("any frame") * mid
