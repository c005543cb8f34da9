"""Moving link-frame points and normals into the root frame, and poses: the one helper for each.

Frames are ``[R | t]`` matrices ``(..., C, 3, 4)`` (metres), one per link, as
:meth:`Kinematics.frames` and :meth:`Gripper.cloud_frames` return them. A point belongs to
one link; ``link`` says which, like pytorch-kinematics' ``Transform3d.transform_points`` and
``transform_normals`` with a per-point choice of transform.

The product is written out per column (``t + R[:, 0] x + R[:, 1] y + R[:, 2] z``): elementwise
broadcasting keeps the frames' memory layout, is differentiable, and is faster than a batch
of tiny 3 x 3 matrix products. A pose is a ``(B, 4, 4)`` matrix, the root frame's in a cloud's frame
(:func:`apply_pose`, :func:`pose_matrix`, :func:`perturb`).

>>> import torch
>>> frames = torch.zeros(1, 2, 3, 4)
>>> frames[..., :3] = torch.eye(3)
>>> frames[0, 1, :, 3] = torch.tensor([0.0, 0.0, 0.1])          # link 1 is 10 cm up
>>> transform_points(frames, torch.tensor([[0.01, 0.0, 0.0], [0.01, 0.0, 0.0]]), torch.tensor([0, 1]))
tensor([[[0.0100, 0.0000, 0.0000],
         [0.0100, 0.0000, 0.1000]]])
"""

from __future__ import annotations

import math

import torch
from pytorch_kinematics.transforms import so3_exp_map


def link_frames(frames: torch.Tensor, link: torch.Tensor | None) -> torch.Tensor:
    """Each point's frame: ``(B, C, 3, 4)`` and ``link`` ``(P,)`` or ``(B, P)`` -> ``(B, P, 3, 4)``;
    ``link=None`` keeps the frames (point ``i`` belongs to link ``i``)."""
    if link is None:
        return frames
    if link.dim() == 1:
        return frames[:, link]
    return frames[torch.arange(frames.shape[0], device=frames.device)[:, None], link]


def transform_points(frames: torch.Tensor, points: torch.Tensor, link: torch.Tensor | None = None) -> torch.Tensor:
    """Link-frame points -> root frame, metres.

    Args:
        frames: ``(B, C, 3, 4)`` link frames.
        points: ``(P, 3)`` shared by the batch, or ``(B, P, 3)``, or ``(B, P, K, 3)`` (``K``
            points per entry, all on that entry's link).
        link: ``(P,)`` or ``(B, P)`` link index of each point; ``None``: ``P == C``, point ``i``
            on link ``i``.

    Returns:
        ``points``' shape with a leading ``B``: ``(B, P, 3)`` or ``(B, P, K, 3)``.
    """
    pose = link_frames(frames, link)
    for _ in range(max(points.dim() - 3, 0)):  # extra point dims share their entry's frame
        pose = pose.unsqueeze(-3)
    out = pose[..., 3] + pose[..., 0] * points[..., 0:1]
    return out.addcmul(pose[..., 1], points[..., 1:2]).addcmul_(pose[..., 2], points[..., 2:3])


def transform_normals(frames: torch.Tensor, normals: torch.Tensor, link: torch.Tensor | None = None) -> torch.Tensor:
    """Link-frame directions -> root frame (rotation only); shapes as :func:`transform_points`."""
    pose = link_frames(frames, link)
    for _ in range(max(normals.dim() - 3, 0)):
        pose = pose.unsqueeze(-3)
    out = pose[..., 0] * normals[..., 0:1]
    return out.addcmul(pose[..., 1], normals[..., 1:2]).addcmul_(pose[..., 2], normals[..., 2:3])


def frames_in(pose: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """Root-frame link frames ``(B, C, 3, 4)`` -> the frame ``pose`` ``(B, 4, 4)`` (the root frame's pose
    in it, e.g. a cloud's) maps them into: ``[R R_l | R t_l + t]``.

    >>> pose = torch.eye(4)[None].clone()
    >>> pose[0, :3, 3] = torch.tensor([0.0, 0.0, 0.5])
    >>> frames_in(pose, torch.eye(3, 4)[None, None])[0, 0, :, 3]
    tensor([0.0000, 0.0000, 0.5000])
    """
    rotation = pose[:, None, :3, :3].to(frames)
    moved = rotation @ frames
    return torch.cat([moved[..., :3], moved[..., 3:] + pose[:, None, :3, 3:].to(frames)], -1)


def apply_pose(pose: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Root-frame points ``(B, N, 3)`` -> the cloud's frame through ``(B, 4, 4)``: ``R x + t``."""
    return points @ pose[:, :3, :3].transpose(1, 2) + pose[:, None, :3, 3]


def pose_matrix(rotation: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """``(B, 3, 3)`` and ``(B, 3)`` metres -> ``(B, 4, 4)``."""
    pose = torch.zeros(*rotation.shape[:-2], 4, 4, dtype=rotation.dtype, device=rotation.device)
    pose[..., :3, :3] = rotation
    pose[..., :3, 3] = translation
    pose[..., 3, 3] = 1.0
    return pose


def perturb(pose: torch.Tensor, degrees: float, metres: float, generator: torch.Generator | None = None
            ) -> torch.Tensor:
    """``pose`` moved by a rotation of a random axis and an angle uniform in ``[0, degrees]`` and a
    translation of random direction and length uniform in ``[0, metres]``, both in the root frame."""
    b = pose.shape[0]
    like = dict(device=pose.device, dtype=pose.dtype)
    axis = torch.nn.functional.normalize(torch.randn(b, 3, generator=generator, **like), dim=-1)
    angle = torch.rand(b, 1, generator=generator, **like) * math.radians(degrees)
    shift = torch.nn.functional.normalize(torch.randn(b, 3, generator=generator, **like), dim=-1)
    shift = shift * torch.rand(b, 1, generator=generator, **like) * metres
    return pose @ pose_matrix(so3_exp_map(axis * angle), shift)
