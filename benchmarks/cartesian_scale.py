"""Which reading of the paper's Cartesian percentage reproduces its figures.

Usage: python benchmarks/cartesian_scale.py [--held-out 2000]

The paper divides the Cartesian error by "the Euclidean distance between the extreme positions
of each keypoint, considering the full range of motion". A percentage and a mean in mm imply a
scale, ``mm / (pct / 100)``: the paper's dense / cluster / handprint cells imply 134.6 / 129.2 /
134.1 mm. Its joint cells do the same with the joint ranges (0.075 rad = 4.49% -> 1.670 rad).
For each shipped Allegro model this prints, on ``--held-out`` held-out clouds, the scale each
reading implies:

* ``global``: every keypoint's error over one scale, the largest reach of any keypoint (the
  largest distance between two positions of one keypoint; what the project used before), all
  keypoints;
* ``reach``: each keypoint's error over its own reach (the largest distance between two of its
  positions), averaged over the keypoints that move (:func:`keypoint_reach`, what it uses now);
* ``lower-upper``: the same with the distance between the keypoint at the all-lower and at
  the all-upper limits;
* ``reach, all``: the reach reading with the millimetres averaged over all keypoints, the
  ones that never move included (their ratios are undefined and left out).

and, for the joints, the implied range of the mean of per-joint ratios (the project's joint
percentage) beside the paper's.
"""

from __future__ import annotations

import argparse

import torch

from gripper_cvae.data.held_out import held_out_clouds, held_out_joints
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.model.cvae import load_model
from gripper_cvae.model.metrics import MOVING, keypoint_reach
from gripper_cvae.model.pretrained import pretrained_checkpoint

PAPER = {"dense": (3.889, 2.89, 0.075, 4.49), "cluster": (3.967, 3.07, 0.064, 3.90),
         "handprint": (3.821, 2.85, 0.063, 3.84)}
"""Cloud kind -> the paper's (Cartesian mm, Cartesian %, joint rad, joint %)."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--held-out", type=int, default=2000)
    args = parser.parse_args()
    print("| model | paper | global | reach | lower-upper | reach, all | joints: paper | joints: ours |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for kind, (p_mm, p_pct, p_rad, p_jpct) in PAPER.items():
        model = load_model(pretrained_checkpoint("allegro", kind)).eval()
        g, k = model.gripper, model.gripper.kinematics
        q = held_out_joints(g, args.held_out)
        points = held_out_clouds(model.gripper, q, *model.cloud_spec)
        predictor = Predictor(model)
        with torch.inference_mode():
            pred = torch.cat([predictor.predict(p, fit=False).joints for p in points.split(500)])
        err = (g.keypoints_of(pred) - g.keypoints_of(q)).norm(dim=-1)  # (M, P) metres
        reach = keypoint_reach(g)
        moving = reach >= MOVING
        kp = g.keypoints_of(torch.cat([k.lower[None], k.upper[None]]))
        lower_upper = (kp[1] - kp[0]).norm(dim=-1)
        largest = reach.max()  # the old single scale: the largest reach of any keypoint

        def implied(mm: torch.Tensor, ratio: torch.Tensor) -> str:
            return f"{mm * 1000:.3f} mm / {100 * ratio:.2f}% = {mm / ratio * 1000:.1f} mm"

        cells = [
            implied(err.mean(), err.mean() / largest),
            implied(err[:, moving].mean(), (err[:, moving] / reach[moving]).mean()),
            implied(err[:, moving].mean(), (err[:, moving] / lower_upper[moving].clamp_min(1e-9)).mean()),
            implied(err.mean(), (err[:, moving] / reach[moving]).mean()),
        ]
        jerr = (pred - q).abs()
        jratio = (jerr / (k.upper - k.lower)).mean()
        print(f"| {kind} | {p_mm:.3f} mm / {p_pct:.2f}% = {p_mm / p_pct * 100:.1f} mm | " + " | ".join(cells)
              + f" | {p_rad:.3f} / {p_jpct:.2f}% = {p_rad / p_jpct * 100:.3f} rad"
              + f" | {jerr.mean():.3f} / {100 * jratio:.2f}% = {jerr.mean() / jratio:.3f} rad |")


if __name__ == "__main__":
    main()
