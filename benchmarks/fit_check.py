"""How well the fit check tells a hand from what is not one.

Usage: python benchmarks/fit_check.py [CKPT ...] [--clouds 500] [--seed 0]

For each checkpoint (default: every built-in gripper's shipped dense model and the Allegro's
handprint and cluster ones) it prints the model's fit limit (``Predictor.fit_limit``: 3x the
99th percentile of ``fit_mm`` over 128 of the predictor's own clouds) and, for ``--clouds``
held-out clouds drawn as ``gripper-cvae evaluate`` draws them, the median ``fit_mm`` (mean
distance of a cloud's points from its answered hand's surface) and the share flagged as
poorly fitted, for the clouds as they are, turned half a turn about z around their centre,
and for random points filling their bounding box. One thread.
"""

from __future__ import annotations

import argparse

import torch

from gripper_cvae.data.held_out import held_out_clouds, held_out_joints
from gripper_cvae.gripper.registry import discover
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.model.cvae import load_model
from gripper_cvae.model.pretrained import pretrained_checkpoint, pretrained_checkpoints


def cases(points: torch.Tensor, seed: int) -> dict[str, torch.Tensor]:
    """The held-out ``(M, N, 3)`` clouds, turned half a turn about z, and random points in their boxes."""
    centre = points.mean(1, keepdim=True)
    turned = (points - centre) * points.new_tensor([-1.0, -1.0, 1.0]) + centre
    lo, hi = points.amin(1, keepdim=True), points.amax(1, keepdim=True)
    box = lo + (hi - lo) * torch.rand(points.shape, generator=torch.Generator().manual_seed(seed))
    return {"as drawn": points, "turned 180 deg": turned, "random in its box": box}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", nargs="*")
    parser.add_argument("--clouds", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    checkpoints = args.checkpoints or [pretrained_checkpoint(g, "dense") for g in sorted(discover())] + [
        p for kind, p in pretrained_checkpoints("allegro").items() if kind in ("handprint", "cluster")]
    print("| checkpoint | limit (mm) | " + " | ".join(f"{c}: median fit_mm, flagged" for c in cases(
        torch.zeros(1, 2, 3), 0)) + " |")
    print("| --- " * 5 + "|")
    for path in checkpoints:
        predictor = Predictor(load_model(path))
        model = predictor.model
        joints = held_out_joints(model.gripper, args.clouds, args.seed)
        points = held_out_clouds(model.gripper, joints, *model.cloud_spec, args.seed)
        limit = predictor.fit_limit()
        cells = []
        for name, clouds in cases(points, args.seed).items():
            fit = predictor.predict(clouds).score
            cells.append(f"{float(fit.median()):.1f}, {float((fit > limit).float().mean()):.1%}")
        print(f"| {model.gripper.name} {model.hparams.cloud} | {limit:.1f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
