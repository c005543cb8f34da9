"""Held-out configurations and their clouds: what evaluation, the zoo's judge and the benchmarks score on.

Drawn on the evaluation stream (``EVALUATE``), which training never draws, by the training
sampler: collision-free uniform configurations, each turned into a cloud of a kind and point
count as a model of them was trained on.

>>> from gripper_cvae.gripper import load_gripper
>>> g = load_gripper("allegro")
>>> q = held_out_joints(g, 4)
>>> held_out_clouds(g, q, "dense", 128).shape
torch.Size([4, 128, 3])
"""

from __future__ import annotations

import torch

from ..gripper.gripper import Gripper
from .datamodule import EVALUATE
from .point_clouds import CloudSampler, SurfaceSamples
from .sampling import PairSampler, seeded_generator


def held_out_joints(gripper: Gripper, n: int, seed: int = 0, delta: float | None = None) -> torch.Tensor:
    """``(n, J)`` collision-free uniform configurations (radians) from the evaluation stream."""
    return PairSampler(gripper, delta=delta, surface_seed=seed).sample(n, seeded_generator(seed, EVALUATE))["joints"]


def held_out_sampler(gripper: Gripper, kind: str, num_points: int, seed: int = 0,
                     uniform_share: float = 0.0) -> CloudSampler:
    """The sampler of a cloud kind and point count as training (data seed ``seed``) built it
    (``uniform_share``: :class:`~gripper_cvae.data.point_clouds.CloudSampler`'s area-uniform draws)."""
    return CloudSampler(gripper, SurfaceSamples(gripper, seed), kind, num_points, seed, uniform_share)


def held_out_clouds(gripper: Gripper, joints: torch.Tensor, kind: str, num_points: int, seed: int = 0,
                    uniform_share: float = 0.0) -> torch.Tensor:
    """Clouds of ``kind`` for ``(M, J)`` radians -> ``(M, num_points, 3)`` metres, from the training sampler
    (evenly spread; ``uniform_share=1``: area-uniform random points)."""
    sampler = held_out_sampler(gripper, kind, num_points, seed, uniform_share)
    return torch.cat([sampler(gripper.cloud_frames(q), seeded_generator(seed, EVALUATE, 1, i))
                      for i, q in enumerate(joints.split(4096))])
