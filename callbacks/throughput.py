"""``Throughput``: training samples per second, in the progress bar and the logs."""

from __future__ import annotations

import time

import lightning as L

from gripper_cvae.model.schedules import writes_step_logs


class Throughput(L.Callback):
    """Logs ``train/samples_per_s`` over the training steps since its last value, on the steps the
    loggers write (:func:`~gripper_cvae.model.schedules.writes_step_logs`)."""

    def __init__(self):
        self._since: float | None = None
        self._samples = 0

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        now = time.perf_counter()
        self._samples += len(batch["joints"])
        if self._since is None:  # the first step includes start-up: time from its end
            self._since, self._samples = now, 0
        elif writes_step_logs(trainer, before_step=False) and now > self._since:
            pl_module.log("train/samples_per_s", self._samples / (now - self._since), prog_bar=True,
                          batch_size=len(batch["joints"]))
            self._since, self._samples = now, 0
