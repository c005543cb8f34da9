"""Which of a URDF's joints a gripper's joint vector holds, and where its URDF is: torch-free.

``gripper-cvae grippers list`` counts each gripper's actuated joints from here without loading
the gripper (whose kinematics and meshes import torch and read every mesh);
:func:`~gripper_cvae.gripper.gripper.load_gripper` builds its kinematics from the same answer.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import GripperError
from . import assets
from .manifest import Manifest

MOVABLE = ("revolute", "continuous", "prismatic")
"""URDF joint types that move (the others are fixed, or kinds no gripper here uses)."""


def urdf_file(folder: Path, manifest: Manifest, manifest_file: Path, log=print) -> Path:
    """The gripper's URDF: ``model.urdf`` under its asset source's root (fetched if need be) or its folder."""
    root = assets.resolve(manifest.model.source, manifest_file, log=log) if manifest.model.source is not None \
        else folder
    path = root / manifest.model.urdf
    if not path.is_file():
        raise GripperError(f"the URDF '{manifest.model.urdf}' does not exist (looked for {path})",
                           file=manifest_file, field="model.urdf")
    return path


def actuated_joints(manifest: Manifest, urdf, urdf_path: Path, manifest_file: Path) -> list[str]:
    """``joints.actuated``, or every movable joint of the parsed ``urdf`` (yourdfpy) without ``<mimic>``
    that is not held under ``joints.fixed``, in URDF order; a name the URDF lacks is refused by field."""
    joints = manifest.joints
    actuated = joints.actuated
    if actuated is None:
        actuated = [j.name for j in urdf.robot.joints
                    if j.type in MOVABLE and j.mimic is None and j.name not in joints.fixed]
    for field, names in (("joints.actuated", actuated), ("joints.fixed", list(joints.fixed))):
        for j in names:
            if j not in urdf.joint_map:
                raise GripperError(f"joint '{j}' is not in the URDF {urdf_path.name}; its joints are "
                                   f"{sorted(urdf.joint_map)}", file=manifest_file, field=field)
    return actuated
