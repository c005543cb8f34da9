"""Training pairs from a gripper: uniform joints, self-collision filter, point clouds.

:class:`PairSampler` is the whole on-the-fly pipeline of the paper's dataset generation:
joint configurations uniform on each joint's normalised ``[0, 1]`` range, rejection of
self-colliding ones, and a cloud of the chosen kind for each kept configuration.
"""

from __future__ import annotations

import numpy as np
import torch

from ..errors import GripperError
from ..gripper.collision import SelfCollision
from ..gripper.gripper import Gripper
from .point_clouds import CloudKind, CloudSampler, SurfaceSamples
from .sensor import Sensor


def seeded_generator(*key: int) -> torch.Generator:
    """A torch generator whose stream is a pure function of ``key`` (e.g. seed, stream, index)."""
    state = np.random.SeedSequence([int(k) for k in key]).generate_state(1, dtype=np.uint64)[0]
    return torch.Generator().manual_seed(int(state) & ((1 << 63) - 1))


class PairSampler(torch.nn.Module):
    """Draws collision-free ``(cloud, joints)`` pairs of one gripper.

    Args:
        gripper: the loaded gripper.
        kind: ``dense``, ``handprint`` or ``cluster``.
        num_points: points per cloud ``N``.
        delta: self-collision threshold in metres (default: the manifest's ``collision.delta``).
        surface_seed: seed of the once-per-gripper surface sampling and cells.
        sensor: corruptions applied to every cloud drawn (:mod:`gripper_cvae.data.sensor`), e.g. noise
            or single views; default: perfect clouds.
        uniform_share: share of the clouds with area-uniform random points instead of evenly
            spread ones (:class:`~gripper_cvae.data.point_clouds.CloudSampler`).
    """

    def __init__(self, gripper: Gripper, kind: CloudKind | str = CloudKind.DENSE, num_points: int = 512,
                 delta: float | None = None, surface_seed: int = 0, sensor: Sensor | None = None,
                 uniform_share: float = 0.0):
        super().__init__()
        self.gripper = gripper
        self.sensor = sensor or Sensor()
        self.kinematics = gripper.kinematics
        self.collision = SelfCollision(gripper, delta)
        self.clouds = CloudSampler(gripper, SurfaceSamples(gripper, surface_seed), kind, num_points, surface_seed,
                                   uniform_share)
        # fixed at construction so that a batch depends only on its generator, never on
        # what this process drew before (workers and ranks must agree)
        self.acceptance = self.acceptance_rate(4096)
        if self.acceptance == 0:
            raise GripperError(
                f"no uniform configuration passes the self-collision filter (delta = "
                f"{self.collision.delta.max().item() if len(self.collision.delta) else 0} m); lower "
                f"'collision.delta' or disable always-close link pairs under 'collision.pairs'",
                file=gripper.manifest_file, field="collision")

    def uniform_joints(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``(n, J)`` radians, uniform on each joint's range (collisions not filtered)."""
        u = torch.rand(n, self.kinematics.num_joints, generator=generator)
        return self.kinematics.denormalise(u)

    def sample(self, n: int, generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        """``n`` collision-free pairs.

        Returns:
            ``points``: ``(n, N, 3)`` metres in the root frame (in a camera's frame with
            ``sensor.camera``); ``joints``: ``(n, J)`` radians; with ``sensor.camera``, ``pose``
            ``(n, 4, 4)``: the root frame's pose in the cloud's frame; with a sensor object or
            table, ``hand`` ``(n, N)`` bool: which points are the hand's.
        """
        frames, qs, have = [], [], 0
        while have < n:
            draw = int((n - have) / self.acceptance * 1.03) + 16
            q = self.uniform_joints(draw, generator)
            cloud_frames = self.gripper.cloud_frames(q)
            free = self.collision.free(self.gripper.keypoints(cloud_frames))
            keep = torch.nonzero(free).squeeze(1)[: n - have]
            frames.append(cloud_frames[keep])
            qs.append(q[keep])
            have += len(keep)
        frames, q = (torch.cat(x) if len(x) > 1 else x[0] for x in (frames, qs))
        points = self.clouds(frames, generator)
        if not self.sensor.active:
            return {"points": points, "joints": q}
        grasp = self.gripper.grasp_region(frames) if self.sensor.object != "none" else None
        seen = self.sensor.observe(points, generator, grasp, self.gripper.palm_normal)
        out = {"points": seen["points"], "joints": q}
        if self.sensor.camera:
            out["pose"] = seen["pose"]
        if self.sensor.foreign:
            out["hand"] = seen["hand"]
        return out

    def acceptance_rate(self, n: int = 10_000, seed: int = 0) -> float:
        """Share of ``n`` uniform configurations that pass the self-collision filter."""
        q = self.uniform_joints(n, seeded_generator(seed))
        return float(self.collision.free(self.gripper.keypoints_of(q)).float().mean())
