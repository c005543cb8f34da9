"""``GripperCVAE``: the paper's conditional VAE from a point cloud to joint configurations.

* Encoder (training only): PointNet(cloud) ++ MLP(normalised joints) -> latent mean and
  log-variance of ``q(z | cloud, joints)``.
* Decoder: a second PointNet(cloud) ++ z -> MLP -> normalised joints in ``[0, 1]`` units.
* Prior ``N(0, I)``; inference uses ``z = 0`` (the prior mean) or K prior samples.
* Loss: RMSE between normalised joints (the paper's Equation 4) + beta * KL, with beta
  set by :class:`~gripper_cvae.callbacks.BetaSchedule` (constant without it).

The joint count, limits and keypoints come from the gripper, so one class serves every
gripper. Point clouds are ``(B, N, 3)`` metres in the gripper's root frame.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import lightning as L
import torch
from lightning.pytorch.callbacks import Timer
from torch import nn

from .checkpoints import read_checkpoint
from .errors import GripperError
from .fitting import HandCloud, select_by_chamfer
from .gripper import Gripper, load_gripper
from .input_checks import UNITS, InputRange
from .metrics import CartesianError, JointError, largest_displacement
from .point_clouds import CloudSampler, SurfaceSamples
from .refinement import Refiner


def mlp(sizes: list[int], last_activation: bool = False) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2 or last_activation:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class PointNet(nn.Module):
    """Shared per-point MLP (Linear, BatchNorm, ReLU) + max pooling: ``(B, N, 3) -> (B, widths[-1])``.

    Without autograd in eval mode (inference), each BatchNorm is folded into its Linear, an
    affine map of an affine map: that removes a pass over every point per layer, measured in
    ``benchmarks/train.py``. The folded weights are made on the first inference call and
    dropped by ``train()``/``eval()``, ``to()`` and ``load_state_dict()``; after editing
    weights in place by hand, call ``eval()`` again.
    """

    def __init__(self, widths: list[int]):
        super().__init__()
        layers: list[nn.Module] = []
        for a, b in zip([3, *widths[:-1]], widths):
            layers += [nn.Linear(a, b), _PointBatchNorm(b), nn.ReLU()]
        self.net = nn.Sequential(*layers)
        self._folded: list[tuple[torch.Tensor, torch.Tensor]] | None = None
        self.register_load_state_dict_post_hook(lambda module, _keys: module._unfold())

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        if self.training or torch.is_grad_enabled() or torch.compiler.is_compiling():
            # max() routes the gradient by index; amax()'s backward builds and normalises a tie
            # mask over every point, measured 2x slower for (500, 512, 128) activations
            return self.net(points).max(dim=1).values
        if self._folded is None:
            self._folded = self._fold()
        *hidden, (weight, bias) = self._folded
        h = points
        for w, b in hidden:
            h = torch.relu(torch.nn.functional.linear(h, w, b))
        # the last bias and ReLU commute with the max over points: apply them to (B, F) only
        return torch.relu((h @ weight.T).amax(dim=1) + bias)

    def _fold(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """``(weight, bias)`` of each Linear with its BatchNorm's running statistics folded in."""
        layers = []
        for linear, norm in zip(self.net[0::3], self.net[1::3]):
            scale = norm.weight * torch.rsqrt(norm.running_var + norm.eps)
            layers.append((linear.weight * scale[:, None], (linear.bias - norm.running_mean) * scale + norm.bias))
        return layers

    def _unfold(self) -> None:
        self._folded = None

    def train(self, mode: bool = True) -> PointNet:
        self._unfold()
        return super().train(mode)

    def _apply(self, fn, *args, **kwargs):
        self._unfold()
        return super()._apply(fn, *args, **kwargs)


class _PointBatchNorm(nn.BatchNorm1d):
    """BatchNorm over every point of every cloud: ``(B, N, C) -> (B, N, C)``."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(x.reshape(-1, x.shape[-1])).view_as(x)


RMSE_EPS = 1e-10
"""Added under the RMSE's square root (normalised joints squared): a 1e-5 floor on the loss."""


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
            from ``lr`` to 0 over the training budget (:func:`budget_fraction`: ``max_steps``,
            ``max_epochs`` or ``max_time``, whichever ends training first).
        lr_patience: validations without improvement before ``plateau`` halves the learning rate.
        beta: KL weight when no BetaSchedule callback drives it.
        best_of: K latent samples for the best-of-K validation metrics (0 disables them).
        shared_pointnet: one PointNet for encoder and decoder (fewer FLOPs per step) instead of two.
        compile: ``torch.compile`` the PointNets and MLPs (CPU and GPU; the first steps pay
            the compilation).
        select_of: ``predict`` (the CLI's): decode this many latent samples and keep the one that
            best matches the cloud (0 or 1: the prior mean).
        refine_steps: ``predict`` (the CLI's): Gauss-Newton refinement steps after that (0: none).
    """

    def __init__(self, gripper: str = "allegro", cloud: str = "dense", num_points: int = 512, latent_dim: int = 32,
                 point_widths: tuple[int, ...] = (64, 128, 256), joint_widths: tuple[int, ...] = (128, 128),
                 decoder_widths: tuple[int, ...] = (256, 256), lr: float = 1e-3,
                 lr_schedule: Literal["constant", "plateau", "cosine"] = "constant", lr_patience: int = 3,
                 beta: float = 1e-4, best_of: int = 8, shared_pointnet: bool = False, compile: bool = False,
                 select_of: int = 0, refine_steps: int = 0):
        super().__init__()
        if lr_schedule not in ("constant", "plateau", "cosine"):
            raise GripperError(f"lr_schedule must be constant, plateau or cosine, got {lr_schedule!r}")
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
        self.beta = float(beta)
        self._extent = largest_displacement(self.gripper)  # once: every Cartesian metric divides by it
        self.val_metrics = self.make_metrics()
        self.test_metrics = self.make_metrics()
        self.input_range: InputRange | None = None  # what the training clouds looked like (checkpointed)
        self.last_clamped: torch.Tensor | None = None  # (J,) values clamped onto the limits by the last predict
        self._surface: SurfaceSamples | None = None  # the model's own (seed 1), read once for both below
        self._hand: HandCloud | None = None
        self._refiner: Refiner | None = None

    def make_metrics(self, oracle: bool | None = None, select: bool = False) -> nn.ModuleDict:
        """Fresh ``joint`` and ``cartesian`` metrics by finger group, ``*_best`` ones for the lowest
        error of K samples when ``oracle`` (default: when the ``best_of`` hyperparameter, K, is
        set), and ``*_select`` ones for the self-selected sample when ``select``."""
        k = self.kinematics
        groups = {g: sorted({j for f in fs for j in self.gripper.finger_joints[f]})
                  for g, fs in self.gripper.finger_groups.items()}
        kp_groups = {g: [self.gripper.cloud_links.index(ln) for f in fs for ln in self.gripper.fingers[f]]
                     for g, fs in self.gripper.finger_groups.items()}
        metrics = {"joint": JointError(k.lower, k.upper, groups),
                   "cartesian": CartesianError(self.gripper, kp_groups, self._extent)}
        suffixes = (["_best"] if (self.hparams.best_of if oracle is None else oracle) else []) \
            + (["_select"] if select else [])
        for suffix in suffixes:
            metrics["joint" + suffix] = JointError(k.lower, k.upper, groups)
            metrics["cartesian" + suffix] = CartesianError(self.gripper, kp_groups, self._extent)
        return nn.ModuleDict(metrics)

    # ---- the network -------------------------------------------------------------------
    def _normalise_points(self, points: torch.Tensor) -> torch.Tensor:
        return (points - self._centre) * self._scale

    def features(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Cloud features for the encoder and the decoder: ``(B, N, 3)`` metres -> two ``(B, F)``.

        A shared PointNet runs once and serves both.
        """
        p = self._normalise_points(points)
        dec = self.decoder_points(p)
        return (dec if self.hparams.shared_pointnet else self.encoder_points(p)), dec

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

    def _joints(self, features: torch.Tensor, num_samples: int = 1, generator: torch.Generator | None = None,
                clamp: bool = True) -> torch.Tensor:
        """Radians from decoder features: the prior mean ``(B, J)``, or ``(B, K, J)`` for K prior samples,
        clamped onto the URDF limits unless ``clamp`` is False (the decoder is not bounded)."""
        b, z_dim = features.shape[0], self.hparams.latent_dim
        if num_samples == 1:
            z = features.new_zeros(b, z_dim)
        else:
            z = torch.randn(b, num_samples, z_dim, generator=generator, device=features.device).to(features.dtype)
        q = self.kinematics.denormalise(self.decode(features, z))
        return q.clamp(self.kinematics.lower, self.kinematics.upper) if clamp else q

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """Joints from clouds at ``z = 0``: ``(B, N, 3)`` metres -> ``(B, J)`` radians."""
        return self._joints(self.decoder_points(self._normalise_points(points)))

    @torch.no_grad()
    def predict(self, points: torch.Tensor, num_samples: int = 1, generator: torch.Generator | None = None,
                select: bool = False, refine: int = 0, units: str = "m") -> torch.Tensor:
        """Joint configurations for ``(B, N, 3)`` clouds (metres), in radians, within the URDF limits.

        Clouds unlike the training clouds (another unit, another frame) are refused with a
        :class:`GripperError` (:class:`~gripper_cvae.input_checks.InputRange`). Answers are
        clamped onto the joint limits; ``last_clamped`` holds how many values of each joint
        the last call clamped, ``(J,)``.

        Args:
            points: ``(B, N, 3)`` clouds in the gripper's root frame, in ``units``.
            num_samples: 1 decodes the prior mean (z = 0) and returns ``(B, J)``; ``K > 1``
                decodes K prior samples and returns ``(B, K, J)``, or ``(B, J)`` with ``select``.
            generator: random stream of the latent samples.
            select: of the K samples, keep the one whose cloud (through FK) best matches the input
                (chamfer; no ground truth needed): :func:`~gripper_cvae.fitting.select_by_chamfer`.
            refine: Gauss-Newton steps of :class:`~gripper_cvae.refinement.Refiner` from the answer
                (0: none); needs a ``(B, J)`` answer.
            units: ``m`` or ``mm``, the unit of ``points``.
        """
        points = self._check_points(points, units)
        raw = self._joints(self.decoder_points(self._normalise_points(points)), num_samples, generator, clamp=False)
        k = self.kinematics
        q = raw.clamp(k.lower, k.upper)
        self.last_clamped = (q != raw).reshape(-1, k.num_joints).sum(0)
        if select and num_samples > 1:
            q = select_by_chamfer(self.hand_cloud(), points, q)
        if refine:
            if q.dim() != 2:
                raise GripperError(f"refine needs one answer per cloud: use num_samples=1 or select=True "
                                   f"(got num_samples={num_samples})")
            q = self.refiner()(points, q, iterations=refine)
        return q

    def hand_cloud(self) -> HandCloud:
        """The gripper's own cloud of the model's kind, for :meth:`predict`'s selection (built once).

        Its surface sample (seed 1) is not the one the training clouds came from (seed 0), as
        with a real sensor's points.
        """
        if self._hand is None:
            g = self.gripper
            sampler = CloudSampler(g, self._own_surface(), self.hparams.cloud, self.hparams.num_points, seed=1)
            # 64 points x 128 observed ones rank 16 samples about as well as 256 x 512 (within 1%)
            # at a sixteenth of the cost (measured in docs/inference.md)
            self._hand = HandCloud(g, sampler, points=64).to(self.device)
        return self._hand

    def refiner(self) -> Refiner:
        """The :class:`~gripper_cvae.refinement.Refiner` of :meth:`predict` (built once)."""
        if self._refiner is None:
            self._refiner = Refiner(self.gripper, surface=self._own_surface()).to(self.device)
        return self._refiner

    def _own_surface(self) -> SurfaceSamples:
        if self._surface is None:
            self._surface = SurfaceSamples(self.gripper, 1)
        return self._surface

    def _check_points(self, points, units: str = "m") -> torch.Tensor:
        """``(B, N, 3)`` clouds in ``units`` -> metres, refused unless they look like the training clouds."""
        if units not in UNITS:
            raise GripperError(f"units must be one of {sorted(UNITS)}, got {units!r}")
        points = torch.as_tensor(points, dtype=torch.float32, device=self.device) * UNITS[units]
        n = self.hparams.num_points
        if points.dim() != 3 or points.shape[-1] != 3:
            raise GripperError(f"clouds must have shape (B, {n}, 3) in metres, got {tuple(points.shape)}")
        if points.shape[0] == 0:
            raise GripperError(f"no clouds given: expected (B, {n}, 3) with B >= 1, got {tuple(points.shape)}")
        if points.shape[1] != n:
            raise GripperError(f"this model was trained on {n}-point clouds, got {points.shape[1]} points per cloud; "
                               f"resample the clouds to {n} points")
        if not torch.isfinite(points).all():
            bad = (~torch.isfinite(points)).any(-1).any(-1).nonzero().flatten().tolist()
            raise GripperError(f"clouds contain NaN or infinite values (cloud indices {bad[:10]})")
        self.training_range().check(points)
        return points

    def training_range(self) -> InputRange:
        """Extent and centre statistics of the training clouds (:class:`InputRange`).

        Fit records them from the validation set (drawn like the training data, sensor
        included) and checkpoints keep them; a model without them (built in code, or a
        checkpoint written before they were recorded) takes them from 512 clouds of its own
        kind at uniform configurations.
        """
        if self.input_range is None:
            g = self.gripper
            generator = torch.Generator(device=self.device).manual_seed(1)  # the model's own (training data: 0)
            sampler = CloudSampler(g, self._own_surface(), self.hparams.cloud, self.hparams.num_points,
                                   seed=1).to(self.device)
            u = torch.rand(512, g.num_joints, generator=generator, device=self.device)
            self.input_range = InputRange.of(sampler(g.cloud_frames(self.kinematics.denormalise(u)), generator))
        return self.input_range

    # ---- training ----------------------------------------------------------------------
    def losses(self, batch: dict[str, torch.Tensor],
               features: tuple[torch.Tensor, torch.Tensor] | None = None) -> dict[str, torch.Tensor]:
        """RMSE (normalised joints, the paper's Eq. 4), KL and their beta-weighted sum.

        ``features``: :meth:`features` of ``batch["points"]`` when the caller has them already.
        """
        enc, dec = self.features(batch["points"]) if features is None else features
        target = self.kinematics.normalise(batch["joints"])
        mu, logvar = self.encode(enc, target)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)
        pred = self.decode(dec, z)
        # the epsilon keeps the root's gradient finite where a prediction is exact: in bf16 a
        # gripper with one joint reaches exact predictions, and 1 / sqrt(0) would poison the step
        rmse = (((pred - target) ** 2).mean(-1) + RMSE_EPS).sqrt().mean()
        kl = (-0.5 * (1 + logvar - mu ** 2 - logvar.exp()).sum(-1)).mean()
        return {"loss": rmse + self.beta * kl, "rmse": rmse, "kl": kl}

    def training_step(self, batch, batch_idx):
        out = self.losses(batch)
        bs = len(batch["joints"])
        self.log_dict({f"train/{k}": v for k, v in out.items()}, prog_bar=True, batch_size=bs)
        self.log("train/beta", self.beta, batch_size=bs)
        self.log("train/lr", self.trainer.optimizers[0].param_groups[0]["lr"], batch_size=bs)
        return out["loss"]

    def _evaluate(self, batch, metrics: nn.ModuleDict, stage: str):
        features = self.features(batch["points"])
        out = self.losses(batch, features)
        bs = len(batch["joints"])
        self.log_dict({f"{stage}/{k}": v for k, v in out.items()}, batch_size=bs, sync_dist=True)
        pred = self._joints(features[1])
        metrics["joint"].update(pred, batch["joints"])
        metrics["cartesian"].update(pred, batch["joints"])
        if "joint_best" in metrics:
            samples = self._joints(features[1], self.hparams.best_of)
            metrics["joint_best"].update(samples, batch["joints"])
            metrics["cartesian_best"].update(samples, batch["joints"])
        return pred

    def _log_metrics(self, metrics: nn.ModuleDict, stage: str):
        for name, metric in metrics.items():
            self.log_dict({f"{stage}/{name}_{k}": v for k, v in metric.compute().items()}, sync_dist=True)
            metric.reset()

    def validation_step(self, batch, batch_idx):
        return self._evaluate(batch, self.val_metrics, "val")

    def on_validation_epoch_end(self):
        self._log_metrics(self.val_metrics, "val")

    def test_step(self, batch, batch_idx):
        return self._evaluate(batch, self.test_metrics, "test")

    def on_test_epoch_end(self):
        self._log_metrics(self.test_metrics, "test")

    def predict_step(self, batch, batch_idx):
        k = self.hparams.select_of
        # batch i's latent samples come from seed i: the same command gives the same joints
        generator = torch.Generator(device=self.device).manual_seed(batch_idx) if k > 1 else None
        joints = self.predict(batch["points"], num_samples=max(k, 1), generator=generator, select=k > 1,
                              refine=self.hparams.refine_steps)
        return {"joints": joints, "clamped": self.last_clamped}

    def on_fit_start(self) -> None:
        data = self.trainer.datamodule
        if self.input_range is None and hasattr(data, "val_dataloader"):
            with torch.no_grad():
                points = torch.cat([b["points"] for b in data.val_dataloader()])
            self.input_range = InputRange.of(points)

    def on_train_batch_start(self, batch, batch_idx) -> None:
        if self.hparams.lr_schedule == "cosine":
            lr = self.hparams.lr * 0.5 * (1 + math.cos(math.pi * budget_fraction(self.trainer)))
            for group in self.trainer.optimizers[0].param_groups:
                group["lr"] = lr

    def configure_optimizers(self):
        optimizer = torch.optim.Adam(self.parameters(), lr=self.hparams.lr)
        if self.hparams.lr_schedule != "plateau":
            return optimizer
        plateau = torch.optim.lr_scheduler.ReduceLROnPlateau(optimizer, factor=0.5, patience=self.hparams.lr_patience)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": plateau, "monitor": "val/joint_rad"}}

    # ---- checkpoints -------------------------------------------------------------------
    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint["gripper_cvae"] = {"gripper": self.gripper.name, "joint_names": self.gripper.joint_names,
                                      "cloud": self.hparams.cloud, "num_points": self.hparams.num_points,
                                      "beta": self.beta, "input_range": self.training_range().to_dict()}

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        meta = checkpoint.get("gripper_cvae", {})
        if meta and meta["joint_names"] != self.gripper.joint_names:
            raise GripperError(
                f"the checkpoint was trained on gripper '{meta['gripper']}' ({len(meta['joint_names'])} joints), "
                f"but this model is for '{self.gripper.name}' ({self.gripper.num_joints} joints); pass "
                f"--gripper {meta['gripper']} or another checkpoint")
        self.beta = float(meta.get("beta", self.beta))
        if "input_range" in meta:
            self.input_range = InputRange.from_dict(meta["input_range"])
        if meta:  # the checkpoint's cloud kind and point count, whatever the CLI defaults said
            self.hparams.update(cloud=meta["cloud"], num_points=meta["num_points"])


def load_model(ckpt_path: str | Path, map_location: str = "cpu") -> GripperCVAE:
    """Load a trained model for inference: ``load_model(p).predict(points)`` -> ``(B, J)`` radians."""
    path = Path(ckpt_path)
    read_checkpoint(path)  # refuses a missing, corrupt or code-carrying file before Lightning reads it
    try:
        model = GripperCVAE.load_from_checkpoint(str(path), map_location=map_location, weights_only=True)
    except GripperError:
        raise
    except (RuntimeError, KeyError, TypeError, ValueError) as exc:
        raise GripperError(f"does not hold a model its own hyperparameters describe ({type(exc).__name__}: "
                           f"{str(exc).splitlines()[0][:300]})", file=path) from None
    return model.eval()
