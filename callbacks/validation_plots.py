"""``ValidationPlots``: per-epoch images of the model's answers, sent to W&B.

After every validation epoch it draws, for the first held-out clouds, the cloud with the
true and predicted keypoints (FK of the predicted joints), and the mean error of each
joint over the first validation batch. Loggers without image support are skipped.
"""

from __future__ import annotations

import lightning as L
import torch
from lightning.pytorch.loggers import WandbLogger


class ValidationPlots(L.Callback):
    """Args: clouds: how many held-out clouds to draw (one panel each)."""

    def __init__(self, clouds: int = 2):
        self.clouds = clouds

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        loggers = [lg for lg in trainer.loggers if isinstance(lg, WandbLogger)]
        if not loggers or trainer.sanity_checking or trainer.global_rank != 0:
            return
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        batch = next(iter(trainer.datamodule.val_dataloader()))
        points, joints = batch["points"].to(pl_module.device), batch["joints"].to(pl_module.device)
        with torch.no_grad():
            pred = pl_module(points)
        g = pl_module.gripper
        kp_true, kp_pred = g.keypoints_of(joints).cpu() * 1e3, g.keypoints_of(pred).cpu() * 1e3
        fig = plt.figure(figsize=(5 * self.clouds, 5))
        for i in range(min(self.clouds, len(points))):
            ax = fig.add_subplot(1, self.clouds, i + 1, projection="3d")
            p = points[i].cpu() * 1e3
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=1, c="lightgray")
            ax.scatter(*kp_true[i].T, s=14, c="tab:green", label="true keypoints")
            ax.scatter(*kp_pred[i].T, s=14, c="tab:red", marker="x", label="predicted")
            ax.set(xlabel="x mm", ylabel="y mm", zlabel="z mm")
        fig.axes[0].legend(loc="upper left", fontsize=8)
        errors = (pred - joints).abs().mean(0).cpu()
        bars, ax = plt.subplots(figsize=(max(6, 0.4 * len(errors)), 3))
        ax.bar(range(len(errors)), errors.numpy())
        ax.set_xticks(range(len(errors)), g.joint_names, rotation=90, fontsize=7)
        ax.set_ylabel("mean abs error (rad)")
        bars.tight_layout()
        for logger in loggers:
            logger.log_image("val/keypoints", [fig], step=trainer.global_step)
            logger.log_image("val/joint_errors", [bars], step=trainer.global_step)
        plt.close(fig)
        plt.close(bars)
