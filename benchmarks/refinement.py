"""Refinement through FK: accuracy and time against the CVAE alone and fitting from mid-range.

Usage: python benchmarks/refinement.py [--ckpt PATH] [--clouds 100] [--seed 0]

On ``--clouds`` held-out clouds of the checkpoint's kind (default: the shipped Allegro dense
model) it prints, for each method, the mean joint error (rad), the mean Cartesian keypoint
error (mm) and the time per cloud in a batch of 100 and for a single cloud (one thread,
medians), with the ratio to the CVAE's own time:

* the CVAE at z = 0 (``Predictor.predict``, input checks included, no fit score), and its self-selected best of 16 latent samples;
* the CVAE followed by 2-16 Gauss-Newton steps (:class:`gripper_cvae.inference.refinement.Refiner`);
* the Gauss-Newton steps from the true joints (the floor of their cost, with the default
  256 and with all 512 observed points);
* the same Gauss-Newton steps from mid-range, and the Table I baseline (Adam on the chamfer
  distance from mid-range, :class:`gripper_cvae.inference.fitting.ChamferFit`), at several step counts:
  what the refinement replaces when there is no CVAE to start from.
"""

from __future__ import annotations

import argparse

import torch
from common import add_model_arguments, model_and_clouds

from gripper_cvae.data.held_out import held_out_sampler
from gripper_cvae.evaluation.table import inference_ms
from gripper_cvae.inference.fitting import ChamferFit, HandCloud
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.inference.refinement import Refiner


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_model_arguments(parser, clouds=100)
    args = parser.parse_args()
    model, joints, points = model_and_clouds(args)
    g, k = model.gripper, model.gripper.kinematics
    mid = (k.lower + k.upper)[None].expand(args.clouds, -1) / 2
    predictor = Predictor(model)
    refiner = predictor.refiner()
    chamfer = HandCloud(g, held_out_sampler(model.gripper, *model.cloud_spec, args.seed))

    def sixteen(x):
        return predictor.predict(x, 16, torch.Generator().manual_seed(0), select=True, fit=False).joints

    # every row through the Predictor (its input checks included, no fit score), so the rows compare;
    # Table I's time rows are the network alone
    methods = {"CVAE (z = 0)": lambda x: predictor.predict(x, fit=False).joints, "CVAE, self-selected best of 16": sixteen}
    for steps in (2, 4, 8, 16):
        methods[f"CVAE + {steps} Gauss-Newton steps"] = \
            lambda x, s=steps: predictor.predict(x, refine=s, fit=False).joints
    # the floor of the cost: where the steps go when they start at the answer
    methods["16 Gauss-Newton steps from the true joints"] = lambda x: refiner(x, joints[:len(x)], iterations=16)
    dense_refiner = Refiner(g, observed_points=512)
    methods["the same with all 512 observed points"] = lambda x: dense_refiner(x, joints[:len(x)], iterations=16)
    for steps in (8, 16, 32):
        methods[f"{steps} Gauss-Newton steps from mid-range"] = \
            lambda x, s=steps: refiner(x, mid[:len(x)], iterations=s)
    for steps in (100, 300):
        methods[f"chamfer fit, {steps} Adam steps from mid-range"] = \
            lambda x, s=steps: ChamferFit(chamfer, steps=s)(x)

    print(f"{g.name}, {model.hparams.cloud} clouds, {args.clouds} held-out configurations, one thread")
    print(f"{'method':46s} {'joint rad':>10s} {'mm':>7s} {'ms/cloud (100)':>15s} {'ms (1 cloud)':>13s} {'x CVAE':>8s}")
    base = None
    for name, run in methods.items():
        fit = "chamfer" in name  # Adam needs autograd, and is slow: fewer repeats
        batch_ms = inference_ms(run, points, 100, 1 if fit else 3, autograd=fit) / min(100, len(points))
        single_ms = inference_ms(run, points, 1, 3 if fit else 20, autograd=fit)
        with torch.inference_mode(not fit):
            q = run(points)
        joint = (q - joints).abs().mean().item()
        mm = 1e3 * (g.keypoints_of(q) - g.keypoints_of(joints)).norm(dim=-1).mean().item()
        base = base or batch_ms
        print(f"{name:46s} {joint:10.4f} {mm:7.2f} {batch_ms:15.3f} {single_ms:13.2f} {batch_ms / base:8.1f}")


if __name__ == "__main__":
    main()
