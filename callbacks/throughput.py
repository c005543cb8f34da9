"""``Throughput``: training samples per second, in the progress bar and the logs."""

from __future__ import annotations

import time

import lightning as L


class Throughput(L.Callback):
    """Logs ``train/samples_per_s``, averaged over the last ``window`` training steps."""

    def __init__(self, window: int = 10):
        self.window = window
        self._times: list[float] = []
        self._sizes: list[int] = []

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        self._times.append(time.perf_counter())
        self._sizes.append(len(batch["joints"]))
        self._times, self._sizes = self._times[-self.window - 1:], self._sizes[-self.window - 1:]
        if len(self._times) > 1:
            rate = sum(self._sizes[1:]) / (self._times[-1] - self._times[0])
            pl_module.log("train/samples_per_s", rate, prog_bar=True, batch_size=self._sizes[-1])
