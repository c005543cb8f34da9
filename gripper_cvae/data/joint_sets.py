"""External joint configurations to evaluate on: grasp datasets' files, ``.npy`` and ``.csv`` files.

* The grasp datasets' layouts (:mod:`gripper_cvae.grasps.layouts`): DexGraspNet and BODex ``.npy``,
  UniDexGrasp ``.npz``, MultiDex (as GenDexGrasp ships it, ``MultiDex/{robot}/{robot}.pt``) and
  DRO-Grasp's CMap ``.pt``; told by their content, read through the gripper's joint map for the
  layout (``aliases:`` in its ``gripper.yaml``), with the hand's pose in the object's frame
  (:attr:`JointSet.poses`). A ``.pt`` file's values follow the URDF's kinematic chain as
  pytorch-kinematics lists it (the order those projects' hand models use) unless the map or
  ``joint_names`` says otherwise.
* ``.csv``: a header row of joint names (any order, every joint of the gripper), one
  configuration per row, radians.
* ``.npy``: ``(M, J)`` radians in the gripper's joint order (``gripper-cvae grippers list``
  shows it), or a structured array whose field names are the joint names; a ``.npy`` of pickled
  dicts is a grasp dataset's (above), read without running code.

**Joint limits rule.** Values outside the URDF limits are counted per joint (how many, and
the largest excess in radians), reported, and then clamped onto the nearest limit; every
configuration is kept, colliding ones included. Where the order is only assumed (a ``.pt``
without a joint map and plain ``.npy`` without ``joint_names``), a joint with most of its values out of range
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
from ..grasps.layouts import ReadOptions, grasps_from
from ..grasps.safe_numpy import read_numpy
from .cloud_files import real_numbers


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
        joint_names: the file's joint order (``.pt`` and plain ``.npy`` only); default:
            the URDF chain order (``.pt``) or the gripper's order (``.npy``).
        robot_name: MultiDex and CMap: keep only the records of this robot; default: all where the
            file holds one robot, else those of the map's robot name (the gripper's name).
        layout: a grasp dataset's layout (``dexgraspnet``, ``unidexgrasp``, ``bodex``, ``multidex``,
            ``cmap``); default: told by the file's content.
    """
    path = Path(path)
    if not path.is_file():
        raise GripperError("joint file not found; expected a MultiDex .pt, a .csv with a header of joint "
                           "names, or a .npy of (M, J) radians", file=path)
    suffix = path.suffix.lower()
    if suffix in (".pt", ".npy", ".npz"):
        # .pt by torch.load(weights_only=True); pickled .npy / .npz through a restricted unpickler: no code runs
        content = read_torch_file(path, "MultiDex or CMap .pt") if suffix == ".pt" else read_numpy(path)
        if suffix != ".npy" or layout is not None or not isinstance(content, np.ndarray) or content.dtype.hasobject:
            grasps = grasps_from(content, path, gripper, layout, ReadOptions(robot_name, joint_names))
            joints = torch.tensor(grasps.joints, dtype=torch.float32)
            # values whose joints are stated are real beyond the limits; an assumed order is checked
            joints, report = _clamp_to_limits(joints, gripper, path, check_order=not grasps.named)
            return JointSet(joints, path, grasps.objects, report, grasps.poses, grasps.layout)
    if suffix == ".csv":
        (values, names), stated = _read_csv(path), True
    elif suffix == ".npy":
        values, names = _read_npy(content, path)
        stated = names is not None or joint_names is not None
        names = names or joint_names or gripper.joint_names
    else:
        raise GripperError(f"unknown joint file type '{path.suffix}'; use .pt (MultiDex, CMap), .csv, .npy or a "
                           f"grasp dataset's .npy / .npz", file=path)
    joints = _reorder(values, names, gripper, path)
    # a file that names its columns states their order: values beyond the limits are then real
    # (calibration offsets, firmware limits wider than the URDF's) and are clamped; only an
    # assumed order is checked against the limits
    joints, report = _clamp_to_limits(joints, gripper, path, check_order=not stated)
    return JointSet(joints, path, None, report)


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
