"""The full answer to one complete cloud in any frame, step by step, eager and compiled, side by side in one run.

Usage: python benchmarks/full_answer.py [--clouds 60] [--k 16] [--refine-steps 8]

The shipped Allegro any-frame pair (``dense-any-frame.ckpt``, its joints by ``dense.ckpt``) answers
``--clouds`` held-out complete clouds in a random frame (the any-frame table's first case), one at
a time on one thread, as ``predict --frame any --predictor.refine_steps 8`` does: its pipeline's
steps (the input checks, ``--k`` pose hypotheses, the decoder, the refinement over pose and joints,
the fit score) are timed one by one. Each cloud is answered by an eager predictor and by one built
with ``compile=True`` (compiled before the clock runs); it prints each step's median milliseconds,
the whole answer's median and 95th percentile, and the answers' rotation error (degrees) and joint
error (rad), so that the two can be seen to answer alike.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from gripper_cvae import Predictor, load_model
from gripper_cvae.evaluation.pose_table import CASES, posed_clouds
from gripper_cvae.inference.steps import Transition
from gripper_cvae.model.pose import rotation_error_deg
from gripper_cvae.model.pretrained import pretrained_checkpoint


def stepwise(predictor: Predictor, points: torch.Tensor, refine: int) -> tuple[dict[str, float], object]:
    """One cloud ``(1, N, 3)`` through the predictor's pipeline: milliseconds per step, and the answer."""
    times, t = {}, Transition(points)
    for step in predictor.pipeline(refine=refine).steps:
        start = time.perf_counter()
        t = step(t)
        times[step.name] = times.get(step.name, 0.0) + (time.perf_counter() - start) * 1e3
    return times, t.answer()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clouds", type=int, default=60)
    parser.add_argument("--k", type=int, default=16, help="pose hypotheses")
    parser.add_argument("--refine-steps", type=int, default=8)
    args = parser.parse_args()
    torch.set_num_threads(1)
    models = dict(model=load_model(pretrained_checkpoint("allegro", "dense", "any")),
                  joint_model=load_model(pretrained_checkpoint("allegro", "dense")))
    predictors = {"eager": Predictor(**models, pose_hypotheses=args.k),
                  "compiled": Predictor(**models, pose_hypotheses=args.k, compile=True)}
    clouds = posed_clouds(predictors["eager"], CASES["complete, random frame"], args.clouds)
    with torch.inference_mode():
        predictors["eager"].fit_limit()  # measured once per model, not per answer
        start = time.perf_counter()
        for i in range(2):
            stepwise(predictors["compiled"], clouds["points"][i:i + 1], args.refine_steps)
        print(f"allegro any-frame pair, {args.clouds} complete clouds in a random frame, K = {args.k}, "
              f"{args.refine_steps} refinement steps, batch 1, one thread (compiled in "
              f"{time.perf_counter() - start:.0f} s, before the clock)")
        results = {}
        for i in range(args.clouds):  # the two take turns, so that the host's noise hits both alike
            for name, predictor in predictors.items():
                times, answer = stepwise(predictor, clouds["points"][i:i + 1], args.refine_steps)
                results.setdefault(name, []).append((times, answer))
    steps = list(results["eager"][0][0])
    print("| step | " + " | ".join(f"{n} (ms, median)" for n in predictors) + " |")
    print("| --- " * (1 + len(predictors)) + "|")
    for step in steps:
        print(f"| {step} | " + " | ".join(f"{statistics.median(r[0][step] for r in results[n]):.2f}"
                                          for n in predictors) + " |")
    for label, stat in (("whole answer, median", statistics.median),
                        ("whole answer, 95th percentile", lambda v: float(torch.tensor(v).quantile(0.95)))):
        print(f"| {label} | " + " | ".join(f"{stat([sum(r[0].values()) for r in results[n]]):.2f}"
                                           for n in predictors) + " |")
    for name in predictors:
        pose = torch.cat([r[1].pose for r in results[name]])
        joints = torch.cat([r[1].joints for r in results[name]])
        print(f"{name}: rotation error {rotation_error_deg(pose, clouds['pose']).mean():.3f} degrees, joint error "
              f"{(joints - clouds['joints']).abs().mean():.4f} rad")


if __name__ == "__main__":
    main()
