"""How much a model depends on the even spread of its training clouds.

Usage: python benchmarks/cloud_spread.py [CKPT ...] [--held-out 2000] [--layout-seed 1]

Other samplers and sensors give area-uniform random points, clumped where the project's
clouds are evenly spread (one point per cell: :mod:`gripper_cvae.data.point_clouds`), and
even another evenly spread sampler puts its cells elsewhere. For each checkpoint (default:
the shipped Allegro dense, handprint and cluster models) this scores the z = 0 answer on
``--held-out`` held-out configurations three times: as evenly spread clouds (how they are
trained), as area-uniform random clouds (``uniform_share=1``), and as evenly spread clouds
whose cells were laid out from another seed (``--layout-seed``: the data seed lays out the
cells), the same configurations, drawn as ``gripper-cvae evaluate`` draws its clouds.
"""

from __future__ import annotations

import argparse

from gripper_cvae.evaluation.table import clouds_of, held_out_joints, score
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.model.cvae import load_model
from gripper_cvae.model.pretrained import pretrained_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", nargs="*")
    parser.add_argument("--held-out", type=int, default=2000)
    parser.add_argument("--layout-seed", type=int, default=1, help="the data seed of the other cell layout")
    args = parser.parse_args()
    paths = args.checkpoints or [pretrained_checkpoint("allegro", k) for k in ("dense", "handprint", "cluster")]
    print(f"| checkpoint | evenly spread (rad) | area-uniform (rad) | change | cells of seed {args.layout_seed} (rad) "
          f"| change |")
    print("| --- | --- | --- | --- | --- | --- |")
    for path in paths:
        model = load_model(path)
        predictor = Predictor(model)
        joints = held_out_joints(model.gripper, args.held_out)
        clouds = [clouds_of(model, joints, uniform_share=1.0 * uniform, seed=seed)
                  for uniform, seed in ((0, 0), (1, 0), (0, args.layout_seed))]
        even, uniform, other = (score(predictor, c, joints, best_of=1)[""]["joint/rad"] for c in clouds)
        print(f"| {path} | {even:.4f} | {uniform:.4f} | {100 * (uniform / even - 1):+.1f}% | {other:.4f} "
              f"| {100 * (other / even - 1):+.1f}% |")


if __name__ == "__main__":
    main()
