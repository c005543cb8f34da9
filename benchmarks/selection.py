"""Self-selected best of K: how many points the chamfer ranking needs, and what it costs.

Usage: python benchmarks/selection.py [--ckpt PATH] [--clouds 500] [--k 16]

On ``--clouds`` held-out clouds of the checkpoint's kind (default: the shipped Allegro dense
model), decodes K latent samples per cloud once, then picks one per cloud with
:func:`gripper_cvae.inference.fitting.select_by_chamfer` for several sizes of the hand cloud and of the
observed cloud, printing the chosen samples' mean joint error and the selection's time per
cloud on one thread; beside them the z = 0 answer and the oracle best of the same K.
"""

from __future__ import annotations

import argparse

import torch
from common import add_model_arguments, model_and_clouds

from gripper_cvae.data.point_clouds import OWN_SEED, CloudSampler
from gripper_cvae.inference.fitting import HandCloud, select_by_chamfer
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.timing import median_ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_model_arguments(parser, clouds=500)
    parser.add_argument("--k", type=int, default=16)
    args = parser.parse_args()
    model, joints, points = model_and_clouds(args)
    torch.set_num_threads(1)
    g = model.gripper
    predictor = Predictor(model)
    candidates = predictor.predict(points, args.k, torch.Generator().manual_seed(0)).joints
    oracle = (candidates - joints[:, None]).abs().mean(-1).min(1).values.mean().item()
    print(f"{g.name} {model.hparams.cloud}, {args.clouds} clouds, K = {args.k}: z = 0 "
          f"{(predictor.predict(points, fit=False).joints - joints).abs().mean().item():.4f} rad, "
          f"oracle best of K {oracle:.4f} rad")
    # the sampler Predictor.predict(select=True) uses: a surface sample independent of the clouds'
    sampler = CloudSampler(g, predictor.surface(), *model.cloud_spec, seed=OWN_SEED)
    for hand_points, observed in ((256, 512), (128, 256), (128, 128), (64, 128)):
        hand = HandCloud(g, sampler, points=hand_points)

        def select():  # in chunks of 100: bounded memory for the B K P N distances
            return torch.cat([select_by_chamfer(hand, p, c, observed_points=observed)
                              for p, c in zip(points.split(100), candidates.split(100))])
        ms = median_ms(select, repeats=1, warmup=0) / args.clouds
        error = (select() - joints).abs().mean().item()
        print(f"hand {hand_points:3d} x observed {observed:3d} points: chosen {error:.4f} rad, {ms:6.2f} ms per cloud")


if __name__ == "__main__":
    main()
