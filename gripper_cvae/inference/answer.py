"""``Answer``: what a :class:`~gripper_cvae.inference.Predictor` says about a batch of clouds.

One type for every model and every consumer: the joints, the root frame's pose in each
cloud's frame (the identity for a model that reads clouds in the root frame), the hand mask
of a model that has one, how well the answer fits its cloud, and what the input checks and
the decoder changed on the way (points dropped and resampled, values clamped). The writer,
the viewer, the Rerun recording and the evaluation read these fields and never ask what kind
of model answered.

>>> import torch
>>> a = Answer(joints=torch.zeros(2, 3), pose=identity_poses(2), hand=None, score=torch.tensor([1.0, 9.0]),
...            fit_limit=5.0, clamped=torch.zeros(3, dtype=torch.long), dropped=torch.zeros(2, dtype=torch.long),
...            counts=torch.tensor([512, 700]), estimated_pose=False)
>>> a.poor_fit.tolist(), len(a), Answer.cat([a, a]).joints.shape
([False, True], 2, torch.Size([4, 3]))
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace

import torch

from ..model.pose import apply, canonical
from ..transforms import frames_in


def identity_poses(b: int, device: torch.device | str | None = None) -> torch.Tensor:
    """``(b, 4, 4)`` identities: the pose of a root-frame reading (the cloud is in the root frame)."""
    return torch.eye(4, device=device).expand(b, 4, 4).clone()


@dataclass
class Answer:
    """The answer to ``B`` clouds.

    Attributes:
        joints: ``(B, J)`` radians within the URDF limits, or ``(B, K, J)`` for K latent samples.
        pose: ``(B, 4, 4)``: the gripper's root frame in each cloud's frame (a root-frame point ``x``
            is at ``R x + t``, metres); the identity where the clouds were read in the root frame.
        hand: ``(B, N)`` in [0, 1], how much each of the (resampled) points is the hand's, for a model
            with a hand mask; else ``None``.
        score: ``(B,)`` millimetres: the mean distance of each cloud's points from the answered hand's
            surface (:class:`~gripper_cvae.inference.steps.FitScore`); ``None`` for K answers per cloud
            or where the step was left out.
        fit_limit: millimetres: the largest ``score`` of a cloud like the model's training ones
            (:meth:`~gripper_cvae.inference.Predictor.fit_limit`); ``None`` where it was not checked.
        clamped: ``(J,)`` how many decoded values of each joint were clamped onto its limits.
        dropped: ``(B,)`` non-finite points dropped from each cloud.
        counts: ``(B,)`` finite points each cloud had before it was resampled to the model's ``N``.
        estimated_pose: whether ``pose`` was read from the clouds (an any-frame model) rather than
            the identity of clouds given in the root frame.
        removed: scene-preparation step (``crop``, ``voxel``, ``plane``, ``outliers``) -> ``(B,)`` points it
            removed from each cloud (:class:`~gripper_cvae.data.preparation.ScenePreparation`); empty
            where the clouds were not prepared.
        tracked: ``(B,)`` bool for the frames of a stream (:class:`~gripper_cvae.inference.tracking.Tracker`):
            ``True`` where the frame was answered from the frame before's answer, ``False`` where it was
            answered in full (the first frame, or the track was lost); ``None`` for clouds answered alone.
    """

    joints: torch.Tensor
    pose: torch.Tensor
    hand: torch.Tensor | None
    score: torch.Tensor | None
    fit_limit: float | None
    clamped: torch.Tensor
    dropped: torch.Tensor
    counts: torch.Tensor
    estimated_pose: bool
    removed: dict[str, torch.Tensor] = field(default_factory=dict)
    tracked: torch.Tensor | None = None

    def __len__(self) -> int:
        return len(self.joints)

    @property
    def poor_fit(self) -> torch.Tensor | None:
        """``(B,)`` bool: clouds farther from their answered hand than ``fit_limit`` (probably not this
        hand, or not in the frame the model reads); ``None`` where either is missing."""
        if self.score is None or self.fit_limit is None:
            return None
        return self.score > self.fit_limit

    def to_cloud_frame(self, points: torch.Tensor) -> torch.Tensor:
        """Root-frame points ``(B, M, 3)`` (e.g. the answered hand's) -> each cloud's frame, metres."""
        return apply(self.pose.to(points), points)

    def to_root_frame(self, points: torch.Tensor) -> torch.Tensor:
        """Cloud-frame points ``(B, M, 3)`` -> the answered root frame of each cloud, metres."""
        return canonical(points, self.pose.to(points)).to(points.dtype)

    def link_frames(self, gripper, index: int = 0) -> torch.Tensor:
        """``(C, 3, 4)``: each cloud link's frame in cloud ``index``'s frame at its answered joints and pose."""
        frames = gripper.cloud_frames(self.joints[index:index + 1])
        return frames_in(self.pose[index:index + 1], frames)[0]

    def cpu(self) -> Answer:
        """The same answer with every tensor on the CPU."""
        moved = {f.name: getattr(self, f.name).cpu() for f in fields(self)
                 if isinstance(getattr(self, f.name), torch.Tensor)}
        return replace(self, **moved, removed={k: v.cpu() for k, v in self.removed.items()})

    @staticmethod
    def cat(answers: Sequence[Answer]) -> Answer:
        """The answers of several batches as one (``clamped`` summed; ``fit_limit`` the first's)."""
        first = answers[0]

        def joined(name: str):
            values = [getattr(a, name) for a in answers]
            return None if any(v is None for v in values) else torch.cat(values)
        return Answer(joints=joined("joints"), pose=joined("pose"), hand=joined("hand"), score=joined("score"),
                      fit_limit=first.fit_limit, clamped=sum(a.clamped for a in answers), dropped=joined("dropped"),
                      counts=joined("counts"), estimated_pose=first.estimated_pose,
                      removed={k: torch.cat([a.removed[k] for a in answers]) for k in first.removed},
                      tracked=joined("tracked"))
