"""``SessionLimit``: stop this session's training after some minutes, leaving the budget alone.

Lightning's ``max_time`` is part of a run's budget: its ``Timer`` is restored on resume and the
cosine schedule reads it (:func:`~gripper_cvae.model.schedules.budget_fraction`), so a run that should
last many sessions cannot use it to stop one. This callback counts only this process's training
time (or steps), is not checkpointed, and stops the fit at the next step after ``minutes``
have passed (or ``steps`` were taken);
``last.ckpt`` is written then (:class:`~gripper_cvae.callbacks.LastCheckpoint`) and
``fit --ckpt_path`` continues the run where it stopped (``benchmarks/zoo.py`` trains the model
zoo this way, session after session).
"""

from __future__ import annotations

import time

import lightning as L


class SessionLimit(L.Callback):
    """Args: minutes: stop after this many minutes of training in this process (0: no limit);
    steps: or after this many training steps in this process (0: no limit)."""

    def __init__(self, minutes: float = 0.0, steps: int = 0):
        if minutes < 0 or steps < 0:
            raise ValueError(f"session.minutes and session.steps must be 0 or more, got {minutes} and {steps}")
        self.minutes, self.steps = minutes, steps
        self._start: tuple[float, int] | None = None

    def on_train_start(self, trainer, pl_module) -> None:
        self._start = (time.monotonic(), trainer.global_step)

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        if self._start is None:
            return
        seconds, first = self._start
        if (self.minutes and time.monotonic() - seconds >= 60 * self.minutes) or (
                self.steps and trainer.global_step - first >= self.steps):
            trainer.should_stop = True
