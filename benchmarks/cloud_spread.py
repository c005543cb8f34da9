"""How much a model depends on the even spread of its training clouds.

Usage: python benchmarks/cloud_spread.py [CKPT ...] [--held-out 2000]

Other samplers and sensors give area-uniform random points, clumped where the project's
clouds are evenly spread (one point per cell: :mod:`gripper_cvae.data.point_clouds`). For each
checkpoint (default: the shipped Allegro dense and cluster models) this scores the z = 0 answer
on ``--held-out`` held-out configurations twice: as evenly spread clouds (how they are
trained) and as area-uniform random clouds (``uniform_share=1``), the same configurations,
drawn as ``gripper-cvae evaluate`` draws its clouds.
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
    args = parser.parse_args()
    paths = args.checkpoints or [pretrained_checkpoint("allegro", k) for k in ("dense", "cluster")]
    print("| checkpoint | evenly spread (rad) | area-uniform (rad) | change |")
    print("| --- | --- | --- | --- |")
    for path in paths:
        model = load_model(path)
        predictor = Predictor(model)
        joints = held_out_joints(model.gripper, args.held_out)
        errors = [score(predictor, clouds_of(model, joints, uniform_share=share), joints, best_of=1)[""]["joint/rad"]
                  for share in (0.0, 1.0)]
        print(f"| {path} | {errors[0]:.4f} | {errors[1]:.4f} | {100 * (errors[1] / errors[0] - 1):+.1f}% |")


if __name__ == "__main__":
    main()
