"""``gripper-cvae fit|validate|test|predict``: LightningCLI with the project's defaults.

* ``--gripper NAME|PATH`` is given once and sets both ``data.gripper`` and
  ``model.gripper``; ``data.cloud`` and ``data.num_points`` flow into the model too.
* Logging: W&B in offline mode under ``outputs/`` (``wandb sync outputs/wandb/offline-run-*``
  uploads later); ``--trainer.logger CSVLogger`` or ``TensorBoardLogger`` swap it, and
  ``WANDB_MODE=disabled`` turns W&B off.
* Callbacks: best (lowest ``val/joint_rad``) and last (every epoch) checkpoints, the beta schedule,
  samples/s in a rich progress bar, per-epoch images in W&B; ``predict`` writes ``.npy`` +
  ``.csv`` joints.
"""

from __future__ import annotations

import os

from jsonargparse import lazy_instance
from lightning.pytorch.callbacks import ModelCheckpoint, RichProgressBar
from lightning.pytorch.cli import LightningCLI
from lightning.pytorch.loggers import WandbLogger

from .callbacks import BetaSchedule, PredictionWriter, Throughput, ValidationPlots
from .allocator import keep_freed_memory
from .datamodule import GripperDataModule
from .model import GripperCVAE
from .pretrained import pretrained_checkpoint

TRAINER_DEFAULTS = {
    "default_root_dir": "outputs",
    # offline through WANDB_MODE (set below unless the user set it), so WANDB_MODE=disabled works
    "logger": lazy_instance(WandbLogger, project="gripper-cvae", save_dir="outputs"),
}


INFERENCE_OPTIONS = ("select_of", "refine_steps")
"""Model arguments that ``predict`` and ``test`` take from the command line even with a checkpoint."""


class GripperCLI(LightningCLI):
    def add_arguments_to_parser(self, parser) -> None:
        parser.add_argument("--gripper", type=str, default="allegro",
                            help="built-in gripper name or gripper folder path (sets data and model)")
        parser.link_arguments("gripper", "data.gripper")
        parser.link_arguments("gripper", "model.gripper")
        parser.link_arguments("data.cloud", "model.cloud")
        parser.link_arguments("data.num_points", "model.num_points")
        # always-on callbacks, each configurable as --<name>.<option> (e.g. --beta.end 0.01)
        parser.add_lightning_class_args(BetaSchedule, "beta")
        parser.add_lightning_class_args(ModelCheckpoint, "checkpoint")
        parser.set_defaults({"checkpoint.monitor": "val/joint_rad", "checkpoint.mode": "min",
                             "checkpoint.filename": "best-{epoch}-{step}"})
        parser.add_lightning_class_args(Throughput, "throughput")
        parser.add_lightning_class_args(PredictionWriter, "predictions")
        parser.add_lightning_class_args(ValidationPlots, "plots")

    def _parse_ckpt_path(self) -> None:
        # predict without --ckpt_path: the gripper's shipped model of the chosen cloud kind. Set
        # here, before Lightning reads the checkpoint's hyperparameters to build the model.
        sub = self.config.get("subcommand")
        if sub == "predict" and not self.config[sub].get("ckpt_path"):
            config = self.config[sub]
            config.ckpt_path = str(pretrained_checkpoint(config.gripper, config.data.cloud))
        # Lightning lays the checkpoint's hyperparameters over the command line; the inference
        # options are the user's choice for this call, not a property of the trained model
        options = {k: self.config[sub].model.get(k) for k in INFERENCE_OPTIONS} if sub else {}
        super()._parse_ckpt_path()
        for key, value in options.items():
            self.config[sub].model[key] = value

    def _instantiate_trainer(self, config: dict, callbacks: list):
        # last.ckpt after every epoch: Lightning's monitored checkpoint refreshes "last" only
        # when it also saves a new best, which would lose epochs on resume
        callbacks = [*callbacks, ModelCheckpoint(filename="latest-{epoch}-{step}", save_top_k=1, save_last=True)]
        if config.get("enable_progress_bar") is not False:  # a rich bar unless the user turned bars off
            callbacks.append(RichProgressBar())
        return super()._instantiate_trainer(config, callbacks)

    def after_fit(self) -> None:
        trainer = self.trainer
        if trainer.global_rank != 0:
            return
        best = trainer.checkpoint_callback  # the monitored one, configured as --checkpoint.*
        last = [c for c in trainer.checkpoint_callbacks if c.save_last][-1:]
        if best is not None:
            print(f"gripper-cvae: best checkpoint {best.best_model_path or '(none yet)'}")
        if last:
            print(f"gripper-cvae: last checkpoint {last[0].last_model_path or '(none yet)'}")
        for logger in trainer.loggers:
            run_dir = logger.experiment.dir if isinstance(logger, WandbLogger) else getattr(logger, "log_dir", None)
            if run_dir:
                print(f"gripper-cvae: {type(logger).__name__} run in {run_dir}")


def run_lightning_cli(argv: list[str]) -> GripperCLI:
    os.environ.setdefault("WANDB_MODE", "offline")
    keep_freed_memory()
    return GripperCLI(GripperCVAE, GripperDataModule, args=argv, trainer_defaults=TRAINER_DEFAULTS,
                      save_config_kwargs={"overwrite": True}, parser_kwargs={"prog": "gripper-cvae"})
