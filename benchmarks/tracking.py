"""Streams at camera rate: tracking against answering every frame in full, side by side in one run.

Usage: python benchmarks/tracking.py [--sequences 3] [--frames 300] [--waypoints 4] [--steps 5 [3 ...]]
[--refine-steps 8] [--k 16] [--viewpoint origin]

Each sequence (:func:`gripper_cvae.evaluation.sequences.moving_hand`, seeds 0, 1, ...) is a hand
of the shipped Allegro any-frame pair's gripper at 30 Hz: the fingers pass through ``--waypoints``
held-out configurations while the hand turns at 30 degrees a second and drifts on a 3 cm circle in the
camera's view; each frame is one pinhole view with 1 mm range noise at 0.5 m (the project's
sensor, the camera 0.3-0.7 m away), and in the second case the same with a grasped object
(sphere, cylinder or box between the fingertips). Every frame is answered twice by the shipped
pair (``dense-any-frame.ckpt``, its joints by ``dense.ckpt``; ``K`` pose hypotheses ranked as the
camera at the origin sees them): in full (``--refine-steps`` Gauss-Newton steps), and by a
:class:`~gripper_cvae.inference.Tracker` (the first frame in full, each later one from the last
answer with ``--steps`` steps, a row for each value, in full again where the track was lost). It prints the mean joint
error (rad), rotation (degrees), translation (mm), the share of frames where the track was lost,
and milliseconds per frame (median and 95th percentile), on one thread.
"""

from __future__ import annotations

import argparse
import logging
import time

import torch

from gripper_cvae import Predictor, load_model
from gripper_cvae.data.sampling import PairSampler
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.evaluation.sequences import moving_hand
from gripper_cvae.inference import Tracker
from gripper_cvae.model.pose import rotation_error_deg, translation_error_mm
from gripper_cvae.model.pretrained import pretrained_checkpoint

CASES = {
    "one view, 1 mm range noise": Sensor(camera=True, view=True, pinhole=True, range_noise_mm=1.0),
    "one view, 1 mm range noise, grasped object": Sensor(camera=True, view=True, pinhole=True,
                                                         range_noise_mm=1.0, object="any"),
}


def timed(answer_one, frames: torch.Tensor) -> tuple[list, list[float]]:
    """Each frame answered in order: the answers and the milliseconds each took."""
    answers, ms = [], []
    for i in range(len(frames)):
        start = time.perf_counter()
        answers.append(answer_one(frames[i:i + 1]))
        ms.append((time.perf_counter() - start) * 1e3)
    return answers, ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequences", type=int, default=3)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--waypoints", type=int, default=4, help="configurations the fingers pass through")
    parser.add_argument("--steps", type=int, nargs="+", default=[5], help="Gauss-Newton steps of a tracked frame")
    parser.add_argument("--refine-steps", type=int, default=8, help="Gauss-Newton steps of a full answer")
    parser.add_argument("--k", type=int, default=16, help="pose hypotheses of a full answer")
    parser.add_argument("--viewpoint", default="origin", choices=["none", "origin"])
    parser.add_argument("--compile", action="store_true",
                        help="also answer every frame with the refinement compiled (Predictor(compile=True)): more rows")
    args = parser.parse_args()
    torch.set_num_threads(1)
    logging.getLogger("gripper_cvae.inference.tracking").setLevel(logging.ERROR)  # counted below instead
    models = dict(model=load_model(pretrained_checkpoint("allegro", "dense", "any")),
                  joint_model=load_model(pretrained_checkpoint("allegro", "dense")))
    predictors = {"": Predictor(**models, pose_hypotheses=args.k, viewpoint=args.viewpoint)}
    if args.compile:
        predictors[", compiled"] = Predictor(**models, pose_hypotheses=args.k, viewpoint=args.viewpoint, compile=True)
    predictor = predictors[""]
    print(f"allegro, {args.sequences} sequence(s) of {args.frames} frames at 30 Hz, K = {args.k}, viewpoint "
          f"{args.viewpoint}, fingers through {args.waypoints} configurations; full answers refined by "
          f"{args.refine_steps} steps; one thread")
    print("| case | answers | joints (rad) | rotation (deg) | translation (mm) | frames lost | ms per frame: median "
          "| 95th percentile |")
    print("| --- " * 8 + "|")
    for case, sensor in CASES.items():
        sampler = PairSampler(predictor.model.gripper, *predictor.model.cloud_spec, sensor=sensor)
        rows: dict[str, list] = {f"{how}{tag}": [] for tag in predictors
                                 for how in ("per frame", *(f"tracked, {n} steps" for n in args.steps))}
        lost = dict.fromkeys(rows, 0)
        for seed in range(args.sequences):
            seq = moving_hand(sampler, frames=args.frames, waypoints=args.waypoints, seed=seed)
            runs = {}
            for tag, answerer in predictors.items():
                with torch.inference_mode():
                    if tag and seed == 0:  # compiled before the clock runs: every step kind, at batch 1
                        start = time.perf_counter()
                        timed(Tracker(answerer, steps=args.steps[0], refine=args.refine_steps), seq["points"][:3])
                        print(f"(compiled in {time.perf_counter() - start:.0f} s)", flush=True)
                    runs[f"per frame{tag}"] = timed(lambda x: answerer.predict(x, refine=args.refine_steps),
                                                    seq["points"])
                    for n in args.steps:
                        tracker = Tracker(answerer, steps=n, refine=args.refine_steps)
                        runs[f"tracked, {n} steps{tag}"] = timed(tracker, seq["points"])
                        lost[f"tracked, {n} steps{tag}"] += len(tracker.lost)
            for name, (answers, ms) in runs.items():
                pose = torch.cat([a.pose for a in answers])
                joints = torch.cat([a.joints for a in answers])
                rows[name].append((
                    (joints - seq["joints"]).abs().mean(-1), rotation_error_deg(pose, seq["pose"]),
                    translation_error_mm(pose, seq["pose"]), torch.tensor(ms)))
        for name, parts in rows.items():
            joint, rotation, translation, ms = (torch.cat(x) for x in zip(*parts))
            share = f"{100 * lost[name] / len(ms):.1f}%" if name.startswith("tracked") else "-"
            print(f"| {case} | {name} | {joint.mean():.3f} | {rotation.mean():.2f} | {translation.mean():.1f} | "
                  f"{share} | {ms.median():.1f} | {ms.quantile(0.95):.1f} |", flush=True)


if __name__ == "__main__":
    main()
