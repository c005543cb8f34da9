"""Where a Gauss-Newton step's time goes at batch 1, eager and compiled, side by side in one run.

Usage: python benchmarks/refinement_ops.py [--ckpt PATH] [--batches 1 16] [--rounds 40]

On held-out clouds of the checkpoint's kind (default: the shipped Allegro dense model), moved into
a random frame, it times on one thread (medians of ``--rounds``) each piece of
:class:`~gripper_cvae.inference.refinement.Refiner`'s step: the frames and their derivatives, the
matches, the damped step (joints, and joints with the pose), and the coarse match's argmin over
the last dimension against :func:`~gripper_cvae.inference.reductions.blocked_min`; then the
same pieces and five pose-and-joint steps through ``Refiner(compile=True)`` (its compilation,
printed, not timed), with the largest difference between the two answers.
"""

from __future__ import annotations

import argparse
import functools
import time

import torch
from common import add_model_arguments, model_and_clouds

from gripper_cvae.inference.reductions import blocked_min
from gripper_cvae.inference.refinement import Refiner
from gripper_cvae.model.pose import turns
from gripper_cvae.timing import median_ms as timer


def pieces(refiner: Refiner, points: torch.Tensor, q: torch.Tensor) -> dict:
    """Name -> a call of one piece of a step on ``points`` ``(B, N, 3)`` (root frame) from ``q`` ``(B, J)``."""
    p = refiner.observed(points).contiguous()
    frames, d_frames = refiner._frames_and_derivatives(q)
    scale = torch.tensor(0.01)
    match = refiner._match(p, frames, scale)
    return {
        "frames and derivatives": lambda: refiner._frames_and_derivatives(q),
        "matches": lambda: refiner._match(p, frames, scale),
        "step (joints)": lambda: refiner._step(q, p, match, frames, d_frames),
        "step (joints and pose)": lambda: refiner._step(q, p, match, frames, d_frames, with_pose=True),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_model_arguments(parser, clouds=16)
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 16])
    parser.add_argument("--rounds", type=int, default=40)
    args = parser.parse_args()
    torch.set_num_threads(1)
    median_ms = functools.partial(timer, warmup=3)  # (run, rounds)
    model, joints, points = model_and_clouds(args)
    g = model.gripper
    eager = Refiner(g, robust_scale=0.003, robust_start=0.02)
    start = time.perf_counter()
    compiled = Refiner(g, robust_scale=0.003, robust_start=0.02, compile=True)
    pose = torch.eye(4).repeat(len(points), 1, 1)
    pose[:, :3, :3] = turns(len(points) + 1, seed=1)[1:]
    pose[:, :3, 3] = torch.tensor([0.0, 0.0, 0.5])
    posed = points @ pose[:, :3, :3].transpose(1, 2) + pose[:, None, :3, 3]
    q0 = joints + 0.05
    print(f"{g.name}, {model.hparams.cloud} clouds, {eager.observed_points} observed points, one thread; ms, medians "
          f"of {args.rounds}")
    with torch.no_grad():
        for b in args.batches:
            compiled.refine_pose(posed[:b], q0[:b], pose[:b], iterations=2)  # built (or read from torch's cache)
            print(f"batch {b}: compiled (or read from torch's cache) in {time.perf_counter() - start:.0f} s")
            print("| batch | piece | eager | compiled | eager / compiled |\n| --- | --- | --- | --- | --- |")
            timed = {name: (median_ms(e, args.rounds), median_ms(c, args.rounds)) for (name, e), c in zip(
                pieces(eager, points[:b], q0[:b]).items(), pieces(compiled, points[:b], q0[:b]).values())}
            d = torch.randn(b, eager.observed_points, len(eager.coarse))
            timed[f"argmin over {d.shape[-1]} coarse points: argmin / blocked"] = (
                median_ms(lambda: d.argmin(-1), args.rounds), median_ms(lambda: blocked_min(d), args.rounds))
            timed["5 steps, pose and joints"] = tuple(median_ms(
                lambda r=r: r.refine_pose(posed[:b], q0[:b], pose[:b], iterations=5), args.rounds)
                for r in (eager, compiled))
            for name, (e, c) in timed.items():
                print(f"| {b} | {name} | {e:.2f} | {c:.2f} | {e / c:.1f} |")
            a, c = (r.refine_pose(posed[:b], q0[:b], pose[:b], iterations=5) for r in (eager, compiled))
            print(f"batch {b}: largest |eager - compiled|: joints {(a[0] - c[0]).abs().max():.1e} rad, "
                  f"pose {(a[1] - c[1]).abs().max():.1e}", flush=True)
            start = time.perf_counter()


if __name__ == "__main__":
    main()
