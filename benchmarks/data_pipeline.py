"""Data pipeline throughput: FK, FK + self-collision filter, full (cloud, joints) pipeline.

Usage: python benchmarks/data_pipeline.py [--gripper allegro] [--batch 4096] [--train-batch 64] [--repeats 5]

Prints samples per second on this machine (all its cores, as torch uses them), per cloud
kind, and the ratio of our level-batched FK to pytorch-kinematics' own batched FK; then the
cost of one training batch of ``--train-batch`` dense clouds, drawn alone and drawn with the
others of its chunk as the training data does (:class:`~gripper_cvae.data.datamodule.OnTheFlyBatches`).
"""

from __future__ import annotations

import argparse

import pytorch_kinematics as pk
import torch

from gripper_cvae import load_gripper
from gripper_cvae.data.datamodule import chunk_batches
from gripper_cvae.data.point_clouds import CloudKind
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.timing import median_ms


def rate(fn, items: int, repeats: int) -> float:
    """``items`` per second of the median call of ``fn``."""
    return items / (median_ms(fn, repeats) / 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gripper", default="allegro")
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--num-points", type=int, default=512)
    parser.add_argument("--train-batch", type=int, default=64, help="the training batch size to time")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    g = load_gripper(args.gripper)
    k, b, n = g.kinematics, args.batch, args.repeats
    gen = torch.Generator().manual_seed(0)
    q = k.denormalise(torch.rand(b, k.num_joints, generator=gen))
    print(f"{g.name}: {k.num_joints} joints, {len(k.link_names)} links, batch {b}, "
          f"{torch.get_num_threads()} torch threads")

    chain = pk.build_chain_from_urdf(g.urdf_path.read_bytes())
    q_full = torch.rand(b, len(chain.get_joint_parameter_names()), generator=gen)
    fk_pk = rate(lambda: chain.forward_kinematics_tensor(q_full), b, n)
    fk = rate(lambda: k.frames(q), b, n)
    print(f"FK (pytorch-kinematics forward_kinematics_tensor): {fk_pk:>10,.0f} configs/s")
    print(f"FK (gripper_cvae Kinematics.frames):               {fk:>10,.0f} configs/s  ({fk / fk_pk:.1f}x)")

    for kind in CloudKind:
        sampler = PairSampler(g, kind, args.num_points)

        def fk_filter():
            return sampler.collision.free(g.keypoints(g.cloud_frames(q)))

        configs = rate(fk_filter, b, n)
        full = rate(lambda: sampler.sample(b, gen), b, n)
        print(f"{kind.value:<10} FK + filter: {configs:>10,.0f} configs/s ({configs * sampler.acceptance:>9,.0f} "
              f"accepted/s, acceptance {sampler.acceptance:.1%}); full pipeline: {full:>9,.0f} accepted "
              f"{sampler.clouds.num_points}-point clouds/s")

    sampler, size = PairSampler(g, CloudKind.DENSE, args.num_points), args.train_batch
    chunk = chunk_batches(size)
    alone = median_ms(lambda: [sampler.sample(size, seeded_generator(0, i)) for i in range(chunk)], n) / chunk
    together = median_ms(lambda: sampler.sample_batches(size, [seeded_generator(0, i) for i in range(chunk)]),
                         n) / chunk
    print(f"a training batch of {size} dense clouds: {alone:.2f} ms drawn alone, {together:.2f} ms drawn "
          f"{chunk} at a time (the same batches)")


if __name__ == "__main__":
    main()
