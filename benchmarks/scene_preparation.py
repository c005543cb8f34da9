"""What scene preparation costs and keeps, on a camera-like scene of the shipped Allegro pair.

Usage: python benchmarks/scene_preparation.py [--points 5000 50000] [--repeats 5]

For each total point count it builds one scene: a complete Allegro cloud in a camera's frame
(``Sensor(camera=True)``, densified to a tenth of the total) in front of a wall-sized table that
holds the rest, 1 mm noise on the table. It prints, on one thread, the milliseconds of each
preparation step (``ScenePreparation``: voxel grid 3 mm, the plane at 5 mm, outliers at 2
standard deviations), the points each removed and kept, and the milliseconds of the any-frame
pair's answer (16 pose hypotheses, no refinement) to the prepared cloud, input checks and
resampling included.
"""

from __future__ import annotations

import argparse
import time

import torch

from gripper_cvae import Predictor, load_model
from gripper_cvae.data.preparation import ScenePreparation
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.model.pretrained import pretrained_checkpoint


def camera_scene(model, total: int, seed: int = 0) -> torch.Tensor:
    """``(total, 3)`` metres: a tenth of the points on the hand (a camera's complete cloud), the rest on a
    0.8 m table behind it."""
    sampler = PairSampler(model.gripper, num_points=max(total // 10, 512), sensor=Sensor(camera=True))
    hand = sampler.sample(1, seeded_generator(seed, 11))["points"][0]
    gen = torch.Generator().manual_seed(seed)
    axis = torch.nn.functional.normalize(hand.mean(0), dim=0)
    u = torch.nn.functional.normalize(torch.linalg.cross(axis, torch.tensor([1.0, 0, 0])), dim=0)
    v = torch.linalg.cross(axis, u)
    m = total - len(hand)
    ab = (torch.rand(m, 2, generator=gen) - 0.5) * 0.8
    table = (hand.norm(dim=1).max() + 0.03) * axis + ab[:, :1] * u + ab[:, 1:] * v
    return torch.cat([hand, table + 0.001 * torch.randn(m, 3, generator=gen)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, nargs="+", default=[5000, 50000])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model = load_model(pretrained_checkpoint("allegro", "dense", "any"))
    steps = {"voxel": ScenePreparation(voxel_mm=3), "plane": ScenePreparation(plane_mm=5),
             "outliers": ScenePreparation(outlier_std=2.0)}
    everything = ScenePreparation(voxel_mm=3, plane_mm=5, outlier_std=2.0)
    predictor = Predictor(model)
    print("| points | " + " | ".join(f"{s}: ms, removed" for s in steps) + " | kept | answer (ms) |")
    print("| --- " * (len(steps) + 3) + "|")
    for total in args.points:
        cloud, cells = camera_scene(model, total), []
        for name, step in steps.items():
            start = time.perf_counter()
            for _ in range(args.repeats):
                out = step(cloud)
            cells.append(f"{1e3 * (time.perf_counter() - start) / args.repeats:.1f}, {out.removed[name]}")
            cloud = out.points  # each step on what the one before left, as ScenePreparation runs them
        kept = len(everything(camera_scene(model, total)).points)
        start = time.perf_counter()
        with torch.no_grad():
            for _ in range(args.repeats):
                predictor.predict(cloud[None], fit=False)
        answer_ms = 1e3 * (time.perf_counter() - start) / args.repeats
        print(f"| {total} | " + " | ".join(cells) + f" | {kept} | {answer_ms:.1f} |", flush=True)


if __name__ == "__main__":
    main()
