"""Moving link-frame points and normals into the root frame: the one helper for it.

Frames are ``[R | t]`` matrices ``(..., C, 3, 4)`` (metres), one per link, as
:meth:`Kinematics.frames` and :meth:`Gripper.cloud_frames` return them. A point belongs to
one link; ``link`` says which, like pytorch-kinematics' ``Transform3d.transform_points`` and
``transform_normals`` with a per-point choice of transform.

The product is written out per column (``t + R[:, 0] x + R[:, 1] y + R[:, 2] z``): elementwise
broadcasting keeps the frames' memory layout, is differentiable, and is faster than a batch
of tiny 3 x 3 matrix products.

>>> import torch
>>> frames = torch.zeros(1, 2, 3, 4)
>>> frames[..., :3] = torch.eye(3)
>>> frames[0, 1, :, 3] = torch.tensor([0.0, 0.0, 0.1])          # link 1 is 10 cm up
>>> transform_points(frames, torch.tensor([[0.01, 0.0, 0.0], [0.01, 0.0, 0.0]]), torch.tensor([0, 1]))
tensor([[[0.0100, 0.0000, 0.0000],
         [0.0100, 0.0000, 0.1000]]])
"""

from __future__ import annotations

import torch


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
