"""How a hand mask reads scenes: the hand's, the object's and the table's points, each told right or not.

Usage: python benchmarks/scene_mask.py [--views 100] [--ckpt A.ckpt B.ckpt ...] [--gripper allegro]

For each model (default: the shipped any-frame model of ``--gripper``; any other checkpoint with a
hand mask, ``segment``), it prints the share of points its mask tells right (probability 0.5):

* on ``--views`` ray-cast scenes (:func:`~gripper_cvae.evaluation.pose_table.raycast_clouds` with
  ``scene``: the held-out hands, a grasped object mesh and a 0.6 m table slab, 320 x 240, 1 mm range
  noise) after the scene preparation a user runs on a camera's cloud
  (:data:`~gripper_cvae.evaluation.pose_table.RAYCAST_SCENE`: a 3 mm voxel grid, the table's plane at
  8 mm) and the predictor's resampling to the model's points: of the hand's points the share kept,
  of the object's and of what is left of the table the share rejected (each prepared point takes
  the label of the nearest ray-cast point), and the share of the hand's voxels the plane step took;
* on as many of the sensor's scenes as ``configs/view-dense.yaml`` draws them (pinhole, 1 mm range
  noise, 4x dense samples, 3 mm pixels, mesh occlusion), every one with an object, once with its
  table and once without (``table_chance`` 0): the hand's points kept, the foreign points rejected.

One thread; the same clouds for every model.
"""

from __future__ import annotations

import argparse
import dataclasses
import os

import torch

from gripper_cvae import load_model
from gripper_cvae.data.cloud_files import model_clouds
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.evaluation.pose_table import RAYCAST_SCENE, raycast_clouds
from gripper_cvae.model.pretrained import pretrained_checkpoint

SENSOR = Sensor(camera=True, view=True, pinhole=True, range_noise_mm=1.0, oversample=4, pixel_mm=3.0,
                occlusion="mesh", object="any", table=True)
"""configs/view-dense.yaml's scenes, an object in every one."""


def told_right(model, points: torch.Tensor, labels: torch.Tensor) -> list[float]:
    """For each label of ``labels`` ``(B, N)`` (0: the hand's points, which the mask should keep; any
    other: foreign, which it should reject) present in it, the share of its points the mask of
    ``model`` tells right on ``(B, N, 3)`` clouds, in order of the label."""
    with torch.inference_mode():
        hand = torch.cat([model.hand(c) for c in points.split(64)]) > 0.5
    return [float((hand[labels == i] == (i == 0)).float().mean()) for i in range(int(labels.max()) + 1)]


def label(points: torch.Tensor, raw: torch.Tensor, part: torch.Tensor) -> torch.Tensor:
    """``(P,)`` the mesh of each of ``points`` ``(P, 3)`` (a voxel's mean, a resampled point): that of the
    nearest of at most about 8,000 evenly strided ray-cast ``raw`` ``(R, 3)`` points, whose meshes are ``part``."""
    every = slice(None, None, max(1, len(raw) // 8000))
    raw, part = raw[every], part[every]
    return torch.cat([part[torch.cdist(chunk, raw).argmin(1)] for chunk in points.split(1024)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--views", type=int, default=100)
    parser.add_argument("--gripper", default="allegro")
    parser.add_argument("--ckpt", nargs="+", default=None, help="models with a hand mask (default: the shipped one)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    paths = args.ckpt or [str(pretrained_checkpoint(args.gripper, "dense", "any"))]
    models = [load_model(p) for p in paths]
    gripper, n = models[0].gripper, models[0].hparams.num_points
    scenes = raycast_clouds(gripper, args.views, scene=True)
    prepared = [RAYCAST_SCENE(c).points for c in scenes["points"]]
    points = model_clouds(prepared, n)[0]  # (V, N, 3), as the predictor resamples them
    parts = torch.stack([label(c, raw, part) for c, raw, part in zip(points, scenes["points"], scenes["part"])])
    # the hand's voxels the plane step took: the prepared cloud's against the voxel grid's alone
    grid = dataclasses.replace(RAYCAST_SCENE, plane_mm=0.0)
    hand = [(label(c, raw, part) == 0).sum() for c, raw, part in zip(prepared, scenes["points"], scenes["part"])]
    voxels = [(label(grid(raw).points, raw, part) == 0).sum() for raw, part in zip(scenes["points"], scenes["part"])]
    lost = 1 - float(sum(hand)) / float(sum(voxels))
    both = {chance: PairSampler(gripper, "dense", n, sensor=dataclasses.replace(SENSOR, table_chance=chance))
            .sample(args.views, seeded_generator(0, 9)) for chance in (1.0, 0.0)}
    print(f"{args.gripper}, {args.views} scenes each; ray-cast after preparation: "
          + ", ".join(f"{name} {float((parts == i).float().mean()):.0%}" for i, name in enumerate(("hand", "object", "table")))
          + f" of the points; the plane step took {lost:.1%} of the hand's voxels")
    print("| model | ray-cast: hand kept | object rejected | table rejected | sensor, with table: hand kept "
          "| foreign rejected | sensor, object alone: hand kept | object rejected |")
    print("| --- " * 8 + "|")
    for path, model in zip(paths, models):
        cells = told_right(model, points, parts)
        for chance in (1.0, 0.0):
            cells += told_right(model, both[chance]["points"], (~both[chance]["hand"]).long())
        print(f"| {os.path.relpath(path)} | " + " | ".join(f"{c:.1%}" for c in cells) + " |", flush=True)


if __name__ == "__main__":
    main()
