"""The root frame's pose in a cloud's frame: the math, and the network that estimates it.

A pose is ``(B, 4, 4)``: the gripper's root frame in the cloud's frame, so a root-frame point
``x`` lies at ``R x + t`` in the cloud (:func:`apply`). A model's frame component is
:class:`RootFrame` (clouds in the root frame: nothing to estimate) or :class:`PoseHead`, which
``GripperCVAE(pose=True)`` composes, with its own losses and metric; it answers in two passes:

1. :class:`PoseNet` reads the cloud as it comes, centred on its own centroid (so that where
   the camera is does not matter), and regresses the rotation in the continuous 6D
   representation of Zhou et al. (pytorch-kinematics' ``rotation_6d_to_matrix``) and the root
   frame's offset from the centroid: a coarse pose, uniform over SO(3) in training.
2. The cloud moved into that estimate of the root frame (:func:`canonical`) is what the joint
   decoder reads, as in a root-frame model; a small head on the same features regresses the
   pose that is left (the estimate's error, a few degrees), which corrects the coarse pose.

In training the second pass reads clouds moved by the true pose perturbed by up to
``perturb_degrees`` / ``perturb_m`` (:func:`perturb`), so that it learns the residuals the first
pass leaves, whatever state the first pass is in.

>>> import torch
>>> pose = pose_matrix(torch.eye(3)[None], torch.tensor([[0.0, 0.0, 0.5]]))
>>> apply(pose, torch.zeros(1, 2, 3))[0, 0]                 # the root's origin, half a metre ahead
tensor([0.0000, 0.0000, 0.5000])
>>> torch.allclose(compose(invert(pose), pose), torch.eye(4))
True
"""

from __future__ import annotations

from typing import Callable

import torch
from pytorch_kinematics.transforms import matrix_to_quaternion, quaternion_to_matrix, rotation_6d_to_matrix
from torch import nn
from torchmetrics import MetricCollection

from ..errors import GripperError
from ..transforms import apply_pose as apply  # noqa: F401 (this module's name for it)
from ..transforms import perturb, pose_matrix
from .hand_mask import weighted_centroid
from .networks import PointNet, mlp

ReadFeatures = Callable[[torch.Tensor, "torch.Tensor | None"], torch.Tensor]
"""The decoder's reading of root-frame clouds: ``(B, N, 3)`` metres and hand weights -> ``(B, F)``."""


def invert(pose: torch.Tensor) -> torch.Tensor:
    """``(B, 4, 4)`` -> its inverse (the cloud's frame in the root frame)."""
    rotation_t = pose[..., :3, :3].transpose(-1, -2)
    return pose_matrix(rotation_t, -(rotation_t @ pose[..., :3, 3:]).squeeze(-1))


def compose(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``a @ b`` for ``(B, 4, 4)`` poses: ``b`` first, then ``a``."""
    return a @ b


def canonical(points: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """Cloud-frame points ``(B, N, 3)`` -> the root frame of ``pose``: ``R^T (p - t)``."""
    return (points - pose[:, None, :3, 3]) @ pose[:, :3, :3]


def turns(k: int, seed: int = 0) -> torch.Tensor:
    """``(k, 3, 3)``: the identity, then ``k - 1`` rotations uniform over SO(3), the same for a seed
    (normalised Gaussian quaternions are uniform on the unit sphere; pytorch-kinematics'
    ``quaternion_to_matrix``). The turns an any-frame predictor reads a cloud in too, one pose
    hypothesis each (:class:`~gripper_cvae.inference.Predictor`'s ``pose_hypotheses``).

    >>> r = turns(4)
    >>> r.shape, torch.equal(r[0], torch.eye(3)), torch.allclose(r @ r.transpose(1, 2), torch.eye(3).expand(4, 3, 3), atol=1e-6)
    (torch.Size([4, 3, 3]), True, True)
    """
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    generator = torch.Generator().manual_seed(seed)
    quaternions = torch.nn.functional.normalize(torch.randn(k - 1, 4, generator=generator), dim=-1)
    return torch.cat([torch.eye(3)[None], quaternion_to_matrix(quaternions)])


def rotation_error_deg(estimate: torch.Tensor, truth: torch.Tensor) -> torch.Tensor:
    """``(B,)`` the angle of ``R_estimate^T R_truth`` in degrees, in [0, 180]: from its unit
    quaternion (pytorch-kinematics' ``matrix_to_quaternion``), ``2 atan2(|xyz|, |w|)``, exact near
    zero where the arc cosine of the trace loses precision."""
    relative = estimate[..., :3, :3].transpose(-1, -2) @ truth[..., :3, :3]
    q = matrix_to_quaternion(relative.double())
    return torch.rad2deg(2 * torch.atan2(q[..., 1:].norm(dim=-1), q[..., 0].abs())).to(estimate.dtype)


def translation_error_mm(estimate: torch.Tensor, truth: torch.Tensor) -> torch.Tensor:
    """``(B,)`` the distance between the two root origins, millimetres."""
    return (estimate[..., :3, 3] - truth[..., :3, 3]).norm(dim=-1) * 1000


def pose_loss(estimate: torch.Tensor, truth: torch.Tensor, scale: torch.Tensor | float) -> torch.Tensor:
    """Squared chordal distance of the rotations plus the squared translation error in units of
    ``1 / scale`` (the hand's size), averaged over the batch: ``(B, 4, 4)`` twice -> a scalar."""
    rotation = (estimate[:, :3, :3] - truth[:, :3, :3]).square().sum((-1, -2))
    translation = ((estimate[:, :3, 3] - truth[:, :3, 3]) * scale).square().sum(-1)
    return (rotation + translation).mean()


class PoseNet(nn.Module):
    """The coarse pose of a cloud in any frame: ``(B, N, 3)`` metres -> ``(B, 4, 4)``.

    Args:
        point_widths: its PointNet's per-point widths.
        widths: hidden widths of the MLP after pooling.
        scale: ``1 / hand size`` (per metre): clouds are centred on their centroid and scaled by it.
    """

    def __init__(self, point_widths: list[int], widths: list[int], scale: float):
        super().__init__()
        self.points = PointNet(point_widths)
        self.head = mlp([point_widths[-1], *widths, 9])
        self.scale = float(scale)

    def forward(self, points: torch.Tensor, weights: torch.Tensor | None = None) -> torch.Tensor:
        """``weights`` ``(B, N)``: how much each point is the hand's (:mod:`~gripper_cvae.model.hand_mask`),
        for the centroid and the pooling; ``None``: every point is."""
        centroid = weighted_centroid(points, weights)
        out = self.head(self.points((points - centroid[:, None]) * self.scale, weights)).float()
        return pose_matrix(rotation_6d_to_matrix(out[:, :6] + _IDENTITY_6D.to(out)), centroid + out[:, 6:] / self.scale)


class ResidualPose(nn.Module):
    """The pose left after canonicalising: root-frame cloud features ``(B, F)`` -> ``(B, 4, 4)``,
    near the identity (its rotation and translation both start at zero)."""

    def __init__(self, features: int, widths: list[int], scale: float):
        super().__init__()
        self.head = mlp([features, *widths, 9])
        self.scale = float(scale)
        nn.init.zeros_(self.head[-1].weight)
        nn.init.zeros_(self.head[-1].bias)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        out = self.head(features).float()
        return pose_matrix(rotation_6d_to_matrix(out[:, :6] + _IDENTITY_6D.to(out)), out[:, 6:] / self.scale)


_IDENTITY_6D = torch.tensor([1.0, 0.0, 0.0, 0.0, 1.0, 0.0])
"""The first two rows of the identity: the 6D outputs are offsets from it, so zeros mean no rotation."""


class RootFrame(nn.Module):
    """The frame component of a model that reads clouds in the gripper's root frame: the cloud is read
    as it comes, and no pose is estimated, learned or scored. :class:`PoseHead`'s interface, empty."""

    reads_any_frame = False

    def read(self, points: torch.Tensor, hand: torch.Tensor | None, features: ReadFeatures
             ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(B, N, 3)`` clouds -> the decoder's features ``(B, F)`` and the pose the cloud was read in:
        the identity ``(B, 4, 4)``."""
        identity = torch.eye(4, dtype=torch.float32, device=points.device).expand(points.shape[0], 4, 4)
        return features(points, hand), identity

    def training_view(self, points: torch.Tensor, batch: dict, hand: torch.Tensor | None,
                      generator: torch.Generator | None, losses: dict) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The cloud the decoder learns from (as it comes) and the pose it was moved by (none)."""
        return points, None

    def residual_loss(self, features: torch.Tensor, start: torch.Tensor | None, batch: dict, losses: dict) -> None:
        """Nothing to learn."""

    def weighted_loss(self, losses: dict) -> torch.Tensor | None:
        return None

    def metrics(self, gripper, reach, prefix: str) -> dict[str, MetricCollection]:
        return {}

    def update(self, metrics: nn.ModuleDict, joints: torch.Tensor, pose: torch.Tensor, batch: dict) -> None:
        """Nothing to score."""


class PoseHead(RootFrame):
    """The frame component of an any-frame model: the root frame's pose in the cloud's frame, in two passes.

    :class:`PoseNet` reads the cloud as it comes (the coarse pose); the decoder's PointNet then reads
    the cloud moved into that estimate (:func:`canonical`), and :class:`ResidualPose` on those features
    corrects the pose, ``passes`` times. Its losses: :func:`pose_loss` of the coarse pose on the cloud as
    it comes (``pose_coarse``) and of the residual on the cloud moved by the true pose perturbed by up to
    ``perturb_degrees`` / ``perturb_m`` (``pose_residual``), weighted by ``weight``; its metric:
    :class:`~gripper_cvae.model.metrics.PoseError` (``val/rotation_deg``, ...).

    Args:
        point_widths, widths: the PointNet's per-point widths and the MLP widths after pooling.
        scale: ``1 / hand size`` (per metre).
        passes: corrections by the second pass at inference (>= 1).
        weight: weight of the pose terms in the loss.
        perturb_degrees, perturb_m: training's perturbation of the true pose for the second pass.
    """

    reads_any_frame = True

    def __init__(self, point_widths: list[int], widths: list[int], scale: float, passes: int = 2,
                 weight: float = 1.0, perturb_degrees: float = 20.0, perturb_m: float = 0.02):
        super().__init__()
        if passes < 1:
            raise GripperError(f"pose_passes must be >= 1, got {passes}")
        self.coarse = PoseNet(point_widths, widths, scale)
        self.residual = ResidualPose(point_widths[-1], widths[:1], scale)
        self.scale, self.passes, self.weight = float(scale), int(passes), float(weight)
        self.perturb_degrees, self.perturb_m = float(perturb_degrees), float(perturb_m)

    def read(self, points, hand, features):
        """``(B, N, 3)`` clouds in any frame -> the features of the last reading ``(B, F)`` (of the cloud
        moved by the estimate before the last correction) and the pose ``(B, 4, 4)``."""
        pose = self.coarse(points, hand)
        for _ in range(self.passes):
            read = features(canonical(points, pose).to(points.dtype), hand)
            pose = compose(pose, self.residual(read))
        return read, pose

    def training_view(self, points, batch, hand, generator, losses):
        truth = batch.get("pose")
        if truth is None:
            raise GripperError("an any-frame model (pose=True) trains on batches with the root frame's pose: "
                               "set --data.sensor.camera true (configs/any-frame.yaml)")
        losses["pose_coarse"] = pose_loss(self.coarse(points, hand), truth, self.scale)
        start = perturb(truth, self.perturb_degrees, self.perturb_m, generator)
        return canonical(points, start).to(points.dtype), start

    def residual_loss(self, features, start, batch, losses):
        losses["pose_residual"] = pose_loss(self.residual(features), compose(invert(start), batch["pose"]), self.scale)

    def weighted_loss(self, losses):
        return self.weight * (losses["pose_coarse"] + losses["pose_residual"])

    def metrics(self, gripper, reach, prefix):
        from .metrics import PoseError  # the metric module reads this one's pose math

        return {"pose": MetricCollection({"pose": PoseError(gripper, reach)}, prefix=prefix)}

    def update(self, metrics, joints, pose, batch):
        metrics["pose"].update(joints, pose, batch["joints"], batch["pose"])


LEGACY_KEYS = {"pose_net.": "pose_head.coarse.", "residual_pose.": "pose_head.residual."}
"""State-dict prefixes of checkpoints written before the pose head was one module -> today's."""


def upgrade_state_dict(state: dict) -> dict:
    """``state`` with :data:`LEGACY_KEYS` renamed (in place, and returned): older checkpoints load."""
    for key in [k for k in state if k.startswith(tuple(LEGACY_KEYS))]:
        old = next(p for p in LEGACY_KEYS if key.startswith(p))
        state[LEGACY_KEYS[old] + key[len(old):]] = state.pop(key)
    return state
