"""Point clouds from the files users have, and the rule that makes any cloud the model's size.

:func:`read_clouds` yields one :class:`Frame` per cloud from

* ``.npy`` / ``.npz``: ``(N, P, 3)`` or ``(P, 3)`` arrays (an ``.npz`` holds ``points`` or one array);
* ``.ply`` (trimesh) and ``.pcd`` (pypcd4): one cloud each, from the ``x y z`` fields;
* ROS bags, read by the pure-Python ``rosbags`` (ROS 1 ``.bag``, ROS 2 ``.db3`` / ``.mcap`` or
  their folder): every ``sensor_msgs/PointCloud2`` message on ``topic`` (optional when the bag
  has one such topic), stamped with its header time;
* a folder of any of these files, in name order, stamped with each file's modification time.

Depth cameras mark missing returns with NaN: non-finite points are dropped and counted
(:attr:`Frame.dropped`). :func:`resample` then brings each cloud to the model's N points
(:func:`model_clouds` does both for clouds given in Python):
a cloud with more points keeps the N farthest-point-sampled ones (they cover the hand evenly,
as the training clouds' slots do); one with fewer keeps all of them and repeats randomly
chosen ones. Both draws are seeded by the cloud's index, so a file always gives the same answer.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..errors import GripperError
from .input_checks import UNITS
from .point_clouds import farthest_points

BAG_SUFFIXES = (".bag", ".db3", ".mcap")


@dataclass
class Frame:
    """One cloud as read: ``points`` ``(P, 3)`` metres (finite), where it came from, when.

    Attributes:
        points: ``(P, 3)`` float32 metres, non-finite points removed.
        label: ``file`` or ``file[i]`` or ``bag:topic[i]``.
        time: seconds since the epoch (a message's header stamp, a file's modification
            time), or ``None`` for clouds of one array file.
        dropped: how many non-finite points were removed.
        removed: how many points each scene-preparation step removed
            (:class:`~gripper_cvae.data.preparation.ScenePreparation`); empty where none ran.
    """

    points: torch.Tensor
    label: str
    time: float | None
    dropped: int = 0
    removed: dict[str, int] = field(default_factory=dict)


def read_clouds(path: str | Path, units: str = "m", topic: str | None = None) -> Iterator[Frame]:
    """Every cloud in ``path`` (a file of a kind in :data:`SUFFIXES`, a ROS 2 bag folder, or a
    folder of such files), in ``units``, as :class:`Frame` s in order."""
    if units not in UNITS:
        raise GripperError(f"units must be one of {sorted(UNITS)}, got {units!r}")
    path = Path(path)
    if not path.exists():
        raise GripperError(f"not found; expected a cloud file ({', '.join(SUFFIXES)}) or a folder of them",
                           file=path)
    if _is_bag(path):
        frames = _bag_frames(path, topic)
    elif path.is_dir():
        files = files_in(path)
        if not files:
            raise GripperError(f"holds no cloud files ({', '.join(SUFFIXES)})", file=path)
        frames = (f for file in files for f in read_clouds(file, "m", topic))
    else:
        frames = _file_frames(path)
    scale = UNITS[units]
    for frame in frames:
        frame.points = frame.points * scale
        yield frame


def files_in(path: str | Path) -> list[Path]:
    """The cloud files :func:`read_clouds` reads in a folder (none for a file or a bag)."""
    path = Path(path)
    if not path.is_dir() or _is_bag(path):
        return []
    return sorted(p for p in path.iterdir() if p.suffix.lower() in SUFFIXES or _is_bag(p))


def label(name: str) -> str:
    """A file name as a printable, UTF-8-safe label: bytes that are not UTF-8 (which Python keeps
    as surrogates, ``os.fsdecode``) are written as ``\\xNN``, so a CSV row or a message never fails on them.

    >>> label(os.fsdecode(b"scan-\\xff.npy"))
    'scan-\\\\xff.npy'
    """
    return os.fsencode(name).decode("utf-8", "backslashreplace")


FPS_POOL = 32
"""A cloud of more than ``FPS_POOL x n`` points first keeps a seeded uniform subset of that many:
farthest-point sampling costs ``P x n``, and a 10-million-point cloud took minutes before its
input check could say anything; 32 candidates a slot still cover the hand evenly."""


def resample(points: torch.Tensor, n: int, seed: int = 0) -> torch.Tensor:
    """``(P, 3)`` -> ``(n, 3)``: farthest-point subset when ``P > n`` (of at most ``FPS_POOL x n``
    uniformly drawn candidates), all points plus random repeats when ``P < n`` (the rule in the
    module docstring), seeded by ``seed``."""
    p = len(points)
    if p == 0:
        raise GripperError("a cloud with no finite points cannot be answered")
    if p == n:
        return points
    rng = np.random.default_rng(seed)
    if p < n:
        return torch.cat([points, points[torch.from_numpy(rng.integers(p, size=n - p))]])
    if p > FPS_POOL * n:
        points = points[torch.from_numpy(np.sort(rng.choice(p, FPS_POOL * n, replace=False)))]
    return points[torch.from_numpy(farthest_points(points.numpy(), n, rng))]


def model_clouds(clouds, n: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Clouds of any point count, with or without NaN points, as the model's ``(B, n, 3)``.

    Args:
        clouds: ``(B, P, 3)`` (a tensor, or anything :func:`torch.as_tensor` takes) or a
            sequence of ``(P_i, 3)`` clouds of their own counts.
        n: the model's point count.

    Returns:
        ``(B, n, 3)`` float32 clouds, each with its non-finite points removed and then
        :func:`resample` d (seeded by its index), and ``(B,)`` how many points each one lost.
        A ``(B, n, 3)`` tensor of finite points comes back unchanged, on its own device.

    >>> cloud = torch.rand(700, 3)
    >>> cloud[:10] = float("nan")                         # a depth camera's missing returns
    >>> points, dropped = model_clouds([cloud, torch.rand(5, 3)], 64)
    >>> points.shape, dropped.tolist()
    (torch.Size([2, 64, 3]), [10, 0])
    """
    if isinstance(clouds, (list, tuple)):
        clouds = [torch.as_tensor(c, dtype=torch.float32) for c in clouds]
    else:
        clouds = torch.as_tensor(clouds, dtype=torch.float32)
        if clouds.dim() != 3 or clouds.shape[-1] != 3:
            raise GripperError(f"clouds must have shape (B, P, 3), got {tuple(clouds.shape)}")
    if len(clouds) == 0:
        raise GripperError("no clouds given: expected (B, P, 3) with B >= 1")
    if isinstance(clouds, torch.Tensor) and clouds.shape[1] == n and torch.isfinite(clouds).all():
        return clouds, torch.zeros(len(clouds), dtype=torch.long)
    out, dropped = [], []
    for i, cloud in enumerate(clouds):
        if cloud.dim() != 2 or cloud.shape[-1] != 3:
            raise GripperError(f"cloud {i} has shape {tuple(cloud.shape)}; expected (P, 3)")
        keep = torch.isfinite(cloud).all(-1)
        if not keep.any():
            raise GripperError(f"cloud {i} has no finite points ({len(cloud)} points, all NaN or infinite)")
        out.append(resample(cloud[keep].cpu(), n, seed=i))  # resample draws on the CPU
        dropped.append(int((~keep).sum()))
    return torch.stack(out), torch.tensor(dropped)


def _finite(points: np.ndarray, label: str, time: float | None, file: Path) -> Frame:
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    keep = np.isfinite(points).all(axis=1)
    if not keep.any():
        raise GripperError(f"{label}: no finite points ({len(points)} points, all NaN or infinite)", file=file)
    return Frame(torch.from_numpy(points[keep].astype(np.float32)), label, time, int((~keep).sum()))


def _file_frames(path: Path) -> Iterator[Frame]:
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise GripperError(f"is not a cloud file this tool reads; expected one of {', '.join(SUFFIXES)}", file=path)
    clouds = reader(path)
    if clouds.ndim == 2:  # one cloud: stamped with the file's modification time
        yield _finite(clouds, label(path.name), path.stat().st_mtime, path)
        return
    for i, cloud in enumerate(clouds):
        yield _finite(cloud, f"{label(path.name)}[{i}]", None, path)


def real_numbers(array: np.ndarray, file: Path, what: str = "values") -> np.ndarray:
    """``array`` if it holds real numbers (floats, integers); a :class:`GripperError` naming
    ``file`` for text, objects, booleans or complex numbers (whose imaginary part would be lost)."""
    kind = array.dtype.kind
    if kind not in "fiu":
        names = {"c": "complex numbers", "U": "text", "S": "bytes", "O": "Python objects", "b": "true/false values",
                 "V": "records", "M": "dates", "m": "time spans"}
        raise GripperError(f"holds {names.get(kind, array.dtype.name)} (dtype {array.dtype}); expected {what} as "
                           f"real numbers (float or integer)", file=file)
    return array


def _read_array(path: Path) -> np.ndarray:
    try:
        data = np.load(path, allow_pickle=False)
        if isinstance(data, np.lib.npyio.NpzFile):
            with data:
                names = list(data.files)
                if "points" not in names and len(names) != 1:
                    raise GripperError(f"holds arrays {names}; expected one named 'points' (or a single array)",
                                       file=path)
                data = data["points" if "points" in names else names[0]]
    except GripperError:
        raise
    except Exception as exc:  # numpy and zipfile raise ValueError, OSError, BadZipFile, EOFError, ...
        reason = ("it holds Python objects, which are never unpickled" if "allow_pickle" in str(exc)
                  else f"{type(exc).__name__}: {exc}")
        raise GripperError(f"is not a readable {path.suffix} array ({reason}); expected (N, P, 3) or (P, 3) "
                           f"numbers", file=path) from None
    real_numbers(data, path, "points")
    if data.ndim not in (2, 3) or data.shape[-1] != 3:
        raise GripperError(f"expected clouds of shape (N, P, 3) or (P, 3), got {data.shape}", file=path)
    if data.size == 0:
        raise GripperError(f"holds no clouds (shape {data.shape}); expected (N, P, 3) or (P, 3) with P >= 1",
                           file=path)
    return data


def _read_ply(path: Path) -> np.ndarray:
    import trimesh

    try:
        geometry = trimesh.load(path, process=False)
    except Exception as exc:  # trimesh raises many kinds on a bad file
        raise GripperError(f"is not a readable PLY file ({type(exc).__name__}: {exc})", file=path) from None
    vertices = getattr(geometry, "vertices", None)
    if vertices is None or len(vertices) == 0:
        raise GripperError("holds no vertices", file=path)
    return np.asarray(vertices)


def _read_pcd(path: Path) -> np.ndarray:
    from pypcd4 import PointCloud

    try:
        cloud = PointCloud.from_path(path)
    except Exception as exc:  # pypcd4 raises many kinds on a bad file
        raise GripperError(f"is not a readable PCD file ({type(exc).__name__}: {exc})", file=path) from None
    if not {"x", "y", "z"} <= set(cloud.fields):
        raise GripperError(f"has fields {list(cloud.fields)}; expected x, y and z", file=path)
    return cloud.numpy(("x", "y", "z"))


READERS = {".npy": _read_array, ".npz": _read_array, ".ply": _read_ply, ".pcd": _read_pcd}
"""Suffix -> reader of a cloud file: ``path -> (P, 3)`` (one cloud) or ``(N, P, 3)`` numbers. A new
format is one function here; every command that reads clouds takes it (ROS bags are read apart:
a bag may be a folder)."""

SUFFIXES = (*READERS, *BAG_SUFFIXES)


# ---- ROS bags ---------------------------------------------------------------------------
POINTCLOUD2 = ("sensor_msgs/msg/PointCloud2", "sensor_msgs/PointCloud2")
_DATATYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
"""PointCloud2 field datatypes (sensor_msgs/PointField) -> NumPy type codes."""


def _is_bag(path: Path) -> bool:
    return (path.is_file() and path.suffix.lower() in BAG_SUFFIXES) or (path.is_dir() and
                                                                         (path / "metadata.yaml").is_file())


def _bag_frames(path: Path, topic: str | None) -> Iterator[Frame]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = path.parent if path.suffix.lower() in (".db3", ".mcap") and (path.parent / "metadata.yaml").is_file() \
        else path
    try:
        reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as exc:  # rosbags raises its own error kinds on a bad bag
        raise GripperError(f"is not a readable ROS bag ({type(exc).__name__}: {exc})", file=path) from None
    try:
        clouds = sorted({c.topic for c in reader.connections if c.msgtype in POINTCLOUD2})
        if topic is None and len(clouds) != 1:
            raise GripperError(f"has PointCloud2 topics {clouds}; choose one with --data.topic" if clouds
                               else "has no sensor_msgs/PointCloud2 topic", file=path)
        topic = topic or clouds[0]
        if topic not in clouds:
            raise GripperError(f"has no PointCloud2 topic {topic!r}; its PointCloud2 topics are {clouds}", file=path)
        connections = [c for c in reader.connections if c.topic == topic]
        for i, (connection, _, raw) in enumerate(reader.messages(connections=connections)):
            msg = reader.deserialize(raw, connection.msgtype)
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            yield _finite(pointcloud2_xyz(msg, path), f"{label(path.name)}:{topic}[{i}]", stamp, path)
    finally:
        reader.close()


def pointcloud2_xyz(msg, file: Path | None = None) -> np.ndarray:
    """The ``(P, 3)`` ``x y z`` of a ``sensor_msgs/PointCloud2`` message (any field layout, either
    byte order, organised or not)."""
    fields = {f.name: f for f in msg.fields}
    if not {"x", "y", "z"} <= set(fields):
        raise GripperError(f"a PointCloud2 message has fields {list(fields)}; expected x, y and z", file=file)
    for c in "xyz":
        if fields[c].datatype not in _DATATYPES:
            raise GripperError(f"a PointCloud2 message's field {c} has datatype {fields[c].datatype}; expected one "
                               f"of sensor_msgs/PointField's 1-8", file=file)
    order = ">" if msg.is_bigendian else "<"
    formats = [np.dtype(order + _DATATYPES[fields[c].datatype]) for c in "xyz"]
    end = max(fields[c].offset + f.itemsize for c, f in zip("xyz", formats))
    height, width, point_step, row_step = (int(v) for v in (msg.height, msg.width, msg.point_step, msg.row_step))
    data = np.asarray(msg.data, dtype=np.uint8)
    problem = (f"point_step {point_step} is smaller than its x, y, z fields need ({end} bytes)" if point_step < end
               else f"row_step {row_step} is smaller than width {width} x point_step {point_step}"
               if row_step < width * point_step
               else f"it has {len(data)} bytes of data where height {height} x row_step {row_step} = "
                    f"{height * row_step} are needed" if len(data) < height * row_step
               else None)
    if problem:
        raise GripperError(f"a PointCloud2 message is malformed: {problem}", file=file)
    dtype = np.dtype({"names": ["x", "y", "z"], "formats": formats,
                      "offsets": [fields[c].offset for c in "xyz"], "itemsize": point_step})
    rows = data[:height * row_step].reshape(height, row_step)[:, :width * point_step]  # row padding dropped
    points = np.frombuffer(np.ascontiguousarray(rows).tobytes(), dtype=dtype)
    return np.stack([points["x"], points["y"], points["z"]], axis=-1).astype(np.float64)
