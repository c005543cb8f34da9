"""How much a model depends on the even spread of its training clouds.

Usage: python benchmarks/cloud_spread.py [CKPT ...] [--held-out 2000] [--layout-seeds 1 2]

Other samplers and sensors give area-uniform random points, clumped where the project's
clouds are evenly spread (one point per cell: :mod:`gripper_cvae.data.point_clouds`), and
even another evenly spread sampler puts its cells elsewhere. For each checkpoint (default:
the shipped Allegro dense, handprint and cluster models) this scores the z = 0 answer on
``--held-out`` held-out configurations: as evenly spread clouds (how they are trained), as
area-uniform random clouds (``uniform_share=1``), and as evenly spread clouds whose surface
samples and cells were laid out from other seeds (``--layout-seeds``: the data seed lays them
out; training's ``--data.layouts K`` uses seeds ``seed + 1000 k``, so 1 and 2 are never
trained on), the same configurations, drawn as ``gripper-cvae evaluate`` draws its clouds.
"""

from __future__ import annotations

import argparse

from gripper_cvae.data.held_out import held_out_clouds, held_out_joints
from gripper_cvae.evaluation.table import score
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.model.cvae import load_model
from gripper_cvae.model.pretrained import pretrained_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", nargs="*")
    parser.add_argument("--held-out", type=int, default=2000)
    parser.add_argument("--layout-seeds", type=int, nargs="+", default=[1, 2],
                        help="data seeds of the other cell layouts, one column each")
    args = parser.parse_args()
    paths = args.checkpoints or [pretrained_checkpoint("allegro", k) for k in ("dense", "handprint", "cluster")]
    others = [f"cells of seed {s} (rad) | change" for s in args.layout_seeds]
    print("| checkpoint | evenly spread (rad) | area-uniform (rad) | change | " + " | ".join(others) + " |")
    print("| --- " * (4 + 2 * len(others)) + "|")
    for path in paths:
        model = load_model(path)
        predictor = Predictor(model)
        joints = held_out_joints(model.gripper, args.held_out)
        draws = [(0.0, 0), (1.0, 0), *((0.0, s) for s in args.layout_seeds)]
        even, *rest = (score(predictor, held_out_clouds(model.gripper, joints, *model.cloud_spec, s, u), joints,
                             best_of=1)[""]["joint/rad"] for u, s in draws)
        cells = " | ".join(f"{e:.4f} | {100 * (e / even - 1):+.1f}%" for e in rest)
        print(f"| {path} | {even:.4f} | {cells} |")


if __name__ == "__main__":
    main()
