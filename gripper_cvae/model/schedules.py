"""What a training step reads of the trainer's progress: the cosine learning rate over the budget,
the warm-up's share of it, and whether this step's values reach the loggers.

The KL weight's schedule is the :class:`~gripper_cvae.callbacks.BetaSchedule` callback; the learning
rate's is the model's hyperparameter ``lr_schedule`` (``constant``, ``plateau``: Lightning's
ReduceLROnPlateau, ``cosine``: :func:`cosine_lr` here), set before every step from the budget spent.

>>> cosine_lr(1e-3, 0.0), cosine_lr(1e-3, 0.5), cosine_lr(1e-3, 1.0)
(0.001, 0.0005, 0.0)
"""

from __future__ import annotations

import math

import lightning as L
from lightning.pytorch.callbacks import Timer

from ..errors import GripperError


def cosine_lr(lr: float, fraction: float) -> float:
    """A cosine from ``lr`` at ``fraction`` 0 to 0 at ``fraction`` 1 (the budget spent, :func:`budget_fraction`)."""
    return lr * 0.5 * (1 + math.cos(math.pi * fraction))


def warmup_factor(step: int, warmup_steps: int) -> float:
    """The share of the scheduled learning rate that step ``step`` (0-based) takes in a linear warm-up
    of ``warmup_steps`` steps: ``(step + 1) / warmup_steps`` until it reaches 1 (0 steps: always 1).

    >>> [warmup_factor(s, 4) for s in range(5)], warmup_factor(0, 0)
    ([0.25, 0.5, 0.75, 1.0, 1.0], 1.0)
    """
    return 1.0 if warmup_steps <= 0 else min(1.0, (step + 1) / warmup_steps)


def budget_fraction(trainer: L.Trainer) -> float:
    """How much of the training budget is spent, in [0, 1]: the largest of
    ``global_step / max_steps``, epochs over ``max_epochs`` and elapsed over ``max_time``.

    Every part is restored on resume (the step counter and Lightning's ``Timer`` state), so
    a schedule built on it continues where it stopped.
    """
    fractions = []
    if math.isfinite(trainer.estimated_stepping_batches):
        fractions.append(trainer.global_step / max(trainer.estimated_stepping_batches, 1))
    timer = next((c for c in trainer.callbacks if isinstance(c, Timer)), None)
    if timer is not None and timer.time_remaining("train") is not None:
        elapsed, left = timer.time_elapsed("train"), timer.time_remaining("train")
        fractions.append(elapsed / max(elapsed + left, 1e-9))
    if not fractions:
        raise GripperError("lr_schedule cosine needs a training budget: set trainer.max_steps, "
                           "trainer.max_epochs or trainer.max_time")
    return min(max(fractions), 1.0)


def writes_step_logs(trainer: L.Trainer, before_step: bool) -> bool:
    """Whether the loggers write this training step's values: Lightning writes step values every
    ``log_every_n_steps`` steps (and when training stops), so ``log`` calls on the other steps, about half a
    millisecond each, are thrown away (docs/training.md, the profile). ``before_step``: asked in
    ``training_step``, before the optimizer step has counted this step in ``global_step``."""
    n = trainer.log_every_n_steps
    step = trainer.global_step + (1 if before_step else 0)
    return bool(n) and (step % n == 0 or trainer.should_stop)  # Lightning's rule (should_update_logs)
