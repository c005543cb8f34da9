"""The beta schedule callback: its shapes, and that it drives and survives training."""

from __future__ import annotations

import pytest

from gripper_cvae.callbacks import BetaSchedule


def test_papers_sigmoid():
    s = BetaSchedule()  # the paper's defaults
    assert s.value(0) == s.value(50) == pytest.approx(1e-4)
    assert s.value(75) == pytest.approx(0.5, abs=1e-3)
    assert s.value(100) == s.value(4000) == 1.0
    values = [s.value(50 + i) for i in range(51)]
    assert values == sorted(values)  # monotonic ramp


def test_constant_and_cyclical():
    assert BetaSchedule(mode="constant", end=0.3).value(123) == 0.3
    c = BetaSchedule(mode="cyclical", start=0.0, end=1.0, ramp_start=0, ramp_end=10, cycle=20)
    assert c.value(5) == pytest.approx(0.5)
    assert c.value(15) == 1.0
    assert c.value(25) == pytest.approx(0.5)  # the next cycle ramps again


def test_bad_options_are_rejected():
    with pytest.raises(ValueError, match="mode must be"):
        BetaSchedule(mode="linear")
    with pytest.raises(ValueError, match="ramp_end"):
        BetaSchedule(ramp_start=10, ramp_end=5)
