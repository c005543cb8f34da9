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
from .depth_camera import MeshOcclusion
from .point_clouds import CloudKind, CloudSampler, SurfaceSamples
from .sensor import Sensor


def layout_seed(seed: int, k: int) -> int:
    """The surface seed of cell layout ``k`` of data seed ``seed`` (0: the seed's own); far from
    the small seeds a user picks, so that another seed's own layout stays unseen in training."""
    return seed + 1000 * k


def seeded_generator(*key: int, device: torch.device | str = "cpu") -> torch.Generator:
    """A torch generator (on ``device``) whose stream is a pure function of ``key`` (e.g. seed, stream, index)."""
    state = np.random.SeedSequence([int(k) for k in key]).generate_state(1, dtype=np.uint64)[0]
    return torch.Generator(device=device).manual_seed(int(state) & ((1 << 63) - 1))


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
        layouts: how many cell layouts the clouds come from: the surface seed's own and
            ``layouts - 1`` others (:func:`layout_seed`), one drawn for each batch, so that a model
            does not learn one sampler's cells (docs/training.md, "Clouds from other samplers").
    """

    def __init__(self, gripper: Gripper, kind: CloudKind | str = CloudKind.DENSE, num_points: int = 512,
                 delta: float | None = None, surface_seed: int = 0, sensor: Sensor | None = None,
                 uniform_share: float = 0.0, layouts: int = 1):
        super().__init__()
        if layouts < 1:
            raise GripperError(f"layouts must be at least 1, got {layouts}")
        self.gripper = gripper
        self.sensor = sensor or Sensor()
        self.kinematics = gripper.kinematics
        self.collision = SelfCollision(gripper, delta)
        drawn = num_points * self.sensor.oversample  # the sensor gives num_points of them
        self.occlusion = MeshOcclusion(gripper) if self.sensor.occlusion == "mesh" else None
        self.clouds = CloudSampler(gripper, SurfaceSamples(gripper, surface_seed), kind, drawn, surface_seed,
                                   uniform_share)
        seeds = [layout_seed(surface_seed, k) for k in range(1, layouts)]
        self.other_layouts = torch.nn.ModuleList(
            CloudSampler(gripper, SurfaceSamples(gripper, s), kind, drawn, s, uniform_share) for s in seeds)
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
            ``sensor.camera``, unless ``sensor.root_frame``); ``joints``: ``(n, J)`` radians; in a camera's
            frame, ``pose`` ``(n, 4, 4)``: the root frame's pose in the cloud's frame; with a sensor object or
            table, ``hand`` ``(n, N)`` bool: which points are the hand's.
        """
        return self.sample_batches(n, [generator])[0]

    def sample_batches(self, n: int, generators: list[torch.Generator | None]) -> list[dict[str, torch.Tensor]]:
        """One batch of ``n`` pairs per generator, each exactly what :meth:`sample` gives for it.

        Every random number of batch ``b`` comes from ``generators[b]``, in :meth:`sample`'s
        order; only the deterministic work (kinematics, collision, moving the surface points)
        runs once over all the batches, which at small ``n`` costs about what one batch does
        (the per-call overhead dominates: ``benchmarks/data_pipeline.py``).
        """
        k = len(generators)
        frames: list[list[torch.Tensor]] = [[] for _ in range(k)]
        qs: list[list[torch.Tensor]] = [[] for _ in range(k)]
        have = [0] * k
        pending = list(range(k))
        while pending:
            draws = [self.uniform_joints(int((n - have[b]) / self.acceptance * 1.03) + 16, generators[b])
                     for b in pending]
            q = torch.cat(draws) if len(draws) > 1 else draws[0]
            cloud_frames = self.gripper.cloud_frames(q)
            free = self.collision.free(self.gripper.keypoints(cloud_frames))
            for b, rows in zip(pending, torch.arange(len(q)).split([len(d) for d in draws])):
                keep = rows[free[rows]][: n - have[b]]
                frames[b].append(cloud_frames[keep])
                qs[b].append(q[keep])
                have[b] += len(keep)
            pending = [b for b in pending if have[b] < n]
        frames, joints = ([torch.cat(x) if len(x) > 1 else x[0] for x in per] for per in (frames, qs))
        clouds = self._clouds(frames, generators)
        if not self.sensor.active:
            return [{"points": p, "joints": q} for p, q in zip(clouds, joints)]
        return [self._observe(p, q, f, g) for p, q, f, g in zip(clouds, joints, frames, generators)]

    def clouds_at(self, joints: torch.Tensor, generator: torch.Generator | None = None,
                  camera: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """What :meth:`sample` gives, at given configurations ``(B, J)`` radians (not filtered for
        collisions) and, where given, cameras ``(B, 4, 4)`` (root -> camera:
        :meth:`~gripper_cvae.data.sensor.Sensor.observe`): the frames of a sequence."""
        frames = self.gripper.cloud_frames(joints)
        points = self._clouds([frames], [generator])[0]
        if not self.sensor.active:
            return {"points": points, "joints": joints}
        return self._observe(points, joints, frames, generator, camera)

    def _clouds(self, frames: list[torch.Tensor], generators: list[torch.Generator | None]) -> list[torch.Tensor]:
        """Each batch's clouds from its frames, with one layout drawn per batch when there are several."""
        if not len(self.other_layouts):
            return self.clouds.many(frames, generators)
        layouts = [self.clouds, *self.other_layouts]
        pick = [int(torch.randint(len(layouts), (), generator=g)) for g in generators]  # before the points
        clouds: list[torch.Tensor | None] = [None] * len(frames)
        for index, layout in enumerate(layouts):
            batches = [b for b, p in enumerate(pick) if p == index]
            if batches:
                drawn = layout.many([frames[b] for b in batches], [generators[b] for b in batches])
                for b, cloud in zip(batches, drawn):
                    clouds[b] = cloud
        return clouds

    def _observe(self, points: torch.Tensor, joints: torch.Tensor, frames: torch.Tensor,
                 generator: torch.Generator | None, camera: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """One batch as the sensor gives it (:meth:`Sensor.observe`), with the labels it asks for."""
        grasp = self.gripper.grasp_region(frames) if self.sensor.object != "none" else None
        seen = self.sensor.observe(points, generator, grasp, self.gripper.palm_normal, camera, frames, self.occlusion)
        out = {"points": seen["points"], "joints": joints}
        if self.sensor.gives_pose:
            out["pose"] = seen["pose"]
        if self.sensor.foreign:
            out["hand"] = seen["hand"]
        return out

    def acceptance_rate(self, n: int = 10_000, seed: int = 0) -> float:
        """Share of ``n`` uniform configurations that pass the self-collision filter."""
        q = self.uniform_joints(n, seeded_generator(seed))
        return float(self.collision.free(self.gripper.keypoints_of(q)).float().mean())
