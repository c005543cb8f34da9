"""Sensor-like clouds: what a depth camera does to the perfect clouds of the samplers.

:class:`Sensor` corrupts ``(B, N, 3)`` clouds in one batched pass, in the order a camera
would: a single view (only the points a camera sees), random dropout, Gaussian noise and
outliers. Points that are removed are replaced by copies of kept ones, so every cloud keeps
its ``N`` points and batches stack; the PointNet's max over points is blind to repeats.

The view test is a depth render of the points themselves: an orthographic camera from a
random direction per cloud, each point's depth spread over 3 x 3 pixels of ``pixel_mm``, and a
point kept when it lies within ``depth_tolerance_mm`` of the nearest depth in its pixel. The
back of a finger, two centimetres behind its front, is hidden; points a few millimetres apart
on one face are not.

>>> import torch
>>> s = Sensor(noise_mm=1.0, dropout=0.5, view=True)
>>> s.label
'view, dropout 50%, noise 1 mm'
>>> s(torch.rand(2, 64, 3) * 0.1, torch.Generator().manual_seed(0)).shape
torch.Size([2, 64, 3])
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

from ..errors import GripperError


@dataclass
class Sensor:
    """Corruptions of a cloud; all off by default.

    Args:
        noise_mm: standard deviation of Gaussian noise on every coordinate (mm).
        dropout: share of the points removed at random, in [0, 1).
        outliers: share of the points replaced by uniform points in the cloud's bounding box
            grown by ``outlier_margin_mm`` on every side, in [0, 1).
        outlier_margin_mm: see ``outliers`` (mm).
        view: keep only the points seen from one random direction per cloud.
        pixel_mm: pixel size of the view's depth test (mm).
        depth_tolerance_mm: a point behind the nearest depth of its pixel by more than this is hidden (mm).
    """

    noise_mm: float = 0.0
    dropout: float = 0.0
    outliers: float = 0.0
    outlier_margin_mm: float = 20.0
    view: bool = False
    pixel_mm: float = 4.0
    depth_tolerance_mm: float = 6.0

    def __post_init__(self) -> None:
        for name in ("dropout", "outliers"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise GripperError(f"sensor.{name} must be in [0, 1), got {value}")
        for name in ("noise_mm", "outlier_margin_mm"):
            if getattr(self, name) < 0:
                raise GripperError(f"sensor.{name} must be >= 0 (mm), got {getattr(self, name)}")
        for name in ("pixel_mm", "depth_tolerance_mm"):
            if getattr(self, name) <= 0:
                raise GripperError(f"sensor.{name} must be > 0 (mm), got {getattr(self, name)}")

    @property
    def active(self) -> bool:
        """Whether the sensor changes clouds at all."""
        return bool(self.view or self.dropout or self.noise_mm or self.outliers)

    @property
    def label(self) -> str:
        """A short description, e.g. ``view, noise 1 mm`` (``perfect`` when inactive)."""
        parts = (["view"] if self.view else []) + ([f"dropout {self.dropout:.0%}"] if self.dropout else []) \
            + ([f"noise {self.noise_mm:g} mm"] if self.noise_mm else []) \
            + ([f"outliers {self.outliers:.0%}"] if self.outliers else [])
        return ", ".join(parts) or "perfect"

    def to_dict(self) -> dict:
        return asdict(self)

    def __call__(self, points: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """``(B, N, 3)`` metres -> ``(B, N, 3)`` metres, corrupted (the input is not changed)."""
        if not self.active:
            return points
        b, n, _ = points.shape
        keep = torch.ones(b, n, dtype=torch.bool, device=points.device)
        if self.view:
            keep &= visible_from(points, _random_directions(b, generator, points), self.pixel_mm * 1e-3,
                                 self.depth_tolerance_mm * 1e-3)
        if self.dropout:
            keep &= torch.rand(b, n, generator=generator, device=points.device) >= self.dropout
        out = refill(points, keep, generator)
        if self.noise_mm:
            out = out + torch.randn(out.shape, generator=generator, device=out.device) * (self.noise_mm * 1e-3)
        if self.outliers:
            margin = self.outlier_margin_mm * 1e-3
            lo, hi = out.amin(1, keepdim=True) - margin, out.amax(1, keepdim=True) + margin
            uniform = lo + (hi - lo) * torch.rand(out.shape, generator=generator, device=out.device)
            swap = torch.rand(b, n, 1, generator=generator, device=out.device) < self.outliers
            out = torch.where(swap, uniform, out)
        return out


def _random_directions(b: int, generator: torch.Generator | None, like: torch.Tensor) -> torch.Tensor:
    """``(B, 3)`` unit vectors, uniform on the sphere."""
    d = torch.randn(b, 3, generator=generator, device=like.device, dtype=like.dtype)
    return d / d.norm(dim=-1, keepdim=True).clamp_min(1e-9)


def visible_from(points: torch.Tensor, direction: torch.Tensor, pixel: float, tolerance: float) -> torch.Tensor:
    """Which points an orthographic camera looking from ``direction`` sees.

    Args:
        points: ``(B, N, 3)`` metres.
        direction: ``(B, 3)`` unit vectors from the cloud towards the camera.
        pixel: pixel size (metres); each point covers 3 x 3 pixels of the depth buffer.
        tolerance: depth margin (metres) behind the nearest point of a pixel still counted as seen.

    Returns:
        ``(B, N)`` bool.
    """
    b, n, _ = points.shape
    helper = torch.where(direction[:, :1].abs() < 0.9, points.new_tensor([1.0, 0.0, 0.0]),
                         points.new_tensor([0.0, 1.0, 0.0]))
    u = torch.linalg.cross(direction, helper)
    u = u / u.norm(dim=-1, keepdim=True)
    v = torch.linalg.cross(direction, u)
    centred = points - points.mean(1, keepdim=True)
    depth = -(centred * direction[:, None]).sum(-1)  # (B, N): smaller is nearer the camera
    ix = torch.floor((centred * u[:, None]).sum(-1) / pixel).long()
    iy = torch.floor((centred * v[:, None]).sum(-1) / pixel).long()
    ix, iy = ix - ix.amin(1, keepdim=True), iy - iy.amin(1, keepdim=True)
    side = int(max(ix.max(), iy.max())) + 1
    pixel_of = (torch.arange(b, device=points.device)[:, None] * side * side + iy * side + ix).flatten()
    zbuffer = points.new_full((b * side * side,), float("inf"))
    zbuffer.scatter_reduce_(0, pixel_of, depth.flatten(), reduce="amin")
    # the splat: each pixel takes the nearest depth of its 3 x 3 neighbourhood (a min-pool)
    z = torch.nn.functional.pad(zbuffer.view(b, side, side), (1, 1, 1, 1), value=float("inf"))
    z = torch.minimum(torch.minimum(z[:, :-2], z[:, 1:-1]), z[:, 2:])  # separable: rows, then columns
    z = torch.minimum(torch.minimum(z[..., :-2], z[..., 1:-1]), z[..., 2:])
    nearest = z.flatten()[pixel_of].view(b, n)
    return depth <= nearest + tolerance


def refill(points: torch.Tensor, keep: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """Replace the points not kept by copies of random kept points of the same cloud.

    Args:
        points: ``(B, N, 3)``.
        keep: ``(B, N)`` bool; a cloud with no kept point keeps its first one.

    Returns:
        ``(B, N, 3)``.
    """
    b, n = keep.shape
    keep = keep.clone()
    keep[~keep.any(1), 0] = True
    kept_first = torch.argsort((~keep).to(torch.int8), dim=1, stable=True)  # kept indices lead each row
    count = keep.sum(1, keepdim=True)
    pick = (torch.rand(b, n, generator=generator, device=points.device) * count).long().clamp_max(count - 1)
    source = torch.where(keep, torch.arange(n, device=points.device).expand(b, n), kept_first.gather(1, pick))
    return points.gather(1, source[..., None].expand(-1, -1, 3))
