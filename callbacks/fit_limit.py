"""``FitLimit``: how far a model's answers may lie from clouds like its training ones, in its checkpoints.

After every validation (before the checkpoints of that validation are written: Lightning runs
checkpoint callbacks last), the current weights answer the first ``clouds`` (128) validation clouds,
which are drawn like the training ones (sensor included), and
:meth:`~gripper_cvae.inference.Predictor.fit_limit` of those answers is stored on the model
(:attr:`~gripper_cvae.model.GripperCVAE.fit_limit_mm`), which every checkpoint records. ``predict``
then flags (or, with ``--predictor.strict true``, refuses) clouds whose answer lies farther
from them: a cloud turned half a turn, random points, another hand.
"""

from __future__ import annotations

import lightning as L
import torch

from gripper_cvae.inference.predictor import Predictor


class FitLimit(L.Callback):
    """Args: clouds: validation clouds the limit is measured on (0: off)."""

    def __init__(self, clouds: int = 128):
        self.clouds = clouds

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        data = trainer.datamodule
        if trainer.sanity_checking or not self.clouds or not hasattr(data, "val_dataloader"):
            return
        points = []
        for batch in data.val_dataloader():
            points.append(batch["points"])
            if sum(len(p) for p in points) >= self.clouds:
                break
        points = torch.cat(points)[:self.clouds].to(pl_module.device)
        with torch.no_grad():
            pl_module.fit_limit_mm = Predictor(pl_module).fit_limit(points)
