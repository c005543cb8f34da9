"""Scores of hypotheses (a pose and joints per candidate) against an observed cloud: which explains it best.

:class:`ChamferScore` compares the whole hand with the cloud, both ways: right for a complete cloud
(a grasp generator's, a fused scan). A depth camera sees one side of the hand; then the hidden side
should not count against a hypothesis. :class:`ViewScore` judges a hypothesis as the camera at the
cloud frame's origin would see it:

* the hand's surface samples (with outward normals) posed by FK and the hypothesis's pose, those
  facing the camera kept (back faces culled; one finger hiding another is not modelled);
* every observed point's distance to the nearest facing sample (observed -> visible hand);
* free space: a facing sample nearer the camera than the observed point on its ray (within
  ``ray`` radians) by more than ``tolerance`` is where the camera saw through the hand, and
  that depth counts against the hypothesis.

Both take ``points`` ``(B, N, 3)`` in the cloud's frame, ``pose`` ``(B, K, 4, 4)`` (``None``: the
clouds are in the root frame), ``joints`` ``(B, K, J)`` and optionally ``weights`` ``(B, N)`` in [0, 1],
a hand mask: the observed points are then the hand's in proportion (a grasped object is not for
the hand to explain; as an occluder it still bounds the free space). They return ``(B, K)``, lower is
better.
Measured on one view of the shipped Allegro any-frame model (docs/inference.md, section 7).
"""

from __future__ import annotations

import torch

from ..data.point_clouds import SurfaceSamples
from ..errors import GripperError
from ..gripper.gripper import Gripper
from ..model.pose import canonical
from ..transforms import transform_normals, transform_points
from .fitting import HandCloud, chamfer_scores


class ChamferScore:
    """The chamfer between the hand's cloud at each candidate and the cloud in its root frame
    (:func:`~gripper_cvae.inference.fitting.chamfer_scores`): ``(B, K)`` mean squared metres."""

    def __init__(self, hand: HandCloud):
        self.hand = hand

    def __call__(self, points: torch.Tensor, pose: torch.Tensor | None, joints: torch.Tensor,
                 weights: torch.Tensor | None = None) -> torch.Tensor:
        if pose is None:
            return chamfer_scores(self.hand, points, joints, weights=weights)
        b, k, n = *pose.shape[:2], points.shape[1]
        root = canonical(points.repeat_interleave(k, 0), pose.reshape(b * k, 4, 4)).to(points.dtype)
        return chamfer_scores(self.hand, root.view(b, k, n, 3), joints, weights=weights)


class ViewScore:
    """How well each candidate explains a camera's cloud, the camera at the origin (module docstring):
    ``(B, K)`` metres.

    Args:
        gripper: the gripper.
        surface: its surface samples with normals (the predictor's own).
        samples: surface samples kept (an even stride over the links).
        observed: at most this many observed points (an even stride) are compared.
        ray: two directions from the camera closer than this (radians, as a chord) are one ray.
        tolerance: metres a facing sample may lie in front of the observed depth on its ray.
    """

    def __init__(self, gripper: Gripper, surface: SurfaceSamples, samples: int = 512, observed: int = 128,
                 ray: float = 0.01, tolerance: float = 0.005):
        self.gripper, self.observed, self.ray, self.tolerance = gripper, observed, ray, tolerance
        keep = slice(None, None, max(1, len(surface.points) // samples))
        self.local = torch.from_numpy(surface.points[keep]).float()
        self.normal = torch.from_numpy(surface.normals[keep]).float()
        self.link = torch.from_numpy(surface.link[keep]).long()

    def to(self, device: torch.device | str) -> ViewScore:
        self.local, self.normal, self.link = self.local.to(device), self.normal.to(device), self.link.to(device)
        return self

    def __call__(self, points: torch.Tensor, pose: torch.Tensor | None, joints: torch.Tensor,
                 weights: torch.Tensor | None = None, chunk: int = 512) -> torch.Tensor:
        """In chunks of ``chunk`` clouds times candidates: ``(chunk, M, S)`` distances at most."""
        if pose is None:
            raise GripperError("a viewpoint needs clouds in the camera's frame and a model that reads any frame "
                               "(it estimates the pose); for clouds in the gripper's root frame use viewpoint none")
        b, k = pose.shape[:2]
        step = max(1, chunk // k)
        weights = points.new_ones(points.shape[:2]) if weights is None else weights.to(points.dtype)
        return torch.cat([self._score(points[i:i + step], pose[i:i + step], joints[i:i + step], weights[i:i + step])
                          for i in range(0, b, step)])

    def _score(self, points: torch.Tensor, pose: torch.Tensor, joints: torch.Tensor,
               weights: torch.Tensor) -> torch.Tensor:
        b, k = pose.shape[:2]
        frames = self.gripper.cloud_frames(joints.reshape(b * k, -1))
        rotation, shift = pose.reshape(b * k, 4, 4)[:, :3, :3], pose.reshape(b * k, 4, 4)[:, None, :3, 3]
        hand = transform_points(frames, self.local, self.link) @ rotation.transpose(1, 2) + shift  # (BK, S, 3)
        normal = transform_normals(frames, self.normal, self.link) @ rotation.transpose(1, 2)
        facing = ((normal * hand).sum(-1) < 0).to(hand.dtype)  # (BK, S): its outward normal toward the camera
        stride = max(1, -(-points.shape[1] // self.observed))
        seen = points[:, ::stride].repeat_interleave(k, 0)  # (BK, M, 3)
        w = weights[:, ::stride].repeat_interleave(k, 0)  # (BK, M)
        # squared distances |p|^2 + |h|^2 - 2 p.h in one fused product; back faces moved a kilometre off, never nearest
        away = hand + (1 - facing[..., None]) * 1e3
        square = torch.baddbmm((away * away).sum(-1)[:, None, :], seen, away.transpose(1, 2), alpha=-2)
        nearest_square = (square.amin(2) + (seen * seen).sum(-1)).clamp_min(0)  # (BK, M)
        observed_to_visible = (nearest_square.sqrt() * w).sum(1) / w.sum(1).clamp_min(1e-6)
        # each sample's ray: the observed direction nearest its own (the largest cosine; chord^2 = 2 - 2 cos)
        cosine = torch.nn.functional.normalize(hand, dim=-1) @ torch.nn.functional.normalize(seen, dim=-1).transpose(1, 2)
        best, nearest = cosine.max(-1)  # (BK, S): the observed point on (nearly) each sample's ray
        depth = seen.norm(dim=-1).gather(1, nearest)
        on_ray = (best > 1 - self.ray ** 2 / 2).to(hand.dtype)
        in_front = torch.relu(depth - hand.norm(dim=-1) - self.tolerance) * facing * on_ray
        free_space = in_front.sum(1) / facing.sum(1).clamp_min(1)
        return (observed_to_visible + free_space).view(b, k)
