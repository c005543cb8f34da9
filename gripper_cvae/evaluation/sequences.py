"""Held-out sequences at camera rate: one hand moving in front of one camera, frame by frame.

A tracker (:class:`~gripper_cvae.inference.tracking.Tracker`) is judged on what a camera gives of
one hand over time: the fingers moving from one configuration to the next and the hand turning
and drifting in the camera's view, ``fps`` frames a second, each frame a cloud of the sensor's
(one pinhole view with range noise, say) in the camera's frame. :func:`moving_hand` makes such a
sequence from the training sampler on the evaluation stream (configurations training never
draws); ``jump_at`` adds what loses a track, the hand turned by 90 degrees from one frame to the
next (an occlusion ended, a cut in the stream).

>>> from gripper_cvae.data.sampling import PairSampler
>>> from gripper_cvae.data.sensor import Sensor
>>> from gripper_cvae import load_gripper
>>> sampler = PairSampler(load_gripper("allegro"), "dense", 256, sensor=Sensor(camera=True, view=True))
>>> seq = moving_hand(sampler, frames=12)
>>> seq["points"].shape, seq["joints"].shape, seq["pose"].shape
(torch.Size([12, 256, 3]), torch.Size([12, 16]), torch.Size([12, 4, 4]))
"""

from __future__ import annotations

import math

import torch
from pytorch_kinematics.transforms import so3_exp_map

from ..data.datamodule import EVALUATE
from ..data.sampling import PairSampler, seeded_generator
from ..data.scene import camera_frames
from ..errors import GripperError
from ..model.pose import compose, pose_matrix

SEQUENCES = 5
"""The stream index of :func:`moving_hand`'s draws on the evaluation stream (apart from the held-out clouds')."""


def moving_hand(sampler: PairSampler, frames: int = 300, fps: float = 30.0, seed: int = 0,
                waypoints: int = 4, turn_deg_s: float = 30.0, drift_mm: float = 30.0,
                jump_at: int | None = None) -> dict[str, torch.Tensor]:
    """One sequence of ``frames`` clouds, ``fps`` a second.

    Args:
        sampler: the gripper's sampler; its sensor makes each frame's cloud (it needs ``camera``).
        frames: how many frames.
        fps: frames a second.
        seed: the sequence (configurations, camera, the sensor's draws).
        waypoints: collision-free held-out configurations the fingers pass through, evenly spaced in
            time, eased in and out (a smooth cosine blend between neighbours; the blend itself is not
            filtered for collisions).
        turn_deg_s: the hand turns about its centre, about an axis drawn per sequence, this many
            degrees a second in the camera's view (the camera orbiting it).
        drift_mm: the hand's centre drifts in the camera's frame on a circle of this radius once per
            sequence (the wrist moving).
        jump_at: from this frame on the hand is turned by a further 90 degrees about a drawn axis: a
            jump no frame-to-frame motion explains.

    Returns:
        ``points`` ``(T, N, 3)`` metres in the camera's frame, ``joints`` ``(T, J)`` radians,
        ``pose`` ``(T, 4, 4)`` the root frame's pose in the camera's frame, ``hand`` ``(T, N)`` bool
        (which points are the hand's), ``time`` ``(T,)`` seconds.
    """
    if not sampler.sensor.camera:
        raise GripperError("a sequence is a camera's: its sensor needs camera=True")
    if frames < 1 or waypoints < 2 or fps <= 0:
        raise GripperError(f"frames >= 1, waypoints >= 2 and fps > 0 expected, got {frames}, {waypoints}, {fps}")
    generator = seeded_generator(seed, EVALUATE, SEQUENCES)
    stops = sampler.sample(waypoints, generator)["joints"]  # (W, J), collision-free
    time = torch.arange(frames, dtype=torch.float32) / fps
    # the fingers: waypoint i at s = i, a cosine ease between neighbours
    s = torch.linspace(0, waypoints - 1, frames)
    i = s.floor().clamp(max=waypoints - 2).long()
    ease = (1 - torch.cos(math.pi * (s - i))) / 2
    joints = stops[i] + ease[:, None] * (stops[i + 1] - stops[i])
    # the hand in the camera's view: a start drawn as the sensor draws cameras, then turned and drifted
    centre = sampler.gripper.keypoints(sampler.gripper.cloud_frames(joints[:1])).mean(1)  # (1, 3) root frame
    d = torch.randn(1, 3, generator=generator)
    distance = sampler.sensor.distance_m[0] + torch.rand(1, generator=generator) * (
        sampler.sensor.distance_m[1] - sampler.sensor.distance_m[0])
    start = camera_frames(centre, d / d.norm(), distance, generator)  # (1, 4, 4) root -> camera
    axis = _unit(torch.randn(3, generator=generator))
    turn = so3_exp_map(axis * torch.deg2rad(turn_deg_s * time)[:, None])  # (T, 3, 3)
    if jump_at is not None:
        jump = so3_exp_map(_unit(torch.randn(3, generator=generator))[None] * (math.pi / 2))[0]
        turn[jump_at:] = jump @ turn[jump_at:]
    about_centre = pose_matrix(turn, centre - turn @ centre[0])  # (T, 4, 4) root -> root, the centre held
    phase = 2 * math.pi * time * fps / max(frames, 1)
    drift = drift_mm * 1e-3 * torch.stack([phase.cos() - 1, phase.sin(), torch.zeros_like(phase)], 1)
    pose = compose(start.expand(frames, 4, 4), about_centre)
    pose[:, :3, 3] += drift
    seen = sampler.clouds_at(joints, generator, camera=pose)
    hand = seen.get("hand", torch.ones(seen["points"].shape[:2], dtype=torch.bool))
    return {"points": seen["points"], "joints": joints, "pose": pose, "hand": hand, "time": time}


def _unit(v: torch.Tensor) -> torch.Tensor:
    return v / v.norm().clamp_min(1e-9)
