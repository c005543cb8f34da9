"""Where the refinement's own optimum lies on one camera view: refined from the true joints and pose.

Usage: python benchmarks/refine_from_truth.py [--views 60] [--points 256 512] [--steps 8] [--start 0 0.15]
[--gripper allegro] [--range-noise-mm 1]

Views ray-cast from the meshes (:func:`~gripper_cvae.evaluation.pose_table.raycast_clouds`, the hand
alone) are thinned to the any-frame model's ``N`` points, as the predictor thins a camera's cloud, and
refined with the predictor's own refinement of a camera's view (the view term, the camera at the
origin) starting from the true joints and pose, or from the true joints with Gaussian noise of
``--start`` radians on each joint (clamped to the limits). Each row prints the mean joint error
after ``--steps`` steps with ``--points`` of the cloud's points fitted (``Predictor(refine_points=)``):
from the truth, an objective whose optimum is the truth keeps it; what it drifts to is its bias,
a floor under every refined answer. One thread.
"""

from __future__ import annotations

import argparse

import torch

from gripper_cvae.data.cloud_files import model_clouds
from gripper_cvae.evaluation.pose_table import raycast_clouds
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.model.cvae import load_model
from gripper_cvae.model.pretrained import pretrained_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--views", type=int, default=60)
    parser.add_argument("--points", type=int, nargs="+", default=[256, 512], help="refine_points: points fitted")
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--start", type=float, nargs="+", default=[0.0, 0.15],
                        help="noise on the true joints the refinement starts from (rad, standard deviation)")
    parser.add_argument("--gripper", default="allegro", help="a gripper that ships an any-frame model")
    parser.add_argument("--range-noise-mm", type=float, default=1.0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model = load_model(pretrained_checkpoint(args.gripper, "dense", "any"))
    views = raycast_clouds(model.gripper, args.views, range_noise_mm=args.range_noise_mm)
    points = model_clouds(views["points"], model.hparams.num_points)[0]
    truth, pose = views["joints"], views["pose"]
    lower, upper = model.gripper.kinematics.lower, model.gripper.kinematics.upper
    print(f"{args.gripper}, {args.views} ray-cast views of the hand alone ({args.range_noise_mm:g} mm range noise), "
          f"thinned to {model.hparams.num_points} points, {args.steps} refinement steps with the view term, one thread")
    print("| start: noise on the true joints (rad) | start error (rad) | points fitted | refined joints (rad) |")
    print("| --- | --- | --- | --- |")
    for noise in args.start:
        generator = torch.Generator().manual_seed(0)
        start = (truth + noise * torch.randn(truth.shape, generator=generator)).clamp(lower, upper)
        for n in args.points:
            refiner = Predictor(model, viewpoint="origin", refine_points=n).refiner()
            with torch.inference_mode():
                joints, _ = refiner.refine_pose(points, start, pose, iterations=args.steps, camera=torch.zeros(3))
            print(f"| {noise:g} | {float((start - truth).abs().mean()):.3f} | {n} | "
                  f"{float((joints - truth).abs().mean()):.3f} |", flush=True)


if __name__ == "__main__":
    main()
