"""What the sensor's scene puts in a cloud: the share of foreign points and the cost of a batch.

Usage: python benchmarks/scene.py [--gripper allegro] [--batch 64] [--batches 8] [SENSOR ...]

Each SENSOR is ``FIELD=VALUE[,...]`` as ``gripper-cvae evaluate --sensor`` takes it (default:
one view with a grasped object, and with a table too). For each it draws ``--batches``
batches of 512-point clouds at collision-free configurations (as training does, one thread)
and prints the mean share of points that are not the hand's, its 5th-95th percentile over the
clouds, the distinct hand points per cloud, and the milliseconds a batch takes.
"""

from __future__ import annotations

import argparse
import time

import torch

from gripper_cvae import load_gripper
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.data.sensor import Sensor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sensors", nargs="*", type=Sensor.from_text,
                        default=[Sensor.from_text(t) for t in ("view=true,object=any",
                                                               "view=true,object=any,table=true")])
    parser.add_argument("--gripper", default="allegro")
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--batches", type=int, default=8)
    args = parser.parse_args()
    torch.set_num_threads(1)
    g = load_gripper(args.gripper, log=lambda *_: None)
    print(f"{g.name}, {args.batches} batches of {args.batch} clouds of 512 points, one thread")
    print(f"{'sensor':60s} {'foreign':>8s} {'5-95%':>11s} {'hand pts':>9s} {'ms/batch':>9s}")
    for sensor in args.sensors:
        sampler = PairSampler(g, sensor=sensor)
        sampler.sample(args.batch, seeded_generator(0, 99))  # warm-up
        shares, distinct, start = [], [], time.perf_counter()
        for i in range(args.batches):
            batch = sampler.sample(args.batch, seeded_generator(0, i))
            hand = batch.get("hand", torch.ones(batch["points"].shape[:2], dtype=torch.bool))
            shares.append(1 - hand.float().mean(1))
            distinct += [len(torch.unique(p[h], dim=0)) for p, h in zip(batch["points"], hand)]
        ms = (time.perf_counter() - start) / args.batches * 1000
        share = torch.cat(shares)
        lo, hi = torch.quantile(share, torch.tensor([0.05, 0.95])).tolist()
        print(f"{sensor.label:60s} {share.mean().item():8.0%} {lo:5.0%}-{hi:<5.0%} "
              f"{sum(distinct) / len(distinct):9.0f} {ms:9.1f}")


if __name__ == "__main__":
    main()
