"""How well and how fast the hand mask learns, by the number of anchors its neighbourhood shapes use.

Usage: python benchmarks/hand_mask.py [--steps 400] [--anchors 512 128]

For each anchor count (:func:`~gripper_cvae.model.hand_mask.local_shape`; 512 = every point of a
512-point cloud, the exact nearest neighbours of each point) it trains a fresh
:class:`~gripper_cvae.model.hand_mask.HandMask` of the default widths alone, on one thread, on
Allegro scenes as ``configs/view.yaml`` draws them (the pinhole camera, 1 mm range noise, a grasped
object and a table in every cloud), batch 32, Adam at 3e-3, for ``--steps`` steps, and prints the
training time (data included) and, on 128 held-out scenes, the share of points judged right, of
the hand's points kept and of the foreign points rejected (probability 0.5).
"""

from __future__ import annotations

import argparse
import time

import torch

from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.gripper.gripper import load_gripper
from gripper_cvae.model.hand_mask import HandMask

SCENES = Sensor(camera=True, view=True, pinhole=True, range_noise_mm=1.0, object="any", table=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--anchors", type=int, nargs="+", default=[512, 128])
    args = parser.parse_args()
    torch.set_num_threads(1)
    gripper = load_gripper("allegro")
    sampler = PairSampler(gripper, "dense", 512, sensor=SCENES)
    keypoints = gripper.keypoints_of(gripper.q_zero[None])[0]
    scale = float(1.0 / (keypoints - keypoints.mean(0)).norm(dim=-1).max())  # GripperCVAE's
    test = sampler.sample(128, seeded_generator(9, 9))
    hand = test["hand"]
    print(f"{args.steps} steps, batch 32, one thread, Allegro scenes of 512 points ({hand.float().mean():.0%} the hand's)")
    print("| anchors | training (s) | accuracy | hand kept | foreign rejected |")
    print("| --- | --- | --- | --- | --- |")
    for anchors in args.anchors:
        torch.manual_seed(0)
        mask = HandMask([32, 64], [64], scale, anchors=anchors)
        optimiser = torch.optim.Adam(mask.parameters(), 3e-3)
        start = time.perf_counter()
        for step in range(args.steps):
            batch = sampler.sample(32, seeded_generator(1, step))
            loss = torch.nn.functional.binary_cross_entropy_with_logits(mask(batch["points"]), batch["hand"].float())
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
        seconds = time.perf_counter() - start
        with torch.no_grad():
            said = torch.sigmoid(mask.eval()(test["points"])) > 0.5
        print(f"| {anchors} | {seconds:.0f} | {(said == hand).float().mean():.3f} | {said[hand].float().mean():.3f} "
              f"| {(~said[~hand]).float().mean():.3f} |")


if __name__ == "__main__":
    main()
