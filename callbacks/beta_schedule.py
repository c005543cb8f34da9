"""``BetaSchedule``: the KL weight of the CVAE over training.

Modes (``phase`` counts epochs, fractional within an epoch, or optimiser steps):

* ``constant``: ``beta = end``.
* ``sigmoid`` (the paper): ``start`` until ``ramp_start``, then a sigmoid
  ``1 / (1 + exp(-steepness * (t - 0.5)))`` in ``t = (phase - ramp_start) / (ramp_end - ramp_start)``,
  rescaled to run exactly from ``start`` to ``end``, then ``end``. The paper: start 1e-4,
  end 1.0, ramp over epochs 50-100, steepness 10.
* ``cyclical`` (Fu et al. 2019): from ``ramp_start`` on, the same ramp followed by ``end``
  repeats every ``cycle`` units.

The value is set on the module (``pl_module.beta``) before every training step and
logged as ``train/beta``. It is a pure function of the trainer's progress, which
Lightning restores on resume, so a resumed run continues the schedule; the last value
and the settings are also kept in the callback's checkpoint state (``gripper-cvae evaluate``
draws the schedule a checkpoint was trained with from them).

>>> s = BetaSchedule(mode="sigmoid", start=1e-4, end=1.0, ramp_start=50, ramp_end=100)
>>> [round(s.value(p), 4) for p in (0, 50, 75, 100, 250)]
[0.0001, 0.0001, 0.5, 1.0, 1.0]
>>> round(s.value(60), 4)
0.0414
"""

from __future__ import annotations

import math
from typing import Literal

import lightning as L


class BetaSchedule(L.Callback):
    """KL-weight schedule.

    Args:
        mode: ``constant``, ``sigmoid`` or ``cyclical``.
        start, end: beta before and after the ramp.
        ramp_start, ramp_end: where the ramp begins and ends, in ``unit``.
        steepness: the sigmoid's slope ``s`` (10 in the authors' code).
        cycle: cyclical mode: period in ``unit`` (ramp, then ``end`` until the next cycle).
        unit: ``epoch`` or ``step`` (steps suit on-the-fly training).
    """

    def __init__(self, mode: Literal["constant", "sigmoid", "cyclical"] = "sigmoid", start: float = 1e-4,
                 end: float = 1.0, ramp_start: float = 50, ramp_end: float = 100, steepness: float = 10.0,
                 cycle: float = 100, unit: Literal["epoch", "step"] = "epoch"):
        if mode not in ("constant", "sigmoid", "cyclical"):
            raise ValueError(f"mode must be constant, sigmoid or cyclical, got {mode!r}")
        if unit not in ("epoch", "step"):
            raise ValueError(f"unit must be epoch or step, got {unit!r}")
        if mode != "constant" and not ramp_end > ramp_start:
            raise ValueError(f"ramp_end ({ramp_end}) must be after ramp_start ({ramp_start})")
        self.mode, self.start, self.end = mode, start, end
        self.ramp_start, self.ramp_end, self.steepness = ramp_start, ramp_end, steepness
        self.cycle, self.unit = cycle, unit
        self.beta = start if mode != "constant" else end

    def value(self, phase: float) -> float:
        """beta at ``phase`` (epochs or steps)."""
        if self.mode == "constant":
            return self.end
        if self.mode == "cyclical":
            phase = self.ramp_start + (phase - self.ramp_start) % self.cycle if phase > self.ramp_start else phase
        if phase <= self.ramp_start:
            return self.start
        if phase >= self.ramp_end:
            return self.end
        t = (phase - self.ramp_start) / (self.ramp_end - self.ramp_start)
        lo, hi, mid = (1 / (1 + math.exp(-self.steepness * (x - 0.5))) for x in (0.0, 1.0, t))
        return self.start + (self.end - self.start) * (mid - lo) / (hi - lo)

    def phase(self, trainer: L.Trainer, batch_idx: int) -> float:
        if self.unit == "step":
            return float(trainer.global_step)
        per_epoch = max(int(trainer.num_training_batches), 1) if trainer.num_training_batches != float("inf") else 1
        return trainer.current_epoch + batch_idx / per_epoch

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        self.beta = self.value(self.phase(trainer, batch_idx))
        pl_module.beta = self.beta

    def settings(self) -> dict:
        """The constructor arguments: ``BetaSchedule(**s.settings())`` is the same schedule."""
        return {"mode": self.mode, "start": self.start, "end": self.end, "ramp_start": self.ramp_start,
                "ramp_end": self.ramp_end, "steepness": self.steepness, "cycle": self.cycle, "unit": self.unit}

    def state_dict(self) -> dict:
        return {"beta": self.beta, "settings": self.settings()}

    def load_state_dict(self, state_dict: dict) -> None:
        self.beta = float(state_dict["beta"])
