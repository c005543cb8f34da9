"""Batched forward kinematics of a gripper's link tree, with mimic and held joints.

The joint vector of the model holds only the *actuated* joints. Mimic joints
(``q_m = multiplier * q_a + offset``) and joints held at a constant (``joints.fixed``
in the manifest) are expanded inside :class:`Kinematics`, so callers never see them.

FK is evaluated level by level over the link tree: all links at one depth are posed at
once, with the batch as the innermost dimension, so the cost grows with the tree's depth
(about 6 for a hand), not with its number of links. The URDF is parsed by yourdfpy, and
the result is checked against yourdfpy's and pytorch-kinematics' FK in the tests; on the
CPU it runs 2.5x-5x faster than pytorch-kinematics' ``forward_kinematics_tensor``
(``benchmarks/data_pipeline.py`` prints the ratio).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import yourdfpy

from ..errors import GripperError
from .joints import MOVABLE


class Kinematics(torch.nn.Module):
    """Forward kinematics for a ``(B, J)`` batch of actuated joints.

    Args:
        urdf: the parsed model.
        actuated: actuated joint names, the order of the joint vector.
        fixed: movable joints held at a constant value (rad or m).
        file: the URDF path, for error messages.

    Attributes:
        link_names: the ``L`` links, parents before children (root first).
        joint_names: the ``J`` actuated joints.
        lower, upper: ``(J,)`` joint limits (rad or m).
    """

    def __init__(self, urdf: yourdfpy.URDF, actuated: list[str], fixed: dict[str, float], file: Path | str):
        super().__init__()
        _check_joints(urdf, [*actuated, *fixed], file)
        self.joint_names = list(actuated)
        self.link_names = _links_by_depth(urdf)
        lower, upper = _limits(urdf, self.joint_names, file)
        tree = _tree(urdf, self.link_names, self.joint_names, fixed, file)
        f32 = dict(dtype=torch.float32)
        self.register_buffer("lower", torch.tensor(lower, **f32))
        self.register_buffer("upper", torch.tensor(upper, **f32))
        for name, value in zip(("_const", "_sin", "_cos", "_lin"), _motion_terms(tree)):
            # stored component-major (3, 4, L, 1): see frames()
            self.register_buffer(name, torch.tensor(value.transpose(1, 2, 0)[..., None].copy(), **f32))
        self.register_buffer("_expand", torch.tensor(tree.expand.T, **f32))
        self.register_buffer("_offset", torch.tensor(tree.offset, **f32))
        # links are sorted by depth, so each level is a contiguous slice whose parents
        # lie in the previous slice
        bounds = np.flatnonzero(np.diff(tree.depth)) + 1
        self._levels = [(int(a), int(b)) for a, b in zip(np.r_[0, bounds], np.r_[bounds, len(self.link_names)])]
        self.register_buffer("_parent", torch.tensor(tree.parent))
        # for derivatives: each joint's axis in its child link's frame, and which joints move
        # which link: ancestry (L, L) times the joint expansion (L, J). Not persistent: they
        # are derived from the URDF, so checkpoints need not carry them
        ancestry = np.eye(len(self.link_names))
        for i in range(1, len(self.link_names)):
            ancestry[i] += ancestry[tree.parent[i]]
        self.register_buffer("_rot_axis", torch.tensor(tree.rot_axis, **f32), persistent=False)
        self.register_buffer("_trans_axis", torch.tensor(tree.trans_axis, **f32), persistent=False)
        self.register_buffer("_moved_by", torch.tensor(np.einsum("la,aj->laj", ancestry, tree.expand), **f32),
                             persistent=False)

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def parents(self) -> list[int]:
        """For each link, the index of its parent link (0 for the root itself)."""
        return self._parent.tolist()

    def link_joint_values(self, q: torch.Tensor) -> torch.Tensor:
        """``(B, J)`` actuated joints -> ``(B, L)`` value of the joint above each link (mimic and
        held joints expanded; 0 for fixed joints and the root)."""
        return torch.addmm(self._offset, q, self._expand)

    def link_index(self, names: list[str]) -> torch.Tensor:
        """``(len(names),)`` indices of links into the ``L`` axis of :meth:`forward`."""
        return torch.tensor([self.link_names.index(n) for n in names], dtype=torch.long)

    def forward(self, q: torch.Tensor) -> torch.Tensor:
        """Link poses in the root frame.

        Args:
            q: ``(B, J)`` actuated joints (rad, or m for prismatic joints).

        Returns:
            ``(B, L, 4, 4)`` homogeneous transforms (metres), links in ``link_names`` order.
        """
        frames = self.frames(q)
        bottom = frames.new_tensor([0.0, 0.0, 0.0, 1.0]).expand(*frames.shape[:2], 1, 4)
        return torch.cat([frames, bottom], dim=-2)

    def frames(self, q: torch.Tensor, links: torch.Tensor | None = None) -> torch.Tensor:
        """Like :meth:`forward` without the constant last row.

        Args:
            q: ``(B, J)`` actuated joints.
            links: optional ``(L',)`` link indices (:meth:`link_index`) to return.

        Returns:
            ``(B, L', 3, 4)`` frames ``[R | t]`` (metres). The tensor is a view of
            component-major memory (batch innermost), which keeps every step elementwise and
            contiguous; call ``.contiguous()`` if you need row-major memory.
        """
        value = self.link_joint_values(q).T  # (L, B): each link's joint value
        local = (self._const + torch.sin(value) * self._sin + (1 - torch.cos(value)) * self._cos
                 + value * self._lin)  # (3, 4, L, B)
        levels = [local[:, :, :1].expand(-1, -1, -1, q.shape[0])]
        for (start, stop), (prev_start, _) in zip(self._levels[1:], self._levels):
            parent = levels[-1][:, :, self._parent[start:stop] - prev_start]  # (3, 4, n, B)
            # parent @ local for n x B frames at once, unrolled over the inner dimension
            child = local[:, :, start:stop]
            frame = parent[:, 0, None] * child[None, 0]
            frame.addcmul_(parent[:, 1, None], child[None, 1]).addcmul_(parent[:, 2, None], child[None, 2])
            frame[:, 3] += parent[:, 3]
            levels.append(frame)
        out = torch.cat(levels, dim=2)
        if links is not None:
            out = out[:, :, links.to(out.device)]
        return out.permute(3, 2, 0, 1)

    def frame_derivatives(self, q: torch.Tensor, links: torch.Tensor | None = None
                          ) -> tuple[torch.Tensor, torch.Tensor]:
        """Frames and their exact derivatives in the actuated joints (mimic joints included).

        A revolute joint with world axis ``w`` at ``o`` turns every link below it:
        ``dR = [w]x R`` and ``dt = w x (t - o)``; a prismatic one with world axis ``v``
        moves them by ``dt = v``. Summed over the link's ancestors, weighted by how each
        joint follows the actuated ones.

        Args:
            q: ``(B, J)`` actuated joints.
            links: optional ``(L',)`` link indices (:meth:`link_index`).

        Returns:
            ``(B, L', 3, 4)`` frames ``[R | t]`` (metres) and ``(B, L', J, 3, 4)``
            their derivatives (per radian, or per metre for prismatic joints).
        """
        frames = self.frames(q).contiguous()
        rot, pos = frames[..., :3], frames[..., 3]
        w = rot @ self._rot_axis[:, :, None]  # (B, L, 3, 1) world axes of the joints above each link
        v = (rot @ self._trans_axis[:, :, None]).squeeze(-1)
        w = w.squeeze(-1)
        moved_by = self._moved_by if links is None else self._moved_by[links.to(q.device)]  # (L', L, J)
        omega = torch.einsum("laj,bax->bljx", moved_by, w)  # (B, L', J, 3)
        shift = torch.einsum("laj,bax->bljx", moved_by, v - torch.linalg.cross(w, pos))
        if links is not None:
            frames = frames[:, links.to(q.device)]
        d_rot = torch.linalg.cross(omega[..., None, :], frames[:, :, None, :, :3].transpose(-1, -2)).transpose(-1, -2)
        d_pos = torch.linalg.cross(omega, frames[:, :, None, :, 3].expand_as(omega)) + shift
        return frames, torch.cat([d_rot, d_pos[..., None]], dim=-1)

    def normalise(self, q: torch.Tensor) -> torch.Tensor:
        """Radians to the paper's ``[0, 1]`` per joint range: ``(B, J) -> (B, J)``."""
        return (q - self.lower) / (self.upper - self.lower)

    def denormalise(self, u: torch.Tensor) -> torch.Tensor:
        """``[0, 1]`` per joint range back to radians: ``(B, J) -> (B, J)``."""
        return self.lower + u * (self.upper - self.lower)


def _links_by_depth(urdf: yourdfpy.URDF) -> list[str]:
    children: dict[str, list[str]] = {}
    for j in urdf.robot.joints:
        children.setdefault(j.parent, []).append(j.child)
    roots = [ln.name for ln in urdf.robot.links if ln.name not in {j.child for j in urdf.robot.joints}]
    order, level = [], roots[:1]
    while level:
        order.extend(level)
        level = [c for link in level for c in children.get(link, [])]
    return order


def _joint_expression(name: str, joints: dict, actuated: list[str], fixed: dict[str, float],
                      file, _seen: tuple = ()) -> tuple[np.ndarray, float]:
    """The joint's value as ``row @ q_actuated + const`` (follows mimic chains)."""
    row = np.zeros(len(actuated))
    if name in actuated:
        row[actuated.index(name)] = 1.0
        return row, 0.0
    if name in fixed:
        return row, float(fixed[name])
    mimic = joints[name].mimic
    if mimic is None:
        raise GripperError(
            f"joint '{name}' is movable but neither actuated, held under 'joints.fixed', nor a <mimic>; "
            f"add it to 'joints.actuated' or 'joints.fixed' in gripper.yaml", file=file)
    if mimic.joint in _seen or mimic.joint not in joints:
        raise GripperError(f"joint '{name}' mimics '{mimic.joint}', which is missing or circular", file=file)
    base_row, base_const = _joint_expression(mimic.joint, joints, actuated, fixed, file, _seen + (name,))
    mult = 1.0 if mimic.multiplier is None else float(mimic.multiplier)
    off = 0.0 if mimic.offset is None else float(mimic.offset)
    return mult * base_row, mult * base_const + off


def _check_joints(urdf: yourdfpy.URDF, names: list[str], file: Path | str) -> None:
    """Every named joint exists in the URDF and can move."""
    joints = urdf.joint_map
    for name in names:
        if name not in joints:
            raise GripperError(f"joint '{name}' is not in the URDF; its joints are {sorted(joints)}", file=file)
        if joints[name].type not in MOVABLE:
            raise GripperError(f"joint '{name}' is {joints[name].type}, expected one of {MOVABLE}", file=file)


def _limits(urdf: yourdfpy.URDF, names: list[str], file: Path | str) -> tuple[list[float], list[float]]:
    """Lower and upper limits of the actuated joints (rad or m), each a usable interval."""
    lower, upper = [], []
    for name in names:
        limit = urdf.joint_map[name].limit
        if limit is None or limit.lower is None or limit.upper is None or limit.lower >= limit.upper:
            raise GripperError(
                f"actuated joint '{name}' has no usable <limit lower=.. upper=..> "
                f"(got {None if limit is None else (limit.lower, limit.upper)}); add limits to the URDF "
                f"or hold the joint at a value under 'joints.fixed' in gripper.yaml", file=file)
        lower.append(limit.lower)
        upper.append(limit.upper)
    return lower, upper


@dataclass
class _Tree:
    """The URDF's link tree as arrays over links sorted by depth (``L`` links, ``J`` actuated joints)."""

    origin: np.ndarray      # (L, 4, 4) each link's joint origin in its parent's frame
    rot_axis: np.ndarray    # (L, 3) unit axis of a revolute joint, else 0
    trans_axis: np.ndarray  # (L, 3) unit axis of a prismatic joint, else 0
    expand: np.ndarray      # (L, J) the link's joint value = expand @ q + offset (zero row: fixed)
    offset: np.ndarray      # (L,)
    parent: np.ndarray      # (L,) parent link index (0 for the root)
    depth: np.ndarray       # (L,)


def _tree(urdf: yourdfpy.URDF, links: list[str], actuated: list[str], fixed: dict[str, float],
          file: Path | str) -> _Tree:
    index = {name: i for i, name in enumerate(links)}
    child_joint = {j.child: j for j in urdf.robot.joints}
    n = len(links)
    tree = _Tree(np.tile(np.eye(4), (n, 1, 1)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, len(actuated))),
                 np.zeros(n), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64))
    for i, link in enumerate(links[1:], start=1):
        joint = child_joint[link]
        tree.parent[i] = index[joint.parent]
        tree.depth[i] = tree.depth[tree.parent[i]] + 1
        if joint.origin is not None:
            tree.origin[i] = joint.origin
        if joint.type not in MOVABLE:
            continue
        axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
        (tree.trans_axis if joint.type == "prismatic" else tree.rot_axis)[i] = axis / np.linalg.norm(axis)
        tree.expand[i], tree.offset[i] = _joint_expression(joint.name, urdf.joint_map, actuated, fixed, file)
    return tree


def _motion_terms(tree: _Tree) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The four constant ``(L, 3, 4)`` terms of each link's local frame ``[R | t]`` = origin @ joint motion.

    With Rodrigues, ``R = O + sin q (O K) + (1 - cos q) (O K^2)`` and ``t = o + q (O a)`` for
    prismatic joints, so the local frames cost only elementwise work at run time.
    """
    n, axis = len(tree.origin), tree.rot_axis
    skew = np.zeros((n, 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    skew = skew - skew.transpose(0, 2, 1)
    rot = tree.origin[:, :3, :3]
    const, sin_term, cos_term, lin_term = (np.zeros((n, 3, 4)) for _ in range(4))
    const[:, :, :3], const[:, :, 3] = rot, tree.origin[:, :3, 3]
    sin_term[:, :, :3] = rot @ skew
    cos_term[:, :, :3] = rot @ skew @ skew
    lin_term[:, :, 3] = np.einsum("lij,lj->li", rot, tree.trans_axis)
    return const, sin_term, cos_term, lin_term
