"""External joint configurations to evaluate on: grasp datasets' files, ``.npy`` and ``.csv`` files.

* The grasp datasets' layouts (DexGraspNet and BODex ``.npy``, UniDexGrasp ``.npz``:
  :mod:`gripper_cvae.grasps.layouts`), told by their content and read through the gripper's joint
  map for the layout (``aliases:`` in its ``gripper.yaml``), with the hand's pose.

* MultiDex, as GenDexGrasp ships it (``MultiDex/{robot}/{robot}.pt``): a dict with ``info``
  and ``metadata``; each record holds ``qpos`` = 3 translation + 6 rotation (rot6d) + the
  joint values, the object name and the robot name. The hand's pose (the first 9 values)
  is dropped: clouds are made in the gripper's root frame, the canonical frame the paper
  evaluates in. The joint values are in the order of the URDF's kinematic chain as
  pytorch-kinematics lists it (``chain.get_joint_parameter_names()``, GenDexGrasp's hand
  model); pass ``joint_names`` when a file uses another order.
* ``.csv``: a header row of joint names (any order, every joint of the gripper), one
  configuration per row, radians.
* ``.npy``: ``(M, J)`` radians in the gripper's joint order (``gripper-cvae grippers list``
  shows it), or a structured array whose field names are the joint names; a ``.npy`` of pickled
  dicts is a grasp dataset's (above), read without running code.

**Joint limits rule.** Values outside the URDF limits are counted per joint (how many, and
the largest excess in radians), reported, and then clamped onto the nearest limit; every
configuration is kept, colliding ones included. Where the order is only assumed (MultiDex
and plain ``.npy`` without ``joint_names``), a joint with most of its values out of range
(in a file of at least 10 configurations) is an error: the file's order almost certainly
differs from the assumed one. A file that names its columns (a ``.csv`` header, a
structured ``.npy``, or ``joint_names``) is taken at its word: real logs carry calibration
offsets and firmware limits wider than the URDF's.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..checkpoints import read_torch_file
from ..errors import GripperError
from ..gripper.collision import SelfCollision
from ..gripper.gripper import Gripper
from ..grasps.layouts import grasps_from
from ..grasps.safe_numpy import read_numpy
from .cloud_files import real_numbers

POSE_VALUES = 9
"""MultiDex ``qpos`` starts with 3 translation and 6 rot6d values before the joints."""


@dataclass
class JointSet:
    """Joint configurations of one gripper from a file.

    Attributes:
        joints: ``(M, J)`` radians in the gripper's joint order, clamped into the limits.
        source: the file read.
        objects: per configuration, the grasped object's name (MultiDex, DexGraspNet), else ``None``.
        out_of_limits: per joint name with values outside its limits, ``(count, largest excess in rad)``.
        poses: ``(M, 4, 4)`` float64, the root link's pose in the object's frame (metres) where the
            layout has one (the grasp datasets), else ``None``.
        layout: the grasp layout read (:data:`gripper_cvae.grasps.layouts.READERS`), else ``None``.
    """

    joints: torch.Tensor
    source: Path
    objects: list[str] | None = None
    out_of_limits: dict[str, tuple[int, float]] = field(default_factory=dict)
    poses: torch.Tensor | None = None
    layout: str | None = None

    def statistics(self, gripper: Gripper, delta: float | None = None) -> dict[str, float | int]:
        """What the paper reports of a dataset: the std of the normalised joints (pooled over
        joints; uniform data gives 1/sqrt(12) = 0.289) and the share of configurations that
        pass the self-collision filter; plus the out-of-limit count."""
        u = gripper.kinematics.normalise(self.joints)
        free = SelfCollision(gripper, delta).free(gripper.keypoints_of(self.joints))
        return {"configurations": len(self.joints), "normalised_std": float(u.std()),
                "collision_free_share": float(free.float().mean()),
                "values_outside_limits": sum(c for c, _ in self.out_of_limits.values())}


def load_joint_set(path: str | Path, gripper: Gripper, joint_names: list[str] | None = None,
                   robot_name: str | None = None, layout: str | None = None) -> JointSet:
    """Read a joint file (``.pt`` MultiDex, ``.csv``, ``.npy``, a grasp dataset's ``.npy`` / ``.npz``) for ``gripper``.

    Args:
        path: the file.
        gripper: the gripper the configurations belong to.
        joint_names: the file's joint order (MultiDex and plain ``.npy`` only); default:
            the URDF chain order (MultiDex) or the gripper's order (``.npy``).
        robot_name: MultiDex: keep only the records of this robot; default: the file must
            hold one robot only.
        layout: a grasp dataset's layout (``dexgraspnet``, ``unidexgrasp``, ``bodex``); default:
            told by the file's content.
    """
    path = Path(path)
    if not path.is_file():
        raise GripperError("joint file not found; expected a MultiDex .pt, a .csv with a header of joint "
                           "names, or a .npy of (M, J) radians", file=path)
    suffix = path.suffix.lower()
    objects = None
    if suffix in (".npy", ".npz"):
        content = read_numpy(path)  # pickled dicts through a restricted unpickler: no code runs
        if layout is not None or not isinstance(content, np.ndarray) or content.dtype.hasobject:
            grasps = grasps_from(content, path, gripper, layout)
            joints = torch.tensor(grasps.joints, dtype=torch.float32)
            # the layout names its joints (through the gripper's map): values beyond the limits are real
            joints, report = _clamp_to_limits(joints, gripper, path, check_order=False)
            return JointSet(joints, path, grasps.objects, report, grasps.poses, grasps.layout)
    if suffix == ".pt":
        values, objects = _read_multidex(path, gripper, robot_name)
        names, stated = joint_names or chain_joint_order(gripper), joint_names is not None
    elif suffix == ".csv":
        (values, names), stated = _read_csv(path), True
    elif suffix == ".npy":
        values, names = _read_npy(content, path)
        stated = names is not None or joint_names is not None
        names = names or joint_names or gripper.joint_names
    else:
        raise GripperError(f"unknown joint file type '{path.suffix}'; use .pt (MultiDex), .csv, .npy or a grasp "
                           f"dataset's .npy / .npz", file=path)
    joints = _reorder(values, names, gripper, path)
    # a file that names its columns states their order: values beyond the limits are then real
    # (calibration offsets, firmware limits wider than the URDF's) and are clamped; only an
    # assumed order is checked against the limits
    joints, report = _clamp_to_limits(joints, gripper, path, check_order=not stated)
    return JointSet(joints, path, objects, report)


def chain_joint_order(gripper: Gripper) -> list[str]:
    """The gripper's joints in the order pytorch-kinematics' chain lists them (GenDexGrasp's order)."""
    import pytorch_kinematics as pk

    chain = pk.build_chain_from_urdf(gripper.urdf_path.read_bytes())
    actuated = set(gripper.joint_names)
    return [n for n in chain.get_joint_parameter_names() if n in actuated]


def _read_multidex(path: Path, gripper: Gripper, robot_name: str | None) -> tuple[np.ndarray, list[str]]:
    data = read_torch_file(path, "MultiDex .pt file")  # tensors, dicts, lists and strings only: no code runs
    if not isinstance(data, dict) or "metadata" not in data:
        raise GripperError("expected a MultiDex dict with 'info' and 'metadata' (records of qpos, object name, "
                           f"robot name), got {type(data).__name__}"
                           f"{' with keys ' + str(sorted(data)) if isinstance(data, dict) else ''}", file=path)
    qpos, objects, robots = [], [], []
    for i, record in enumerate(data["metadata"]):
        if isinstance(record, dict):
            record = (record.get("qpos"), record.get("object_name"), record.get("robot_name"))
        if not isinstance(record, (tuple, list)) or len(record) < 3 or record[0] is None:
            raise GripperError("each record must be (qpos, object_name, robot_name)", file=path,
                               field=f"metadata[{i}]")
        try:
            qpos.append(np.asarray(torch.as_tensor(record[0], dtype=torch.float64)).reshape(-1))
        except (TypeError, ValueError, RuntimeError):
            raise GripperError(f"qpos must be numbers (a tensor or a list of floats), got "
                               f"{type(record[0]).__name__} {str(record[0])[:60]!r}", file=path,
                               field=f"metadata[{i}].qpos") from None
        objects.append(str(record[1]))
        robots.append(str(record[2]))
    if not qpos:
        raise GripperError("holds no records", file=path, field="metadata")
    found = sorted(set(robots))
    if robot_name is None and len(found) > 1:
        raise GripperError(f"holds records of several robots {found}; choose one with robot_name", file=path)
    keep = [i for i, r in enumerate(robots) if robot_name is None or r == robot_name]
    if not keep:
        raise GripperError(f"has no records of robot '{robot_name}'; it holds {found}", file=path)
    lengths = sorted({len(qpos[i]) for i in keep})
    expected = POSE_VALUES + gripper.num_joints
    if lengths != [expected]:
        raise GripperError(f"qpos has {lengths} values; gripper '{gripper.name}' needs {POSE_VALUES} pose values "
                           f"+ {gripper.num_joints} joints = {expected}", file=path, field="metadata[*].qpos")
    values = np.stack([qpos[i][POSE_VALUES:] for i in keep])
    return values, [objects[i] for i in keep]


def _read_csv(path: Path) -> tuple[np.ndarray, list[str]]:
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError as exc:
        raise GripperError(f"is not UTF-8 text (byte {exc.start}: {exc.reason}); expected a CSV with a header of "
                           f"joint names and one configuration per row", file=path) from None
    if not rows:
        raise GripperError("is empty; expected a header of joint names and one configuration per row", file=path)
    names = [n.strip() for n in rows[0]]
    try:
        values = np.array([[float(v) for v in row] for row in rows[1:] if row], dtype=np.float64)
    except ValueError as exc:
        raise GripperError(f"has a value that is not a number ({exc}); the first row must be the joint names "
                           f"and every other row radians", file=path) from None
    if values.size == 0:
        raise GripperError("has a header but no configurations", file=path)
    if values.ndim != 2 or values.shape[1] != len(names):
        raise GripperError(f"rows must have one value per header name ({len(names)})", file=path)
    return values, names


def _read_npy(arr: np.ndarray, path: Path) -> tuple[np.ndarray, list[str] | None]:
    if arr.dtype.names:  # structured: the field names are the joint names
        names = list(arr.dtype.names)
        for n in names:
            real_numbers(arr[n], path, f"joint field {n!r}")
        return np.stack([arr[n].astype(np.float64) for n in names], axis=-1).reshape(-1, len(names)), names
    real_numbers(arr, path, "joint values")
    if arr.ndim != 2:
        raise GripperError(f"expected (M, J) radians, got shape {arr.shape}", file=path)
    return arr.astype(np.float64), None


def _reorder(values: np.ndarray, names: list[str], gripper: Gripper, path: Path) -> torch.Tensor:
    expected = gripper.joint_names
    if len(names) != values.shape[1]:
        raise GripperError(f"has {values.shape[1]} joint values per configuration but {len(names)} joint names "
                           f"were given", file=path)
    missing, unknown = sorted(set(expected) - set(names)), sorted(set(names) - set(expected))
    if missing or unknown or len(set(names)) != len(names):
        raise GripperError(f"joint names do not match gripper '{gripper.name}': missing {missing}, unknown "
                           f"{unknown}; its joints are {expected}", file=path)
    if not np.isfinite(values).all():
        rows = np.flatnonzero(~np.isfinite(values).all(axis=1))
        raise GripperError(f"{len(rows)} configuration(s) contain NaN or infinite values, first at row {rows[0]}",
                           file=path)
    order = [names.index(n) for n in expected]
    return torch.tensor(values[:, order], dtype=torch.float32)


def _clamp_to_limits(joints: torch.Tensor, gripper: Gripper, path: Path, check_order: bool
                     ) -> tuple[torch.Tensor, dict[str, tuple[int, float]]]:
    k = gripper.kinematics
    excess = torch.maximum(k.lower - joints, joints - k.upper).clamp_min(0)  # (M, J) radians
    # float32 rounding of limits read from the URDF: not an excess worth reporting
    outside = excess > 1e-6
    report = {name: (int(outside[:, j].sum()), float(excess[:, j].max()))
              for j, name in enumerate(gripper.joint_names) if outside[:, j].any()}
    wrong = [name for j, name in enumerate(gripper.joint_names)
             if check_order and len(joints) >= 10 and outside[:, j].float().mean() > 0.5]
    if wrong:
        raise GripperError(f"most values of joints {wrong} lie outside their URDF limits: the file's joint order "
                           f"is probably not the assumed one; name the file's columns in order (--joint-names "
                           f"NAME,NAME,...; Python: joint_names=[...])", file=path)
    return joints.clamp(k.lower, k.upper), report
