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

A scene around the hand (:mod:`gripper_cvae.data.scene`): a grasped ``object`` between the
fingertips and a ``table`` beneath, whose points join the cloud before the view test (they
hide the hand and the hand hides them), so that the cloud holds foreign points in a share
that varies with the view; range noise that grows with the depth (``range_noise_mm`` at
0.5 m, times (depth / 0.5 m) squared, along the camera's ray); and ``camera``: the camera at
``distance_m`` from the hand, looking at it from a direction uniform on the sphere or within
``cone_degrees`` of ``toward``, the cloud given in the camera's frame with the root frame's
pose. :meth:`Sensor.observe` returns the cloud with that pose and which points are the hand's.
``root_frame`` gives the camera's cloud back in the root frame, without the pose: what a root-frame
view reader learns from (the joints of a view, read once an any-frame model has moved it there);
``root_error_deg`` / ``root_error_mm`` move that root frame by a random error within those bounds, as
an any-frame model's estimate of the pose is off before refinement.

``pinhole`` (with ``camera``): the view test is the camera's own, a perspective depth render from
its position: each point's pixel is its direction from the camera (``pixel_mm`` at 0.5 m, so a
pixel covers less of a nearer hand), its depth the distance along the optical axis, and range
noise lies along each point's own ray. A table may then fill the camera's crop
(``table_extent_m``), as it does a real camera's image; scene preparation removes it.

>>> import torch
>>> s = Sensor(noise_mm=1.0, dropout=0.5, view=True)
>>> s.label
'view, dropout 50%, noise 1 mm'
>>> s(torch.rand(2, 64, 3) * 0.1, torch.Generator().manual_seed(0)).shape
torch.Size([2, 64, 3])
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np
import torch

from ..errors import GripperError
from ..transforms import apply_pose, perturb
from .point_clouds import farthest_walk
from .scene import SHAPES, camera_directions, camera_frames, object_points, table_points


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
        oversample: with ``view``: the hand (and the object and table in their shares) is drawn
            this many times as densely as the cloud's ``N`` points for the view test
            (:class:`~gripper_cvae.data.sampling.PairSampler` draws ``oversample x N`` hand points),
            and the ``N`` points given are farthest-point samples of what the camera sees, as the
            predictor resamples a camera's cloud (:func:`farthest_index`); a complete clean cloud is
            thinned the same way. 1: the view keeps random ones of ``N`` drawn points. Denser draws
            let less of the hidden surface through the depth test (``benchmarks/sensor_vs_raycast.py``).
        occlusion: with ``pinhole`` and ``view``: ``zbuffer``, the depth test over the points; or
            ``mesh``: the hand's points the depth test sees are tested again, exactly, against the hand's
            own meshes by ray casting (:class:`~gripper_cvae.data.depth_camera.MeshOcclusion`: no hidden
            surface let through), and against the object's and table's points by the depth test.
        depth_tolerance_mm: a point behind the nearest depth of its pixel by more than this is hidden (mm).
        camera: give clouds in the frame of a camera placed around the hand (its ``+z`` the
            optical axis), with the root frame's pose in it (:meth:`observe`).
        root_frame: with ``camera``: the camera's cloud given back in the root frame, without a pose:
            what a root-frame model reads of a camera's view once an any-frame model has moved it there
            (a view reader, ``Predictor(joint_model=...)`` with ``viewpoint="origin"``).
        root_error_deg, root_error_mm: with ``root_frame``: the root frame the cloud is given back in is
            off by a rotation of a random axis and an angle uniform in ``[0, root_error_deg]`` and a
            shift of random direction and length uniform in ``[0, root_error_mm]``, drawn per cloud, as an
            any-frame model's estimate of the pose is before refinement (a view reader that learns from
            such clouds reads the joints at an estimated pose, not only at the true one).
        pinhole: with ``camera`` and ``view``: the view test is a perspective render from the
            camera's position (:func:`visible_from_camera`), ``pixel_mm`` the pixel's size at
            0.5 m; range noise along each point's ray from the camera.
        fov_degrees: the pinhole's field of view (degrees, each side of a square image): points
            outside it are not seen.
        distance_m: ``[near, far]``: the camera's distance from the hand's centre (metres).
        cone_degrees: the camera's direction from the hand lies within this angle of ``toward``
            (180: anywhere on the sphere).
        toward: root-frame direction the cone is centred on (default: the gripper's inward
            palm normal, the camera looking into the palm).
        range_noise_mm: Gaussian noise along the camera's ray, this many mm at 0.5 m and
            growing with the square of the depth (as stereo and structured-light depth does).
        object: a grasped object in each cloud: ``none``, ``sphere``, ``cylinder``, ``box`` or
            ``any`` (one of the three at random per cloud), centred between the fingertips.
        object_size: ``[low, high]``: the object's size (radius or half-extent scale) as a share
            of the fingertips' mean distance from their centre.
        object_share: object points drawn per hand point before the view test.
        table: a table beneath the hand and the object, its top seen by the camera.
        table_share: table points drawn per hand point before the view test.
        table_extent_m: the table's half-width (metres); 0: half the hand's and object's
            bounding-box diagonal (what a crop around the hand holds of it).
        foreign_share: the share of the corrupted clouds that hold the object and the table,
            drawn per cloud; the others are views of the hand alone (one model learns both).
        table_chance: with ``object`` and ``table``: the share of the clouds holding the object that
            hold the table too, drawn per cloud; the others hold the object alone, as a scene is once
            its table is cut away (:class:`~gripper_cvae.data.preparation.ScenePreparation`'s plane),
            so that a hand mask learns to tell the object from the hand, not only the table.
        share: the share of clouds the view, dropout, noise, range noise, outliers, object and
            table apply to, drawn per cloud; the others stay complete and clean (in the camera's frame with
            ``camera``), so that one model learns both.
    """

    noise_mm: float = 0.0
    dropout: float = 0.0
    outliers: float = 0.0
    outlier_margin_mm: float = 20.0
    view: bool = False
    pixel_mm: float = 4.0
    oversample: int = 1
    occlusion: str = "zbuffer"
    depth_tolerance_mm: float = 6.0
    camera: bool = False
    root_frame: bool = False
    root_error_deg: float = 0.0
    root_error_mm: float = 0.0
    pinhole: bool = False
    fov_degrees: float = 90.0
    distance_m: tuple[float, float] = (0.3, 0.7)
    cone_degrees: float = 180.0
    toward: tuple[float, float, float] | None = None
    range_noise_mm: float = 0.0
    object: str = "none"
    object_size: tuple[float, float] = (0.5, 1.0)
    object_share: float = 0.5
    table: bool = False
    table_share: float = 0.5
    table_extent_m: float = 0.0
    foreign_share: float = 1.0
    table_chance: float = 1.0
    share: float = 1.0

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
        if not isinstance(self.oversample, int) or self.oversample < 1:
            raise GripperError(f"sensor.oversample must be a whole number >= 1, got {self.oversample!r}")
        if self.occlusion not in ("zbuffer", "mesh"):
            raise GripperError(f"sensor.occlusion must be zbuffer or mesh, got {self.occlusion!r}")
        if self.occlusion == "mesh" and not (self.pinhole and self.view):
            raise GripperError("sensor.occlusion mesh needs sensor.pinhole and sensor.view true (it casts the camera's "
                               "rays)")
        if self.oversample > 1 and not self.view:
            raise GripperError("sensor.oversample needs sensor.view true (it densifies the view test)")
        for name in ("share", "foreign_share", "table_chance"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise GripperError(f"sensor.{name} must be in [0, 1], got {getattr(self, name)}")
        for name in ("range_noise_mm", "object_share", "table_share", "table_extent_m"):
            if getattr(self, name) < 0:
                raise GripperError(f"sensor.{name} must be >= 0, got {getattr(self, name)}")
        if self.object not in ("none", "any", *SHAPES):
            raise GripperError(f"sensor.object must be one of none, any, {', '.join(SHAPES)}; got {self.object!r}")
        self.distance_m, self.object_size = _range("distance_m", self.distance_m), _range("object_size",
                                                                                        self.object_size)
        if self.distance_m[0] <= 0:
            raise GripperError(f"sensor.distance_m must be > 0 (metres), got {list(self.distance_m)}")
        if not 0 < self.cone_degrees <= 180:
            raise GripperError(f"sensor.cone_degrees must be in (0, 180], got {self.cone_degrees}")
        if not 0 < self.fov_degrees < 180:
            raise GripperError(f"sensor.fov_degrees must be in (0, 180), got {self.fov_degrees}")
        for name in ("root_error_deg", "root_error_mm"):
            if getattr(self, name) < 0:
                raise GripperError(f"sensor.{name} must be >= 0, got {getattr(self, name)}")
        if (self.root_error_deg or self.root_error_mm) and not self.root_frame:
            raise GripperError("sensor.root_error_deg and root_error_mm need sensor.root_frame true (they move the "
                               "root frame a camera's cloud is given back in)")
        if self.root_frame and not self.camera:
            raise GripperError("sensor.root_frame needs sensor.camera true (it gives a camera's cloud back in the "
                               "root frame)")
        if self.pinhole and not self.camera:
            raise GripperError("sensor.pinhole needs sensor.camera true (the pinhole is the camera placed around "
                               "the hand)")
        if self.toward is not None:
            self.toward = tuple(float(x) for x in self.toward)
            if len(self.toward) != 3 or sum(x * x for x in self.toward) == 0:
                raise GripperError(f"sensor.toward must be a non-zero [x, y, z], got {list(self.toward)}")

    @property
    def active(self) -> bool:
        """Whether the sensor changes clouds at all."""
        return bool(self.view or self.dropout or self.noise_mm or self.outliers or self.camera
                    or self.range_noise_mm or self.foreign)

    @property
    def gives_pose(self) -> bool:
        """Whether clouds come in a camera's frame with the root frame's pose (``camera`` without ``root_frame``)."""
        return self.camera and not self.root_frame

    @property
    def foreign(self) -> bool:
        """Whether clouds get points that are not the hand's (an object, a table)."""
        return self.object != "none" or self.table

    @property
    def label(self) -> str:
        """A short description, e.g. ``view, noise 1 mm`` (``perfect`` when inactive)."""
        parts = ([f"camera{' (root frame' + self._root_error + ')' if self.root_frame else ' frame'}"]
                 if self.camera else []) \
            + ([("pinhole " if self.pinhole else "") + "view"
                + (f" of {self.oversample}x dense samples" if self.oversample > 1 else "")] if self.view else []) \
            + ([f"dropout {self.dropout:.0%}"] if self.dropout else []) \
            + ([f"noise {self.noise_mm:g} mm"] if self.noise_mm else []) \
            + ([f"range noise {self.range_noise_mm:g} mm at 0.5 m"] if self.range_noise_mm else []) \
            + ([f"outliers {self.outliers:.0%}"] if self.outliers else []) \
            + ([f"object ({self.object})"] if self.object != "none" else []) \
            + ([f"table {2 * self.table_extent_m:g} m wide" if self.table_extent_m else "table"] if self.table else [])
        if self.table and self.object != "none" and self.table_chance < 1:
            parts[-1] += f" (with {self.table_chance:.0%} of the objects)"
        if self.foreign and self.foreign_share < 1:
            parts[-1] += f" (in {self.foreign_share:.0%} of them)"
        label = ", ".join(parts) or "perfect"
        return label if self.share == 1 else f"{label} (on {self.share:.0%} of the clouds)"

    @property
    def _root_error(self) -> str:
        """The label's words for ``root_error_*``: ``''`` without them."""
        if not (self.root_error_deg or self.root_error_mm):
            return ""
        return f", off by up to {self.root_error_deg:g} degrees and {self.root_error_mm:g} mm"

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_text(cls, text: str) -> Sensor:
        """``'noise_mm=1,view=true'`` -> a sensor: comma-separated ``field=value`` (booleans ``true``/``false``,
        tuples as numbers joined by ``:``, e.g. ``distance_m=0.3:0.7``); a bad field or value is a
        :class:`~gripper_cvae.errors.GripperError` naming it.

        >>> Sensor.from_text("noise_mm=1,view=true").label
        'view, noise 1 mm'
        """
        kinds = {f.name: f.type for f in fields(cls)}
        values = {}
        for item in filter(None, text.split(",")):
            name, _, value = item.partition("=")
            name, value = name.strip(), value.strip()
            if name not in kinds:
                raise GripperError(f"unknown sensor field {name!r} in {text!r}; fields: {', '.join(kinds)}")
            kind = kinds[name]
            if kind == "bool":
                if value.lower() not in ("true", "false", "1", "0", ""):
                    raise GripperError(f"sensor field {name} takes true or false, got {value!r}")
                values[name] = value.lower() in ("true", "1", "")
            elif kind == "str":
                values[name] = value
            else:
                try:
                    values[name] = tuple(float(v) for v in value.split(":")) if kind.startswith("tuple") \
                        else float(value)
                except ValueError:
                    what = "numbers joined by ':'" if kind.startswith("tuple") else "a number"
                    raise GripperError(f"sensor field {name} takes {what}, got {value!r}") from None
        return cls(**values)

    def __call__(self, points: torch.Tensor, generator: torch.Generator | None = None,
                 grasp: tuple[torch.Tensor, torch.Tensor] | None = None,
                 palm: torch.Tensor | None = None) -> torch.Tensor:
        """``(B, N, 3)`` metres -> ``(B, N, 3)`` metres, corrupted (the input is not changed); the
        points of :meth:`observe`."""
        return self.observe(points, generator, grasp, palm)["points"]

    def observe(self, points: torch.Tensor, generator: torch.Generator | None = None,
                grasp: tuple[torch.Tensor, torch.Tensor] | None = None,
                palm: torch.Tensor | None = None, camera: torch.Tensor | None = None,
                frames: torch.Tensor | None = None, occlusion=None) -> dict[str, torch.Tensor]:
        """What the sensor gives of perfect root-frame hand clouds.

        Args:
            points: ``(B, N, 3)`` metres, the hand in its root frame (``(B, oversample N, 3)`` with
                ``oversample``: ``N`` points are given).
            generator: the random stream.
            grasp: ``(B, 3)`` centre between the fingertips (metres) and ``(B,)`` the tips' mean
                distance from it: where the object goes (needed with ``object``).
            palm: ``(3,)`` the inward palm normal, the default of ``toward``.
            camera: ``(B, 4, 4)`` the root frame's pose in each camera's frame (root -> camera), in place
                of a camera drawn in ``distance_m`` and ``cone_degrees``: a camera that follows a path
                (:mod:`gripper_cvae.evaluation.sequences`). Its optical axis is its ``+z``.
            frames, occlusion: with ``occlusion: mesh``, the cloud links' frames ``(B, C, 3, 4)`` and
                the gripper's :class:`~gripper_cvae.data.depth_camera.MeshOcclusion`.

        Returns:
            ``points`` ``(B, N, 3)`` metres, in the camera's frame with ``camera`` (not ``root_frame``),
            else in the root frame; ``hand`` ``(B, N)`` bool, whether each point is the hand's; and
            in the camera's frame, ``pose`` ``(B, 4, 4)``: the root frame's pose in the camera's frame
            (a root-frame point ``x`` is at ``R x + t``).
        """
        b, n, _ = points.shape
        if n % self.oversample:
            raise GripperError(f"sensor.oversample {self.oversample} needs a multiple of it hand points, got {n}")
        n_out = n // self.oversample
        if not self.active:
            return {"points": points, "hand": torch.ones(b, n, dtype=torch.bool, device=points.device)}
        centre = points.mean(1)
        # the clouds left complete and clean (drawn first: share 1 draws nothing)
        clean = torch.rand(b, generator=generator, device=points.device) >= self.share if self.share < 1 else None
        needs_direction = self.view or self.camera or self.range_noise_mm or self.table
        given = None
        if camera is not None:  # the camera's position in the root frame: -R^T t
            position = -(camera[:, :3, :3].transpose(1, 2) @ camera[:, :3, 3:])[..., 0]
            given = (position - centre).norm(dim=-1)
            direction = (position - centre) / given[:, None].clamp_min(1e-9)
        else:
            direction = self._directions(b, generator, points, palm) if needs_direction else None
        scene = [points]
        if self.object != "none":
            if grasp is None:
                raise GripperError("sensor.object needs the grasp region: draw clouds through PairSampler")
            low, high = self.object_size
            size = grasp[1] * (low + (high - low) * torch.rand(b, generator=generator, device=points.device))
            scene.append(object_points(grasp[0], size, max(int(round(self.object_share * n)), 1), self.object,
                                       generator))
        if self.table:
            scene.append(table_points(torch.cat(scene, 1), direction, max(int(round(self.table_share * n)), 1),
                                      generator, half_width=self.table_extent_m or None))
        everything = torch.cat(scene, 1)  # (B, P, 3): the hand's N points first
        keep = torch.ones(everything.shape[:2], dtype=torch.bool, device=points.device)
        if self.foreign and self.foreign_share < 1:  # the others' object and table are not there: they hide nothing
            alone = torch.rand(b, generator=generator, device=points.device) >= self.foreign_share
            keep[:, n:] &= ~alone[:, None]
        if self.table and self.object != "none" and self.table_chance < 1:  # the object alone: its table cut away
            cut = torch.rand(b, generator=generator, device=points.device) >= self.table_chance
            keep[:, n + scene[1].shape[1]:] &= ~cut[:, None]
        distance = pose = None
        if camera is not None:
            distance, pose = given, camera
        if self.pinhole:  # the camera is placed first: the view test is its own
            if pose is None:
                distance = self._distances(b, generator, points)
                pose = camera_frames(centre, direction, distance, generator)
            if self.view:
                seen = apply_pose(pose, everything)
                pixel, tolerance = self.pixel_mm * 1e-3 / 0.5, self.depth_tolerance_mm * 1e-3
                everyone = visible_from_camera(seen, pixel, tolerance, self.fov_degrees, present=keep)
                if self.occlusion == "mesh":
                    if occlusion is None or frames is None:
                        raise GripperError("sensor.occlusion mesh needs the gripper's meshes and link frames: draw "
                                           "clouds through PairSampler")
                    # the hand's points: past its own meshes exactly, then not behind an object or table point
                    position = -(pose[:, :3, :3].transpose(1, 2) @ pose[:, :3, 3:])[..., 0]  # the camera, root frame
                    is_hand = torch.arange(everything.shape[1], device=keep.device) < n
                    past_foreign = visible_from_camera(seen, pixel, tolerance, self.fov_degrees, present=keep,
                                                       occluders=keep & ~is_hand)
                    # rays only for the points the depth test saw: it lets hidden surface through, and
                    # hides little that a camera sees (benchmarks/sensor_vs_raycast.py)
                    hand_seen = torch.cat([occlusion(points, frames, position, everyone[:, :n]),
                                           keep.new_zeros(b, everything.shape[1] - n)], 1)
                    everyone = torch.where(is_hand, hand_seen & past_foreign, everyone)
                keep &= everyone
        elif self.view:
            keep &= visible_from(everything, direction, self.pixel_mm * 1e-3, self.depth_tolerance_mm * 1e-3,
                                 present=keep)
        if self.dropout:
            keep &= torch.rand(keep.shape, generator=generator, device=points.device) >= self.dropout
        if self.oversample > 1:  # the clean clouds thinned the same way: all their hand points kept
            if clean is not None:
                keep = torch.where(clean[:, None], torch.arange(everything.shape[1], device=keep.device) < n, keep)
            source = farthest_index(everything, keep, n_out, generator)
        else:
            source = refill_index(keep, generator) if everything.shape[1] == n else choose_index(keep, n, generator)
        out = everything.gather(1, source[..., None].expand(-1, -1, 3))
        thinned = out if self.oversample > 1 else points  # a clean cloud as it is given
        hand = source < n
        if self.noise_mm:
            out = out + torch.randn(out.shape, generator=generator, device=out.device) * (self.noise_mm * 1e-3)
        if distance is None and (self.camera or self.range_noise_mm):
            distance = self._distances(b, generator, points)
        if self.range_noise_mm:
            if self.pinhole:  # along each point's own ray from the camera
                ray = out - (centre + distance[:, None] * direction)[:, None]  # (B, N, 3) camera -> point
                depth = ray.norm(dim=-1)
                toward_camera = -ray / depth[..., None].clamp_min(1e-9)
            else:
                depth = distance[:, None] - ((out - centre[:, None]) * direction[:, None]).sum(-1)  # (B, N) metres
                toward_camera = direction[:, None]
            sigma = self.range_noise_mm * 1e-3 * (depth / 0.5) ** 2
            out = out - toward_camera * (sigma * torch.randn(depth.shape, generator=generator,
                                                              device=out.device))[..., None]
        if self.outliers:
            margin = self.outlier_margin_mm * 1e-3
            lo, hi = out.amin(1, keepdim=True) - margin, out.amax(1, keepdim=True) + margin
            uniform = lo + (hi - lo) * torch.rand(out.shape, generator=generator, device=out.device)
            swap = torch.rand(b, n_out, 1, generator=generator, device=out.device) < self.outliers
            out = torch.where(swap, uniform, out)
            hand = hand & ~swap[..., 0]
        if clean is not None:
            out = torch.where(clean[:, None, None], thinned, out)
            hand = hand | clean[:, None]
        result = {"points": out, "hand": hand}
        if self.root_frame and (self.root_error_deg or self.root_error_mm):  # an estimated root frame's error
            error = perturb(torch.eye(4, device=out.device, dtype=out.dtype).expand(b, 4, 4), self.root_error_deg,
                            self.root_error_mm * 1e-3, generator)
            result["points"] = apply_pose(error, out)
        if self.gives_pose:
            pose = camera_frames(centre, direction, distance, generator) if pose is None else pose
            result["points"] = apply_pose(pose, out)
            result["pose"] = pose
        return result

    def _distances(self, b: int, generator: torch.Generator | None, like: torch.Tensor) -> torch.Tensor:
        """``(B,)`` the camera's distance from each hand's centre (metres), uniform in ``distance_m``."""
        near, far = self.distance_m
        return near + (far - near) * torch.rand(b, generator=generator, device=like.device)

    def _directions(self, b: int, generator: torch.Generator | None, like: torch.Tensor,
                    palm: torch.Tensor | None) -> torch.Tensor:
        """``(B, 3)`` unit directions from the hand towards the camera (root frame)."""
        if self.cone_degrees >= 180:
            return _random_directions(b, generator, like)
        toward = self.toward if self.toward is not None else palm
        if toward is None:
            raise GripperError("sensor.cone_degrees < 180 needs sensor.toward (or the gripper's palm normal)")
        return camera_directions(b, generator, toward, self.cone_degrees, like)


def _range(name: str, value) -> tuple[float, float]:
    value = tuple(float(v) for v in value)
    if len(value) != 2 or value[0] > value[1] or value[0] < 0:
        raise GripperError(f"sensor.{name} must be [low, high] with 0 <= low <= high, got {list(value)}")
    return value


def _random_directions(b: int, generator: torch.Generator | None, like: torch.Tensor) -> torch.Tensor:
    """``(B, 3)`` unit vectors, uniform on the sphere."""
    d = torch.randn(b, 3, generator=generator, device=like.device, dtype=like.dtype)
    return d / d.norm(dim=-1, keepdim=True).clamp_min(1e-9)


def visible_from(points: torch.Tensor, direction: torch.Tensor, pixel: float, tolerance: float,
                 present: torch.Tensor | None = None) -> torch.Tensor:
    """Which points an orthographic camera looking from ``direction`` sees.

    Args:
        points: ``(B, N, 3)`` metres.
        direction: ``(B, 3)`` unit vectors from the cloud towards the camera.
        pixel: pixel size (metres); each point covers 3 x 3 pixels of the depth buffer.
        tolerance: depth margin (metres) behind the nearest point of a pixel still counted as seen.
        present: ``(B, N)`` bool, the points that are there (default all): the others hide nothing
            and are not seen.

    Returns:
        ``(B, N)`` bool.
    """
    helper = torch.where(direction[:, :1].abs() < 0.9, points.new_tensor([1.0, 0.0, 0.0]),
                         points.new_tensor([0.0, 1.0, 0.0]))
    u = torch.linalg.cross(direction, helper)
    u = u / u.norm(dim=-1, keepdim=True)
    v = torch.linalg.cross(direction, u)
    centred = points - points.mean(1, keepdim=True)
    depth = -(centred * direction[:, None]).sum(-1)  # (B, N): smaller is nearer the camera
    return _depth_test((centred * u[:, None]).sum(-1) / pixel, (centred * v[:, None]).sum(-1) / pixel, depth,
                       tolerance, present)


def visible_from_camera(points: torch.Tensor, pixel: float, tolerance: float, fov_degrees: float = 90.0,
                        present: torch.Tensor | None = None, occluders: torch.Tensor | None = None) -> torch.Tensor:
    """Which points a pinhole camera at the origin, looking along ``+z``, sees.

    Args:
        points: ``(B, N, 3)`` metres in the camera's frame.
        pixel: the pixel's angle (radians: its size over the focal length); each point covers
            3 x 3 pixels of the depth buffer.
        tolerance: depth margin (metres, along the optical axis) behind the nearest point of a
            pixel still counted as seen.
        fov_degrees: the field of view of the square image (degrees, each side).
        present: as :func:`visible_from`'s.
        occluders: ``(B, N)`` bool, the points that hide others (default: those present); the
            present points are tested against the depths of these only.

    Returns:
        ``(B, N)`` bool; points behind the camera or outside its image are not seen.
    """
    z = points[..., 2]
    half = math.tan(math.radians(fov_degrees) / 2)
    z_safe = z.clamp_min(1e-6)
    u, v = points[..., 0] / z_safe, points[..., 1] / z_safe
    inside = (z > 1e-6) & (u.abs() <= half) & (v.abs() <= half)
    seen = inside if present is None else inside & present
    return _depth_test(u / pixel, v / pixel, z, tolerance, seen, None if occluders is None else inside & occluders)


def _depth_test(u: torch.Tensor, v: torch.Tensor, depth: torch.Tensor, tolerance: float,
                present: torch.Tensor | None = None, occluders: torch.Tensor | None = None) -> torch.Tensor:
    """``(B, N)`` image coordinates in pixels and depths (metres, smaller nearer) -> ``(B, N)`` bool:
    a point is seen when it lies within ``tolerance`` of the nearest depth splatted over its
    pixel's 3 x 3 neighbourhood; points not ``present`` (at pixel 0, say) hide nothing and are not seen;
    with ``occluders``, only those enter the depths the present points are tested against."""
    b, n = depth.shape
    hiding = present if occluders is None else occluders
    if present is not None:
        used = present if occluders is None else present | occluders
        u, v = torch.where(used, u, u.new_zeros(())), torch.where(used, v, v.new_zeros(()))
    occluding = depth if hiding is None else torch.where(hiding, depth, depth.new_full((), float("inf")))
    if present is not None:
        depth = torch.where(present, depth, depth.new_full((), float("inf")))
    ix, iy = torch.floor(u).long(), torch.floor(v).long()
    ix, iy = ix - ix.amin(1, keepdim=True), iy - iy.amin(1, keepdim=True)
    side = int(max(ix.max(), iy.max())) + 1
    pixel_of = (torch.arange(b, device=depth.device)[:, None] * side * side + iy * side + ix).flatten()
    zbuffer = depth.new_full((b * side * side,), float("inf"))
    zbuffer.scatter_reduce_(0, pixel_of, occluding.flatten(), reduce="amin")
    # the splat: each pixel takes the nearest depth of its 3 x 3 neighbourhood (a min-pool)
    z = torch.nn.functional.pad(zbuffer.view(b, side, side), (1, 1, 1, 1), value=float("inf"))
    z = torch.minimum(torch.minimum(z[:, :-2], z[:, 1:-1]), z[:, 2:])  # separable: rows, then columns
    z = torch.minimum(torch.minimum(z[..., :-2], z[..., 1:-1]), z[..., 2:])
    nearest = z.flatten()[pixel_of].view(b, n)
    seen = depth <= nearest + tolerance
    return seen if present is None else seen & present


def refill(points: torch.Tensor, keep: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """Replace the points not kept by copies of random kept points of the same cloud.

    Args:
        points: ``(B, N, 3)``.
        keep: ``(B, N)`` bool; a cloud with no kept point keeps its first one.

    Returns:
        ``(B, N, 3)``.
    """
    return points.gather(1, refill_index(keep, generator)[..., None].expand(-1, -1, 3))


def refill_index(keep: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """``(B, N)`` the source of each point of :func:`refill`: itself if kept, else a random kept one."""
    b, n = keep.shape
    keep = keep.clone()
    keep[~keep.any(1), 0] = True
    kept_first = torch.argsort((~keep).to(torch.int8), dim=1, stable=True)  # kept indices lead each row
    count = keep.sum(1, keepdim=True)
    pick = (torch.rand(b, n, generator=generator, device=keep.device) * count).long().clamp_max(count - 1)
    return torch.where(keep, torch.arange(n, device=keep.device).expand(b, n), kept_first.gather(1, pick))


FARTHEST_POOL = 2
""":func:`farthest_index` chooses among at most this many times ``n`` random kept points: a training
batch's view costs half of what its ~2,000 seen points would, and the choice stays evenly spread."""


def farthest_index(points: torch.Tensor, keep: torch.Tensor, n: int,
                   generator: torch.Generator | None = None) -> torch.Tensor:
    """``(B, n)`` indices of ``n`` farthest-point samples of each cloud's kept points, batched.

    Args:
        points: ``(B, P, 3)``.
        keep: ``(B, P)`` bool, the points that may be chosen; a row with fewer than ``n`` gives all of
            them and random repeats (:func:`choose_index`), one with none its first point.
        n: points per cloud.
        generator: the random first point of each cloud.

    The rule of :func:`~gripper_cvae.data.cloud_files.resample` (a camera's cloud as the predictor
    makes it the model's size), ``n`` steps over the whole batch at once.
    """
    b, p = keep.shape
    keep = keep.clone()
    keep[~keep.any(1), 0] = True
    count = keep.sum(1)
    # the kept points first, in random order (the first of each row starts it), the rest cut off at
    # FARTHEST_POOL n: each step then costs those candidates only
    order = torch.argsort(torch.rand(b, p, generator=generator, device=keep.device) + (~keep) * 2.0, dim=1)
    order = order[:, :min(int(count.max()), FARTHEST_POOL * n)]
    count = count.clamp_max(order.shape[1])
    candidates = points.gather(1, order[..., None].expand(-1, -1, 3))  # (B, M, 3)
    valid = (torch.arange(order.shape[1], device=keep.device) < count[:, None]).cpu().numpy()
    dist = np.where(valid, np.float32(np.inf), np.float32(-1.0))  # a padded slot stays at -1: never chosen
    coords = candidates.permute(2, 0, 1).float().contiguous().cpu().numpy()  # (3, B, M), on the CPU
    chosen = order.gather(1, torch.from_numpy(farthest_walk(coords, dist, np.zeros(b, dtype=np.int64), n)).to(keep.device))
    few = count < n  # all the kept points, then random repeats of them
    if few.any():
        chosen[few] = choose_index(keep[few], n, generator)
    return chosen


def choose_index(keep: torch.Tensor, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """``(B, n)`` indices of ``n`` of the kept points of each row of ``keep`` ``(B, P)``: a random
    subset when more are kept, all of them and random repeats when fewer (the first point when none)."""
    b, p = keep.shape
    keep = keep.clone()
    keep[~keep.any(1), 0] = True
    order = torch.argsort(torch.rand(b, p, generator=generator, device=keep.device) + (~keep) * 2.0, dim=1)
    count = keep.sum(1, keepdim=True)
    pick = (torch.rand(b, n, generator=generator, device=keep.device) * count).long().clamp_max(count - 1)
    first = order[:, :n] if p >= n else torch.cat([order, order[:, :1].expand(b, n - p)], 1)
    return torch.where(torch.arange(n, device=keep.device) < count, first, order.gather(1, pick))
