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
==============  ======  ====================================================================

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

from ..errors import GripperError
from ..gripper.gripper import Gripper
from .joint_map import JointMap
from .safe_numpy import read_numpy

POSE_NAMES = ("WRJTx", "WRJTy", "WRJTz", "WRJRx", "WRJRy", "WRJRz")
"""DexGraspNet's and UniDexGrasp's hand pose entries of ``qpos``: translation (m), then static x-y-z Euler angles."""

BODEX_GRASP_STAGE = 1
"""BODex's stages per grasp: pregrasp, grasp, squeeze; the grasp is the one a dataset's users evaluate."""


@dataclass
class Grasps:
    """Grasps read from a dataset's file.

    Attributes:
        joints: ``(M, J)`` the gripper's joints in its order (radians), as the file gives them (not clamped).
        poses: ``(M, 4, 4)`` float64: the gripper's root link in the object's frame (a root-frame point
            ``x`` is at ``R x + t``, metres), or ``None`` for a layout without a pose.
        objects: per grasp, the object's name where the layout has one.
        layout: the layout read.
    """

    joints: np.ndarray
    poses: torch.Tensor | None
    objects: list[str] | None
    layout: str


def read_grasps(path: str | Path, gripper: Gripper, layout: str | None = None) -> Grasps:
    """Read ``path`` in ``layout`` (default: told by its content) for ``gripper``."""
    path = Path(path)
    if not path.is_file():
        raise GripperError(f"grasp file not found; expected one of the layouts {sorted(READERS)}", file=path)
    return grasps_from(read_numpy(path), path, gripper, layout)


def grasps_from(content: Any, path: Path, gripper: Gripper, layout: str | None = None) -> Grasps:
    """The grasps of a file's content (:func:`~.safe_numpy.read_numpy`) in ``layout`` (default: told by it)."""
    if layout is not None and layout not in READERS:
        raise GripperError(f"unknown layout '{layout}'; expected one of {sorted(READERS)}", file=path)
    return READERS[layout or detect_layout(content, path)](content, path, gripper)


def detect_layout(content: Any, path: Path) -> str:
    """The layout a file's content is in: a dict with ``robot_pose`` is BODex's, a dict with ``qpos`` and
    ``plane`` UniDexGrasp's, a list of dicts with ``qpos`` DexGraspNet's."""
    if isinstance(content, dict) and "robot_pose" in content:
        return "bodex"
    if isinstance(content, dict) and "qpos" in content:
        return "unidexgrasp"
    records = _records(content)
    if records and all(isinstance(r, dict) and "qpos" in r for r in records):
        return "dexgraspnet"
    kind = f"a dict with keys {sorted(map(str, content))}" if isinstance(content, dict) else \
        f"an array of shape {getattr(content, 'shape', '?')} and dtype {getattr(content, 'dtype', '?')}"
    raise GripperError(f"holds {kind}, in none of the grasp layouts: a list of dicts with 'qpos' (DexGraspNet), "
                       f"a dict with 'qpos' and 'plane' (UniDexGrasp) or a dict with 'robot_pose' and "
                       f"'joint_names' (BODex)", file=path)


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


def _read_dexgraspnet(content: Any, path: Path, gripper: Gripper) -> Grasps:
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


def _read_unidexgrasp(content: Any, path: Path, gripper: Gripper) -> Grasps:
    if not isinstance(content, dict) or "qpos" not in content:
        raise GripperError("expected an .npz with 'qpos' (UniDexGrasp)", file=path)
    joints, poses = _qpos_grasps([content["qpos"]], path, gripper, "UniDexGrasp", lambda i: "qpos")
    return Grasps(joints, poses, None, "unidexgrasp")


def _read_bodex(content: Any, path: Path, gripper: Gripper) -> Grasps:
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


def _pose(translation: np.ndarray, rotation: np.ndarray) -> torch.Tensor:
    """``(M, 3)`` metres and ``(M, 3, 3)`` -> ``(M, 4, 4)`` float64."""
    pose = np.tile(np.eye(4), (len(translation), 1, 1))
    pose[:, :3, :3], pose[:, :3, 3] = rotation, translation
    return torch.from_numpy(pose)


READERS: dict[str, Callable[[Any, Path, Gripper], Grasps]] = {
    "dexgraspnet": _read_dexgraspnet, "unidexgrasp": _read_unidexgrasp, "bodex": _read_bodex}
"""Layout name -> its reader of a file's content."""
