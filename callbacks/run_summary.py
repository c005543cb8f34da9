"""``RunSummary``: what a run is, in its W&B summary, so that runs sort and filter in the dashboard."""

from __future__ import annotations

import math
import time

import lightning as L
from lightning.pytorch.loggers import WandbLogger


class RunSummary(L.Callback):
    """When training ends, writes into each W&B run's ``wandb.summary``: ``best/<monitor>`` (the best
    validation value of this fit) and ``best/step`` (the step it came at), ``gripper``, ``cloud``
    (the cloud kind), ``precision`` and ``steps_per_s`` (training steps of this fit over its
    wall time, validations included).

    Args:
        monitor: the validation metric whose best is recorded; lower is better.
    """

    def __init__(self, monitor: str = "val/joint_rad"):
        self.monitor = monitor
        self.best, self.best_step = math.inf, None
        self._start: tuple[float, int] | None = None

    def on_train_start(self, trainer, pl_module) -> None:
        self._start = (time.perf_counter(), trainer.global_step)

    def on_validation_end(self, trainer, pl_module) -> None:
        value = trainer.callback_metrics.get(self.monitor)
        if trainer.sanity_checking or value is None:
            return
        if float(value) < self.best:
            self.best, self.best_step = float(value), trainer.global_step

    def summary(self, trainer, pl_module) -> dict:
        """The values written, as a dict."""
        out = {"gripper": pl_module.hparams.gripper, "cloud": pl_module.hparams.cloud,
               "precision": str(trainer.precision)}
        if self.best_step is not None:
            out[f"best/{self.monitor}"], out["best/step"] = self.best, self.best_step
        if self._start is not None:
            seconds, steps = time.perf_counter() - self._start[0], trainer.global_step - self._start[1]
            if seconds > 0:
                out["steps_per_s"] = steps / seconds
        return out

    def on_train_end(self, trainer, pl_module) -> None:
        loggers = [lg for lg in trainer.loggers if isinstance(lg, WandbLogger)]
        if not loggers or trainer.global_rank != 0:
            return
        values = self.summary(trainer, pl_module)
        for logger in loggers:
            logger.experiment.summary.update(values)
