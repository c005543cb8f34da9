"""Grasp datasets' file layouts: each read into one :class:`Grasps` (joints in the gripper's order, the
hand's root pose in the object's frame), through the gripper's joint map for that layout.

==============  ======  ====================================================================
layout          file    content (the project's own loader, read to get it right)
==============  ======  ====================================================================
``dexgraspnet`` ``.npy`` a list of dicts; ``qpos`` holds ``WRJTx/y/z`` (metres), ``WRJRx/y/z``
                        (Euler angles, static x-y-z: transforms3d's ``sxyz``) and the joints by
                        name (PKU-EPIC/DexGraspNet ``grasp_generation/tests/visualize_result.py``)
``unidexgrasp`` ``.npz`` one grasp: the same ``qpos`` dict, ``scale`` and ``plane`` (a table's normal
                        and offset) (PKU-EPIC/UniDexGrasp ``dexgrasp_generation/datasets/dex_dataset.py``)
``bodex``       ``.npy`` a dict; ``robot_pose`` ``(1, N, stages, 7 + J)``: translation, a w-x-y-z
                        quaternion, the joints in the order of ``joint_names``; stage 1 is the grasp
                        (JYChen18/DexGraspBench ``src/task/convert_format.py``, ``BODex``)
``multidex``    ``.pt`` ``info`` and ``metadata``: records ``(qpos, object, robot)``, ``qpos`` = translation
                        (3), the rotation's first two columns (6, "rot6d") and the joints in the
                        order of the URDF's chain (tengyu-liu/GenDexGrasp
                        ``utils_model/HandModel.py``, ``update_kinematics``)
``cmap``        ``.pt`` ``metadata``: records ``(q, object, robot)``, ``q`` = 6 virtual joints (translation,
                        then intrinsic x-y-z Euler angles) and the joints in chain order
                        (zhenyuwei2003/DRO-Grasp ``data_utils/CMapDataset.py``, ``utils/rotation.py``)
==============  ======  ====================================================================

The ``.pt`` layouts are read by ``torch.load(weights_only=True)``. Their joint values follow the
order of the other project's URDF chain, which for a gripper without ``aliases.multidex`` /
``aliases.cmap`` is taken to be this gripper's URDF chain (pytorch-kinematics' order, as those
projects list it) and its root link.

UniDexGrasp writes DexGraspNet's ``qpos`` dict for the same MJCF Shadow, so both use the
``dexgraspnet`` joint map. Every pickled file is read by :func:`~.safe_numpy.read_numpy`: no code
in a file runs. A layout's pose is of its own base link; :meth:`~.joint_map.JointMap.root_pose`
moves it onto the gripper's root link.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from ..checkpoints import read_torch_file
from ..errors import GripperError
from ..gripper.gripper import Gripper
from .joint_map import JointMap, chain_joint_order
from .safe_numpy import read_numpy, save_numpy

POSE_NAMES = ("WRJTx", "WRJTy", "WRJTz", "WRJRx", "WRJRy", "WRJRz")
"""DexGraspNet's and UniDexGrasp's hand pose entries of ``qpos``: translation (m), then static x-y-z Euler angles."""

BODEX_GRASP_STAGE = 1
"""BODex's stages per grasp: pregrasp, grasp, squeeze; the grasp is the one a dataset's users evaluate."""

POSE_VALUES = {"multidex": 9, "cmap": 6}
"""Values before the joints in a MultiDex ``qpos`` (translation, rot6d) and a CMap ``q`` (translation, Euler)."""


@dataclass(frozen=True)
class ReadOptions:
    """What a user may say about a file beyond its layout.

    Attributes:
        robot_name: MultiDex and CMap files with several robots: the records to keep (default: the
            joint map's robot name where the file holds several).
        joint_names: the order of a ``.pt`` file's joint values, where it is not the map's.
    """

    robot_name: str | None = None
    joint_names: list[str] | None = None


@dataclass
class Grasps:
    """Grasps read from a dataset's file.

    Attributes:
        joints: ``(M, J)`` the gripper's joints in its order (radians), as the file gives them (not clamped).
        poses: ``(M, 4, 4)`` float64: the gripper's root link in the object's frame (a root-frame point
            ``x`` is at ``R x + t``, metres), or ``None`` for a layout without a pose.
        objects: per grasp, the object's name where the layout has one.
        layout: the layout read.
        named: whether each value's joint is stated (by the file's names, the gripper's joint map or the
            user's order) rather than assumed (a ``.pt`` file's chain order).
    """

    joints: np.ndarray
    poses: torch.Tensor | None
    objects: list[str] | None
    layout: str
    named: bool = True


def read_grasps(path: str | Path, gripper: Gripper, layout: str | None = None,
                options: ReadOptions = ReadOptions()) -> Grasps:
    """Read ``path`` in ``layout`` (default: told by its content) for ``gripper``."""
    path = Path(path)
    if not path.is_file():
        raise GripperError(f"grasp file not found; expected one of the layouts {sorted(READERS)}", file=path)
    content = read_torch_file(path, "MultiDex or CMap .pt") if path.suffix.lower() == ".pt" else read_numpy(path)
    return grasps_from(content, path, gripper, layout, options)


def grasps_from(content: Any, path: Path, gripper: Gripper, layout: str | None = None,
                options: ReadOptions = ReadOptions()) -> Grasps:
    """The grasps of a file's content (:func:`~.safe_numpy.read_numpy`, or ``torch.load(weights_only=True)``
    for ``.pt``) in ``layout`` (default: told by it)."""
    if layout is not None and layout not in READERS:
        raise GripperError(f"unknown layout '{layout}'; expected one of {sorted(READERS)}", file=path)
    return READERS[layout or detect_layout(content, path, gripper)](content, path, gripper, options)


def detect_layout(content: Any, path: Path, gripper: Gripper) -> str:
    """The layout a file's content is in: a dict with ``robot_pose`` is BODex's, a dict with ``qpos``
    UniDexGrasp's (an ``.npz``), a list of dicts with ``qpos`` DexGraspNet's; a dict with ``metadata``
    records is MultiDex's where its values are 9 + J a record, CMap's where they are 6 + J."""
    if isinstance(content, dict) and "metadata" in content:
        if not isinstance(content["metadata"], (list, tuple)):
            raise GripperError(f"expected a list of records (values, object_name, robot_name), got "
                               f"{type(content['metadata']).__name__}", file=path, field="metadata")
        counts = {len(_record_values(r, i, path)) for i, r in enumerate(content["metadata"])}
        j = gripper.num_joints
        for layout, before in POSE_VALUES.items():
            if counts == {before + j}:
                return layout
        raise GripperError(f"holds records of {sorted(counts)} values, where gripper '{gripper.name}' has {j} "
                           f"joints: MultiDex records hold {POSE_VALUES['multidex']} + {j} (translation, rot6d, "
                           f"joints), CMap records {POSE_VALUES['cmap']} + {j} (translation, Euler angles, joints)",
                           file=path, field="metadata")
    if isinstance(content, dict) and "robot_pose" in content:
        return "bodex"
    if isinstance(content, dict) and "qpos" in content:
        return "unidexgrasp"
    records = _records(content)
    if records and all(isinstance(r, dict) and "qpos" in r for r in records):
        return "dexgraspnet"
    kind = (f"a dict with keys {sorted(map(str, content))}" if isinstance(content, dict) else
            f"an array of shape {content.shape} and dtype {content.dtype}" if isinstance(content, np.ndarray) else
            f"a {type(content).__name__}")
    raise GripperError(f"holds {kind}, in none of the grasp layouts: a list of dicts with 'qpos' (DexGraspNet), "
                       f"a dict with 'qpos' and 'plane' (UniDexGrasp), a dict with 'robot_pose' and "
                       f"'joint_names' (BODex) or a dict with 'metadata' records (MultiDex, CMap)", file=path)


def _record_values(record: Any, i: int, path: Path) -> np.ndarray:
    """A ``metadata`` record's values ``(V,)`` float64 (a tuple ``(values, object, robot)`` or a dict with
    ``qpos`` / ``q``); a record that is neither, or whose values are not numbers, is named."""
    if isinstance(record, dict):
        record = (record.get("qpos", record.get("q")), record.get("object_name"), record.get("robot_name"))
    if not isinstance(record, (tuple, list)) or len(record) < 3 or record[0] is None:
        raise GripperError("each record must be (values, object_name, robot_name)", file=path, field=f"metadata[{i}]")
    flat = _flat(record[0])
    if not flat.size:
        raise GripperError(f"qpos must be numbers (a tensor or a list of floats), got {type(record[0]).__name__} "
                           f"{str(record[0])[:60]!r}", file=path, field=f"metadata[{i}].qpos")
    return flat


def _flat(value: Any) -> np.ndarray:
    """A record's values as float64 ``(V,)``; empty where they are not numbers."""
    try:
        return np.asarray(torch.as_tensor(value, dtype=torch.float64)).reshape(-1)
    except (TypeError, ValueError, RuntimeError):
        return np.zeros(0)


def _records(content: Any) -> list:
    if isinstance(content, np.ndarray) and content.dtype.hasobject:
        return list(content.reshape(-1))
    return list(content) if isinstance(content, list) else []


def _number(value: Any, path: Path, field: str) -> float:
    try:
        number = float(np.asarray(value, dtype=np.float64).reshape(()))
    except (TypeError, ValueError):
        raise GripperError(f"expected a number, got {str(value)[:60]!r}", file=path, field=field) from None
    if not np.isfinite(number):
        raise GripperError(f"expected a finite number, got {number}", file=path, field=field)
    return number


def _qpos_grasps(qpos: list[dict], path: Path, gripper: Gripper, layout: str, where: Callable[[int], str]
                 ) -> tuple[np.ndarray, torch.Tensor]:
    """DexGraspNet's ``qpos`` dicts -> our joints ``(M, J)`` and root poses ``(M, 4, 4)``."""
    joint_map = JointMap.of(gripper, "dexgraspnet")
    checked, values, pose = set(), [], []
    for i, entry in enumerate(qpos):
        if not isinstance(entry, dict):
            raise GripperError(f"expected a dict of names to numbers, got {type(entry).__name__}", file=path,
                               field=where(i))
        names = [str(n) for n in entry if n not in POSE_NAMES]
        missing_pose = [n for n in POSE_NAMES if n not in entry]
        if missing_pose:
            raise GripperError(f"has no hand pose entries {missing_pose} ({layout} gives the hand's pose as "
                               f"{', '.join(POSE_NAMES)})", file=path, field=where(i))
        if frozenset(names) not in checked:  # each grasp is read by name: its names are checked once
            joint_map.columns(names, path)
            checked.add(frozenset(names))
        values.append([_number(entry[n], path, f"{where(i)}.{n}") for n in joint_map.names])
        pose.append([_number(entry[n], path, f"{where(i)}.{n}") for n in POSE_NAMES])
    if not values:
        raise GripperError("holds no grasps", file=path)
    joints = joint_map.ours(np.array(values))
    pose = np.array(pose)
    base = _pose(pose[:, :3], Rotation.from_euler("xyz", pose[:, 3:]).as_matrix())  # lower-case xyz: static axes
    return joints, joint_map.root_pose(gripper, base, torch.from_numpy(joints))


def _read_dexgraspnet(content: Any, path: Path, gripper: Gripper, options: ReadOptions) -> Grasps:
    records = _records(content)
    if not records:
        raise GripperError("expected a list of grasp dicts with 'qpos' (DexGraspNet), got none", file=path)
    for i, r in enumerate(records):
        if not isinstance(r, dict) or "qpos" not in r:
            raise GripperError("expected a dict with 'qpos'", file=path, field=f"[{i}]")
    joints, poses = _qpos_grasps([r["qpos"] for r in records], path, gripper, "DexGraspNet",
                                 lambda i: f"[{i}].qpos")
    objects = [str(r["object_code"]) for r in records] if all("object_code" in r for r in records) else None
    return Grasps(joints, poses, objects, "dexgraspnet")


def _read_unidexgrasp(content: Any, path: Path, gripper: Gripper, options: ReadOptions) -> Grasps:
    if not isinstance(content, dict) or "qpos" not in content:
        raise GripperError("expected an .npz with 'qpos' (UniDexGrasp)", file=path)
    joints, poses = _qpos_grasps([content["qpos"]], path, gripper, "UniDexGrasp", lambda i: "qpos")
    return Grasps(joints, poses, None, "unidexgrasp")


def _read_bodex(content: Any, path: Path, gripper: Gripper, options: ReadOptions) -> Grasps:
    if not isinstance(content, dict) or "robot_pose" not in content:
        raise GripperError("expected a dict with 'robot_pose' (BODex)", file=path)
    pose = np.asarray(content["robot_pose"])
    if pose.dtype.hasobject or not np.issubdtype(pose.dtype, np.number):
        raise GripperError(f"expected numbers, got dtype {pose.dtype}", file=path, field="robot_pose")
    if pose.ndim == 4 and pose.shape[0] == 1:  # BODex writes a leading batch of one
        pose = pose[0]
    joint_map = JointMap.of(gripper, "bodex")
    width = 7 + len(joint_map.names)
    if pose.ndim != 3 or pose.shape[1] <= BODEX_GRASP_STAGE or pose.shape[2] != width:
        raise GripperError(f"expected shape (1, N, stages, 7 + {len(joint_map.names)}) = (1, N, 3, {width}) "
                           f"(translation, w-x-y-z quaternion, joints; stages pregrasp, grasp, squeeze), got "
                           f"{np.asarray(content['robot_pose']).shape}", file=path, field="robot_pose")
    grasp = pose[:, BODEX_GRASP_STAGE].astype(np.float64)
    if not np.isfinite(grasp).all():
        raise GripperError("holds NaN or infinite values", file=path, field="robot_pose")
    if "joint_names" not in content:
        raise GripperError("has no 'joint_names': BODex files name the order of their joint values there",
                           file=path)
    names = [str(n) for n in np.asarray(content["joint_names"]).reshape(-1)]
    grasp = np.concatenate([grasp[:, :7], grasp[:, 7:][:, joint_map.columns(names, path)]], 1)
    quaternion = grasp[:, 3:7]
    norm = np.linalg.norm(quaternion, axis=1)
    if (abs(norm - 1) > 1e-3).any():
        bad = int(np.argmax(abs(norm - 1)))
        raise GripperError(f"grasp {bad}'s quaternion has norm {norm[bad]:.4f}; expected unit w-x-y-z quaternions",
                           file=path, field="robot_pose")
    rotation = Rotation.from_quat(quaternion[:, [1, 2, 3, 0]]).as_matrix()  # scipy reads x-y-z-w
    joints = joint_map.ours(grasp[:, 7:])
    poses = joint_map.root_pose(gripper, _pose(grasp[:, :3], rotation), torch.from_numpy(joints))
    return Grasps(joints, poses, None, "bodex")


def _read_records(content: Any, path: Path, gripper: Gripper, options: ReadOptions, layout: str) -> Grasps:
    """MultiDex's and CMap's ``metadata`` records ``(values, object, robot)``: the pose values, then the joints."""
    if not isinstance(content, dict) or "metadata" not in content:
        raise GripperError(f"expected a dict with 'metadata' records ({layout}), got {type(content).__name__}",
                           file=path)
    joint_map = JointMap.of(gripper, layout, default_order=chain_joint_order(gripper))
    values, objects, robots = [], [], []
    for i, record in enumerate(content["metadata"]):
        values.append(_record_values(record, i, path))
        if isinstance(record, dict):
            record = (None, record.get("object_name"), record.get("robot_name"))
        objects.append(str(record[1]))
        robots.append(str(record[2]))
    if not values:
        raise GripperError("holds no records", file=path, field="metadata")
    found = sorted(set(robots))
    robot = options.robot_name or (joint_map.robot if len(found) > 1 else None)
    keep = [i for i, r in enumerate(robots) if robot is None or r == robot]
    if not keep:
        raise GripperError(f"has no records of robot '{robot}'; it holds {found} (choose one with --robot-name)",
                           file=path)
    before, j = POSE_VALUES[layout], gripper.num_joints
    lengths = sorted({len(values[i]) for i in keep})
    if lengths != [before + j]:
        raise GripperError(f"records of robot {robot or found[0]!r} hold {lengths} values; gripper '{gripper.name}' "
                           f"needs {before} pose values + {j} joints = {before + j}", file=path,
                           field="metadata[*]")
    rows = np.stack([values[i] for i in keep])
    if not np.isfinite(rows).all():
        bad = int(np.flatnonzero(~np.isfinite(rows).all(1))[0])
        raise GripperError(f"record {keep[bad]} holds NaN or infinite values", file=path, field="metadata")
    theirs = rows[:, before:]
    if options.joint_names is not None:  # the user's order for the file's values
        theirs = theirs[:, joint_map.columns(options.joint_names, path)]
    joints = joint_map.ours(theirs)
    rotation = (rot6d_matrix(rows[:, 3:9]) if layout == "multidex"
                else Rotation.from_euler("XYZ", rows[:, 3:6]).as_matrix())  # upper-case XYZ: intrinsic axes
    poses = joint_map.root_pose(gripper, _pose(rows[:, :3], rotation), torch.from_numpy(joints))
    return Grasps(joints, poses, [objects[i] for i in keep], layout,
                  named=joint_map.aliased or options.joint_names is not None)


def rot6d_matrix(values: np.ndarray) -> np.ndarray:
    """``(M, 6)`` -> ``(M, 3, 3)``: the rotation whose first two columns the six numbers are, made
    orthonormal symmetrically in the two, as GenDexGrasp and DRO-Grasp do
    (``robust_compute_rotation_matrix_from_ortho6d``)."""
    def unit(v):
        return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-8)

    x, y = unit(values[:, :3]), unit(values[:, 3:6])
    middle, across = unit(x + y), unit(x - y)
    x, y = unit(middle + across), unit(middle - across)
    return np.stack([x, y, unit(np.cross(x, y))], axis=-1)


def _pose(translation: np.ndarray, rotation: np.ndarray) -> torch.Tensor:
    """``(M, 3)`` metres and ``(M, 3, 3)`` -> ``(M, 4, 4)`` float64."""
    pose = np.tile(np.eye(4), (len(translation), 1, 1))
    pose[:, :3, :3], pose[:, :3, 3] = rotation, translation
    return torch.from_numpy(pose)


def write_grasps(path: str | Path, layout: str, gripper: Gripper, joints: torch.Tensor, poses: torch.Tensor,
                 objects: list[str]) -> None:
    """Write answers in ``layout`` (one of :data:`WRITERS`) to ``path``, through the gripper's joint map.

    Args:
        path: the file to write (the caller stages it: :func:`gripper_cvae.outputs.staged`).
        layout: ``dexgraspnet`` (``.npy``), ``multidex`` or ``cmap`` (``.pt``).
        joints: ``(M, J)`` radians in the gripper's order.
        poses: ``(M, 4, 4)`` the root link's pose in each cloud's (the object's) frame, metres.
        objects: per answer, the object's (or cloud's) name.
    """
    if layout not in WRITERS:
        raise GripperError(f"answers are written in the layouts {sorted(WRITERS)}, not '{layout}'")
    default = chain_joint_order(gripper) if layout in POSE_VALUES else None
    joint_map = JointMap.of(gripper, layout, default_order=default)
    q = joints.detach().double().cpu()
    base = joint_map.base_pose(gripper, poses.detach().double().cpu(), q).numpy()
    theirs = joint_map.theirs(q.numpy())
    translation, rotation = base[:, :3, 3], base[:, :3, :3]
    if layout == "dexgraspnet":
        euler = Rotation.from_matrix(rotation).as_euler("xyz")  # static axes: transforms3d's sxyz
        records = [{"qpos": {**dict(zip(POSE_NAMES, map(float, [*t, *e]))),
                             **dict(zip(joint_map.names, map(float, v)))}, "object_code": name}
                   for t, e, v, name in zip(translation, euler, theirs, objects)]
        save_numpy(path, records)
        return
    pose = (np.concatenate([rotation[:, :, 0], rotation[:, :, 1]], 1) if layout == "multidex"
            else Rotation.from_matrix(rotation).as_euler("XYZ"))  # rot6d columns; intrinsic Euler
    values = torch.from_numpy(np.concatenate([translation, pose, theirs], 1)).float()
    metadata = [(v, name, joint_map.robot) for v, name in zip(values, objects)]
    data = {"metadata": metadata}
    if layout == "multidex":
        data = {"info": {joint_map.robot: {"num_total": len(metadata)}}, **data}
    torch.save(data, path)


WRITERS = {"dexgraspnet": ".npy", "multidex": ".pt", "cmap": ".pt"}
"""The layouts answers are written in (a grasp pipeline reads them back), and their files' suffix."""

READERS: dict[str, Callable[[Any, Path, Gripper, ReadOptions], Grasps]] = {
    "dexgraspnet": _read_dexgraspnet, "unidexgrasp": _read_unidexgrasp, "bodex": _read_bodex,
    "multidex": lambda content, path, gripper, options: _read_records(content, path, gripper, options, "multidex"),
    "cmap": lambda content, path, gripper, options: _read_records(content, path, gripper, options, "cmap")}
"""Layout name -> its reader of a file's content."""
