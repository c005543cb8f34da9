"""``GripperCVAE``: the paper's conditional VAE from a point cloud to joint configurations.

* Encoder (training only): PointNet(cloud) ++ MLP(normalised joints) -> latent mean and
  log-variance of ``q(z | cloud, joints)``.
* Decoder: a second PointNet(cloud) ++ z -> MLP -> normalised joints in ``[0, 1]`` units.
* Prior ``N(0, I)``; inference uses ``z = 0`` (the prior mean) or K prior samples.
* Loss: RMSE between normalised joints (the paper's Equation 4) + beta * KL, with beta
  set by :class:`~gripper_cvae.callbacks.BetaSchedule` (constant without it).

The joint count, limits and keypoints come from the gripper, so one class serves every
gripper. Point clouds are ``(B, N, 3)`` metres in the gripper's root frame. Two components
compose what only some models do, each with its own losses and metrics:

* :attr:`GripperCVAE.pose_head`: :class:`~gripper_cvae.model.pose.RootFrame`, or with
  ``pose=True`` (an any-frame model) :class:`~gripper_cvae.model.pose.PoseHead`, which reads
  clouds in any frame and estimates the root frame's pose in it;
* :attr:`GripperCVAE.hand_mask`: :class:`~gripper_cvae.model.hand_mask.AllHand`, or with
  ``segment=True`` :class:`~gripper_cvae.model.hand_mask.HandMask`, which tells the hand's
  points from an object's and a table's.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Callable, Literal, NamedTuple

import lightning as L
import torch
from torch import nn

from ..checkpoints import read_checkpoint
from ..data.datamodule import NOISE
from ..data.input_checks import InputRange
from ..data.sampling import seeded_generator
from ..errors import GripperError
from ..gripper.gripper import Gripper, load_gripper
from ..gripper.registry import DEFAULT_GRIPPER, checkpoint_gripper
from .hand_mask import AllHand, HandMask
from .metrics import configuration_errors, keypoint_reach
from .networks import PointNet, mlp
from .pose import PoseHead, RootFrame, upgrade_state_dict
from .schedules import budget_fraction, cosine_lr, warmup_factor, writes_step_logs


class Estimate(NamedTuple):
    """What :meth:`GripperCVAE.estimate` reads from ``(B, N, 3)`` clouds."""

    features: torch.Tensor
    """``(B, F)``: the decoder's cloud features."""
    pose: torch.Tensor
    """``(B, 4, 4)``: the root frame in the cloud's frame, as the model reads it (the identity for a
    root-frame model)."""
    hand: torch.Tensor | None
    """``(B, N)`` in [0, 1]: a ``segment`` model's probability that each point is the hand's; else ``None``."""


METRIC_STATE = ("val_metrics.", "test_metrics.")
"""State-dict prefixes of the metrics: nothing in them is a weight to load or copy."""

RMSE_EPS = 1e-10
"""Added under the RMSE's square root (normalised joints squared): a 1e-5 floor on the loss."""


def _rmse(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Root mean square over the last dimension: ``(..., J)`` -> ``(...)``. The epsilon keeps the
    root's gradient finite where a prediction is exact: in bf16 a gripper with one joint reaches
    exact predictions, and 1 / sqrt(0) would poison the step."""
    return (((pred - target) ** 2).mean(-1) + RMSE_EPS).sqrt()


class GripperCVAE(L.LightningModule):
    """CVAE from point clouds to joint configurations.

    Args:
        gripper: built-in name or folder of the gripper plugin (linked to the data's by the CLI).
        cloud: cloud kind the model is trained on (recorded in checkpoints).
        num_points: points per cloud (recorded in checkpoints and checked at predict time).
        latent_dim: size of z.
        point_widths: per-point MLP widths of each PointNet; the last is its feature size.
        joint_widths: MLP widths on the normalised joints (encoder).
        decoder_widths: hidden widths of the decoder MLP.
        lr: Adam learning rate.
        lr_schedule: ``constant``; ``plateau``: halve the learning rate when ``val/joint_rad`` has
            not improved for ``lr_patience`` validations (ReduceLROnPlateau); ``cosine``: a cosine
            from ``lr`` to 0 over the training budget (:func:`~gripper_cvae.model.schedules.budget_fraction`:
            ``max_steps``, ``max_epochs`` or ``max_time``, whichever ends training first).
        lr_patience: validations without improvement before ``plateau`` halves the learning rate.
        lr_warmup_steps: the learning rate rises linearly from ``lr / lr_warmup_steps`` to the
            schedule's over the first this many steps (:func:`~gripper_cvae.model.schedules.warmup_factor`;
            0: none), whatever the schedule.
        beta: KL weight when no BetaSchedule callback drives it.
        best_of: K latent samples for the best-of-K validation metrics (0 disables them).
        shared_pointnet: one PointNet for encoder and decoder (fewer FLOPs per step) instead of two.
        compile: ``torch.compile`` the PointNets and MLPs (CPU and GPU; the first steps pay
            the compilation).
        free_nats: KL below this many nats (batch mean) is not penalised, so the posterior may
            carry that much of what the cloud leaves open (0: the plain KL).
        prior_weight: weight of an extra RMSE term on the answer at z = 0, which keeps the prior
            mean a regressor when z carries information (0: none).
        wta_samples: K prior samples per cloud whose lowest RMSE is added to the loss
            (winner-takes-all: the samples learn to cover the answers the cloud allows; 0: none).
        pose: an any-frame model: clouds in any frame (a camera's), the root frame's pose
            estimated with the joints (:class:`~gripper_cvae.model.pose.PoseHead`); training
            batches must hold ``pose`` (``--data.sensor.camera true``).
        pose_weight: weight of the pose terms in the loss.
        pose_passes: corrections of the coarse pose by the second pass at inference (the joints
            are read from the cloud moved by the last estimate but one).
        perturb_degrees, perturb_m: training: the second pass reads clouds moved by the true pose
            perturbed by up to this rotation (degrees) and translation (metres).
        segment: a per-point head telling the hand's points from foreign ones (an object, a
            table; :class:`~gripper_cvae.model.hand_mask.HandMask`), trained from ``batch["hand"]``; its
            probabilities weight the pooling, the coarse pose and the refinement.
        segment_weight: weight of its binary cross-entropy in the loss.
        init_from: a gripper-cvae checkpoint whose weights start this fit (fine-tuning; a
            resumed fit takes its own checkpoint's instead): parameters of the same name and
            shape are copied, the ones it lacks (a new head) start fresh.
        trainable: the components that train, by attribute name (e.g. ``[hand_mask]``: a trained
            model's hand mask fine-tuned alone, so that what it reads cannot get worse); the others are
            frozen: no gradients, no optimiser state, their batch norms' running statistics held.
            ``None``: all of them (:meth:`components` names them).

    Inference beyond ``forward`` (input checks, latent samples, selection, refinement) is
    :class:`~gripper_cvae.inference.Predictor`'s; ``predict_step`` answers through the one in
    :attr:`predictor`, which the CLI sets (``--predictor.select_of``, ``--predictor.refine_steps``).
    """

    def __init__(self, gripper: str = DEFAULT_GRIPPER, cloud: str = "dense", num_points: int = 512, latent_dim: int = 32,
                 point_widths: tuple[int, ...] = (64, 128, 256), joint_widths: tuple[int, ...] = (128, 128),
                 decoder_widths: tuple[int, ...] = (256, 256), lr: float = 1e-3,
                 lr_schedule: Literal["constant", "plateau", "cosine"] = "constant", lr_patience: int = 3,
                 lr_warmup_steps: int = 0, beta: float = 1e-4, best_of: int = 8, shared_pointnet: bool = False,
                 compile: bool = False, free_nats: float = 0.0, prior_weight: float = 0.0, wta_samples: int = 0,
                 pose: bool = False, pose_weight: float = 1.0, pose_passes: int = 2, perturb_degrees: float = 20.0,
                 perturb_m: float = 0.02, segment: bool = False, segment_weight: float = 1.0,
                 init_from: str | None = None, trainable: list[str] | None = None):
        super().__init__()
        if lr_schedule not in ("constant", "plateau", "cosine"):
            raise GripperError(f"lr_schedule must be constant, plateau or cosine, got {lr_schedule!r}")
        if lr_warmup_steps < 0:
            raise GripperError(f"lr_warmup_steps must be 0 or more, got {lr_warmup_steps}")
        gripper = str(gripper)
        self.save_hyperparameters()
        self.gripper: Gripper = load_gripper(gripper)
        self.kinematics = self.gripper.kinematics
        j, z = self.gripper.num_joints, latent_dim
        self.encoder_points = PointNet(list(point_widths))
        self.encoder_joints = mlp([j, *joint_widths], last_activation=True)
        self.encoder_latent = mlp([point_widths[-1] + joint_widths[-1], decoder_widths[0], 2 * z])
        self.decoder_points = self.encoder_points if shared_pointnet else PointNet(list(point_widths))
        self.decoder = mlp([point_widths[-1] + z, *decoder_widths, j])
        if compile:
            for name in ("encoder_points", "encoder_joints", "encoder_latent", "decoder_points", "decoder"):
                getattr(self, name).compile()
        # clouds are a few centimetres across: rescale to unit size around the hand's centre
        kp = self.gripper.keypoints_of(self.gripper.q_zero[None])[0]
        self.register_buffer("_centre", kp.mean(0))
        self.register_buffer("_scale", 1.0 / (kp - kp.mean(0)).norm(dim=-1).max().clamp_min(1e-3))
        scale = float(self._scale)
        # the frame and mask components (parameters registered after the CVAE's, as checkpoints order them)
        self.pose_head = PoseHead(list(point_widths), list(decoder_widths), scale, pose_passes, pose_weight,
                                  perturb_degrees, perturb_m) if pose else RootFrame()
        self.hand_mask = HandMask(list(point_widths), [point_widths[-1]], scale, weight=segment_weight) \
            if segment else AllHand()
        self._frozen = self._freeze(trainable)
        self.beta = float(beta)
        self._reach = keypoint_reach(self.gripper)  # once: every Cartesian metric divides by it
        self.val_metrics = self.metrics("val/")
        self.test_metrics = self.metrics("test/")
        for metrics, prefix in ((self.val_metrics, "val/"), (self.test_metrics, "test/")):
            metrics.update({**self.pose_head.metrics(self.gripper, self._reach, prefix),
                            **self.hand_mask.metrics(prefix)})
        self.input_range: InputRange | None = None  # what the training clouds looked like (checkpointed)
        # how far this model's answers may lie from clouds like its training ones, in mm (checkpointed;
        # set by the CLI's FitLimit callback at every validation, else by the Predictor once)
        self.fit_limit_mm: float | None = None
        self.predictor: Callable[[dict, int], object] | None = None  # what predict_step answers with
        # what trained it, one entry per fit session (gripper_cvae.provenance; set by the CLI, checkpointed)
        self.provenance: list[dict] = []

    def components(self) -> list[str]:
        """The names of the parts with weights (``encoder_points``, ..., ``pose_head``, ``hand_mask``), as
        ``trainable`` takes them (a PointNet shared by the encoder and the decoder is ``encoder_points``)."""
        return [name for name, module in self.named_children() if next(module.parameters(), None) is not None]

    def _freeze(self, trainable: list[str] | None) -> list[str]:
        """Freeze every component not in ``trainable``; returns the frozen ones' names."""
        if trainable is None:
            return []
        names = self.components()
        unknown = [name for name in trainable if name not in names]
        if unknown or not trainable:
            raise GripperError(f"model.trainable: expected some of this model's components {names}, got "
                               f"{list(trainable)}" + (f" ({', '.join(map(repr, unknown))} unknown)" if unknown else ""))
        frozen = [name for name in names if name not in trainable]
        for name in frozen:  # eval mode too, which Lightning's loops keep (they restore each module's mode)
            getattr(self, name).requires_grad_(False).eval()
        return frozen

    def train(self, mode: bool = True) -> GripperCVAE:
        """As :meth:`torch.nn.Module.train`, but the frozen components (``trainable``) stay in eval mode:
        their batch norms neither update nor use the batch's statistics."""
        super().train(mode)
        for name in getattr(self, "_frozen", ()):
            getattr(self, name).eval()
        return self

    def metrics(self, prefix: str = "", answers: tuple[str, ...] | None = None) -> nn.ModuleDict:
        """Fresh :func:`~gripper_cvae.model.metrics.configuration_errors` for each kind of answer
        (default: ``mean``, and ``best`` when the ``best_of`` hyperparameter is set), their
        names prefixed with ``prefix``."""
        answers = answers or (("mean", "best") if self.hparams.best_of else ("mean",))
        return nn.ModuleDict({a: configuration_errors(self.gripper, self._reach, a).clone(prefix=prefix)
                              for a in answers})

    # ---- the network -------------------------------------------------------------------
    @property
    def centre(self) -> torch.Tensor:
        """``(3,)`` metres: the keypoints' mean at the zero configuration, where clouds are centred."""
        return self._centre

    def normalise_points(self, points: torch.Tensor) -> torch.Tensor:
        """``(B, N, 3)`` metres -> the PointNets' input: unit size around the hand's centre."""
        return (points - self._centre) * self._scale

    def features(self, points: torch.Tensor, hand: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Cloud features for the encoder and the decoder: ``(B, N, 3)`` metres -> two ``(B, F)``;
        ``hand`` ``(B, N)`` weights each point's part in them (:meth:`hand`).

        A shared PointNet runs once and serves both.
        """
        p = self.normalise_points(points)
        dec = self.decoder_points(p, hand)
        return (dec if self.hparams.shared_pointnet else self.encoder_points(p, hand)), dec

    @property
    def reads_any_frame(self) -> bool:
        """Whether the model reads clouds in any frame and estimates the root frame's pose (its
        :attr:`pose_head` is a :class:`~gripper_cvae.model.pose.PoseHead`)."""
        return self.pose_head.reads_any_frame

    @property
    def cloud_spec(self) -> tuple[str, int]:
        """The cloud kind and point count the model reads: ``held_out_clouds(g, q, *model.cloud_spec)``."""
        return self.hparams.cloud, self.hparams.num_points

    def hand(self, points: torch.Tensor) -> torch.Tensor | None:
        """``(B, N)`` in [0, 1]: a ``segment`` model's probability that each point of ``(B, N, 3)``
        clouds is the hand's, detached (``None`` without the head)."""
        return self.hand_mask.probabilities(points)

    def read(self, points: torch.Tensor, hand: torch.Tensor | None = None) -> torch.Tensor:
        """The decoder's features of root-frame clouds: ``(B, N, 3)`` metres -> ``(B, F)``."""
        return self.decoder_points(self.normalise_points(points), hand)

    def encode(self, features: torch.Tensor, joints_norm: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Encoder features ``(B, F)`` and joints ``(B, J)`` in [0, 1] -> mean and log-variance ``(B, Z)``."""
        mu, logvar = self.encoder_latent(torch.cat([features, self.encoder_joints(joints_norm)], -1)).chunk(2, -1)
        return mu, logvar

    def decode(self, features: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Decoder features ``(B, F)`` and z ``(B, Z)`` or ``(B, K, Z)`` -> joints in [0, 1],
        ``(B, J)`` or ``(B, K, J)``."""
        if z.dim() == 3:
            features = features[:, None].expand(-1, z.shape[1], -1)
        return self.decoder(torch.cat([features, z], dim=-1))

    def decode_joints(self, features: torch.Tensor, num_samples: int = 1, generator: torch.Generator | None = None,
                      clamp: bool = True, z: torch.Tensor | None = None) -> torch.Tensor:
        """Radians from decoder features ``(B, F)``: at the prior mean ``(B, J)``, at K prior samples
        ``(B, K, J)``, or at the given ``z`` ``(B, Z)``; clamped onto the URDF limits unless
        ``clamp`` is False (the decoder is not bounded)."""
        if z is None and num_samples == 1:
            z = features.new_zeros(features.shape[0], self.hparams.latent_dim)
        elif z is None:
            z = torch.randn(features.shape[0], num_samples, self.hparams.latent_dim, generator=generator,
                            device=features.device).to(features.dtype)
        q = self.kinematics.denormalise(self.decode(features, z))
        return q.clamp(self.kinematics.lower, self.kinematics.upper) if clamp else q

    def forward(self, points: torch.Tensor, z: torch.Tensor | None = None) -> torch.Tensor:
        """Joints from clouds: ``(B, N, 3)`` metres [and ``(B, Z)``, default 0] -> ``(B, J)`` radians
        within the URDF limits. No input checks: :class:`~gripper_cvae.inference.Predictor` has them."""
        return self.decode_joints(self.estimate(points).features, z=z)

    def estimate(self, points: torch.Tensor, hand: torch.Tensor | None = None) -> Estimate:
        """What the model reads from ``(B, N, 3)`` clouds: the decoder's features, for an
        any-frame model the root frame's pose (:meth:`PoseHead.read <gripper_cvae.model.pose.PoseHead.read>`),
        for a ``segment`` model the hand's points (``hand`` ``(B, N)``: its :meth:`hand` of these
        points read before, e.g. of the same cloud in another frame; default: read here)."""
        hand = self.hand(points) if hand is None else hand
        features, pose = self.pose_head.read(points, hand, self.read)
        return Estimate(features, pose, hand)

    # ---- training ----------------------------------------------------------------------
    def losses(self, batch: dict[str, torch.Tensor], features: tuple[torch.Tensor, torch.Tensor] | None = None,
               generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        """RMSE (normalised joints, the paper's Eq. 4), KL and their beta-weighted sum, plus the
        ``prior_weight`` and ``wta_samples`` terms when set.

        ``features``: :meth:`features` of ``batch["points"]`` when the caller has them already;
        ``generator``: the random stream of the latent noise and the pose perturbation (training:
        :meth:`step_generator`; ``None``: torch's global one).
        """
        hp = self.hparams
        out: dict[str, torch.Tensor] = {}
        # the mask learns from the labels (the rest reads it detached); the frame may move the cloud
        hand = self.hand_mask.training_hand(batch["points"], batch, out)
        points, start = self.pose_head.training_view(batch["points"], batch, hand, generator, out)
        if start is not None:  # the decoder reads a moved cloud: the caller's features are of another one
            features = None
        enc, dec = self.features(points, hand) if features is None else features
        self.pose_head.residual_loss(dec, start, batch, out)
        target = self.kinematics.normalise(batch["joints"])
        mu, logvar = self.encode(enc, target)
        noise = torch.randn(mu.shape, generator=generator, device=mu.device, dtype=mu.dtype)
        z = mu + noise * torch.exp(0.5 * logvar)
        rmse = _rmse(self.decode(dec, z), target).mean()
        kl = (-0.5 * (1 + logvar - mu ** 2 - logvar.exp()).sum(-1)).mean()
        out.update(rmse=rmse, kl=kl)
        loss = rmse + self.beta * (kl.clamp_min(hp.free_nats) if hp.free_nats else kl)
        for component in (self.pose_head, self.hand_mask):
            term = component.weighted_loss(out)
            if term is not None:
                loss = loss + term
        if hp.prior_weight:
            out["rmse_prior"] = _rmse(self.decode(dec, torch.zeros_like(mu)), target).mean()
            loss = loss + hp.prior_weight * out["rmse_prior"]
        if hp.wta_samples:
            zk = torch.randn(mu.shape[0], hp.wta_samples, mu.shape[1], generator=generator, device=mu.device,
                             dtype=mu.dtype)
            out["rmse_wta"] = _rmse(self.decode(dec, zk), target[:, None]).amin(1).mean()
            loss = loss + out["rmse_wta"]
        return {"loss": loss, **out}

    def step_generator(self) -> torch.Generator:
        """The random stream of this training step: a pure function of the run's seed
        (``torch.initial_seed()``, which ``seed_everything`` sets), the step and the DDP rank, so a
        resumed fit draws what an uninterrupted one would, whatever ran in between (validation's
        samples, a restart)."""
        trainer = self.trainer
        index = trainer.global_step * trainer.world_size + trainer.global_rank
        return seeded_generator(torch.initial_seed(), NOISE, index, device=self.device)

    def training_step(self, batch, batch_idx):
        out = self.losses(batch, generator=self.step_generator())
        if writes_step_logs(self.trainer, before_step=True):
            bs = len(batch["joints"])
            self.log_dict({f"train/{k}": v for k, v in out.items()}, prog_bar=True, batch_size=bs)
            self.log("train/beta", self.beta, batch_size=bs)
            warmup = warmup_factor(self.trainer.global_step, self.hparams.get("lr_warmup_steps", 0))
            self.log("train/lr", self.trainer.optimizers[0].param_groups[0]["lr"] * warmup, batch_size=bs)
        return out["loss"]

    def _evaluate(self, batch, metrics: nn.ModuleDict, stage: str):
        bs = len(batch["joints"])
        estimate = self.estimate(batch["points"])
        # the losses read the cloud as it comes, so a shared PointNet's features of it serve them too
        # (half a validation's point work); an any-frame model's losses read the perturbed truth
        # instead and ignore them, the metrics score the model's own answer
        shared = (estimate.features, estimate.features) if self.hparams.shared_pointnet else None
        out = self.losses(batch, features=shared)
        self.log_dict({f"{stage}/{k}": v for k, v in out.items()}, batch_size=bs, sync_dist=True)
        pred = self.decode_joints(estimate.features)
        self.pose_head.update(metrics, pred, estimate.pose, batch)
        self.hand_mask.update(metrics, estimate.hand, batch)
        metrics["mean"].update(pred, batch["joints"])
        if "best" in metrics:
            metrics["best"].update(self.decode_joints(estimate.features, self.hparams.best_of), batch["joints"])
        return pred

    def _log_metrics(self, metrics: nn.ModuleDict):
        for collection in metrics.values():
            self.log_dict(collection.compute(), sync_dist=True)
            collection.reset()

    def validation_step(self, batch, batch_idx):
        return self._evaluate(batch, self.val_metrics, "val")

    def on_validation_epoch_end(self):
        self._log_metrics(self.val_metrics)

    def test_step(self, batch, batch_idx):
        return self._evaluate(batch, self.test_metrics, "test")

    def on_test_epoch_end(self):
        self._log_metrics(self.test_metrics)

    def predict_step(self, batch, batch_idx):
        """The :class:`~gripper_cvae.inference.answer.Answer` of :attr:`predictor` to the batch."""
        if self.predictor is None:
            raise GripperError("GripperCVAE answers trainer.predict through a Predictor: set model.predictor = "
                               "Predictor(model) (from gripper_cvae.inference) first, as `gripper-cvae predict` does; "
                               "for answers in Python call Predictor(model).predict(points)")
        return self.predictor(batch, batch_idx)

    def on_fit_start(self) -> None:
        # after Lightning's restore: a resumed fit has its own weights, a fresh one may start from init_from
        if self.hparams.init_from and self.trainer.ckpt_path is None:
            fresh = self.initialise_from(self.hparams.init_from)
            if self.trainer.is_global_zero:
                print(f"gripper-cvae: weights from {self.hparams.init_from}"
                      + (f"; fresh: {', '.join(fresh)}" if fresh else ""))
        data = self.trainer.datamodule
        if self.input_range is None and hasattr(data, "val_dataloader"):
            with torch.no_grad():
                points = torch.cat([b["points"] for b in data.val_dataloader()])
            self.input_range = InputRange.of(points)

    def on_train_batch_start(self, batch, batch_idx) -> None:
        if self.hparams.lr_schedule == "cosine":
            lr = cosine_lr(self.hparams.lr, budget_fraction(self.trainer))
            for group in self.trainer.optimizers[0].param_groups:
                group["lr"] = lr

    def optimizer_step(self, epoch, batch_idx, optimizer, optimizer_closure=None):
        # the warm-up scales whatever rate the schedule set, for this step only, so that it composes
        # with the plateau's halvings and the cosine
        factor = warmup_factor(self.trainer.global_step, self.hparams.get("lr_warmup_steps", 0))
        if factor == 1.0:
            return super().optimizer_step(epoch, batch_idx, optimizer, optimizer_closure)
        rates = [group["lr"] for group in optimizer.param_groups]
        for group, lr in zip(optimizer.param_groups, rates):
            group["lr"] = lr * factor
        try:
            return super().optimizer_step(epoch, batch_idx, optimizer, optimizer_closure)
        finally:
            for group, lr in zip(optimizer.param_groups, rates):
                group["lr"] = lr

    def configure_optimizers(self):
        optimizer = torch.optim.Adam([p for p in self.parameters() if p.requires_grad], lr=self.hparams.lr)
        if self.hparams.lr_schedule != "plateau":
            return optimizer
        plateau = torch.optim.lr_scheduler.ReduceLROnPlateau(optimizer, factor=0.5, patience=self.hparams.lr_patience)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": plateau, "monitor": "val/joint_rad"}}

    # ---- checkpoints -------------------------------------------------------------------
    def initialise_from(self, path: str | Path) -> list[str]:
        """Copy the weights of the checkpoint at ``path`` (same gripper) into this model: every
        parameter and buffer of the same name and shape; returns the names it did not have, which
        keep their fresh values. The checkpoint's provenance (the sessions that trained those
        weights) goes before this model's own. A parameter of another shape is refused with a
        :class:`~gripper_cvae.errors.GripperError` naming it."""
        ckpt = read_checkpoint(path)
        meta = ckpt.get("gripper_cvae", {})
        if meta and meta.get("joint_names") != self.gripper.joint_names:
            raise GripperError(f"init_from: the checkpoint is for gripper '{meta.get('gripper')}', this model "
                               f"for '{self.gripper.name}'", file=path)
        theirs = {k: v for k, v in upgrade_state_dict(dict(ckpt["state_dict"])).items()
                  if not k.startswith(METRIC_STATE)}
        own = {k: v for k, v in self.state_dict().items() if not k.startswith(METRIC_STATE)}
        wrong = [f"{k} {tuple(v.shape)} (this model: {tuple(own[k].shape)})" for k, v in theirs.items()
                 if k in own and v.shape != own[k].shape]
        if wrong:
            raise GripperError(f"init_from: {len(wrong)} weights have another shape, e.g. {wrong[0]}: the "
                               f"checkpoint's widths differ from this model's", file=path)
        self.load_state_dict({k: v for k, v in theirs.items() if k in own}, strict=False)
        self.provenance = [*meta.get("provenance", []), *self.provenance]
        return sorted({k.split(".")[0] for k in own if k not in theirs})

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint["gripper_cvae"] = {"gripper": self.gripper.name, "joint_names": self.gripper.joint_names,
                                      "cloud": self.hparams.cloud, "num_points": self.hparams.num_points,
                                      "beta": self.beta}
        if self.input_range is not None:  # fit records it; a model built in code has none
            checkpoint["gripper_cvae"]["input_range"] = self.input_range.to_dict()
        if self.fit_limit_mm is not None:
            checkpoint["gripper_cvae"]["fit_limit_mm"] = self.fit_limit_mm
        if self.provenance:
            checkpoint["gripper_cvae"]["provenance"] = self.provenance

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        # metrics hold nothing to restore; older checkpoints carry their scale buffers under old names
        for key in [k for k in checkpoint.get("state_dict", {}) if k.startswith(METRIC_STATE)]:
            del checkpoint["state_dict"][key]
        upgrade_state_dict(checkpoint.get("state_dict", {}))
        meta = checkpoint.get("gripper_cvae", {})
        if meta and meta["joint_names"] != self.gripper.joint_names:
            raise GripperError(
                f"the checkpoint was trained on gripper '{meta['gripper']}' ({len(meta['joint_names'])} joints), "
                f"but this model is for '{self.gripper.name}' ({self.gripper.num_joints} joints); pass "
                f"--gripper {meta['gripper']} or another checkpoint")
        self.beta = float(meta.get("beta", self.beta))
        if "input_range" in meta:
            self.input_range = InputRange.from_dict(meta["input_range"])
        if "fit_limit_mm" in meta:
            self.fit_limit_mm = float(meta["fit_limit_mm"])
        # a resumed fit: the earlier sessions first, then this one's entry (set before the load)
        self.provenance = [*meta.get("provenance", []), *self.provenance]
        if meta:  # the checkpoint's cloud kind and point count, whatever the CLI defaults said
            self.hparams.update(cloud=meta["cloud"], num_points=meta["num_points"])


def load_model(ckpt_path: str | Path, map_location: str = "cpu", gripper: str | Path | None = None) -> GripperCVAE:
    """Load a trained model for inference: ``Predictor(load_model(p)).predict(points)``.

    The file is read once, with ``torch.load(weights_only=True)``
    (:func:`~gripper_cvae.checkpoints.read_checkpoint`), and the model built from that dict as
    Lightning's ``load_from_checkpoint`` builds it: its hyperparameters (those ``__init__`` takes),
    :meth:`GripperCVAE.on_load_checkpoint`, then the weights.

    Args:
        ckpt_path: a checkpoint written by ``gripper-cvae fit``.
        map_location: where its tensors go.
        gripper: the gripper's name or folder. Default: the known gripper the checkpoint names
            (:func:`~gripper_cvae.gripper.registry.checkpoint_gripper`); a folder path recorded in a
            checkpoint is never loaded unless it is passed here.
    """
    path = Path(ckpt_path)
    ckpt = read_checkpoint(path)  # refuses a missing, corrupt or code-carrying file
    gripper = str(gripper) if gripper is not None else checkpoint_gripper(ckpt, path)
    accepted = inspect.signature(GripperCVAE.__init__).parameters
    hparams = {k: v for k, v in dict(ckpt["hyper_parameters"]).items() if k in accepted}
    try:
        model = GripperCVAE(**{**hparams, "gripper": gripper})
        model.on_load_checkpoint(ckpt)
        model.load_state_dict(ckpt["state_dict"])
    except GripperError:
        raise
    except (RuntimeError, KeyError, TypeError, ValueError) as exc:
        raise GripperError(f"does not hold a model its own hyperparameters describe ({type(exc).__name__}: "
                           f"{str(exc).splitlines()[0][:300]})", file=path) from None
    return model.to(map_location).eval()
