"""An any-frame model's pose hypotheses and joint model: what each buys, and what it costs.

Usage: python benchmarks/pose_hypotheses.py [--any PATH] [--joints PATH] [--clouds 500] [--k 1 8 16 32]

On the first ``--clouds`` of the 5,000 complete clouds in a random frame that ``gripper-cvae
evaluate`` scores (so its refinement column's clouds), scores the shipped Allegro any-frame
model (or ``--any``) alone and with the shipped dense model (or ``--joints``) answering the joints,
for each number of pose hypotheses ``K`` (:class:`gripper_cvae.inference.Predictor`'s
``pose_hypotheses``): rotation error, share within 10 degrees and joint error of the answer
alone and after 8 refinement steps, and the time per cloud at batch 1 on one thread.
"""

from __future__ import annotations

import argparse

import torch

from gripper_cvae.evaluation.pose_table import CASES, posed_clouds, score_poses
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.model.cvae import load_model
from gripper_cvae.model.pretrained import pretrained_checkpoint
from gripper_cvae.timing import median_ms

CASE = "complete, random frame"
EVALUATED = 5000
"""The clouds ``gripper-cvae evaluate`` draws per case: the first of them are its refinement column's."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--any", help="any-frame checkpoint (default: the shipped Allegro one)")
    parser.add_argument("--joints", help="root-frame checkpoint (default: the shipped Allegro dense one)")
    parser.add_argument("--clouds", type=int, default=500)
    parser.add_argument("--k", type=int, nargs="+", default=[1, 8, 16, 32])
    parser.add_argument("--refine-steps", type=int, default=8)
    args = parser.parse_args()
    any_frame = load_model(args.any or pretrained_checkpoint("allegro", "dense", "any"))
    joint_model = load_model(args.joints or pretrained_checkpoint("allegro", any_frame.hparams.cloud))
    torch.set_num_threads(1)
    clouds = posed_clouds(Predictor(any_frame), CASES[CASE], EVALUATED)
    clouds = {k: v[:args.clouds] for k, v in clouds.items()}
    print(f"{any_frame.gripper.name} {CASE}, {args.clouds} clouds; refined: {args.refine_steps} steps")
    print("| joints | K | rotation (deg) | within 10 deg | joints (rad) | refined: rotation (deg) | within 10 deg "
          "| joints (rad) | translation (mm) | batch-1 ms (refined) |")
    print("| --- " * 10 + "|")
    for joints in ("own", joint_model.hparams.cloud):
        for k in args.k:
            predictor = Predictor(any_frame, joint_model=None if joints == "own" else joint_model, pose_hypotheses=k)
            def run(x, p=predictor, steps=0):
                return p.predict(x, refine=steps, fit=False)
            alone = score_poses(run, predictor, clouds)
            refined = score_poses(lambda x: run(x, steps=args.refine_steps), predictor, clouds)
            with torch.inference_mode():
                ms = median_ms(lambda: run(clouds["points"][:1], steps=args.refine_steps), 10)
            print(f"| {joints} | {k} | {alone['pose/rotation_deg']:.2f} | {alone['pose/converged_pct']:.1f}% "
                  f"| {alone['joint/rad']:.3f} | {refined['pose/rotation_deg']:.3f} "
                  f"| {refined['pose/converged_pct']:.1f}% | {refined['joint/rad']:.4f} "
                  f"| {refined['pose/translation_mm']:.3f} | {ms:.1f} |", flush=True)


if __name__ == "__main__":
    main()
