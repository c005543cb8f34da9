"""Point clouds of a posed gripper, in the paper's three kinds.

Each cloud link's surface is sampled once per gripper (area-weighted, evenly spread by
farthest-point sampling, cached on disk). A cloud kind is then a fixed set of ``N``
*slots*: each slot belongs to one link and owns a *cell*, a contiguous run of that
link's surface samples (a Voronoi cell around a farthest-point seed). Drawing clouds
picks one random sample per cell and moves it by the link's pose, so every cloud has
exactly ``N`` evenly spread points and batches stack. With ``uniform_share`` > 0, that share
of the draws instead picks each slot's point anywhere on its link (area-uniform random
points, clumped the way other samplers and sensors give them), so that a model trained on
them does not rely on the even spread. The random pick is shared by a
group of ``GROUP`` (256) clouds of one batch and drawn afresh for the next group: the
points of a cloud still vary from draw to draw, and the transform becomes one small
GEMM per link instead of a gather and a 3x3 product per point.

Kinds:

* ``dense``: slots over every cloud link, in proportion to its area.
* ``handprint``: only samples whose normal, at q = 0 in the root frame, has
  ``dot(normal, direction) > threshold``; direction is the palm's inward normal (or a
  per-link override). Slots in proportion to the kept area.
* ``cluster``: per link, the samples within ``R = cluster_ratio * radius`` of a centre on
  the link's inner surface (the inward-facing sample nearest the link's keypoint); the
  ``N`` slots are shared evenly between links.
"""

from __future__ import annotations

import hashlib
import tempfile
from enum import Enum
from pathlib import Path

import numpy as np
import torch
from filelock import FileLock

from ..errors import GripperError
from ..gripper.assets import cache_root
from ..gripper.gripper import Gripper

_SURFACE_VERSION = 2  # bump when the sampling below changes, so stale caches are not reused


GROUP = 256
"""Clouds that share one draw of surface points: each group of ``GROUP`` consecutive clouds
in a batch gets its own random point per cell (see :meth:`CloudSampler.transform`)."""


class CloudKind(str, Enum):
    DENSE = "dense"
    HANDPRINT = "handprint"
    CLUSTER = "cluster"


OWN_SEED = 1
"""Seed of the surface sample and clouds a trained model's inference draws for itself (selection,
refinement, the fit check, the viewer): not the training data's (0), as with a real sensor's points."""


class SurfaceSamples:
    """Per-gripper surface samples in link frames.

    Attributes:
        points: ``(S, 3)`` metres, link frame.
        normals: ``(S, 3)`` unit outward normals, link frame.
        link: ``(S,)`` index into ``gripper.cloud_links``.
        area: ``(C,)`` surface area per cloud link (m^2).
    """

    def __init__(self, gripper: Gripper, seed: int = 0):
        spec = gripper.manifest.clouds
        meshes = [gripper.meshes[ln] for ln in gripper.cloud_links]
        self.area = np.array([m.area for m in meshes])
        counts = np.maximum(spec.min_points_per_link,
                            np.round(spec.surface_points * self.area / self.area.sum())).astype(int)
        path = self.cache_file(gripper, seed, counts)
        if self._read(path):
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        # one process samples and writes; the others wait for the lock and read its file
        with FileLock(str(path.with_suffix(".lock"))):
            if self._read(path):
                return
            self._sample(meshes, counts, seed)
            with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.stem}-", suffix=".npz",
                                             delete=False) as tmp:
                np.savez(tmp, points=self.points, normals=self.normals, link=self.link)
            Path(tmp.name).replace(path)  # atomic: a reader never sees half a file

    @staticmethod
    def cache_file(gripper: Gripper, seed: int, counts: np.ndarray) -> Path:
        """Where the sample of ``gripper``'s meshes for ``seed`` and per-link ``counts`` is cached
        (``<cache>/surface/<name>-<hash>.npz``; its lock is the same path ending in ``.lock``)."""
        key = hashlib.sha256(repr((_SURFACE_VERSION, seed, np.asarray(counts).tolist())).encode())
        for ln in gripper.cloud_links:
            m = gripper.meshes[ln]
            key.update(np.ascontiguousarray(m.vertices, dtype=np.float64).tobytes())
            key.update(np.ascontiguousarray(m.faces, dtype=np.int64).tobytes())
        return cache_root() / "surface" / f"{gripper.name}-{key.hexdigest()[:16]}.npz"

    def _read(self, path: Path) -> bool:
        if not path.is_file():
            return False
        try:
            with np.load(path, allow_pickle=False) as data:
                points, normals, link = data["points"], data["normals"], data["link"]
        except Exception as exc:  # a truncated or foreign file: numpy and zipfile raise many kinds
            print(f"gripper-cvae: the surface-sample cache {path} is unreadable ({type(exc).__name__}); sampling "
                  f"it again")
            return False
        if not (points.ndim == normals.ndim == 2 and points.shape == normals.shape and points.shape[-1] == 3
                and link.shape == points.shape[:1]):
            print(f"gripper-cvae: the surface-sample cache {path} holds arrays of the wrong shapes; sampling it again")
            return False
        self.points, self.normals, self.link = points, normals, link
        return True

    def _sample(self, meshes: list, counts: np.ndarray, seed: int) -> None:
        rng = np.random.default_rng(seed)
        pts, nrm, lnk = [], [], []
        for i, (mesh, n) in enumerate(zip(meshes, counts)):
            cand, faces = _sample_surface(mesh, 4 * n, rng)
            keep = farthest_points(cand, n, rng)
            pts.append(cand[keep])
            nrm.append(mesh.face_normals[faces[keep]])
            lnk.append(np.full(n, i))
        self.points = np.concatenate(pts).astype(np.float32)
        self.normals = np.concatenate(nrm).astype(np.float32)
        self.link = np.concatenate(lnk)


def _sample_surface(mesh, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Area-uniform random surface points: ``(count, 3)`` and their face indices."""
    tri = mesh.triangles
    area = mesh.area_faces
    faces = rng.choice(len(area), size=count, p=area / area.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[faces]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0]), faces


def farthest_points(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``n`` farthest-point samples of ``(M, 3)`` points (all of them if ``n >= M``), the
    first one drawn from ``rng``."""
    m = len(points)
    if n >= m:
        return np.arange(m)
    coords = np.ascontiguousarray(np.asarray(points, dtype=np.float32).T[:, None])  # (3, 1, M)
    start = np.array([rng.integers(m)])
    return farthest_walk(coords, np.full((1, m), np.inf, dtype=np.float32), start, n)[0]


def farthest_walk(coords: np.ndarray, dist: np.ndarray, start: np.ndarray, n: int) -> np.ndarray:
    """``(B, n)`` indices of ``n`` farthest-point steps over each of ``B`` clouds at once, from ``start``.

    Args:
        coords: ``(3, B, M)`` float32, each coordinate contiguous (a sum over a last axis of 3 costs
            several times these adds).
        dist: ``(B, M)`` float32, ``inf`` at the points that may be chosen and ``-1`` at padding
            (never chosen); overwritten with each point's squared distance to the chosen ones.
        start: ``(B,)`` each cloud's first index.
        n: steps.

    In numpy, on the CPU: the walk is ``n`` small steps, and a numpy call costs a fraction of a torch
    call's dispatch (3.4x faster for one cloud of 7,000 points, 1.2-1.9x for 32 of 1,024-4,096,
    the same indices; measured on an AMD EPYC core).
    """
    x, y, z = coords
    rows = np.arange(x.shape[0])
    chosen = np.empty((x.shape[0], n), dtype=np.int64)
    current = np.asarray(start, dtype=np.int64)
    d, t = np.empty_like(dist), np.empty_like(dist)  # written in place: no allocation a step
    for k in range(n):
        chosen[:, k] = current
        np.square(np.subtract(x, x[rows, current][:, None], out=d), out=d)  # added in a sum's order: x, y, z
        d += np.square(np.subtract(y, y[rows, current][:, None], out=t), out=t)
        d += np.square(np.subtract(z, z[rows, current][:, None], out=t), out=t)
        np.minimum(dist, d, out=dist)
        current = dist.argmax(1)
    return chosen


class CloudSampler(torch.nn.Module):
    """Draws clouds of one kind from link poses.

    Args:
        gripper, surface: the gripper and its surface samples.
        kind: ``dense``, ``handprint`` or ``cluster``.
        num_points: ``N``, points per cloud.
        seed: seed of the cells' farthest-point seeds.
        uniform_share: share of the draws, in [0, 1], whose points are area-uniform random on
            each slot's link instead of one per cell (evenly spread).

    Attributes:
        num_points: ``N``, points per cloud.
        slot_link: ``(N,)`` index into ``gripper.cloud_links`` of each slot's link.
    """

    def __init__(self, gripper: Gripper, surface: SurfaceSamples, kind: CloudKind | str, num_points: int = 512,
                 seed: int = 0, uniform_share: float = 0.0):
        super().__init__()
        if not 0.0 <= uniform_share <= 1.0:
            raise GripperError(f"uniform_share must be in [0, 1], got {uniform_share}")
        self.kind = CloudKind(kind)
        self.num_points = int(num_points)
        self.uniform_share = float(uniform_share)
        rng = np.random.default_rng(seed)
        candidates = _candidates(gripper, surface, self.kind)
        slots = _allocate(gripper, surface, candidates, self.kind, self.num_points)
        pool, cell_start, cell_size, slot_link, link_start, link_size = [], [], [], [], [], []
        offset = 0
        for c, (cand, n) in enumerate(zip(candidates, slots)):
            if n == 0:
                continue
            pts = surface.points[cand]
            if len(cand) < n:  # fewer samples than slots: the slots cycle through them
                order = np.arange(len(cand))
                start, size = np.arange(n) % len(cand), np.ones(n, dtype=np.int64)
            else:
                seeds = farthest_points(pts, n, rng)
                owner = np.linalg.norm(pts[:, None, :] - pts[None, seeds, :], axis=-1).argmin(axis=1)
                order = np.argsort(owner, kind="stable")
                size = np.bincount(owner, minlength=n)
                start = np.concatenate([[0], np.cumsum(size)[:-1]])
            pool.append(pts[order])
            cell_start.append(start + offset)
            cell_size.append(size)
            slot_link.append(np.full(n, c))
            link_start.append(np.full(n, offset))
            link_size.append(np.full(n, len(order)))
            offset += len(order)
        self.register_buffer("pool", torch.tensor(np.concatenate(pool), dtype=torch.float32))
        self.register_buffer("cell_start", torch.tensor(np.concatenate(cell_start), dtype=torch.long))
        self.register_buffer("cell_size", torch.tensor(np.concatenate(cell_size), dtype=torch.float32))
        self.register_buffer("slot_link", torch.tensor(np.concatenate(slot_link), dtype=torch.long))
        # the run of the pool that holds each slot's whole link (its uniform draws pick from it)
        self.register_buffer("link_start", torch.tensor(np.concatenate(link_start), dtype=torch.long))
        self.register_buffer("link_size", torch.tensor(np.concatenate(link_size), dtype=torch.float32))
        link_of_slot = self.slot_link.tolist()
        bounds = np.flatnonzero(np.diff(link_of_slot)) + 1
        starts, stops = np.r_[0, bounds], np.r_[bounds, len(link_of_slot)]
        # contiguous runs of slots per link: the transform is one batched matmul per run
        self._segments = [(link_of_slot[a], int(a), int(b)) for a, b in zip(starts, stops)]

    def sample_local(self, groups: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``(groups, N, 3)`` draws of the slots' points in their links' frames (metres): one point per
        cell, or, for a ``uniform_share`` of the draws, anywhere on the slot's link."""
        u = torch.rand(groups, self.num_points, generator=generator, device=self.pool.device)
        idx = self.cell_start + (u * self.cell_size).long()
        if self.uniform_share:
            anywhere = torch.rand(groups, 1, generator=generator, device=u.device) < self.uniform_share
            idx = torch.where(anywhere, self.link_start + (u * self.link_size).long(), idx)
        return self.pool[idx]

    def forward(self, cloud_frames: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Clouds from link poses; every ``GROUP`` consecutive clouds share one draw of surface points.

        Args:
            cloud_frames: ``(B, C, 3, 4)`` cloud-link frames ``[R | t]`` (:meth:`Gripper.cloud_frames`).
            generator: the random stream (seeded for reproducible clouds).

        Returns:
            ``(B, N, 3)`` points in the root frame, metres.
        """
        return self.many([cloud_frames], [generator])[0]

    def many(self, cloud_frames: list[torch.Tensor], generators: list[torch.Generator | None]) -> list[torch.Tensor]:
        """:meth:`forward` of several batches in one :meth:`transform`, each batch drawing its
        surface points from its own generator: ``[(B_i, C, 3, 4)]`` -> ``[(B_i, N, 3)]`` metres."""
        sizes = [len(f) for f in cloud_frames]
        groups = [-(-b // GROUP) for b in sizes]
        local = [self.sample_local(g, gen) for g, gen in zip(groups, generators)]
        if len(cloud_frames) == 1:
            return [self.transform(local[0], cloud_frames[0])]
        # each batch padded to whole groups, so that its groups meet their own draws
        padded = [torch.cat([f, f.new_zeros(g * GROUP - b, *f.shape[1:])])
                  for f, b, g in zip(cloud_frames, sizes, groups)]
        out = self.transform(torch.cat(local), torch.cat(padded))
        starts = [GROUP * sum(groups[:i]) for i in range(len(sizes))]
        return [out[a:a + b] for a, b in zip(starts, sizes)]

    def transform(self, local: torch.Tensor, cloud_frames: torch.Tensor) -> torch.Tensor:
        """Move link-frame points by their links' frames.

        Args:
            local: ``(G, N, 3)`` point draws; draw ``g`` serves clouds ``g * GROUP`` to ``(g + 1) * GROUP - 1``.
            cloud_frames: ``(B, C, 3, 4)`` with ``B <= G * GROUP``.

        Returns:
            ``(B, N, 3)`` metres.
        """
        batch, n, groups = cloud_frames.shape[0], self.num_points, local.shape[0]
        # Per link, the points of a group of clouds are one GEMM: (GROUP, 12) frame rows [R | t]
        # times a (12, 3 n_link) "lift" of the link-frame points, far faster than a gather and
        # a tiny 3 x 3 product per point.
        pose = cloud_frames.reshape(batch, -1, 12)
        if batch < groups * GROUP:
            pose = torch.cat([pose, pose.new_zeros(groups * GROUP - batch, *pose.shape[1:])])
        pose = pose.view(groups, GROUP, -1, 12).permute(2, 0, 1, 3).contiguous()  # (C, G, GROUP, 12)
        lift = local.new_zeros(groups, 12, n, 3)
        for i in range(3):
            lift[:, 4 * i:4 * i + 3, :, i] = local.transpose(1, 2)
            lift[:, 4 * i + 3, :, i] = 1.0
        lift = lift.view(groups, 12, 3 * n)
        out = local.new_empty(groups, GROUP, 3 * n)
        for c, a, b in self._segments:
            out[..., 3 * a:3 * b] = torch.bmm(pose[c], lift[..., 3 * a:3 * b])
        return out.view(groups * GROUP, n, 3)[:batch]


def _candidates(g: Gripper, s: SurfaceSamples, kind: CloudKind) -> list[np.ndarray]:
    """Per cloud link, the indices of the surface samples this kind may use."""
    per_link = [np.flatnonzero(s.link == c) for c in range(len(g.cloud_links))]
    if kind is CloudKind.DENSE:
        return per_link
    inward = _inward(g, s)
    if kind is CloudKind.HANDPRINT:
        return [idx[inward[idx]] for idx in per_link]
    centres = cluster_centres(g, s, inward)
    radius = g.manifest.clouds.cluster_ratio * g.radius.numpy()
    return [idx[np.linalg.norm(s.points[idx] - centres[c], axis=1) <= radius[c]] for c, idx in enumerate(per_link)]


def cluster_centres(g: Gripper, s: SurfaceSamples, inward: np.ndarray | None = None) -> np.ndarray:
    """``(C, 3)`` cluster centres (link frames, metres): per link, the inward-facing surface
    sample nearest the link's keypoint (any sample if none faces inward)."""
    if inward is None:
        inward = _inward(g, s)
    out = []
    for c in range(len(g.cloud_links)):
        idx = np.flatnonzero(s.link == c)
        inner = idx[inward[idx]] if inward[idx].any() else idx
        kp = g.keypoints_local[c].numpy()
        out.append(s.points[inner[np.linalg.norm(s.points[inner] - kp, axis=1).argmin()]])
    return np.stack(out)


def _inward(g: Gripper, s: SurfaceSamples) -> np.ndarray:
    """``(S,)`` bool: the sample's normal at q = 0 passes the Handprint rule."""
    rot = g.cloud_frames(g.q_zero[None])[0, :, :, :3].numpy()  # (C, 3, 3)
    facing = np.einsum("sij,sj->si", rot[s.link], s.normals)
    return (facing * g.handprint_dirs.numpy()[s.link]).sum(-1) > g.manifest.handprint.threshold


def _allocate(g: Gripper, s: SurfaceSamples, candidates: list[np.ndarray], kind: CloudKind, n: int) -> np.ndarray:
    """Slots per cloud link: even for clusters, else in proportion to the usable area."""
    sizes = np.array([len(c) for c in candidates], dtype=float)
    if kind is CloudKind.CLUSTER:
        weight = (sizes > 0).astype(float)
    else:
        per_link = np.bincount(s.link, minlength=len(candidates))
        weight = s.area * sizes / np.maximum(per_link, 1)
    if weight.sum() == 0:
        raise GripperError(f"no surface sample qualifies for the {kind.value} cloud; check 'palm.normal', "
                           f"'handprint' and 'clouds.cluster_ratio'", file=g.manifest_file)
    share = n * weight / weight.sum()
    slots = np.floor(share).astype(int)
    slots[np.argsort(slots - share)[: n - slots.sum()]] += 1  # largest remainders
    return slots
