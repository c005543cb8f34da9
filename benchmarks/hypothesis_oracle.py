"""Where one view's wrong answers come from: the pose hypotheses themselves, or their ranking.

Usage: python benchmarks/hypothesis_oracle.py [--views 100] [--k 16 64] [--cases alone scene] [--gripper allegro]
[--grid 0 64 512] [--rigid 0 3] [--grid-joints best|read]

On ``--views`` views ray-cast from the meshes (:func:`~gripper_cvae.evaluation.pose_table.raycast_clouds`;
``scene``: with a grasped object and a table, prepared by
:data:`~gripper_cvae.evaluation.pose_table.RAYCAST_SCENE`), thinned to the model's points, the
shipped any-frame model reads each view as it comes and turned by ``K - 1`` fixed rotations
(:meth:`PoseHypotheses.readings <gripper_cvae.inference.steps.PoseHypotheses.readings>`), and the
viewpoint's score (:class:`~gripper_cvae.inference.viewpoint.ViewScore`) ranks them. Printed, before
any refinement, the share of views with a hypothesis within 10 (and 30) degrees of the true
rotation: the best of all ``K`` picked with the ground truth (the oracle), the best ranked, and the
best of the 4 best ranked (what ``refine_hypotheses=4`` refines). An oracle far below 100% says the
readings, not the ranking, lose those views.

``--grid G`` (G > 0) adds hypotheses that do not come from the learned reading (issue 27's
"rotations that cover SO(3)"): ``G`` rotations uniform over SO(3) (:func:`~gripper_cvae.model.pose.turns`,
seed 1), each placed so that the hand's surface facing the camera has the view's (hand-mask
weighted) centroid, at the joints of the best-ranked reading (``--grid-joints read``: each at the
joints the gripper's shipped dense model reads from the view moved into that hypothesis's root
frame, one batched pass). ``--rigid S`` (S > 0) gives every
hypothesis, learned or grid, the first ``S`` steps of the predictor's 8-step refinement (its rigid
ones, which move the pose alone) before it is ranked again. Rows for each grid and each ``S``: the
learned readings refined alone are the control, so the grid's rows say whether a rotation grid
finds the basins the readings miss.

Last, for each case: the share of views where the true pose at the true joints scores worse than
the best-ranked reading, i.e. where no hypothesis, however close, would be chosen by the score.
"""

from __future__ import annotations

import argparse

import torch

from gripper_cvae import Predictor, load_model
from gripper_cvae.data.cloud_files import model_clouds
from gripper_cvae.evaluation.pose_table import RAYCAST_SCENE, raycast_clouds
from gripper_cvae.gripper.gripper import Gripper
from gripper_cvae.inference.predictor import POSE_RIGID_STEPS
from gripper_cvae.inference.refinement import Refiner
from gripper_cvae.inference.steps import PoseHypotheses
from gripper_cvae.inference.viewpoint import ViewScore
from gripper_cvae.model.cvae import GripperCVAE
from gripper_cvae.model.pose import invert, pose_matrix, rotation_error_deg, turns
from gripper_cvae.model.pretrained import pretrained_checkpoint
from gripper_cvae.transforms import transform_normals, transform_points


REFINE_STEPS = 8
"""The schedule whose first (rigid) steps the hypotheses get: ``one_view.py``'s default refinement."""


ROWS = 4096
"""Hypotheses refined in one call at most (their points' matches bound the memory)."""


def grid_poses(score: ViewScore, gripper: Gripper, points: torch.Tensor, joints: torch.Tensor, hand: torch.Tensor | None,
               g: int) -> torch.Tensor:
    """``(B, G, 4, 4)``: ``G`` rotations, each translated so that the surface of ``joints`` ``(B, J)`` facing
    the camera (at the origin, seen along the view's centroid) has the centroid of ``points`` ``(B, N, 3)``,
    weighted by ``hand`` ``(B, N)``."""
    rotation = turns(g, seed=1).to(points)  # (G, 3, 3)
    frames = gripper.cloud_frames(joints)
    surface = transform_points(frames, score.local, score.link)  # (B, S, 3) root frame
    normal = transform_normals(frames, score.normal, score.link)
    w = points.new_ones(points.shape[:2]) if hand is None else hand
    centre = (points * w[..., None]).sum(1) / w.sum(1, keepdim=True)  # (B, 3)
    toward = torch.einsum("gji,bj->bgi", rotation, -torch.nn.functional.normalize(centre, dim=-1))  # R^T, root frame
    facing = (torch.einsum("bsi,bgi->bgs", normal, toward) > 0).to(points.dtype)  # (B, G, S)
    seen = torch.einsum("bgs,bsi->bgi", facing, surface) / facing.sum(-1, keepdim=True).clamp_min(1)
    shift = centre[:, None] - torch.einsum("gij,bgj->bgi", rotation, seen)
    return pose_matrix(rotation.expand(len(points), g, 3, 3), shift)


def rigid(refiner: Refiner, points: torch.Tensor, joints: torch.Tensor, pose: torch.Tensor,
          hand: torch.Tensor | None, steps: int) -> torch.Tensor:
    """``(B, M, 4, 4)``: each of the ``M`` hypotheses ``pose`` ``(B, M, 4, 4)`` at ``joints`` ``(B, M, J)``
    moved by the first ``steps`` (rigid) steps of the predictor's refinement against ``points`` ``(B, N, 3)``."""
    b, m = pose.shape[:2]
    w = None if hand is None else hand.repeat_interleave(m, 0)
    rows = (points.repeat_interleave(m, 0), joints.reshape(b * m, -1), pose.reshape(b * m, 4, 4))
    step = max(1, ROWS // m) * m  # whole views' hypotheses, ROWS rows at most a call
    return torch.cat([refiner.refine_pose(*(r[i:i + step] for r in rows), iterations=REFINE_STEPS,
                                          weights=None if w is None else w[i:i + step], span=(0, steps),
                                          camera=points.new_zeros(3))[1]  # the predictor's: viewpoint origin
                      for i in range(0, b * m, step)]).view(b, m, 4, 4)


def read_joints(reader: GripperCVAE, points: torch.Tensor, pose: torch.Tensor, hand: torch.Tensor | None
                ) -> torch.Tensor:
    """``(B, G, J)``: ``reader``'s joints (z = 0) from ``points`` ``(B, N, 3)`` moved into each of the root
    frames ``pose`` ``(B, G, 4, 4)``, the points weighted by ``hand`` ``(B, N)``."""
    b, g = pose.shape[:2]
    inverse = invert(pose.reshape(b * g, 4, 4))[:, None, :3]  # (B G, 1, 3, 4): cloud -> root
    rows = points.repeat_interleave(g, 0)
    w = None if hand is None else hand.repeat_interleave(g, 0)
    return torch.cat([reader.decode_joints(reader.read(transform_points(inverse[i:i + ROWS], rows[i:i + ROWS]),
                                                       None if w is None else w[i:i + ROWS]))
                      for i in range(0, b * g, ROWS)]).view(b, g, -1)


def shares(error: torch.Tensor, ranks: torch.Tensor) -> dict[int, list[float]]:
    """``{10: [...], 30: [...]}``: the share (%) of views with a hypothesis within that many degrees: the
    oracle, the best ranked, the best of the 4 best ranked."""
    ranked = error.gather(1, ranks)
    return {within: [(e < within).float().mean().item() * 100 for e in (ranked.amin(1), ranked[:, 0],
                                                                          ranked[:, :4].amin(1))]
            for within in (10, 30)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--views", type=int, default=100)
    parser.add_argument("--k", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--cases", nargs="+", choices=["alone", "scene"], default=["alone", "scene"])
    parser.add_argument("--gripper", default="allegro", help="a gripper that ships an any-frame model")
    parser.add_argument("--grid", type=int, nargs="+", default=[0],
                        help="rotation-grid hypotheses added to the readings (0: the readings alone)")
    parser.add_argument("--grid-joints", choices=["best", "read"], default="best",
                        help="the grid hypotheses' joints: the best-ranked reading's, or the dense model's reading "
                             "of the view in each hypothesis's root frame")
    parser.add_argument("--rigid", type=int, nargs="+", default=[0],
                        help="rigid refinement steps of every hypothesis before it is ranked (at most the "
                             "refinement's rigid ones; 0: unrefined)")
    args = parser.parse_args()
    if not all(0 <= r <= POSE_RIGID_STEPS for r in args.rigid):
        parser.error(f"--rigid must be 0 to {POSE_RIGID_STEPS}, the refinement's rigid steps; got {args.rigid}")
    torch.set_num_threads(1)
    model = load_model(pretrained_checkpoint(args.gripper, "dense", "any"))
    predictor = Predictor(model, viewpoint="origin")
    reader = load_model(pretrained_checkpoint(args.gripper, "dense")) if args.grid_joints == "read" else None
    score, refiner = predictor.hypothesis_score(), predictor.refiner()
    print(f"{args.gripper}, {args.views} ray-cast views a case, one thread")
    print("| case | K | grid | rigid steps | within | oracle | best ranked | best of the 4 best ranked |")
    print("| --- " * 8 + "|")
    worse = {}
    for case in args.cases:
        views = raycast_clouds(model.gripper, args.views, scene=case == "scene")
        clouds = [RAYCAST_SCENE(c).points for c in views["points"]] if case == "scene" else views["points"]
        points = model_clouds(clouds, model.hparams.num_points)[0].float()  # (B, N, 3), as the predictor thins
        truth, b = views["pose"].to(points)[:, None], len(points)
        for k in args.k:
            with torch.no_grad():
                features, pose, hand, read_score = PoseHypotheses(model, k, score).readings(points)
                joints = model.decode_joints(features).view(b, k, -1)
                pose, hand = pose.view(b, k, 4, 4), None if hand is None else hand[::k]
                true = score(points, truth, views["joints"].to(points)[:, None], hand)[:, 0]  # (B,)
            worse[case, k] = (true > read_score.amin(1)).float().mean().item() * 100
            for g, steps in ((g, r) for g in args.grid for r in args.rigid):
                every, q, ranking = pose, joints, read_score
                if g:
                    with torch.no_grad():
                        best = joints[torch.arange(b), read_score.argmin(1)]  # (B, J)
                        grid = grid_poses(score, model.gripper, points, best, hand, g)
                        every = torch.cat([pose, grid], 1)
                        q = torch.cat([joints, best[:, None].expand(b, g, -1) if reader is None
                                       else read_joints(reader, points, grid, hand)], 1)
                        ranking = score(points, every, q, hand)
                if steps:
                    with torch.no_grad():
                        every = rigid(refiner, points, q, every, hand, steps)
                        ranking = score(points, every, q, hand)
                error = rotation_error_deg(every, truth)
                for within, row in shares(error, ranking.argsort(1)).items():
                    print(f"| {case} | {k} | {g} | {steps} | {within} deg | " + " | ".join(f"{s:.1f}%" for s in row)
                          + " |", flush=True)
    for (case, k), share in worse.items():
        print(f"{case}, K = {k}: the true pose and joints score worse than the best-ranked reading on {share:.1f}% "
              "of the views")


if __name__ == "__main__":
    main()
