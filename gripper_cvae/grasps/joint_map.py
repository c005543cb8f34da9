"""A grasp layout's joint names and hand frame, mapped onto a gripper: ``aliases:`` in its ``gripper.yaml``.

Grasp datasets describe a hand with their own model of it: DexGraspNet's MJCF Shadow numbers each
finger's joints from the tip (``robot0:FFJ3`` .. ``FFJ0``) and flips two abduction axes, BODex uses
the Shadow's own ``rh_FFJ4`` .. ``rh_FFJ1``, and each gives the hand's pose as the pose of its own
base link. A gripper folder says how such a layout maps onto its URDF::

    aliases:
      dexgraspnet:
        description: DexGraspNet's MJCF Shadow (grasp_generation/mjcf/shadow_hand_wrist_free.xml)
        base: palm                      # their pose is of this link of ours
        joints:
          robot0:FFJ3: {joint: index_finger_joint1, sign: -1, range: [-0.349, 0.349]}
          robot0:FFJ2: {joint: index_finger_joint2, range: [0, 1.571]}
          ...

so that ``ours = sign * theirs + offset`` for each joint, and the hand's root pose is the layout's
base pose times the inverse of the base link's pose in our root frame (by FK at the configuration).
Where their hand frame is no link of ours (the LEAP's ``palm_lower`` against ghand's export),
``origin: {xyz, rpy}`` places it in ``base``'s frame as a URDF ``<origin>`` would.
A layout without a map uses this gripper's own joint names and root link. ``grippers check``
tests each map's stated ranges against the URDF's limits (:meth:`JointMap.range_problems`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from ..errors import GripperError
from ..gripper.gripper import Gripper

RANGE_OVERLAP = 0.5
"""A mapped range must cover at least this share of our joint's range (a flipped sign or a wrong
joint on an asymmetric range covers none of it)."""


@dataclass(frozen=True)
class JointMap:
    """One layout's joints as a gripper's.

    Attributes:
        layout: the layout's name (``aliases.<layout>``).
        names: the layout's ``N`` joint names, in its order for unnamed values.
        column: ``(J,)`` for each of our joints, its column among ``names``.
        sign, offset: ``(J,)``: ours = sign * theirs + offset.
        base: our link whose frame the layout's hand pose gives.
        ranges: ``(J, 2)`` the layout's stated limits of each of our joints, NaN where not stated.
        source: the gripper's manifest, for messages.
        robot: the robot's name in the layout's files (``aliases.<layout>.robot``, else the gripper's name).
        origin: ``(4, 4)`` the layout's hand frame in ``base``'s frame (``aliases.<layout>.origin``; identity).
        aliased: whether the map comes from ``aliases.<layout>`` (else the identity).
    """

    layout: str
    names: list[str]
    column: np.ndarray
    sign: np.ndarray
    offset: np.ndarray
    base: str
    ranges: np.ndarray
    source: Path
    robot: str
    origin: np.ndarray = field(default_factory=lambda: np.eye(4))
    aliased: bool = True

    @classmethod
    def of(cls, gripper: Gripper, layout: str, default_order: list[str] | None = None) -> JointMap:
        """The map ``aliases.<layout>`` of ``gripper``'s manifest, or the identity: our names (in
        ``default_order`` if given: a permutation of them), our root link."""
        ours = gripper.joint_names
        spec = gripper.manifest.aliases.get(layout)
        file = gripper.manifest_file
        if spec is None:
            names = list(default_order or ours)
            j = len(ours)
            return cls(layout, names, np.array([names.index(o) for o in ours]), np.ones(j), np.zeros(j),
                       gripper.kinematics.link_names[0], np.full((j, 2), np.nan), file, gripper.name, aliased=False)
        where = f"aliases.{layout}"
        targets = {theirs: alias.joint for theirs, alias in spec.joints.items()}
        unknown = {t: o for t, o in targets.items() if o not in ours}
        if unknown:
            raise GripperError(f"maps onto joints this gripper does not have: {unknown}; its joints are {ours}",
                               file=file, field=f"{where}.joints")
        mapped = list(targets.values())
        missing = [o for o in ours if o not in mapped]
        twice = sorted({o for o in mapped if mapped.count(o) > 1})
        if missing or twice:
            raise GripperError(f"must map every joint of this gripper once: missing {missing}, more than once {twice}",
                               file=file, field=f"{where}.joints")
        base = spec.base or gripper.kinematics.link_names[0]
        if base not in gripper.kinematics.link_names:
            raise GripperError(f"link '{base}' is not in the URDF; its links are {gripper.kinematics.link_names}",
                               file=file, field=f"{where}.base")
        names = list(spec.order or spec.joints)
        by_ours = {alias.joint: (theirs, alias) for theirs, alias in spec.joints.items()}
        rows = [by_ours[o] for o in ours]
        origin = np.eye(4)
        if spec.origin is not None:  # URDF's rpy: fixed axes x, then y, then z (scipy's lower-case "xyz")
            origin[:3, :3] = Rotation.from_euler("xyz", spec.origin.rpy).as_matrix()
            origin[:3, 3] = spec.origin.xyz
        return cls(layout, names, np.array([names.index(t) for t, _ in rows]),
                   np.array([a.sign for _, a in rows]), np.array([a.offset for _, a in rows]), base,
                   np.array([a.range if a.range is not None else [np.nan, np.nan] for _, a in rows], dtype=float),
                   file, spec.robot or gripper.name, origin)

    def ours(self, values: np.ndarray) -> np.ndarray:
        """``(M, N)`` the layout's values in its order -> ``(M, J)`` ours (radians or metres)."""
        return values[:, self.column] * self.sign + self.offset

    def theirs(self, q: np.ndarray) -> np.ndarray:
        """``(M, J)`` our joints -> ``(M, N)`` the layout's values in its order."""
        out = np.zeros((len(q), len(self.names)))
        out[:, self.column] = (q - self.offset) * self.sign
        return out

    def columns(self, names: list[str], file: Path | str) -> np.ndarray:
        """For a file that names its values: ``(N,)`` where each of :attr:`names` is among ``names``."""
        missing = [n for n in self.names if n not in names]
        extra = [n for n in names if n not in self.names]
        if missing or extra:
            mapping = (f"aliases.{self.layout} in {self.source}" if self.aliased
                       else f"this gripper's own joint names ({self.source} has no aliases.{self.layout})")
            raise GripperError(f"its joint names do not match {mapping}: missing {missing}, unknown {extra}", file=file)
        return np.array([names.index(n) for n in self.names])

    def root_pose(self, gripper: Gripper, base_pose: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """``(M, 4, 4)`` the layout's base-link pose (in the object's frame) -> our root link's pose there,
        at our joints ``q`` ``(M, J)``."""
        return base_pose @ torch.linalg.inv(self._base_in_root(gripper, q))

    def base_pose(self, gripper: Gripper, root_pose: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """The inverse of :meth:`root_pose`: our root pose -> the layout's base-link pose."""
        return root_pose @ self._base_in_root(gripper, q)

    def _base_in_root(self, gripper: Gripper, q: torch.Tensor) -> torch.Tensor:
        """``(M, 4, 4)`` the layout's hand frame in our root frame at ``q``: the base link's pose, then the origin."""
        k = gripper.kinematics
        link = k(q.to(torch.float32))[:, k.link_names.index(self.base)].to(torch.float64)
        return link @ torch.from_numpy(self.origin)

    def range_problems(self, gripper: Gripper) -> list[str]:
        """Joints whose stated range, mapped by sign and offset, covers less than :data:`RANGE_OVERLAP`
        of the URDF's: a wrong sign, offset or joint."""
        k = gripper.kinematics
        lower, upper = k.lower.double().numpy(), k.upper.double().numpy()
        mapped = np.sort(self.ranges * self.sign[:, None] + self.offset[:, None], axis=1)
        overlap = np.minimum(mapped[:, 1], upper) - np.maximum(mapped[:, 0], lower)
        problems = []
        for j in np.flatnonzero(np.isfinite(mapped[:, 0])):
            if overlap[j] < RANGE_OVERLAP * (upper[j] - lower[j]):
                problems.append(f"aliases.{self.layout}: {self.names[self.column[j]]} -> {k.joint_names[j]}: the "
                                f"stated range {self.ranges[j].tolist()} maps to {np.round(mapped[j], 4).tolist()}, "
                                f"which covers {max(overlap[j], 0) / (upper[j] - lower[j]):.0%} of the URDF's "
                                f"[{lower[j]:.4f}, {upper[j]:.4f}]: check its sign, offset and joint")
        return problems


def chain_joint_order(gripper: Gripper) -> list[str]:
    """The gripper's joints in the order pytorch-kinematics' chain lists them: the order GenDexGrasp's
    and DRO-Grasp's hand models give a file's joint values in (``chain.get_joint_parameter_names()``)."""
    import pytorch_kinematics as pk  # loaded on first use: it builds a chain from the URDF

    chain = pk.build_chain_from_urdf(gripper.urdf_path.read_bytes())
    actuated = set(gripper.joint_names)
    return [n for n in chain.get_joint_parameter_names() if n in actuated]
