"""Where one view's wrong answers come from: the pose hypotheses themselves, or their ranking.

Usage: python benchmarks/hypothesis_oracle.py [--views 100] [--k 16 64] [--cases alone scene] [--gripper allegro]

On ``--views`` views ray-cast from the meshes (:func:`~gripper_cvae.evaluation.pose_table.raycast_clouds`;
``scene``: with a grasped object and a table, prepared by
:data:`~gripper_cvae.evaluation.pose_table.RAYCAST_SCENE`), thinned to the model's points, the
shipped any-frame model reads each view as it comes and turned by ``K - 1`` fixed rotations
(:class:`~gripper_cvae.inference.steps.PoseHypotheses`' readings), and the viewpoint's score
(:class:`~gripper_cvae.inference.viewpoint.ViewScore`) ranks them. Printed, before any refinement,
the share of views with a hypothesis within 10 (and 30) degrees of the true rotation: the best of
all ``K`` picked with the ground truth (the oracle), the best ranked, and the best of the 4 best
ranked (what ``refine_hypotheses=4`` refines). An oracle far below 100% says the readings, not the
ranking, lose those views.
"""

from __future__ import annotations

import argparse

import torch

from gripper_cvae import Predictor, load_model
from gripper_cvae.data.cloud_files import model_clouds
from gripper_cvae.evaluation.pose_table import RAYCAST_SCENE, raycast_clouds
from gripper_cvae.model.pose import compose, pose_matrix, rotation_error_deg, turns
from gripper_cvae.model.pretrained import pretrained_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--views", type=int, default=100)
    parser.add_argument("--k", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--cases", nargs="+", choices=["alone", "scene"], default=["alone", "scene"])
    parser.add_argument("--gripper", default="allegro", help="a gripper that ships an any-frame model")
    args = parser.parse_args()
    torch.set_num_threads(1)
    model = load_model(pretrained_checkpoint(args.gripper, "dense", "any"))
    score = Predictor(model, viewpoint="origin").hypothesis_score()
    print(f"{args.gripper}, {args.views} ray-cast views a case, unrefined, one thread")
    print("| case | K | within | oracle of K | best ranked | best of the 4 best ranked |")
    print("| --- " * 6 + "|")
    for case in args.cases:
        views = raycast_clouds(model.gripper, args.views, scene=case == "scene")
        clouds = [RAYCAST_SCENE(c).points for c in views["points"]] if case == "scene" else views["points"]
        points = model_clouds(clouds, model.hparams.num_points)[0].float()  # (B, N, 3), as the predictor thins
        b = len(points)
        for k in args.k:
            turn = turns(k).to(points)  # (K, 3, 3), the identity first
            with torch.no_grad():
                hand = model.hand(points)
                estimate = model.estimate((points[:, None] @ turn.transpose(1, 2)).reshape(b * k, -1, 3),
                                          None if hand is None else hand.repeat_interleave(k, 0))
                back = pose_matrix(turn.transpose(1, 2), turn.new_zeros(k, 3)).repeat(b, 1, 1)
                pose = compose(back, estimate.pose).view(b, k, 4, 4)
                ranks = score(points, pose, model.decode_joints(estimate.features).view(b, k, -1), hand).argsort(1)
            error = rotation_error_deg(pose, views["pose"].to(pose)[:, None]).gather(1, ranks)  # (B, K), best ranked first
            for within in (10, 30):
                shares = [(e < within).float().mean().item() * 100
                          for e in (error.amin(1), error[:, 0], error[:, :4].amin(1))]
                print(f"| {case} | {k} | {within} deg | " + " | ".join(f"{s:.1f}%" for s in shares) + " |", flush=True)


if __name__ == "__main__":
    main()
