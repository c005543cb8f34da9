"""``ValidationPlots``: the model's answers drawn for W&B, during a fit and at its end.

After the first validation epoch and every ``every_n_epochs``-th after it, it draws, for the first
held-out clouds, each cloud with its true and predicted keypoints and skeletons twice: as a
``wandb.Object3D`` panel that turns in the dashboard (``val/hands``, :mod:`gripper_cvae.dashboard`;
an any-frame model's predicted root frame as three axes) and as a matplotlib image
(``val/keypoints``, for viewers without 3D), with the mean error of each joint over the first
validation batch (``val/joint_errors``). When training ends it logs ``val/worst_clouds``: a
``wandb.Table`` of the held-out clouds with the largest joint errors, a 3D panel in each row.
Loggers other than W&B's are skipped. A drawing takes about 0.7 s, as long as 16 training steps of
the default config on one thread, so it does not run at every validation (docs/training.md, "The
dashboard": 0.7% of a default fit).
"""

from __future__ import annotations

import lightning as L
import torch
from lightning.pytorch.loggers import WandbLogger

from gripper_cvae.dashboard import hand_panels, posed_keypoints, worst_clouds_table
from gripper_cvae.plotting import joint_error_figure, keypoint_figure


class ValidationPlots(L.Callback):
    """Args:
        clouds: how many held-out clouds to draw (one panel each).
        every_n_epochs: draw after the first validation and every this many validations.
        worst: rows of the worst-cloud table at the end of training (0: none).
    """

    def __init__(self, clouds: int = 2, every_n_epochs: int = 10, worst: int = 8):
        self.clouds, self.every_n_epochs, self.worst = clouds, max(int(every_n_epochs), 1), int(worst)
        self._validations = 0

    @staticmethod
    def _loggers(trainer) -> list[WandbLogger]:
        if trainer.sanity_checking or trainer.global_rank != 0:
            return []
        return [lg for lg in trainer.loggers if isinstance(lg, WandbLogger)]

    @staticmethod
    def _answers(pl_module, batch: dict) -> dict[str, torch.Tensor | None]:
        """The model's own answer to a held-out batch: joints, and for an any-frame model its pose
        beside the true one (``None`` for a root-frame model)."""
        points = batch["points"].to(pl_module.device)
        with torch.no_grad():
            estimate = pl_module.estimate(points)
            pred = pl_module.decode_joints(estimate.features)
        any_frame = pl_module.reads_any_frame
        return {"points": points, "true": batch["joints"].to(pl_module.device), "pred": pred,
                "true_pose": batch["pose"].to(pl_module.device) if any_frame else None,
                "pred_pose": estimate.pose if any_frame else None}

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        loggers = self._loggers(trainer)
        if not loggers:
            return
        self._validations += 1
        if (self._validations - 1) % self.every_n_epochs:
            return
        a = self._answers(pl_module, next(iter(trainer.datamodule.val_dataloader())))
        g, n = pl_module.gripper, self.clouds
        first = {k: None if v is None else v[:n] for k, v in a.items()}
        panels = hand_panels(g, **first)
        true_kp = posed_keypoints(g, first["true"], first["true_pose"])
        keypoints = keypoint_figure(g, first["points"], true_kp, posed_keypoints(g, first["pred"], first["pred_pose"]))
        bars = joint_error_figure(g, (a["pred"] - a["true"]).abs().mean(0))
        for logger in loggers:
            logger.log_metrics({"val/hands": panels}, step=trainer.global_step)
            logger.log_image("val/keypoints", [keypoints], step=trainer.global_step)
            logger.log_image("val/joint_errors", [bars], step=trainer.global_step)
        import matplotlib.pyplot as plt  # after the figures: they select the headless backend

        plt.close(keypoints)
        plt.close(bars)

    def on_train_end(self, trainer, pl_module) -> None:
        loggers = self._loggers(trainer)
        if not loggers or not self.worst:
            return
        answers = [self._answers(pl_module, b) for b in trainer.datamodule.val_dataloader()]
        joined = {k: None if answers[0][k] is None else torch.cat([a[k] for a in answers]) for k in answers[0]}
        table = worst_clouds_table(pl_module.gripper, **joined, rows=self.worst)
        for logger in loggers:
            logger.log_metrics({"val/worst_clouds": table}, step=trainer.global_step)
