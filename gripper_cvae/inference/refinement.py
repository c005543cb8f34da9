"""Refinement: a few Gauss-Newton steps from the CVAE's answer to the joints that fit the cloud.

The cost, for observed points ``p_i`` matched to points ``m_i(q)`` of the gripper's own
surface (moved by differentiable FK) with outward normals ``n_i(q)``::

    E(q) = mean_i w_i (n_i . (p_i - m_i))^2                    point-to-plane distance
         + limit_weight * sum_j (max(q_j - upper_j, 0) + max(lower_j - q_j, 0))^2
         + collision_weight * sum_pairs max(delta - |k_a(q) - k_b(q)|, 0)^2

the last term being the self-collision cost of the data's filter (:mod:`gripper_cvae.gripper.collision`)
on the keypoints (an articulated ICP: point-to-plane lets a point slide along the surface,
so a step is not held back by matches that are a few millimetres off). ``w_i`` drops matches farther than ``max_distance`` (outliers, points of
other objects). Matches are found coarse to fine: the nearest of ``model_points`` evenly
spread surface points, then the nearest of that point's ``neighbours`` on a fine surface
sample. The model's surface is its own sample (seed ``OWN_SEED``), independent of the clouds' (seed 0),
as a real sensor's points are.

**The pose too** (:meth:`Refiner.refine_pose`): for a cloud in another frame (a camera's), the
root frame's pose ``T`` in the cloud's frame is refined with the joints. The cost is the same
with ``p_i`` replaced by ``A p_i``, ``A = T^-1``; a step updates ``A <- exp(d) A`` on SE(3)
(``d = (omega, v)``, the root frame's small rotation and translation; pytorch-kinematics'
``so3_exp_map``), whose Jacobian per point is ``(A p_i x n_i, n_i)``. Foreign points (the
grasped object, a table, stray returns) are kept from pulling the hand by a robust loss:
Geman-McClure weights ``w_i = (s^2 / (s^2 + d_i^2))^2`` on each match's distance ``d_i``
(iteratively reweighted least squares), with ``s`` shrinking from ``robust_start`` to
``robust_scale`` over the steps so that a start a few centimetres or tens of degrees off still
finds its matches, and ``max_distance`` growing to ``4 s`` while ``s`` is large.

**One view** (``refine_pose(..., camera=...)``): a camera sees one side of the hand, so the cost
also draws the hand the camera would see to what it saw, the second term of
:class:`~gripper_cvae.inference.viewpoint.ViewScore`: each of ``visible_points`` coarse surface
samples facing the camera and not hidden (the observed point nearest its ray not more than
``tolerance`` nearer, within ``occluder`` across it) is paired with its nearest observed point, the
same point-to-plane residual on the sample's normal, with the same robust weights; the pairs together
weigh ``visible_weight`` times the observed points' (both found anew each step). Without it a hand
seen from one side is fitted only from the seen points, which say nothing where the camera saw no hand.

The Jacobian comes from the exact frame derivatives of the FK
(:meth:`~gripper_cvae.gripper.kinematics.Kinematics.frame_derivatives`) and the per-link sums
``sum_i a_i a_i^T`` of the point terms, so a step costs ``O(B N)`` point work plus small
``(B, C, 12, J)`` products, with no per-point Jacobians.
"""

from __future__ import annotations

import os
import shutil

import numpy as np
import torch
from pytorch_kinematics.transforms import so3_exp_map

from ..data.point_clouds import OWN_SEED, SurfaceSamples
from ..errors import GripperError
from ..gripper.collision import SelfCollision
from ..gripper.gripper import Gripper
from ..model.pose import invert, pose_matrix
from ..transforms import link_frames, transform_normals, transform_points
from .reductions import BLOCK, blocked_min
from .viewpoint import OCCLUDER, TOLERANCE, Rays


class Refiner:
    """Gauss-Newton refinement of joint configurations against clouds.

    Args:
        gripper: the gripper.
        iterations: Gauss-Newton steps.
        match_every: new matches every this many steps (the first step always matches).
        model_points: surface points searched first for each observed point (``M``).
        neighbours: fine surface points searched around that first match (``K``).
        observed_points: at most this many observed points per cloud enter the cost (an even
            stride through the cloud); fewer is faster.
        max_distance: matches farther apart than this (metres) are ignored.
        limit_weight: weight of the joint-limit penalty (per squared radian).
        collision_weight: weight of the self-collision penalty (per squared metre).
        damping: Levenberg-Marquardt damping, relative to the diagonal of ``J^T J``.
        surface: the model's own surface sample (default: ``SurfaceSamples(gripper, OWN_SEED)``, not
            the training clouds' seed 0).
        robust_scale: Geman-McClure scale ``s`` (metres) of the last step; ``None``: the plain
            least squares within ``max_distance`` (the joint-only default).
        robust_start: ``s`` of the first step (metres), shrinking geometrically to ``robust_scale``.
        rigid_steps: :meth:`refine_pose` only: the first steps move the pose alone, the joints
            held (a rigid ICP: a pose far off is not absorbed by bent fingers).
        visible_weight: :meth:`refine_pose` with a ``camera`` only: the visible hand's term (the hand
            drawn to the view) against the observed points' term, 1 = as much.
        visible_points: with a ``camera``: about this many coarse surface samples (an even stride)
            are tested for the visible hand's term (of them about half face the camera).
        tolerance, occluder: with a ``camera``: what hides a hand sample, as in
            :class:`~gripper_cvae.inference.viewpoint.ViewScore` (metres).
        compile: run a step's three pieces (the frames and their derivatives, the matches, the
            damped Gauss-Newton step) through ``torch.compile``, which fuses their many small
            operations: on one CPU thread two to three times faster at batch 1, after a build of one
            to two minutes for each batch size with an empty cache (20-45 s later, from torch's
            on-disk cache; docs/inference.md, section 2). For long streams.
    """

    def __init__(self, gripper: Gripper, iterations: int = 6, match_every: int = 1, model_points: int = 1024,
                 neighbours: int = 16, observed_points: int = 256, max_distance: float = 0.01,
                 limit_weight: float = 1e-3, collision_weight: float = 1.0, damping: float = 1e-3,
                 surface: SurfaceSamples | None = None, robust_scale: float | None = None,
                 robust_start: float = 0.02, rigid_steps: int = 0, visible_weight: float = 1.0,
                 visible_points: int = 1024, tolerance: float = TOLERANCE, occluder: float = OCCLUDER, compile: bool = False):
        self.gripper, self.iterations, self.match_every = gripper, int(iterations), max(int(match_every), 1)
        self.robust_scale, self.robust_start = robust_scale, float(robust_start)
        self.rigid_steps = int(rigid_steps)
        self.observed_points, self.max_distance = int(observed_points), float(max_distance)
        self.limit_weight, self.collision_weight, self.damping = limit_weight, collision_weight, damping
        self.visible_weight, self.tolerance, self.occluder = float(visible_weight), float(tolerance), float(occluder)
        self.collision = SelfCollision(gripper)
        surface = SurfaceSamples(gripper, OWN_SEED) if surface is None else surface
        points = torch.from_numpy(surface.points)
        normals = torch.from_numpy(surface.normals)
        link = torch.from_numpy(surface.link).long()
        # fine samples with a homogeneous 1: a frame [R | t] (3, 4) moves them as one product
        self.fine = torch.cat([points, torch.ones(len(points), 1)], 1)  # (S, 4)
        self.fine_normal, self.fine_link = normals, link
        coarse, table = _coarse_to_fine(surface, model_points, neighbours)
        self.coarse, self.table = torch.from_numpy(coarse), torch.from_numpy(table)  # (M,), (M, K)
        self.coarse_local, self.coarse_link = points[self.coarse].contiguous(), link[self.coarse]  # (M, 3), (M,)
        self.coarse_normal = normals[self.coarse].contiguous()  # (M, 3)
        self.visible_stride = max(1, len(self.coarse) // int(visible_points))  # the visible hand's samples
        self.fine_local = points.contiguous()  # (S, 3)
        self._keypoint = torch.cat([gripper.keypoints_local, torch.ones(len(gripper.cloud_links), 1)], 1)  # (C, 4)
        if compile:
            _check_compiler()
            for name in ("_frames_and_derivatives", "_match", "_step"):  # not _visible: its shape is the view's
                setattr(self, name, torch.compile(getattr(self, name)))

    def to(self, device: torch.device | str) -> Refiner:
        """Move the surface tables to ``device`` (the gripper's kinematics moves with its model); returns self."""
        for name in ("fine", "fine_normal", "fine_link", "fine_local", "coarse", "coarse_local", "coarse_link",
                     "coarse_normal", "table", "_keypoint"):
            setattr(self, name, getattr(self, name).to(device))
        self.collision.to(device)
        return self

    def __call__(self, points: torch.Tensor, init: torch.Tensor, iterations: int | None = None,
                 weights: torch.Tensor | None = None, span: tuple[int, int] | None = None) -> torch.Tensor:
        """Refine ``init`` ``(B, J)`` radians against ``(B, N, 3)`` clouds (metres) in the root frame
        -> ``(B, J)`` radians, inside the joint limits; ``iterations`` overrides the constructor's;
        ``weights`` ``(B, N)`` in [0, 1] scale each point's part (e.g. a model's :meth:`hand`
        probabilities: foreign points out); ``span`` as in :meth:`refine_pose`."""
        return self._solve(points, init, None, iterations, weights, span)[0]

    def refine_pose(self, points: torch.Tensor, init: torch.Tensor, pose: torch.Tensor,
                    iterations: int | None = None, weights: torch.Tensor | None = None,
                    span: tuple[int, int] | None = None, camera: torch.Tensor | None = None
                    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Refine joints and pose together against clouds in any frame.

        Args:
            points: ``(B, N, 3)`` clouds in their own frame (a camera's), metres.
            init: ``(B, J)`` starting joints, radians.
            pose: ``(B, 4, 4)`` starting pose of the gripper's root frame in the cloud's frame
                (a root-frame point ``x`` is at ``R x + t`` in the cloud), metres.
            iterations: overrides the constructor's.
            weights: ``(B, N)`` in [0, 1], each point's part (as in :meth:`__call__`).
            span: ``(first, stop)``: only those steps of the ``iterations``-step schedule (its robust
                scale, its rigid steps), so that a refinement can be split, e.g. several hypotheses
                for the first steps and the best of them alone for the rest; ``None``: all of them.
            camera: ``(3,)`` or ``(B, 3)`` the camera's position in the cloud's frame (a camera's cloud:
                the origin): the cloud is one view, and the hand's surface the camera would see is
                drawn to the observed points too (the module docstring); ``None``: a complete cloud.

        Returns:
            ``(B, J)`` radians inside the joint limits and ``(B, 4, 4)`` the refined pose.
        """
        pose = pose.detach().to(torch.float32)
        if camera is not None:
            camera = camera.to(points).expand(len(points), 3)
        q, inverse = self._solve(points, init, invert(pose)[:, :3], iterations, weights, span, camera)  # cloud -> root
        return q, invert(pose_matrix(inverse[:, :, :3], inverse[:, :, 3]))

    def _solve(self, points: torch.Tensor, init: torch.Tensor, inverse: torch.Tensor | None,
               iterations: int | None, weights: torch.Tensor | None = None, span: tuple[int, int] | None = None,
               camera: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The Gauss-Newton loop: joints ``(B, J)`` and, if ``inverse`` ``(B, 3, 4)`` (cloud -> root)
        is given, that transform too; ``weights`` ``(B, N)`` scale the matches; ``span``: the steps run;
        ``camera`` ``(B, 3)``: the view's camera in the cloud's frame (with ``inverse`` only)."""
        k = self.gripper.kinematics
        observed = self.observed(points)
        point_weight = None if weights is None else self.observed(weights)
        q = init.detach().to(torch.float32).clone()
        steps = self.iterations if iterations is None else iterations
        first, stop = (0, steps) if span is None else span
        if not 0 <= first <= stop <= steps:
            raise GripperError(f"span {span} is not a part of a {steps}-step refinement: expected 0 <= first <= stop "
                               f"<= {steps}")
        with torch.no_grad():
            for step in range(first, stop):
                p = observed if inverse is None else transform_points(inverse[:, None], observed)
                scale = self._scale(step, steps)
                if scale is not None:  # a tensor, so that a compiled match serves every step's scale
                    scale = torch.tensor(scale, dtype=torch.float32, device=observed.device)
                rigid = inverse is not None and step < self.rigid_steps
                if not (rigid and step > first):  # a rigid step holds the joints: the first one's frames serve
                    frames, d_frames = self._frames_and_derivatives(q)
                if (step - first) % self.match_every == 0 or inverse is not None:  # a moved cloud needs new matches
                    match = self._match(p, frames, scale)
                    if point_weight is not None:
                        match = (match[0], match[1] * point_weight)
                pairs, matched = p, match
                if camera is not None:  # the hand the camera would see, drawn to the view
                    eye = (inverse[:, :, :3] @ camera[..., None]).squeeze(-1) + inverse[:, :, 3]  # root frame
                    nearest, index, weight = self._visible(p, frames, eye, scale, point_weight)
                    target = p.gather(1, nearest[..., None].expand(-1, -1, 3))  # (B, k, 3)
                    # as much as the observed points' term in all (visible_weight 1), whatever the counts
                    weight = weight * (self.visible_weight * match[1].sum(-1, keepdim=True)
                                       / weight.sum(-1, keepdim=True).clamp_min(1e-6))
                    pairs, matched = torch.cat([p, target], 1), (torch.cat([match[0], index], 1),
                                                                 torch.cat([match[1], weight], 1))
                delta = self._step(q, pairs, matched, frames, d_frames, with_pose=inverse is not None, rigid=rigid)
                q = q + delta[:, :q.shape[1]]
                if inverse is not None:
                    inverse = _left_update(inverse, delta[:, q.shape[1]:])
        return torch.maximum(torch.minimum(q, k.upper), k.lower), inverse

    def observed(self, values: torch.Tensor) -> torch.Tensor:
        """The observed points' share of the cost: ``(B, N, ...)`` points or weights -> every
        ``ceil(N / observed_points)``-th along ``N``, float32."""
        stride = max(1, -(-values.shape[1] // self.observed_points))
        return values[:, ::stride].to(torch.float32)

    def _scale(self, step: int, steps: int) -> float | None:
        """The Geman-McClure scale of ``step`` (metres): ``robust_start`` down to ``robust_scale``."""
        if self.robust_scale is None:
            return None
        if steps <= 1 or self.robust_start <= self.robust_scale:
            return self.robust_scale
        return self.robust_start * (self.robust_scale / self.robust_start) ** (step / (steps - 1))

    # ---- the pieces ----------------------------------------------------------------------
    def _frames_and_derivatives(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Cloud-link frames ``(B, C, 3, 4)`` and their derivatives ``(B, C, 12, J)`` per joint."""
        frames, d = self.gripper.kinematics.frame_derivatives(q, self.gripper.cloud_link_index)
        return frames, d.flatten(3).transpose(2, 3)

    def _match(self, p: torch.Tensor, frames: torch.Tensor, scale: torch.Tensor | None = None
               ) -> tuple[torch.Tensor, torch.Tensor]:
        """Surface sample index ``(B, N)`` of each observed point's match and its weight ``(B, N)``:
        1 within ``max_distance`` (``scale``, a 0-d tensor in metres: Geman-McClure weights of scale
        ``scale`` within ``max(max_distance, 4 scale)``), else 0."""
        coarse = transform_points(frames, self.coarse_local, self.coarse_link)  # (B, M, 3)
        # |m|^2 - 2 p.m ranks the coarse points as |p - m|^2 does, in one fused pass over (B, N, M)
        d = torch.baddbmm((coarse * coarse).sum(-1)[:, None, :], p, coarse.transpose(1, 2), alpha=-2)
        nearest = blocked_min(d)[1]  # (B, N)
        candidates = self.table[nearest]  # (B, N, K) fine indices, all on one link
        pose = link_frames(frames, self.coarse_link[nearest])  # (B, N, 3, 4)
        # the observed point moved into its candidates' link frame, R^T (p - t): one transform a point, not K
        local = ((p - pose[..., 3])[..., None, :] @ pose[..., :3]).squeeze(-2)  # (B, N, 3)
        near = self.fine_local.index_select(0, candidates.flatten()).view(*candidates.shape, 3)
        dist = (near - local[:, :, None]).square().sum(-1)  # (B, N, K) squared metres
        best = dist.argmin(-1, keepdim=True)
        index = candidates.gather(-1, best).squeeze(-1)
        return index, self._weight(dist.gather(-1, best).squeeze(-1), scale)

    def _weight(self, dist: torch.Tensor, scale: torch.Tensor | None) -> torch.Tensor:
        """A match's weight from its squared distance (any shape, square metres): 1 within
        ``max_distance`` (``scale``: Geman-McClure weights of that scale within
        ``max(max_distance, 4 scale)``), else 0."""
        if scale is None:
            return (dist < self.max_distance ** 2).to(dist.dtype)
        weight = (scale.square() / (scale.square() + dist)).square()
        return weight * (dist < (4 * scale).clamp_min(self.max_distance).square())

    def _visible(self, p: torch.Tensor, frames: torch.Tensor, camera: torch.Tensor, scale: torch.Tensor | None,
                 point_weight: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The visible hand's pairs on a view: each coarse surface sample that faces the ``(B, 3)``
        camera (root frame) and is not hidden by an observed point (:class:`~gripper_cvae.inference.viewpoint.Rays`),
        paired with its nearest observed point of ``p`` ``(B, N, 3)`` -> that point's index ``(B, k)``, the
        sample's fine index ``(B, k)`` and the pair's weight ``(B, k)`` (:meth:`_weight`, times the
        observed point's ``point_weight``: a hand is not drawn to the grasped object; ``k`` the most
        facing samples of a row, the rest of a row's ``k`` weighted 0)."""
        keep = slice(None, None, self.visible_stride)
        hand = transform_points(frames, self.coarse_local[keep], self.coarse_link[keep])  # (B, M, 3)
        normal = transform_normals(frames, self.coarse_normal[keep], self.coarse_link[keep])
        facing = ((hand - camera[:, None]) * normal).sum(-1) < 0  # (B, M)
        # about half of a surface faces any camera: the facing samples alone go on (the first k of each row)
        k = max(int(facing.sum(1).max()), 1)
        order = facing.to(torch.uint8).argsort(dim=1, descending=True, stable=True)[:, :k]
        hand, facing = hand.gather(1, order[..., None].expand(-1, -1, 3)), facing.gather(1, order)  # (B, k, 3), (B, k)
        # squared distances about the cloud's centroid, so that float32 rounds squares of centimetres
        centre = p.mean(1, keepdim=True)
        near, seen = hand - centre, p - centre
        # |s|^2 - 2 h.s ranks the observed points as |h - s|^2 does: |h|^2 is added to the least alone
        dist, nearest = blocked_min(torch.baddbmm((seen * seen).sum(-1)[:, None, :], near, seen.transpose(1, 2),
                                                  alpha=-2))
        dist = (dist + (near * near).sum(-1)).clamp_min(0)  # (B, k) square metres
        hidden = Rays(hand - camera[:, None], p - camera[:, None]).hidden(self.occluder, self.tolerance)
        weight = self._weight(dist, scale) * (facing & ~hidden)
        if point_weight is not None:
            weight = weight * point_weight.gather(1, nearest)
        return nearest, self.coarse[keep][order], weight

    def _step(self, q: torch.Tensor, p: torch.Tensor, match: tuple[torch.Tensor, torch.Tensor],
              frames: torch.Tensor, d_frames: torch.Tensor, with_pose: bool = False,
              rigid: bool = False) -> torch.Tensor:
        """The damped Gauss-Newton step ``(B, J)`` of E at ``q``, or ``(B, J + 6)`` with the pose's
        ``(omega, v)`` after the joints (``p``: the observed points in the root frame); ``rigid``:
        the pose's step alone, the joints held (zeros)."""
        index, weight = match
        b, n = index.shape
        link = self.fine_link[index]  # (B, N)
        pose = link_frames(frames, link)  # (B, N, 3, 4): gathered once for the point and its normal
        local = self.fine[index]  # (B, N, 4)
        m = transform_points(pose, local[..., :3])  # (B, N, 3)
        normal = transform_normals(pose, self.fine_normal[index])
        r = ((p - m) * normal).sum(-1)  # (B, N) point-to-plane residuals, metres
        share = weight / weight.sum(-1, keepdim=True).clamp_min(1)
        if with_pose:  # d r_i / d(omega, v) = (p_i x n_i, n_i): the pose's rows and columns
            e = torch.cat([torch.linalg.cross(p, normal), normal], -1)  # (B, N, 6)
            se = e * share[..., None]
            h_pp, g_p = se.transpose(1, 2) @ e, (se * r[..., None]).sum(1)
            if rigid:  # the pose's block alone: the joints' terms are not built
                h_pp = h_pp + torch.diag_embed(self.damping * h_pp.diagonal(dim1=1, dim2=2) + 1e-12)
                return torch.cat([torch.zeros_like(q), -torch.linalg.solve(h_pp, g_p[..., None]).squeeze(-1)], 1)
        # d r_i = -a_i . d vec(F_link): a_i = n_i (x) [local_i, 1], 12 numbers per point
        a = (normal[..., :, None] * local[..., None, :]).reshape(b, n, 12)
        onehot = p.new_zeros(b, n, frames.shape[1]).scatter_(2, link[..., None], 1.0)
        onehot = onehot * share[..., None]  # (B, N, C)
        moments = (onehot.transpose(1, 2) @ (a[..., :, None] * a[..., None, :]).reshape(b, n, 144))
        hessian = torch.einsum("bcxj,bcxy,bcyk->bjk", d_frames, moments.view(b, -1, 12, 12), d_frames)
        gradient = -torch.einsum("bcxj,bcx->bj", d_frames, onehot.transpose(1, 2) @ (a * r[..., None]))
        h_l, g_l = self._limit_terms(q)
        h_c, g_c = self._collision_terms(frames, d_frames)
        hessian = hessian + torch.diag_embed(h_l) + h_c
        gradient = gradient + g_l + g_c
        if with_pose:
            cross = onehot.transpose(1, 2) @ (e[..., :, None] * a[..., None, :]).reshape(b, n, 72)  # (B, C, 72)
            h_pq = -torch.einsum("bcpx,bcxj->bpj", cross.view(b, -1, 6, 12), d_frames)  # (B, 6, J)
            hessian = torch.cat([torch.cat([hessian, h_pq.transpose(1, 2)], 2), torch.cat([h_pq, h_pp], 2)], 1)
            gradient = torch.cat([gradient, g_p], 1)
        diag = hessian.diagonal(dim1=1, dim2=2)
        hessian = hessian + torch.diag_embed(self.damping * diag + 1e-12)
        return -torch.linalg.solve(hessian, gradient[..., None]).squeeze(-1)

    def _limit_terms(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Gauss-Newton diagonal ``(B, J)`` and gradient ``(B, J)`` of the joint-limit penalty."""
        k = self.gripper.kinematics
        over, under = q - k.upper, k.lower - q
        active = ((over > 0) | (under > 0)).to(q.dtype)
        excess = torch.relu(over) - torch.relu(under)  # signed: d excess / dq = 1 where active
        return self.limit_weight * active, self.limit_weight * excess

    def _collision_terms(self, frames: torch.Tensor, d_frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Gauss-Newton matrix ``(B, J, J)`` and gradient ``(B, J)`` of the self-collision penalty."""
        b, c, _, j = d_frames.shape
        kp = transform_points(frames, self._keypoint[:, :3])  # (B, C, 3)
        d_kp = (d_frames.view(b, c, 3, 4, j) * self._keypoint[None, :, None, :, None]).sum(3)  # (B, C, 3, J)
        pairs, delta = self.collision.pairs, self.collision.delta
        diff = kp[:, pairs[:, 0]] - kp[:, pairs[:, 1]]  # (B, P, 3)
        dist = diff.norm(dim=-1).clamp_min(1e-9)
        r = torch.relu(delta - dist)  # (B, P) metres of overlap
        jac = -((diff / dist[..., None])[..., None] * (d_kp[:, pairs[:, 0]] - d_kp[:, pairs[:, 1]])).sum(2)  # (B, P, J)
        jac = jac * (r > 0)[..., None]
        w = self.collision_weight
        return w * jac.transpose(1, 2) @ jac, w * (jac * r[..., None]).sum(1)


def _check_compiler() -> None:
    """``torch.compile`` on a CPU builds C++ (its inductor backend): refuse clearly where no compiler is found."""
    names = [os.environ["CXX"]] if os.environ.get("CXX") else ["c++", "g++", "clang++"]
    if not any(shutil.which(n) for n in names):
        raise GripperError(f"compile=True (--predictor.compile true) builds the refinement's steps with a C++ "
                           f"compiler, and none of {', '.join(names)} is on PATH: install one (e.g. g++) "
                           f"or leave compile off")


def _left_update(inverse: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
    """``exp(delta) A``: ``(B, 3, 4)`` transforms moved by ``(B, 6)`` = (rotation vector, translation),
    both in the frame ``A`` maps into."""
    rotation = so3_exp_map(delta[:, :3])
    return torch.cat([rotation @ inverse[:, :, :3], rotation @ inverse[:, :, 3:] + delta[:, 3:, None]], 2)


def _coarse_to_fine(surface: SurfaceSamples, model_points: int, neighbours: int) -> tuple[np.ndarray, np.ndarray]:
    """``(M,)`` coarse surface indices spread over the links by area, and ``(M, K)`` for each the
    indices of its ``K`` nearest surface samples on the same link (itself first); ``M`` padded to a
    multiple of :data:`~gripper_cvae.inference.reductions.BLOCK`."""
    share = surface.area / surface.area.sum()
    coarse, table = [], []
    for link in range(len(surface.area)):
        ids = np.flatnonzero(surface.link == link)
        # the samples of a link are in farthest-point order: any prefix is evenly spread
        head = ids[:min(len(ids), max(8, int(round(model_points * share[link]))))]
        pts = torch.from_numpy(surface.points[ids])
        near = torch.cdist(torch.from_numpy(surface.points[head]), pts).topk(min(neighbours, len(ids)), largest=False)
        table.append(np.pad(ids[near.indices.numpy()], ((0, 0), (0, neighbours - near.indices.shape[1])), mode="edge"))
        coarse.append(head)
    coarse, table = np.concatenate(coarse), np.concatenate(table)
    pad = -len(coarse) % BLOCK  # the last entry repeated: a duplicate is never the first least
    return np.pad(coarse, (0, pad), mode="edge"), np.pad(table, ((0, pad), (0, 0)), mode="edge")
