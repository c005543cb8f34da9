"""``gripper-cvae fit|validate|test|predict``: LightningCLI with the project's defaults.

* ``--gripper NAME|PATH`` is given once and sets both ``data.gripper`` and
  ``model.gripper``; ``data.cloud`` and ``data.num_points`` flow into the model too.
* Logging: W&B in offline mode under ``outputs/`` (``wandb sync outputs/wandb/offline-run-*``
  uploads later); ``--trainer.logger CSVLogger`` or ``TensorBoardLogger`` swap it, and
  ``WANDB_MODE=disabled`` turns W&B off.
* Checkpoints: best (lowest ``val/joint_rad``) and ``last.ckpt`` after every epoch and every
  ``--save_every_minutes`` (default 5) or ``--save_every_n_steps`` within one, so a killed run
  loses at most that much. ``--ckpt_path last`` takes the newest ``last.ckpt`` under the
  output folder for the same gripper and cloud kind (fit resumes it), and says which; it
  fails when there is none.
* Every checkpoint is read with ``torch.load(weights_only=True)`` (:mod:`gripper_cvae.checkpoints`);
  with ``--ckpt_path`` and no ``--gripper``, the checkpoint's own gripper is used.
* Callbacks: the beta schedule, samples/s in a rich progress bar, per-epoch images in W&B, the
  fit limit (:class:`~gripper_cvae.callbacks.FitLimit`); ``predict`` writes ``.npy`` + ``.csv``
  joints, each cloud's ``fit_mm`` and whether it fits poorly (``--predictor.strict true`` refuses
  such clouds).
* ``predict`` answers through a :class:`~gripper_cvae.inference.Predictor`
  (``--predictor.select_of K`` latent samples, ``--predictor.refine_steps S`` Gauss-Newton steps);
  an any-frame model's joints come from ``--joints_ckpt_path`` (a root-frame model; with
  ``--frame any`` the gripper's shipped one, and with ``--predictor.viewpoint origin`` its view reader
  where it ships one: :func:`~gripper_cvae.model.pretrained.shipped_joint_model`) and its pose from
  ``--predictor.pose_hypotheses``.
* Only LightningCLI's public hooks are overridden: ``add_arguments_to_parser``,
  ``parse_arguments``, ``instantiate_trainer``, ``before_fit`` (the commit and config go into
  the checkpoints: :mod:`gripper_cvae.provenance`), ``before_predict``, ``after_fit``.
* Each run's config is written into its own run folder (beside its ``checkpoints/``), and a
  predict run's beside its predictions (``clouds.joints.config.yaml``), never to a shared file.
"""

from __future__ import annotations

import os
import sys
import warnings
from datetime import timedelta
from pathlib import Path
from typing import Literal, Optional

from jsonargparse import lazy_instance
from lightning.pytorch.callbacks import ModelCheckpoint, RichProgressBar
from lightning.pytorch.cli import LightningCLI, SaveConfigCallback
from lightning.pytorch.loggers import WandbLogger

from ..allocator import keep_freed_memory
from ..callbacks import (AtomicCheckpointIO, BetaSchedule, FitLimit, LastCheckpoint, PredictionWriter, ProgressLines,
                         RunSummary, SessionLimit, Throughput, ValidationPlots)
from ..checkpoints import read_checkpoint
from ..data.datamodule import GripperDataModule
from ..errors import GripperError
from ..gripper.registry import DEFAULT_GRIPPER, find, gripper_name
from ..inference.predictor import Predictor
from ..model.cvae import GripperCVAE, load_model
from ..model.pretrained import resolve_checkpoint, shipped_joint_model
from ..precision import fastest_precision
from ..provenance import fit_entry

TRAINER_DEFAULTS = {
    "default_root_dir": "outputs",
    # offline through WANDB_MODE (set below unless the user set it), so WANDB_MODE=disabled works
    "logger": lazy_instance(WandbLogger, project="gripper-cvae", save_dir="outputs"),
    # every checkpoint whole or not at all: a run stopped mid-write keeps its previous last.ckpt
    "plugins": lazy_instance(AtomicCheckpointIO),
}


RETIRED_HPARAMS = ("select_of", "refine_steps")
"""Hyperparameters older checkpoints hold that are now :class:`Predictor` options."""


class GripperCLI(LightningCLI):
    def add_arguments_to_parser(self, parser) -> None:
        parser.add_argument("--gripper", type=Optional[str], default=None,
                            help=f"built-in gripper name or gripper folder path (sets data and model); default: "
                                 f"the checkpoint's gripper with --ckpt_path, else {DEFAULT_GRIPPER}")
        parser.add_argument("--frame", type=Literal["root", "any"], default="root",
                            help="predict without --ckpt_path: the gripper's shipped model of --data.cloud for "
                                 "clouds in its root frame (root), or its any-frame model (any: clouds in any "
                                 "frame, a camera's; it answers the root frame's pose too)")
        parser.add_argument("--joints_ckpt_path", type=Optional[str], default=None,
                            help="predict with an any-frame model: a root-frame model of the same gripper and cloud "
                                 "kind answers the joints from the cloud moved into the estimated root frame "
                                 "(default with --frame any and no --ckpt_path: the gripper's shipped root-frame "
                                 "model of --data.cloud, if it ships one, and with --predictor.viewpoint origin its "
                                 "view reader <cloud>-view.ckpt where it ships one; 'none': the any-frame model's own)")
        parser.add_argument("--save_every_minutes", type=float, default=5.0,
                            help="also write last.ckpt every this many minutes of training within an epoch "
                                 "(0: only at epoch ends)")
        parser.add_argument("--save_every_n_steps", type=int, default=0,
                            help="write last.ckpt every this many training steps instead (0: use minutes)")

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
        parser.add_lightning_class_args(RunSummary, "summary")
        parser.add_lightning_class_args(FitLimit, "fit_limit")
        parser.add_lightning_class_args(SessionLimit, "session")  # --session.minutes: stop this session, not the run
        # after the monitored checkpoint, so that trainer.checkpoint_callback stays the monitored one
        parser.add_lightning_class_args(LastCheckpoint, "last")
        parser.link_arguments("save_every_n_steps", "last.every_n_train_steps")
        parser.link_arguments("save_every_minutes", "last.train_time_interval", compute_fn=_minutes)

        # --predictor.select_of and --predictor.refine_steps (used by predict); built in before_predict
        # (the clouds' scene preparation is the data module's, --data.scene.*, done as it reads them)
        parser.add_class_arguments(Predictor, "predictor", skip={"model", "joint_model", "scene"}, instantiate=False)

    def parse_arguments(self, parser, args) -> None:
        """Lightning's parsing, then ``--ckpt_path`` resolved before Lightning reads it: ``last``,
        the shipped model when ``predict`` has none, the checkpoint's own gripper."""
        super().parse_arguments(parser, args)
        sub = self.config.get("subcommand")
        config = self.config[sub] if sub else self.config  # no subcommand: built with run=False
        _refuse_lambda_callbacks(config.trainer.get("callbacks"))
        if config.get("weights_only") is False:
            raise GripperError("--weights_only false is refused: gripper-cvae reads every checkpoint with "
                               "torch.load(weights_only=True), and a checkpoint written by `gripper-cvae fit` needs "
                               "nothing more; a file that needs the unrestricted loader is not one of ours")
        # Lightning's own names, resolved to a file here so that the restricted read below checks it first
        if config.get("ckpt_path") in KEYWORD_CHECKPOINTS or str(config.get("ckpt_path")).startswith("registry:"):
            config.ckpt_path = str(_keyword_checkpoint(config.ckpt_path,
                                                       Path(config.trainer.default_root_dir or "outputs"),
                                                       config.gripper or DEFAULT_GRIPPER, config.data.cloud))
        # the checkpoint and gripper by the rule every verb follows (resolve_checkpoint): the path given
        # (refused if missing, corrupt or code-carrying, before Lightning opens it) and its known gripper,
        # or for predict without one the gripper's shipped model of the cloud kind and frame
        ckpt = config.get("ckpt_path") or None
        if ckpt or sub == "predict":
            frame = config.get("frame", "root")
            path, config.gripper = resolve_checkpoint(ckpt, config.gripper, config.data.cloud, frame)
            config.ckpt_path = str(path)
            _refuse_retired(read_checkpoint(path)["hyper_parameters"], config.ckpt_path)
            if ckpt is None and frame == "any" and config.get("joints_ckpt_path") is None:
                viewpoint = (config.get("predictor") or {}).get("viewpoint", "none")
                joints = shipped_joint_model(config.gripper, config.data.cloud, viewpoint)
                config.joints_ckpt_path = None if joints is None else str(joints)
        if config.get("joints_ckpt_path") == "none":
            config.joints_ckpt_path = None
        if "weights_only" in config and config.weights_only is None:
            config.weights_only = True  # Lightning reads the checkpoint with the restricted unpickler too
        config.gripper = config.gripper or DEFAULT_GRIPPER
        config.data.gripper = config.model.gripper = config.gripper
        if config.trainer.get("precision") is None and sub in ("fit", None):  # training (None: configured())
            config.trainer.precision, why = fastest_precision(config.trainer.get("accelerator"))  # the fastest
            if sub == "fit":
                print(f"gripper-cvae: training at precision {config.trainer.precision}: {why} "
                      f"(--trainer.precision sets it)", flush=True)
        elif config.trainer.get("precision") is None:
            # answers and scores in float32, as the Python API gives them: bf16 autocast would round the
            # clouds' geometry (millimetres at 0.5 m) and the refinement's float32 steps refuse its tensors
            config.trainer.precision = "32-true"

    def before_instantiate_classes(self) -> None:
        """The gripper chosen in :meth:`parse_arguments` builds the model and the data, whatever the
        checkpoint's hyperparameters (which Lightning lays over the config after parsing) say."""
        config = self.config[self.config.subcommand] if self.config.get("subcommand") else self.config
        config.data.gripper = config.model.gripper = config.gripper

    def instantiate_trainer(self, **kwargs):
        """The trainer, with a rich progress bar on a terminal and a progress line every 500 steps elsewhere
        (a log file, CI: :class:`~gripper_cvae.callbacks.ProgressLines`), unless the user turned bars off."""
        trainer = (self.config_init[self.subcommand] if self.subcommand else self.config_init).get("trainer", {})
        if trainer.get("enable_progress_bar") is False:
            return super().instantiate_trainer(**kwargs)
        given = trainer.get("callbacks") or []
        bar = RichProgressBar() if sys.stdout.isatty() else ProgressLines()
        return super().instantiate_trainer(callbacks=[*(given if isinstance(given, list) else [given]), bar],
                                           **kwargs)

    def before_fit(self) -> None:
        """Record the code's commit and this run's full config in the model's checkpoints; a
        resumed run keeps writing its checkpoints where it wrote them before."""
        self.model.provenance = [fit_entry(self.parser.dump(self.config, skip_none=False))]
        ckpt = self.config[self.subcommand].get("ckpt_path")
        if ckpt:
            _resume_in_place(self.trainer, Path(ckpt))

    def before_predict(self) -> None:
        """``predict_step`` answers through a Predictor with this call's ``--predictor.*`` options."""
        path = self.config["predict"].get("joints_ckpt_path")
        joint_model = load_model(path, gripper=self.config["predict"].gripper).to(self.model.device) if path else None
        for writer in (c for c in self.trainer.callbacks if isinstance(c, PredictionWriter)):
            writer.inputs = [Path(path)] if path else []  # never overwritten by an output
        self.model.predictor = Predictor(self.model, joint_model=joint_model,
                                         **self.config_init["predict"]["predictor"].as_dict())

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


class RunConfig(SaveConfigCallback):
    """Writes a run's config into the run's own folder: ``<save_dir>/<name>/<version>/config.yaml``,
    beside its ``checkpoints/``; for ``predict``, beside the predictions once they are written."""

    def setup(self, trainer, pl_module, stage: str) -> None:
        if self.already_saved or stage == "predict":
            return
        if trainer.is_global_zero:  # the other ranks' loggers have no run (W&B creates it on rank 0)
            self._write(run_folder(trainer) / self.config_filename)
            self.already_saved = True
        self.already_saved = trainer.strategy.broadcast(self.already_saved)

    def on_predict_end(self, trainer, pl_module) -> None:
        writer = next((c for c in trainer.callbacks if isinstance(c, PredictionWriter) and c.written), None)
        if writer is not None and trainer.is_global_zero:
            npy = writer.written[0]
            self._write(npy.with_name(npy.name.removesuffix(".npy") + "." + self.config_filename))

    def _write(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.parser.save(self.config, str(path), skip_none=False, overwrite=True, multifile=self.multifile)


def _refuse_lambda_callbacks(callbacks) -> None:
    """A config's ``LambdaCallback`` calls whatever functions its fields name (``on_fit_start: os.system``):
    a config file is an input, and an input never runs code; refused with what to do instead."""
    for i, callback in enumerate(callbacks if isinstance(callbacks, list) else [callbacks] if callbacks else []):
        path = callback.get("class_path", "") if hasattr(callback, "get") else type(callback).__name__
        if str(path).rsplit(".", 1)[-1] == "LambdaCallback":
            raise GripperError(f"trainer.callbacks[{i}] is a LambdaCallback, which calls the Python functions its "
                               f"fields name; gripper-cvae runs no function named in a config: write a Callback "
                               f"class in a module of your own and give its class_path")


def _minutes(minutes: float) -> timedelta | None:
    """``--save_every_minutes`` -> LastCheckpoint's interval (0: only at epoch ends)."""
    return timedelta(minutes=minutes) if minutes and minutes > 0 else None


def _refuse_retired(hparams: dict, ckpt: str) -> None:
    """A checkpoint of an older gripper-cvae with ``select_of``/``refine_steps`` hyperparameters:
    Lightning would lay them over the command line and fail; say what to do instead."""
    retired = [k for k in RETIRED_HPARAMS if k in hparams]
    if retired:
        drop = "; ".join(f"c['hyper_parameters'].pop('{k}')" for k in retired)
        raise GripperError(
            f"holds the hyperparameters {', '.join(retired)} of an older gripper-cvae; they are options of the "
            f"predictor now (--predictor.select_of, --predictor.refine_steps). Python's load_model reads it as it "
            f"is; for the command line remove them once: python -c \"import torch; p='{ckpt}'; "
            f"c=torch.load(p, weights_only=True); {drop}; torch.save(c, p)\"", file=ckpt)


def _resume_in_place(trainer, resumed: Path) -> None:
    """Point each checkpoint callback at the folder its state in ``resumed`` recorded, when that is
    the folder holding ``resumed`` (the run's own ``checkpoints/``). Lightning restores a callback's
    best score and top-k only when the folders agree; the resumed run's new logger version would
    give it a new one, where its first validation counts as "best" whatever the earlier sessions
    reached. A recorded folder elsewhere is ignored (the file is a user's input), and Lightning
    deletes an old top-k file only inside the callback's folder, never the file resumed from."""
    states = read_checkpoint(resumed).get("callbacks", {})
    for callback in trainer.checkpoint_callbacks:
        recorded = states.get(callback.state_key, {}).get("dirpath")
        if isinstance(recorded, str) and Path(recorded).resolve() == resumed.resolve().parent:
            callback.dirpath = recorded  # the same string: Lightning compares it as saved


def run_folder(trainer) -> Path:
    """The folder of this run: where Lightning's ModelCheckpoint puts ``checkpoints/`` (same rule)."""
    if not trainer.loggers:
        return Path(trainer.default_root_dir)
    logger = trainer.loggers[0]
    version = logger.version if isinstance(logger.version, str) else f"version_{logger.version}"
    return Path(logger.save_dir or trainer.default_root_dir, str(logger.name or ""), version)


KEYWORD_CHECKPOINTS = ("last", "best", "hpc", "registry")
"""``--ckpt_path`` words Lightning resolves itself; :func:`_keyword_checkpoint` resolves them first."""


def _keyword_checkpoint(word: str, root: Path, gripper: str, cloud: str) -> Path:
    """The file ``--ckpt_path last|best|hpc`` means, so that it is checked before Lightning reads it.

    ``last`` and ``best``: the newest ``last*.ckpt`` or monitored ``best*.ckpt`` under ``root``
    trained on ``gripper`` with ``cloud`` clouds (Lightning's own ``last`` looks only in the new
    run's folder, and its ``best`` exists only in the process that trained); ``hpc``: Lightning's
    newest ``hpc_ckpt_<N>.ckpt`` in ``root``; ``registry`` (a download) is refused."""
    if word.startswith("registry"):
        raise GripperError("--ckpt_path registry downloads a model from Lightning's registry; gripper-cvae reads "
                           "only checkpoint files it can check: pass the file's path")
    if word == "hpc":
        found = sorted(root.glob("hpc_ckpt_*.ckpt"), key=lambda p: _hpc_number(p))
        if not found:
            raise GripperError(f"--ckpt_path hpc: no hpc_ckpt_<N>.ckpt in '{root}' (Lightning writes them there "
                               f"when a SLURM job is preempted); pass --trainer.default_root_dir or the file's path")
        print(f"gripper-cvae: --ckpt_path hpc is {found[-1]}")
        return found[-1]
    name = gripper_name(find(gripper))
    found, broken = [], []
    for path in root.rglob(f"{word}*.ckpt"):
        try:
            meta = read_checkpoint(path).get("gripper_cvae", {})
        except GripperError as exc:
            broken.append(str(exc))
            continue
        if meta.get("gripper") == name and meta.get("cloud") == cloud:
            found.append(path)
    what = "resume" if word == "last" else "read"
    if not found:
        corrupt = f"; unreadable: {'; '.join(broken)}" if broken else ""
        raise GripperError(f"--ckpt_path {word}: no readable {word}*.ckpt of gripper '{name}' with {cloud} clouds "
                           f"under '{root}' to {what}{corrupt}. Pass the checkpoint's path, or start a new run "
                           f"without --ckpt_path")
    newest = max(found, key=lambda p: p.stat().st_mtime)
    for reason in broken:
        print(f"gripper-cvae: warning: skipped {reason}")
    print(f"gripper-cvae: resuming from {newest}" if word == "last"
          else f"gripper-cvae: --ckpt_path {word} is {newest}")
    return newest


def _hpc_number(path: Path) -> int:
    """``hpc_ckpt_12.ckpt`` -> 12 (Lightning's numbering); -1 for another name."""
    number = path.stem.removeprefix("hpc_ckpt_")
    return int(number) if number.isdigit() else -1


PARSER_KWARGS = {"prog": "gripper-cvae", "parser_mode": "omegaconf"}
"""Config files are read by OmegaConf: ``${data.num_points}``-style interpolation works in them."""


def run_lightning_cli(argv: list[str]) -> GripperCLI:
    os.environ.setdefault("WANDB_MODE", "offline")
    # the arguments come from gripper-cvae's own parser, which took them from sys.argv
    warnings.filterwarnings("ignore", message="LightningCLI's args parameter is intended")
    keep_freed_memory()
    try:
        return GripperCLI(GripperCVAE, GripperDataModule, args=argv, trainer_defaults=TRAINER_DEFAULTS,
                          save_config_callback=RunConfig, save_config_kwargs={"overwrite": True},
                          parser_kwargs=PARSER_KWARGS)
    finally:
        _finish_wandb_run()


def _finish_wandb_run() -> None:
    """End the W&B run the command started, failed or not, and its service: a second command in
    the same process (Python, a notebook) would otherwise log into this run, and a child process
    would inherit ``WANDB_SERVICE`` and have this process's service write its files, with
    relative paths resolved from this process's folder instead of its own."""
    wandb = sys.modules.get("wandb")  # only loaded if a WandbLogger was made
    if wandb is None:
        return
    if wandb.run is not None:
        wandb.finish()
    wandb.teardown()


def configured(args: list[str]) -> GripperCLI:
    """The model, data module and trainer that ``gripper-cvae fit ARGS`` would build, without running
    or logging anything: ``configured(["--config", "configs/default.yaml"]).model``."""
    warnings.filterwarnings("ignore", message="LightningCLI's args parameter is intended")
    return GripperCLI(GripperCVAE, GripperDataModule, args=args, run=False, save_config_callback=None,
                      trainer_defaults={**TRAINER_DEFAULTS, "logger": False}, parser_kwargs=PARSER_KWARGS)
