"""A depth camera that ray-casts the gripper's own meshes: one view as a real camera returns it.

:class:`~gripper_cvae.data.sensor.Sensor` makes a view fast, from surface samples and a point
z-buffer, for training. :class:`DepthCamera` makes it the way a depth camera (or another project's
renderer) does: one ray per pixel of a pinhole image, the first surface it hits, so that only the
side facing the camera is seen, however densely, with no sample of the hidden side leaking
through. It is the reference the fast sensor is measured against (``benchmarks/one_view.py
--renderer raycast``) and too slow to feed training (milliseconds a view; trimesh's ray queries,
on Intel's Embree through ``embreex`` where it is installed, else trimesh's numpy intersector).

The camera sits at the origin of its frame looking along ``+z`` (``x`` right, ``y`` down), as
:func:`~gripper_cvae.data.scene.camera_frames` places it; the points come back in that frame,
with range noise along each ray growing with the square of the depth, as the sensor's.
A grasped object (sphere, cylinder or box, between the fingertips) and a table under the hand
can be added as meshes (:meth:`DepthCamera.scene_meshes`); which points are the hand's is returned.

>>> from gripper_cvae.gripper.gripper import load_gripper
>>> camera = DepthCamera(load_gripper("allegro"), width=64, height=48)
>>> view = camera.render(torch.zeros(16), camera.look_at(torch.zeros(16), torch.tensor([0.0, 0.0, 1.0]), 0.5))
>>> view["points"].shape[1], bool(view["hand"].all()), 0.3 < float(view["points"][:, 2].mean()) < 0.6
(3, True, True)
"""

from __future__ import annotations

import math

import numpy as np
import torch
import trimesh

from ..gripper.gripper import Gripper
from .scene import SHAPES, camera_frames, random_rotations


class MeshOcclusion:
    """Which of a hand's surface points a camera sees past the hand's own meshes, exactly: the ray from
    the camera to each point is cast against every link's mesh in that link's frame (each link's ray
    structure built once), and a point is hidden when a face lies on its ray more than ``tolerance``
    metres before it. A point z-buffer over surface samples lets hidden surface through its holes or
    hides slanted surface that a camera sees (``benchmarks/sensor_vs_raycast.py``); this does neither.
    :class:`~gripper_cvae.data.sensor.Sensor` uses it with ``occlusion: mesh``.

    >>> from gripper_cvae.gripper.gripper import load_gripper
    >>> g = load_gripper("allegro")
    >>> q = torch.zeros(1, 16)
    >>> frames = g.cloud_frames(q)
    >>> points = torch.stack([frames[0, 0, :, 3], frames[0, 0, :, 3]])[None]   # the palm link's origin, twice
    >>> MeshOcclusion(g)(points, frames, torch.tensor([[0.0, 0.0, 1.0]])).tolist()   # inside the palm: hidden
    [[False, False]]
    """

    def __init__(self, gripper: Gripper, tolerance: float = 1e-3):
        self.meshes = [gripper.meshes[name] for name in gripper.cloud_links]
        self.tolerance = tolerance

    def __call__(self, points: torch.Tensor, frames: torch.Tensor, origin: torch.Tensor,
                 candidates: torch.Tensor | None = None) -> torch.Tensor:
        """``points`` ``(B, N, 3)`` metres and ``frames`` ``(B, C, 3, 4)`` (the cloud links'), both in the
        root frame, the camera at ``origin`` ``(B, 3)`` in it -> ``(B, N)`` bool: seen. Only the points of
        ``candidates`` ``(B, N)`` (default all) cast rays; the others are not seen."""
        b, n, _ = points.shape
        view, which = torch.nonzero(torch.ones(b, n, dtype=torch.bool) if candidates is None else candidates.cpu(),
                                    as_tuple=True)  # (R,) each ray's view and point
        ray = (points - origin[:, None]).double().cpu()  # (B, N, 3): every point, then the candidates' rows
        length = ray.norm(dim=-1)
        direction = ray / length[..., None].clamp_min(1e-12)
        length = length[view, which].numpy()
        hidden = torch.zeros(len(view), dtype=torch.bool)
        for c, mesh in enumerate(self.meshes):
            rotation, shift = frames[:, c, :, :3].double().cpu(), frames[:, c, :, 3].double().cpu()
            start = ((origin.double().cpu() - shift)[:, None] @ rotation)[view, 0].numpy()  # R^T (o - t), link frame
            towards = (direction @ rotation)[view, which].numpy()
            where, rays, _ = mesh.ray.intersects_location(start, towards, multiple_hits=False)
            if len(rays):
                before = np.linalg.norm(where - start[rays], axis=1) < length[rays] - self.tolerance
                hidden[torch.from_numpy(rays[before])] = True
        seen = torch.zeros(b, n, dtype=torch.bool)
        seen[view, which] = ~hidden
        return seen.to(points.device)


class DepthCamera:
    """A pinhole depth camera ray-casting the gripper's meshes at given joints (module docstring).

    Args:
        gripper: the gripper.
        width, height: the image in pixels; one ray per pixel.
        fov_degrees: the horizontal field of view (degrees).
        range_noise_mm: Gaussian noise along each ray, this many mm at 0.5 m, growing with the
            square of the depth.
    """

    def __init__(self, gripper: Gripper, width: int = 320, height: int = 240, fov_degrees: float = 60.0,
                 range_noise_mm: float = 1.0):
        self.gripper, self.width, self.height = gripper, width, height
        self.range_noise_mm = range_noise_mm
        self.meshes = [gripper.meshes[name] for name in gripper.cloud_links]
        focal = (width / 2) / math.tan(math.radians(fov_degrees) / 2)
        u, v = np.meshgrid(np.arange(width) + 0.5 - width / 2, np.arange(height) + 0.5 - height / 2)
        rays = np.stack([u / focal, v / focal, np.ones_like(u)], -1).reshape(-1, 3)
        self.rays = rays / np.linalg.norm(rays, axis=-1, keepdims=True)  # (H W, 3) unit, camera frame

    def look_at(self, joints: torch.Tensor, direction: torch.Tensor, distance: float,
                generator: torch.Generator | None = None) -> torch.Tensor:
        """``(4, 4)`` root -> camera: a camera ``distance`` metres from the hand's centre (its meshes'
        bounding box at ``joints``) along the root-frame unit ``direction``, looking at it, rolled at random."""
        centre = torch.as_tensor(self.hand_mesh(joints).bounds.mean(0), dtype=torch.float32)
        return camera_frames(centre[None], direction[None].float(), torch.tensor([distance]), generator)[0]

    def hand_mesh(self, joints: torch.Tensor) -> trimesh.Trimesh:
        """The gripper's meshes at ``joints`` ``(J,)`` radians, in its root frame, as one mesh."""
        frames = np.tile(np.eye(4), (len(self.meshes), 1, 1))
        frames[:, :3] = self.gripper.cloud_frames(joints[None].float())[0].double().numpy()  # (C, 3, 4)
        return trimesh.util.concatenate([m.copy().apply_transform(f) for m, f in zip(self.meshes, frames)])

    def scene_meshes(self, joints: torch.Tensor, generator: torch.Generator, shape: str = "any",
                     size: tuple[float, float] = (0.5, 1.0), table_half_width: float = 0.3,
                     direction: torch.Tensor | None = None) -> list[trimesh.Trimesh]:
        """A grasped object and a table in the root frame, as the sensor places them
        (:func:`~gripper_cvae.data.scene.object_points`, :func:`~gripper_cvae.data.scene.table_points`):
        the object centred between the fingertips, sized ``size`` x the tips' mean distance from that
        centre; the table a ``2 table_half_width`` square slab under the hand and the object, its top
        facing within 30-75 degrees of ``direction`` (the camera's, from the hand; default: up the z axis)."""
        centre, spread = (x[0] for x in self.gripper.grasp_region(self.gripper.cloud_frames(joints[None].float())))
        scale = float(spread) * (size[0] + (size[1] - size[0]) * float(torch.rand((), generator=generator)))
        kind = SHAPES[int(torch.randint(len(SHAPES), (), generator=generator))] if shape == "any" else shape
        r = lambda lo, hi: lo + (hi - lo) * float(torch.rand((), generator=generator))  # noqa: E731
        if kind == "sphere":
            thing = trimesh.creation.icosphere(subdivisions=3, radius=scale)
        elif kind == "cylinder":
            thing = trimesh.creation.cylinder(radius=scale * r(0.5, 1.0), height=2 * scale * r(1.0, 2.0), sections=32)
        else:
            thing = trimesh.creation.box(extents=2 * scale * np.array([r(0.5, 1.0) for _ in range(3)]))
        pose = np.eye(4)
        pose[:3, :3] = random_rotations(1, generator, torch.zeros(()))[0].double().numpy()
        pose[:3, 3] = centre.double().numpy()
        thing.apply_transform(pose)
        hand = self.hand_mesh(joints)
        up = np.array([0.0, 0.0, 1.0]) if direction is None else direction.double().numpy()
        tilt = math.radians(r(30.0, 75.0))
        side = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
        side /= np.linalg.norm(side)
        normal = math.cos(tilt) * up + math.sin(tilt) * trimesh.transformations.rotation_matrix(
            r(0, 2 * math.pi), up)[:3, :3] @ side
        both = np.concatenate([hand.vertices, thing.vertices])
        height = (both @ normal).min() - r(0.0, 0.02)
        foot = both.mean(0) - ((both.mean(0) @ normal) - height) * normal
        table = trimesh.creation.box(extents=[2 * table_half_width, 2 * table_half_width, 0.02])
        align = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], normal)
        align[:3, 3] = foot - 0.01 * normal  # its top face on the plane
        table.apply_transform(align)
        return [thing, table]

    def render(self, joints: torch.Tensor, camera: torch.Tensor, others: list[trimesh.Trimesh] = (),
               generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        """One view of the hand at ``joints`` ``(J,)`` radians from ``camera`` ``(4, 4)`` (root -> camera).

        Args:
            others: meshes in the root frame that the camera sees too (an object, a table).
            generator: the range noise's random stream.

        Returns:
            ``points`` ``(P, 3)`` metres in the camera's frame, one per pixel whose ray hits a surface;
            ``hand`` ``(P,)`` bool, the points on the gripper; ``part`` ``(P,)`` which mesh each point is
            on (0 the gripper, ``i`` ``others[i - 1]``); ``pose`` ``(4, 4)``, ``camera``.
        """
        hand = self.hand_mesh(joints)
        parts = [hand, *others]
        scene = trimesh.util.concatenate(parts) if len(parts) > 1 else hand
        scene.apply_transform(camera.double().numpy())
        origins = np.zeros_like(self.rays)
        where, ray, face = scene.ray.intersects_location(origins, self.rays, multiple_hits=False)
        points = torch.as_tensor(where, dtype=torch.float32)
        ends = np.cumsum([len(m.faces) for m in parts])  # each part's faces follow the one before's
        part = torch.as_tensor(np.searchsorted(ends, face, side="right"))
        if self.range_noise_mm and len(points):
            depth = points.norm(dim=-1, keepdim=True)
            sigma = self.range_noise_mm * 1e-3 * (depth / 0.5) ** 2
            points = points + points / depth * sigma * torch.randn(depth.shape, generator=generator)
        return {"points": points, "hand": part == 0, "part": part, "pose": camera.float()}
