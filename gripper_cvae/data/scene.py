"""What surrounds the hand in a real cloud: a depth camera placed around it, a grasped object, a table.

:class:`~gripper_cvae.data.sensor.Sensor` uses these pieces, batched and seeded:

* :func:`camera_directions`: where the camera is, as a unit direction from the hand (root frame),
  uniform on the sphere or within a cone around a chosen direction;
* :func:`camera_frames`: the camera's frame looking at the hand from that direction and a
  distance, with a random roll about its optical axis: ``(B, 4, 4)`` root -> camera, the root
  frame's pose in the camera's frame;
* :func:`object_points`: points on a sphere, cylinder or box sized and placed in the grasp
  region (between the fingertips);
* :func:`table_points`: points on a square patch of plane beneath the hand and the object, on
  the side the camera sees.

Random rotations are pytorch-kinematics' ``quaternion_to_matrix`` of normalised Gaussian
quaternions (uniform over SO(3)), drawn from the caller's generator so that a batch is a pure
function of its seed.

>>> import torch
>>> gen = torch.Generator().manual_seed(0)
>>> d = camera_directions(4, gen, toward=(1.0, 0.0, 0.0), cone_degrees=30.0)
>>> bool((d @ torch.tensor([1.0, 0.0, 0.0]) >= torch.cos(torch.deg2rad(torch.tensor(30.0))) - 1e-6).all())
True
>>> pose = camera_frames(torch.zeros(4, 3), d, torch.full((4,), 0.5), gen)
>>> (pose[:, :3, :3] @ d[..., None]).squeeze(-1)[0].round(decimals=4)     # the hand seen along -z
tensor([ 0.,  0., -1.])
"""

from __future__ import annotations

import math

import torch
from pytorch_kinematics.transforms import quaternion_to_matrix

SHAPES = ("sphere", "cylinder", "box")


def random_rotations(b: int, generator: torch.Generator | None, like: torch.Tensor) -> torch.Tensor:
    """``(B, 3, 3)`` rotations uniform over SO(3)."""
    q = torch.randn(b, 4, generator=generator, device=like.device, dtype=like.dtype)
    return quaternion_to_matrix(q / q.norm(dim=-1, keepdim=True).clamp_min(1e-9))


def _rand(*shape, generator, like) -> torch.Tensor:
    return torch.rand(*shape, generator=generator, device=like.device, dtype=like.dtype)


def _basis(d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Two unit vectors ``(B, 3)`` that complete unit vectors ``d`` ``(B, 3)`` to a right-handed frame."""
    helper = torch.where(d[:, :1].abs() < 0.9, d.new_tensor([1.0, 0.0, 0.0]), d.new_tensor([0.0, 1.0, 0.0]))
    u = torch.linalg.cross(d, helper)
    u = u / u.norm(dim=-1, keepdim=True)
    return u, torch.linalg.cross(d, u)


def camera_directions(b: int, generator: torch.Generator | None, toward=(1.0, 0.0, 0.0),
                      cone_degrees: float = 180.0, like: torch.Tensor | None = None) -> torch.Tensor:
    """``(B, 3)`` unit directions from the hand to the camera, uniform on the spherical cap of
    half-angle ``cone_degrees`` around ``toward`` (root frame; 180: the whole sphere)."""
    like = torch.zeros(()) if like is None else like
    axis = torch.as_tensor(toward, dtype=like.dtype, device=like.device)
    axis = (axis / axis.norm().clamp_min(1e-9)).expand(b, 3)
    cos_max = math.cos(math.radians(min(max(cone_degrees, 0.0), 180.0)))
    cos = 1 - _rand(b, generator=generator, like=like) * (1 - cos_max)  # uniform in solid angle
    sin = (1 - cos ** 2).clamp_min(0).sqrt()
    phi = _rand(b, generator=generator, like=like) * (2 * math.pi)
    u, v = _basis(axis)
    return cos[:, None] * axis + sin[:, None] * (phi.cos()[:, None] * u + phi.sin()[:, None] * v)


def camera_frames(centre: torch.Tensor, direction: torch.Tensor, distance: torch.Tensor,
                  generator: torch.Generator | None) -> torch.Tensor:
    """``(B, 4, 4)`` root -> camera transforms: a camera at ``centre + distance * direction`` whose
    optical axis (+z) points at ``centre`` (``(B, 3)`` metres), rolled at random about that axis.
    It is also the pose of the root frame in the camera's frame."""
    b = len(direction)
    z = -direction
    u, v = _basis(z)
    roll = _rand(b, generator=generator, like=direction)[:, None] * (2 * math.pi)
    x = roll.cos() * u + roll.sin() * v
    y = torch.linalg.cross(z, x)
    rotation = torch.stack([x, y, z], 1)  # rows: the camera's axes in the root frame
    position = centre + distance[:, None] * direction
    pose = torch.eye(4, dtype=direction.dtype, device=direction.device).repeat(b, 1, 1)
    pose[:, :3, :3] = rotation
    pose[:, :3, 3] = -(rotation @ position[..., None]).squeeze(-1)
    return pose


def object_points(centre: torch.Tensor, size: torch.Tensor, m: int, shape: str,
                  generator: torch.Generator | None) -> torch.Tensor:
    """``(B, M, 3)`` points area-uniform on one object per cloud, in the root frame.

    Args:
        centre: ``(B, 3)`` the object's centre (metres).
        size: ``(B,)`` its radius or half-extent scale (metres): a sphere of radius ``size``, a
            cylinder of radius 0.5-1 ``size`` and half-height 1-2 ``size``, or a box of
            half-extents 0.5-1 ``size``, each in a random orientation.
        m: points per object.
        shape: one of :data:`SHAPES`, or ``any`` (one of them at random per cloud).
    """
    b, like = len(centre), centre
    gauss = torch.randn(b, m, 3, generator=generator, device=like.device, dtype=like.dtype)
    sphere = gauss / gauss.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    # cylinder along z, radius r, half-height h: side or caps by area
    r = 0.5 + 0.5 * _rand(b, 1, generator=generator, like=like)
    h = 1.0 + _rand(b, 1, generator=generator, like=like)
    angle = _rand(b, m, generator=generator, like=like) * (2 * math.pi)
    pick, s = _rand(b, m, generator=generator, like=like), _rand(b, m, generator=generator, like=like)
    side_share = h / (h + r)  # side area 4 pi r h against caps 2 pi r^2
    on_side = pick < side_share
    rho = torch.where(on_side, r, r * s.sqrt())
    zc = torch.where(on_side, h * (2 * s - 1), h * torch.where(pick < (1 + side_share) / 2, 1.0, -1.0))
    cylinder = torch.stack([rho * angle.cos(), rho * angle.sin(), zc], -1)
    # box of half-extents e: a face by area, a sign, two uniform coordinates
    e = 0.5 + 0.5 * _rand(b, 1, 3, generator=generator, like=like)
    face_area = torch.stack([e[..., 1] * e[..., 2], e[..., 0] * e[..., 2], e[..., 0] * e[..., 1]], -1)  # (B, 1, 3)
    cumulative = (face_area / face_area.sum(-1, keepdim=True)).cumsum(-1)
    axis = (pick[..., None] > cumulative[..., :2]).sum(-1)  # (B, M) in 0..2
    box = (2 * _rand(b, m, 3, generator=generator, like=like) - 1) * e
    sign = torch.where(s < 0.5, -1.0, 1.0)
    box = box.scatter(-1, axis[..., None], (sign * e.expand(b, m, 3).gather(-1, axis[..., None]).squeeze(-1))[..., None])
    shapes = torch.stack([sphere, cylinder, box], 1)  # (B, 3, M, 3)
    if shape == "any":
        kind = (_rand(b, generator=generator, like=like) * len(SHAPES)).long().clamp_max(len(SHAPES) - 1)
    else:
        kind = torch.full((b,), SHAPES.index(shape), device=like.device)
    local = shapes[torch.arange(b, device=like.device), kind]
    rotation = random_rotations(b, generator, like)
    return centre[:, None] + size[:, None, None] * (local @ rotation.transpose(1, 2))


def table_points(points: torch.Tensor, direction: torch.Tensor, m: int, generator: torch.Generator | None,
                 tilt_degrees: tuple[float, float] = (30.0, 75.0), gap: float = 0.02,
                 half_width: float | None = None) -> torch.Tensor:
    """``(B, M, 3)`` points on a table beneath ``points`` ``(B, P, 3)`` (the hand and its object).

    The table's normal makes an angle within ``tilt_degrees`` with the camera's ``direction``
    ``(B, 3)`` (the camera sees its top, obliquely); the plane lies 0 to ``gap`` metres below
    the lowest of ``points`` along that normal; the patch is a square as wide as the points'
    bounding-box diagonal, centred under them (what a crop around the hand holds of the table),
    or ``2 * half_width`` metres wide (a table that fills the camera's crop).
    """
    b, like = len(points), points
    lo, hi = (math.cos(math.radians(t)) for t in tilt_degrees)
    cos = hi + (lo - hi) * _rand(b, generator=generator, like=like)
    sin = (1 - cos ** 2).clamp_min(0).sqrt()
    phi = _rand(b, generator=generator, like=like) * (2 * math.pi)
    u, v = _basis(direction)
    normal = cos[:, None] * direction + sin[:, None] * (phi.cos()[:, None] * u + phi.sin()[:, None] * v)
    height = (points * normal[:, None]).sum(-1).amin(1) - gap * _rand(b, generator=generator, like=like)  # (B,)
    centre = points.mean(1)
    centre = centre - ((centre * normal).sum(-1) - height)[:, None] * normal  # its foot on the plane
    half = 0.5 * (points.amax(1) - points.amin(1)).norm(dim=-1) if half_width is None else \
        points.new_full((b,), half_width)  # (B,)
    e1, e2 = _basis(normal)
    ab = (2 * _rand(b, m, 2, generator=generator, like=like) - 1) * half[:, None, None]
    return centre[:, None] + ab[..., :1] * e1[:, None] + ab[..., 1:] * e2[:, None]
