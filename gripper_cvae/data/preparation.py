"""Scene preparation: a depth camera's cloud made into what a model reads, each step reported.

A camera sees the hand from one side, the grasped object in it and the table under it, often
tens of thousands of points. :class:`ScenePreparation` runs, in order and each only when set:

1. ``crop``: keep the points inside a box in the cloud's frame (the workspace);
2. ``voxel_mm``: a voxel grid: one point (the mean) per occupied voxel, so that a 50,000-point
   cloud costs what a few thousand do;
3. ``plane_mm``: the dominant plane (the table) found by RANSAC, batched over hypotheses in torch,
   refitted by least squares on its inliers, and its points removed when it is a table: at least
   ``plane_share`` of the points and wider than ``plane_extent_m`` (a palm is a plane too, but a
   hand's width across, so it stays);
4. ``outlier_std``: statistical outlier removal: a point whose mean distance to its
   ``outlier_neighbours`` nearest points exceeds the cloud's mean by ``outlier_std`` standard
   deviations is removed (stray returns, flying pixels).

Every step reports how many points it removed (:attr:`Prepared.removed`); a cloud with too few
points left is a :class:`~gripper_cvae.errors.GripperError` that says what each step took.
The input checks then judge what is left (:class:`~gripper_cvae.data.input_checks.InputRange`).

>>> import torch
>>> g = torch.Generator().manual_seed(0)
>>> table = torch.cat([torch.rand(3000, 2, generator=g) * 0.6 - 0.3, torch.zeros(3000, 1)], 1)
>>> ball = torch.nn.functional.normalize(torch.randn(800, 3, generator=g), dim=1) * 0.04 + torch.tensor([0, 0, 0.06])
>>> prepared = ScenePreparation(voxel_mm=2, plane_mm=4)(torch.cat([table, ball]))
>>> prepared.removed["plane"] > 2000, len(prepared.points) > 700
(True, True)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import torch

from ..errors import GripperError

STEPS = ("crop", "voxel", "plane", "outliers")
"""The steps in the order they run: the keys of :attr:`Prepared.removed`."""

MIN_POINTS = 32
"""A prepared cloud keeps at least this many points, or it is refused."""


@dataclass
class Prepared:
    """A prepared cloud: ``points`` ``(P', 3)`` metres and how many points each step removed."""

    points: torch.Tensor
    removed: dict[str, int] = field(default_factory=dict)
    plane: torch.Tensor | None = None
    """``(4,)``: the removed plane ``n . x + d = 0`` (unit ``n``), or ``None`` where none was removed."""


@dataclass
class ScenePreparation:
    """What is done to a camera's cloud before the model reads it (module docstring); all off by default.

    Args:
        crop: ``[xmin, ymin, zmin, xmax, ymax, zmax]``, metres in the cloud's frame: the points kept.
        voxel_mm: the voxel grid's edge (mm; 0: off).
        plane_mm: RANSAC's inlier distance from the plane (mm; 0: no plane removal).
        plane_share: a plane is removed only if it holds at least this share of the points.
        plane_extent_m: ... and if its inliers span more than this (metres, the diagonal of their
            extent in the plane): a table, not a palm.
        plane_hypotheses: planes RANSAC scores, in one batch.
        outlier_std: statistical outlier removal's threshold (standard deviations; 0: off).
        outlier_neighbours: neighbours whose mean distance it judges.
        seed: RANSAC's random stream (the same cloud is always prepared the same way).
    """

    crop: tuple[float, float, float, float, float, float] | None = None
    voxel_mm: float = 0.0
    plane_mm: float = 0.0
    plane_share: float = 0.1
    plane_extent_m: float = 0.25
    plane_hypotheses: int = 256
    outlier_std: float = 0.0
    outlier_neighbours: int = 16
    seed: int = 0

    def __post_init__(self):
        if self.crop is not None:
            self.crop = tuple(float(v) for v in self.crop)
            if len(self.crop) != 6 or any(lo >= hi for lo, hi in zip(self.crop[:3], self.crop[3:])):
                raise GripperError(f"scene.crop must be [xmin, ymin, zmin, xmax, ymax, zmax] with each min below "
                                   f"its max (metres), got {list(self.crop)}")
        for name in ("voxel_mm", "plane_mm", "outlier_std", "plane_extent_m"):
            if getattr(self, name) < 0:
                raise GripperError(f"scene.{name} must be 0 (off) or more, got {getattr(self, name)}")
        if not 0 < self.plane_share <= 1:
            raise GripperError(f"scene.plane_share must be in (0, 1], got {self.plane_share}")
        if self.plane_hypotheses < 1 or self.outlier_neighbours < 1:
            raise GripperError(f"scene.plane_hypotheses and scene.outlier_neighbours must be at least 1, got "
                               f"{self.plane_hypotheses} and {self.outlier_neighbours}")

    @property
    def active(self) -> bool:
        """Whether any step is on."""
        return self.crop is not None or bool(self.voxel_mm or self.plane_mm or self.outlier_std)

    def to_dict(self) -> dict:
        return asdict(self)

    def prepare(self, frame):
        """A :class:`~gripper_cvae.data.cloud_files.Frame` prepared: its points, and what each step removed
        in its ``removed`` (the frame itself when no step is on)."""
        if not self.active:
            return frame
        prepared = self(frame.points, frame.label)
        return replace(frame, points=prepared.points, removed=prepared.removed)

    def __call__(self, points: torch.Tensor, label: str = "the cloud") -> Prepared:
        """``(P, 3)`` finite metres in the cloud's frame -> the :class:`Prepared` cloud; ``label`` names it
        in the error raised when fewer than :data:`MIN_POINTS` points are left."""
        points = torch.as_tensor(points, dtype=torch.float32)
        removed, plane = {}, None

        def keep(step: str, mask: torch.Tensor) -> None:
            nonlocal points
            removed[step] = int((~mask).sum())
            points = points[mask]

        if self.crop is not None:
            lo, hi = points.new_tensor(self.crop[:3]), points.new_tensor(self.crop[3:])
            keep("crop", ((points >= lo) & (points <= hi)).all(-1))
        if self.voxel_mm and len(points):
            before = len(points)
            points = voxel_grid(points, self.voxel_mm / 1000)
            removed["voxel"] = before - len(points)
        if self.plane_mm and len(points) >= 3:
            generator = torch.Generator().manual_seed(self.seed)
            plane, inliers = dominant_plane(points, self.plane_mm / 1000, self.plane_hypotheses, generator)
            table = inliers.float().mean() >= self.plane_share
            if table and plane_extent(points[inliers], plane) > self.plane_extent_m:
                keep("plane", ~inliers)
            else:
                removed["plane"], plane = 0, None
        if self.outlier_std and len(points) > self.outlier_neighbours:
            keep("outliers", ~statistical_outliers(points, self.outlier_neighbours, self.outlier_std))
        if len(points) < MIN_POINTS:
            what = ", ".join(f"{step} {n}" for step, n in removed.items()) or "nothing"
            raise GripperError(f"{label}: {len(points)} points are left after scene preparation (removed: {what}), "
                               f"fewer than the {MIN_POINTS} a hand needs; loosen --data.scene.* or check the crop")
        return Prepared(points, removed, plane)


def voxel_grid(points: torch.Tensor, size: float) -> torch.Tensor:
    """``(P, 3)`` metres -> ``(V, 3)``: the mean of the points in each occupied voxel of edge ``size``."""
    cells = torch.floor(points / size).long()
    cells = cells - cells.amin(0)
    span = cells.amax(0) + 1
    # one integer per voxel (row-major), so that unique sorts numbers, not rows: 6x faster at 50,000 points
    key = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
    _, inverse = torch.unique(key, return_inverse=True)
    count = torch.zeros(int(inverse.max()) + 1, dtype=points.dtype)
    count.index_add_(0, inverse, torch.ones_like(points[:, 0]))
    total = torch.zeros(len(count), 3, dtype=points.dtype).index_add_(0, inverse, points)
    return total / count[:, None]


SCORED_POINTS = 4096
"""RANSAC scores its hypotheses on at most this many of the points (a random subset); the chosen plane's
inliers are then found among all of them."""


def dominant_plane(points: torch.Tensor, distance: float, hypotheses: int = 256,
                   generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """RANSAC: the plane through three points that most points lie within ``distance`` of, over
    ``hypotheses`` random triples scored in one batch on :data:`SCORED_POINTS` of the points, refitted
    by least squares to its inliers among all of them.

    Returns:
        ``(4,)`` the plane ``n . x + d = 0`` with a unit ``n``, and ``(P,)`` bool: its inliers.
    """
    scored = points[torch.randperm(len(points), generator=generator)[:SCORED_POINTS]]
    triples = scored[torch.randint(len(scored), (hypotheses, 3), generator=generator)]  # (H, 3, 3)
    normal = torch.linalg.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    length = normal.norm(dim=-1, keepdim=True)
    normal = normal / length.clamp_min(1e-12)
    offset = -(normal * triples[:, 0]).sum(-1)  # (H,)
    score = ((scored @ normal.T + offset).abs() < distance).sum(0) * (length.squeeze(-1) > 1e-9)  # degenerate: 0
    best = int(score.argmax())
    plane = torch.cat([normal[best], offset[best:best + 1]])
    mask = (points @ plane[:3] + plane[3]).abs() < distance
    if mask.sum() >= 3:  # least squares on its inliers, then the inliers of that plane
        plane = refit_plane(points[mask])
        mask = (points @ plane[:3] + plane[3]).abs() < distance
    return plane, mask


def refit_plane(points: torch.Tensor) -> torch.Tensor:
    """``(P, 3)`` -> ``(4,)``: the least-squares plane through them (the centroid, and the direction of
    least spread: the last right singular vector)."""
    centre = points.mean(0)
    normal = torch.linalg.svd(points - centre, full_matrices=False).Vh[-1]
    return torch.cat([normal, -(normal @ centre)[None]])


def plane_extent(points: torch.Tensor, plane: torch.Tensor) -> float:
    """The diagonal of the extent of ``(P, 3)`` points in the plane ``(4,)`` (metres)."""
    normal = plane[:3]
    helper = torch.eye(3)[int(normal.abs().argmin())]
    u = torch.nn.functional.normalize(torch.linalg.cross(normal, helper), dim=0)
    v = torch.linalg.cross(normal, u)
    flat = torch.stack([points @ u, points @ v], -1)
    return float((flat.amax(0) - flat.amin(0)).norm()) if len(points) else 0.0


REFERENCE_POINTS = 2048
"""Statistical outlier removal measures each point's neighbours among at most this many of the points
(an evenly drawn subset): an isolated point is far from every subset's points too, and the cost stays
``P x 2048`` (a 5,000-point cloud: 300 ms among all points on one thread, 30 ms among 2,048)."""


def statistical_outliers(points: torch.Tensor, neighbours: int = 16, std: float = 2.0,
                         chunk: int = 4096) -> torch.Tensor:
    """``(P,)`` bool: the points whose mean distance to their ``neighbours`` nearest (among
    :data:`REFERENCE_POINTS` of the points) exceeds that distance's mean over the cloud by ``std`` standard
    deviations (in chunks of ``chunk`` rows)."""
    reference = points[::max(1, -(-len(points) // REFERENCE_POINTS))]
    k = min(neighbours + 1, len(reference))  # the nearest may be the point itself: dropped
    mean = torch.cat([torch.cdist(points[i:i + chunk], reference).topk(k, largest=False).values[:, 1:].mean(-1)
                      for i in range(0, len(points), chunk)])
    return mean > mean.mean() + std * mean.std()
