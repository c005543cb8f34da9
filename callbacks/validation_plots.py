"""``ValidationPlots``: per-epoch images of the model's answers, sent to W&B.

After the first validation epoch and every ``every_n_epochs``-th after it, it draws, for the
first held-out clouds, the cloud with the true and predicted keypoints (FK of the predicted
joints), and the mean error of each joint over the first validation batch. Loggers without
image support are skipped. Drawing takes about half a second, as long as 20 training steps of
the default config, so it does not run at every validation (docs/training.md, the profile).
"""

from __future__ import annotations

import lightning as L
import torch
from lightning.pytorch.loggers import WandbLogger

from gripper_cvae.plotting import joint_error_figure, keypoint_figure


class ValidationPlots(L.Callback):
    """Args:
        clouds: how many held-out clouds to draw (one panel each).
        every_n_epochs: draw after the first validation and every this many validations.
    """

    def __init__(self, clouds: int = 2, every_n_epochs: int = 10):
        self.clouds, self.every_n_epochs = clouds, max(int(every_n_epochs), 1)
        self._validations = 0

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        loggers = [lg for lg in trainer.loggers if isinstance(lg, WandbLogger)]
        if not loggers or trainer.sanity_checking or trainer.global_rank != 0:
            return
        self._validations += 1
        if (self._validations - 1) % self.every_n_epochs:
            return
        batch = next(iter(trainer.datamodule.val_dataloader()))
        points, joints = batch["points"].to(pl_module.device), batch["joints"].to(pl_module.device)
        with torch.no_grad():
            pred = pl_module(points)
        g = pl_module.gripper
        keypoints = keypoint_figure(g, points, joints, pred, self.clouds)
        bars = joint_error_figure(g, (pred - joints).abs().mean(0))
        for logger in loggers:
            logger.log_image("val/keypoints", [keypoints], step=trainer.global_step)
            logger.log_image("val/joint_errors", [bars], step=trainer.global_step)
        import matplotlib.pyplot as plt  # after the figures: they select the headless backend

        plt.close(keypoints)
        plt.close(bars)
