"""Scores of hypotheses (a pose and joints per candidate) against an observed cloud: which explains it best.

:class:`ChamferScore` compares the whole hand with the cloud, both ways: right for a complete cloud
(a grasp generator's, a fused scan). A depth camera sees one side of the hand; then the hidden side
should not count against a hypothesis. :class:`ViewScore` judges a hypothesis as the camera at the
cloud frame's origin would see it:

* the hand's surface samples (with outward normals) posed by FK and the hypothesis's pose, those
  facing the camera kept (back faces culled);
* observed -> visible hand: every observed point's distance to the nearest facing sample, at most
  ``reach``: a point no hand could explain (a grasped object, a stray) costs every hypothesis the
  same ``reach``, where an unbounded distance let a wrong pose that covers the object beat the truth;
* visible hand -> observed: every facing sample the camera would see is charged its distance to the
  nearest observed point, at most ``reach``: a hand where the camera saw nothing is a wrong hand. A
  sample whose ray ends nearer the camera (the observed point nearest its ray, within ``occluder``
  across it, more than ``tolerance`` nearer) is hidden, by the grasped object or by another finger,
  and not charged;
* free space: a facing sample nearer the camera than the observed point on its ray (within
  ``ray`` radians) by more than ``tolerance`` is where the camera saw through the hand, and
  that depth counts against the hypothesis.

Both take ``points`` ``(B, N, 3)`` in the cloud's frame, ``pose`` ``(B, K, 4, 4)`` (``None``: the
clouds are in the root frame), ``joints`` ``(B, K, J)`` and optionally ``weights`` ``(B, N)`` in [0, 1],
a hand mask: the observed points are then the hand's to explain in proportion (a grasped object is
not for the hand to explain; as what the camera saw it still bounds the free space, hides the hand
behind it and covers the hand's visible surface, so that the mask's mistakes do not call the true
hand unseen). They return ``(B, K)``, lower is better.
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
from .reductions import blocked_max


TOLERANCE = 0.005
"""Metres a hand sample may lie in front of (or behind, unhidden) the observed depth on its ray."""

OCCLUDER = 0.01
"""Metres across a sample's ray within which an observed point nearer the camera hides it."""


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
        tolerance: metres a facing sample may lie in front of (or behind, unhidden) the observed depth.
        reach: metres at which a distance between the observed points and the visible hand stops counting.
        occluder: metres across a sample's ray within which an observed point nearer the camera hides it.
    """

    def __init__(self, gripper: Gripper, surface: SurfaceSamples, samples: int = 256, observed: int = 512,
                 ray: float = 0.01, tolerance: float = TOLERANCE, reach: float = 0.02, occluder: float = OCCLUDER):
        self.gripper, self.observed, self.ray, self.tolerance = gripper, observed, ray, tolerance
        self.reach, self.occluder = reach, occluder
        keep = slice(None, None, max(1, len(surface.points) // samples))
        self.local = torch.from_numpy(surface.points[keep]).float()
        self.normal = torch.from_numpy(surface.normals[keep]).float()
        self.link = torch.from_numpy(surface.link[keep]).long()

    def to(self, device: torch.device | str) -> ViewScore:
        self.local, self.normal, self.link = self.local.to(device), self.normal.to(device), self.link.to(device)
        return self

    def __call__(self, points: torch.Tensor, pose: torch.Tensor | None, joints: torch.Tensor,
                 weights: torch.Tensor | None = None, chunk: int = 1 << 20) -> torch.Tensor:
        """In chunks of candidates, ``chunk`` (candidates x observed x samples) pairs at most: the score
        makes a few passes over its pairs, which run faster while a chunk's pairs fit the CPU's cache."""
        if pose is None:
            raise GripperError("a viewpoint needs clouds in the camera's frame and a model that reads any frame "
                               "(it estimates the pose); for clouds in the gripper's root frame use viewpoint none")
        b, k = pose.shape[:2]
        stride = max(1, -(-points.shape[1] // self.observed))
        points = points[:, ::stride].repeat_interleave(k, 0)  # (BK, M, 3)
        weights = points.new_ones(points.shape[:2]) if weights is None \
            else weights[:, ::stride].to(points.dtype).repeat_interleave(k, 0)
        pose, joints = pose.reshape(b * k, 4, 4), joints.reshape(b * k, -1)
        step = max(1, chunk // (points.shape[1] * len(self.local)))
        return torch.cat([self._score(points[i:i + step], pose[i:i + step], joints[i:i + step], weights[i:i + step])
                          for i in range(0, b * k, step)]).view(b, k)

    def _score(self, seen: torch.Tensor, pose: torch.Tensor, joints: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        """Candidate by candidate: ``seen`` ``(R, M, 3)``, ``pose`` ``(R, 4, 4)``, ``joints`` ``(R, J)``,
        ``w`` ``(R, M)`` -> ``(R,)``."""
        frames = self.gripper.cloud_frames(joints)
        rotation, shift = pose[:, :3, :3], pose[:, None, :3, 3]
        hand = transform_points(frames, self.local, self.link) @ rotation.transpose(1, 2) + shift  # (R, S, 3)
        normal = transform_normals(frames, self.normal, self.link) @ rotation.transpose(1, 2)
        facing = ((normal * hand).sum(-1) < 0).to(hand.dtype)  # (R, S): its outward normal toward the camera
        # squared distances |p|^2 + |h|^2 - 2 p.h as one product of augmented coordinates (each pass over the
        # (R, M, S) pairs costs about as much as the product), both about the cloud's centroid so that
        # float32 rounds squares of centimetres, not of metres; back faces moved a kilometre off, never nearest
        centre = seen.mean(1, keepdim=True)
        near, away = seen - centre, hand - centre + (1 - facing[..., None]) * 1e3
        square = torch.cat([near, (near * near).sum(-1, keepdim=True), torch.ones_like(near[..., :1])], -1) @ torch.cat(
            [-2 * away, torch.ones_like(away[..., :1]), (away * away).sum(-1, keepdim=True)], -1).transpose(1, 2)
        explained = square.amin(2).clamp_min(0).sqrt().clamp_max(self.reach)  # (R, M)
        observed_to_visible = (explained * w).sum(1) / w.sum(1).clamp_min(1e-6)
        nearest_observed = square.amin(1).clamp_min(0).sqrt().clamp_max(self.reach)  # (R, S)
        rays = Rays(hand, seen)
        on_ray = (rays.cosine > 1 - self.ray ** 2 / 2).to(hand.dtype)
        in_front = torch.relu(rays.behind - self.tolerance) * facing * on_ray
        free_space = in_front.sum(1) / facing.sum(1).clamp_min(1)
        visible = facing * (~rays.hidden(self.occluder, self.tolerance)).to(hand.dtype)
        visible_to_observed = (nearest_observed * visible).sum(1) / visible.sum(1).clamp_min(1)
        return observed_to_visible + visible_to_observed + free_space


class Rays:
    """Each hand sample's ray from the camera at the origin, and the observed point nearest it.

    Args:
        hand: ``(R, S, 3)`` surface samples, metres, the camera at the origin.
        seen: ``(R, M, 3)`` observed points, the same frame.

    Attributes:
        distance: ``(R, S)`` metres from the camera to each sample.
        cosine: ``(R, S)`` the cosine between a sample's direction and the nearest observed direction.
        behind: ``(R, S)`` metres from the sample back to that observed point along the ray (negative:
            the observed point is nearer the camera).
    """

    def __init__(self, hand: torch.Tensor, seen: torch.Tensor):
        self.distance, depth = hand.norm(dim=-1), seen.norm(dim=-1)  # (R, S), (R, M)
        cosine = (hand / self.distance[..., None]) @ (seen / depth[..., None]).transpose(1, 2)  # (R, S, M)
        self.cosine, nearest = blocked_max(cosine)
        self.behind = depth.gather(1, nearest) - self.distance

    def hidden(self, occluder: float, tolerance: float) -> torch.Tensor:
        """``(R, S)`` bool: the observed point nearest a sample's ray, within ``occluder`` metres across it
        (a cosine above ``1 - occluder^2 / (2 distance^2)``, as chord^2 = 2 - 2 cos), lies more than
        ``tolerance`` metres nearer the camera: something the camera saw (the grasped object, another
        finger) hides the sample."""
        across = self.cosine > 1 - occluder ** 2 / (2 * self.distance * self.distance)
        return across & (self.behind < -tolerance)
