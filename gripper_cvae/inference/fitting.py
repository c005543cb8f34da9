"""Matching joints to a cloud through differentiable FK: the chamfer distance and what uses it.

* :class:`HandCloud`: the gripper's own cloud at given joints, differentiable in the joints.
* :class:`ChamferFit`: the numerical route the CVAE replaces (the Table I baseline): Adam on
  the normalised joints from mid-range (or from given joints, e.g. the CVAE's answer),
  minimising the chamfer distance between the observed cloud and the hand's cloud; joints
  projected into their limits after every step; all clouds of a batch fitted at once.
* :func:`select_by_chamfer`: of K candidate configurations per cloud, the one whose hand
  cloud best matches the observed cloud, without ground truth.
* :class:`SurfaceDistance`: how far each observed point lies from the hand's surface at given
  joints (the viewer's colours, the predictor's fit check).
"""

from __future__ import annotations

import torch

from ..data.point_clouds import CloudSampler, SurfaceSamples
from ..data.sampling import seeded_generator
from ..gripper.gripper import Gripper
from ..transforms import transform_points


FOREIGN_M2 = 1.0
"""Squared metres added to a foreign point's distance (hand weight 0) in :func:`chamfer`: never the nearest."""


def chamfer(a: torch.Tensor, b: torch.Tensor, b_weights: torch.Tensor | None = None) -> torch.Tensor:
    """Symmetric chamfer distance: ``(B, N, 3)`` and ``(B, M, 3)`` metres -> ``(B,)`` mean squared metres.

    ``b_weights`` ``(B, M)`` in [0, 1] (a hand mask of the observed cloud ``b``): ``b``'s mean distance
    to ``a`` is weighted by it, and a point of weight ``w`` is ``(1 - w)`` :data:`FOREIGN_M2` farther from
    every point of ``a``, so that an object or a table beside the hand is neither explained by it nor
    explains it."""
    # |a|^2 + |b|^2 - 2 a.b with the product fused into one batched GEMM, instead of an
    # (B, N, M, 3) difference tensor
    squares = (a * a).sum(-1)[:, :, None] + (b * b).sum(-1)[:, None, :]
    d = torch.baddbmm(squares, a, b.transpose(1, 2), alpha=-2).clamp_min(0)
    if b_weights is None:
        return d.min(dim=2).values.mean(-1) + d.min(dim=1).values.mean(-1)
    w = b_weights.to(d.dtype)
    a_to_b = (d + (1 - w[:, None, :]) * FOREIGN_M2).min(dim=2).values.mean(-1)
    b_to_a = (d.min(dim=1).values * w).sum(-1) / w.sum(-1).clamp_min(1e-6)
    return a_to_b + b_to_a


class HandCloud:
    """The gripper's cloud of one kind at given joints, differentiable in them.

    Args:
        gripper: the gripper.
        clouds: the sampler of the kind; its link-frame points are moved by FK.
        points: every ``N / points``-th slot of the sampler, so the points are spread over
            the links like an observed cloud; the chamfer costs ``B * N * points`` distances.
        seed: seed of the surface points drawn in each slot.
    """

    def __init__(self, gripper: Gripper, clouds: CloudSampler, points: int = 256, seed: int = 0):
        self.gripper = gripper
        slots = torch.linspace(0, clouds.num_points - 1, min(points, clouds.num_points)).round().long()
        self.local = clouds.sample_local(1, seeded_generator(seed, 7))[0, slots]  # (P, 3) link-frame points
        self.link = clouds.slot_link[slots]  # (P,) cloud-link index of each point

    def to(self, device: torch.device | str) -> HandCloud:
        """Move the points to ``device`` (the gripper's kinematics moves with its model); returns self."""
        self.local, self.link = self.local.to(device), self.link.to(device)
        return self

    def __call__(self, q: torch.Tensor) -> torch.Tensor:
        """``(B, J)`` radians -> ``(B, P, 3)`` metres in the root frame."""
        # a gather of each point's link frame: fine for a few hundred points, and differentiable
        return transform_points(self.gripper.cloud_frames(q), self.local, self.link)


class SurfaceDistance:
    """Distance from cloud points to the gripper's surface at configurations.

    The surface is a sample of the link meshes (``surface``, e.g. the predictor's own, seed 1),
    moved by FK; a point's distance is to its nearest sample, so it is accurate to about the
    sample spacing (a few millimetres on the Allegro with the 2,048 samples kept by default).

    Args:
        gripper: the gripper.
        surface: its surface samples (link frames).
        points: keep every ``S / points``-th sample (an even stride over the links); ``None``: all.
    """

    def __init__(self, gripper: Gripper, surface: SurfaceSamples, points: int | None = 2048):
        self.gripper = gripper
        keep = slice(None, None, max(1, len(surface.points) // points) if points else 1)
        self.local = torch.from_numpy(surface.points[keep])
        self.link = torch.from_numpy(surface.link[keep]).long()

    def to(self, device: torch.device | str) -> SurfaceDistance:
        self.local, self.link = self.local.to(device), self.link.to(device)
        return self

    def __call__(self, points: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """``(B, N, 3)`` metres and ``(B, J)`` radians -> ``(B, N)`` metres."""
        surface = transform_points(self.gripper.cloud_frames(q), self.local, self.link)  # (B, S, 3)
        squares = (points * points).sum(-1)[:, :, None] + (surface * surface).sum(-1)[:, None, :]
        d = torch.baddbmm(squares, points, surface.transpose(1, 2), alpha=-2)  # one GEMM, as in chamfer
        return d.amin(dim=2).clamp_min(0).sqrt()


class ChamferFit:
    """Fit joints to clouds by Adam on the chamfer distance through differentiable FK.

    Args:
        hand: the gripper's differentiable cloud of the observed clouds' kind.
        steps: Adam steps.
        lr: Adam learning rate on joints normalised to [0, 1].
    """

    def __init__(self, hand: HandCloud, steps: int = 100, lr: float = 0.05):
        self.hand, self.steps, self.lr = hand, steps, lr

    def __call__(self, points: torch.Tensor, init: torch.Tensor | None = None) -> torch.Tensor:
        """``(B, N, 3)`` metres, optional start ``(B, J)`` radians (default mid-range) -> ``(B, J)`` radians."""
        k = self.hand.gripper.kinematics
        start = torch.full((points.shape[0], k.num_joints), 0.5) if init is None else k.normalise(init)
        u = start.detach().clone().clamp_(0.0, 1.0).requires_grad_(True)
        optimiser = torch.optim.Adam([u], lr=self.lr)
        for _ in range(self.steps):
            loss = chamfer(self.hand(k.denormalise(u)), points).sum()
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            with torch.no_grad():
                u.clamp_(0.0, 1.0)
        return k.denormalise(u.detach())


def chamfer_scores(hand: HandCloud, points: torch.Tensor, candidates: torch.Tensor,
                   observed_points: int = 128, weights: torch.Tensor | None = None) -> torch.Tensor:
    """How well each candidate's hand cloud matches its cloud: chamfer, lower is better.

    Args:
        hand: the gripper's differentiable cloud; a few dozen points rank candidates well.
        points: ``(B, N, 3)`` observed clouds, one for all K candidates, or ``(B, K, N, 3)``, one
            per candidate (e.g. a cloud moved into K pose hypotheses' root frames), metres.
        candidates: ``(B, K, J)`` radians.
        observed_points: at most this many observed points (an even stride) enter the chamfer.
        weights: ``(B, N)`` in [0, 1], each observed point's hand weight (a hand mask), or ``None``: all
            the hand's (:func:`chamfer`).

    Returns:
        ``(B, K)`` mean squared metres.
    """
    b, k, j = candidates.shape
    stride = max(1, -(-points.shape[-2] // observed_points))
    points = points[..., ::stride, :]
    if points.dim() == 3:
        points = points[:, None].expand(-1, k, -1, -1)
    if weights is not None:
        weights = weights[:, None, ::stride].expand(-1, k, -1).reshape(b * k, -1)
    with torch.no_grad():
        model = hand(candidates.reshape(b * k, j))
        return chamfer(model, points.reshape(b * k, *points.shape[2:]), weights).view(b, k)


def select_by_chamfer(hand: HandCloud, points: torch.Tensor, candidates: torch.Tensor,
                      observed_points: int = 128) -> torch.Tensor:
    """For each cloud, the candidate whose hand cloud is nearest (chamfer) to it.

    Args:
        hand: the gripper's differentiable cloud; a few dozen points rank candidates well.
        points: ``(B, N, 3)`` observed clouds, metres.
        candidates: ``(B, K, J)`` radians, e.g. K latent samples of the CVAE.
        observed_points: at most this many observed points (an even stride) enter the chamfer.

    Returns:
        ``(B, J)`` radians.
    """
    pick = chamfer_scores(hand, points, candidates, observed_points).argmin(dim=1)
    return candidates[torch.arange(candidates.shape[0], device=candidates.device), pick]
