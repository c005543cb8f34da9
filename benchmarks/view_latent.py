"""Does the latent carry what one camera view leaves open? z = 0, the oracle best of K, the chosen one.

Usage: python benchmarks/view_latent.py [--clouds 200] [--k 16] [--gripper allegro] [--pair true|false]

On ``--clouds`` views ray-cast from the meshes (:func:`~gripper_cvae.evaluation.pose_table.raycast_clouds`:
the hand alone, 0.3-0.7 m away, 1 mm range noise), the gripper's shipped any-frame model (with
``--pair true`` its joints answered by the shipped root-frame dense model, as ``one_view.py`` does)
ranks 16 pose hypotheses by the viewpoint (``Predictor(viewpoint="origin")``), then answers each
view's joints three ways, unrefined: the prior mean (z = 0), the per-view oracle (the lowest mean
absolute joint error of ``K`` prior samples, picked with the ground truth) and the sample the
predictor chooses without ground truth (``select``: by the viewpoint's score). Issue 28's goal for
one view: the oracle 25% or more below z = 0, the chosen sample within 10% of the oracle.
"""

from __future__ import annotations

import argparse

import torch

from gripper_cvae import Predictor, load_model
from gripper_cvae.evaluation.pose_table import raycast_clouds
from gripper_cvae.model.pretrained import pretrained_checkpoint

CHUNK = 50
"""Views a predict call answers at once (bounded memory for K samples of each)."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clouds", type=int, default=200)
    parser.add_argument("--k", type=int, default=16, help="latent samples per view")
    parser.add_argument("--gripper", default="allegro", help="a gripper that ships an any-frame model")
    parser.add_argument("--pair", choices=["true", "false"], default="true",
                        help="answer the joints with the shipped root-frame dense model (joint_model)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    model = load_model(pretrained_checkpoint(args.gripper, "dense", "any"))
    joints_model = load_model(pretrained_checkpoint(args.gripper, "dense")) if args.pair == "true" else None
    predictor = Predictor(model, joint_model=joints_model, pose_hypotheses=16, viewpoint="origin")
    views = raycast_clouds(model.gripper, args.clouds)
    errors: dict[str, list[torch.Tensor]] = {"z = 0": [], f"oracle best of {args.k}": [], "chosen": []}
    for i in range(0, args.clouds, CHUNK):
        points, truth = views["points"][i:i + CHUNK], views["joints"][i:i + CHUNK].float()
        samples = predictor.predict(points, args.k, torch.Generator().manual_seed(i), fit=False).joints  # (B, K, J)
        chosen = predictor.predict(points, args.k, torch.Generator().manual_seed(i), select=True, fit=False).joints
        errors["z = 0"].append((predictor.predict(points, fit=False).joints - truth).abs().mean(1))
        errors[f"oracle best of {args.k}"].append((samples - truth[:, None]).abs().mean(2).amin(1))
        errors["chosen"].append((chosen - truth).abs().mean(1))
    mean = {name: torch.cat(e).mean().item() for name, e in errors.items()}
    z0, oracle = mean["z = 0"], mean[f"oracle best of {args.k}"]
    print(f"{args.gripper}, {args.clouds} ray-cast views, 16 pose hypotheses by the viewpoint, "
          f"joints by {'the root-frame dense model' if joints_model else 'the any-frame model'}, unrefined, one thread")
    print("| answer | joint error (rad) | against z = 0 | against the oracle |")
    print("| --- | --- | --- | --- |")
    for name, value in mean.items():
        print(f"| {name} | {value:.4f} | {100 * (value / z0 - 1):+.0f}% | {100 * (value / oracle - 1):+.0f}% |")


if __name__ == "__main__":
    main()
