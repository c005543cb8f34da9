"""``ProgressLines``: the progress bar for output that is not a terminal (a log file, CI): a line every N steps."""

from __future__ import annotations

import datetime
import sys
import time

from lightning.pytorch.callbacks import ProgressBar


SHOWN = ("val/joint_rad", "val/cartesian_mm", "val/rotation_deg", "val/converged_pct", "val/hand_accuracy")
"""The validation metrics a validation's line shows, where the model logs them."""


class ProgressLines(ProgressBar):
    """Prints ``step 1200/60000 (2.0%), 14.2 steps/s, ETA 1:08:00, train/loss 0.123`` every ``every_n_steps``
    training steps, and one line per validation (:data:`SHOWN`), where a rich bar would print nothing until the run ends
    (the CLI takes it when standard output is not a terminal).

    Args:
        every_n_steps: training steps between two lines.
        stream: where the lines go (default: standard output).
    """

    def __init__(self, every_n_steps: int = 500, stream=None):
        super().__init__()
        if every_n_steps < 1:
            raise ValueError(f"every_n_steps must be >= 1, got {every_n_steps}")
        self.every_n_steps, self.stream = every_n_steps, stream
        self._enabled = True
        self._since: tuple[float, int] | None = None

    def disable(self) -> None:
        self._enabled = False

    def enable(self) -> None:
        self._enabled = True

    def on_train_start(self, trainer, pl_module) -> None:
        self._since = (time.perf_counter(), trainer.global_step)

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        step = trainer.global_step
        if not self._enabled or step % self.every_n_steps or self._since is None:
            return
        now = time.perf_counter()
        start, first = self._since
        rate = (step - first) / max(now - start, 1e-9)  # since this process started training (a resume too)
        total = trainer.max_steps if trainer.max_steps and trainer.max_steps > 0 else \
            trainer.estimated_stepping_batches
        parts = [f"step {step}/{total} ({100 * step / total:.1f}%)" if total and total != float("inf")
                 else f"step {step}", f"{rate:.1f} steps/s"]
        if total and total != float("inf") and rate > 0:
            parts.append(f"ETA {datetime.timedelta(seconds=round((total - step) / rate))}")
        loss = outputs.get("loss") if isinstance(outputs, dict) else outputs  # this step's, logged or not
        if loss is not None:
            parts.append(f"train/loss {float(loss):.4g}")
        self._print(", ".join(parts))

    def on_validation_end(self, trainer, pl_module) -> None:
        if not self._enabled or trainer.sanity_checking:
            return
        metrics = trainer.callback_metrics
        shown = [f"{k} {float(metrics[k]):.4g}" for k in SHOWN if k in metrics]
        if shown:
            self._print(f"validation at step {trainer.global_step}: " + ", ".join(shown))

    def _print(self, line: str) -> None:
        print(f"gripper-cvae: {line}", file=self.stream or sys.stdout, flush=True)
