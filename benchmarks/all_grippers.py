"""Every built-in gripper, trained briefly with the same budget: one table.

Usage: python benchmarks/all_grippers.py [--minutes 2] [--config configs/default.yaml]
       [--grippers allegro shadow ...] [--held-out 1000] [--per-joint]

For each gripper (default: every one ``gripper-cvae grippers list`` shows) it prints the
actuated joints, the share of uniform configurations passing the self-collision filter, the
cloud kinds that can be built, then trains it for ``--minutes`` exactly as
``gripper-cvae fit --config CONFIG --gripper NAME --data.cloud dense`` does (the same CLI, its
callbacks and beta schedule included; no logger, checkpoints under
``outputs/all_grippers/NAME``) and scores the best checkpoint on ``--held-out`` held-out
configurations: mean joint error (rad; beside it the mid-range guess), mean Cartesian
keypoint error (mm), training steps, and batch-1 inference time on one thread.
``--per-joint`` also prints each joint's error beside its mid-range guess: which joints the
clouds reveal and which they leave ambiguous.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from gripper_cvae.cli.lightning import run_lightning_cli
from gripper_cvae.data.point_clouds import CloudKind, CloudSampler, SurfaceSamples
from gripper_cvae.data.sampling import PairSampler
from gripper_cvae.errors import GripperError
from gripper_cvae.evaluation.table import clouds_of, held_out_joints, inference_ms, score
from gripper_cvae.gripper.gripper import load_gripper
from gripper_cvae.gripper.registry import discover
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.model.cvae import GripperCVAE

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=2.0)
    parser.add_argument("--config", default="configs/default.yaml")
    parser.add_argument("--grippers", nargs="*", help="default: every discovered gripper")
    parser.add_argument("--held-out", type=int, default=1000)
    parser.add_argument("--per-joint", action="store_true", help="print every joint's error and mid-range guess")
    args = parser.parse_args()
    config = Path(args.config) if Path(args.config).exists() else ROOT / args.config
    rows = []
    for name in args.grippers or sorted(discover()):
        g = load_gripper(name, log=lambda *_: None)
        acceptance = PairSampler(g).acceptance_rate(10_000)
        budget_min, budget_s = divmod(round(args.minutes * 60), 60)
        duration = f"00:{budget_min // 60:02d}:{budget_min % 60:02d}:{budget_s:02d}"  # Lightning's DD:HH:MM:SS
        start = time.perf_counter()
        # the user's own command: the config's trainer, model, data and beta schedule
        cli = run_lightning_cli([
            "fit", "--config", str(config), "--gripper", name, "--data.cloud", "dense",
            "--trainer.max_time", duration, "--trainer.logger", "false",
            "--trainer.enable_progress_bar", "false", "--trainer.enable_model_summary", "false",
            "--trainer.default_root_dir", f"outputs/all_grippers/{name}"])
        trainer, minutes = cli.trainer, (time.perf_counter() - start) / 60
        best = trainer.checkpoint_callback.best_model_path  # empty if the budget ended before a validation
        model = GripperCVAE.load_from_checkpoint(best, map_location="cpu") if best else cli.model
        model.eval()
        surface, kinds = SurfaceSamples(g), []
        for kind in CloudKind:
            try:
                CloudSampler(g, surface, kind, model.hparams.num_points)
                kinds.append(kind.value)
            except GripperError:
                pass
        joints = held_out_joints(g, args.held_out)
        points = clouds_of(model, joints)
        predictor = Predictor(model)
        numbers = score(predictor, points, joints, best_of=1)[""]
        k = g.kinematics
        mid = ((k.lower + k.upper) / 2 - joints).abs().mean().item()
        if args.per_joint:
            with torch.inference_mode():
                pred = torch.cat([predictor.predict(p) for p in points.split(500)])
            err, guess = (pred - joints).abs().mean(0), ((k.lower + k.upper) / 2 - joints).abs().mean(0)
            print(f"{name} per joint, error / mid-range guess (rad): "
                  + ", ".join(f"{n} {e:.3f}/{m:.3f}" for n, e, m in zip(k.joint_names, err, guess)), flush=True)
        rows.append((name, k.num_joints, acceptance, "/".join(kinds), numbers["joint/rad"], mid,
                     numbers["cartesian/mm"], trainer.global_step, minutes, inference_ms(model, points, 1, 200)))
        print(f"{name}: done ({trainer.global_step} steps)", flush=True)
    print(f"\n{args.minutes:g} minutes of training each ({config.name}, dense clouds); "
          f"{args.held_out} held-out configurations")
    print("| gripper | joints | collision-free | cloud kinds | joint error (rad) | mid-range guess (rad) "
          "| Cartesian error (mm) | steps | wall (min) | batch-1 (ms) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, j, acc, kinds, err, mid, mm, steps, minutes, ms in rows:
        print(f"| {name} | {j} | {acc:.0%} | {kinds} | {err:.3f} | {mid:.3f} | {mm:.2f} | {steps} | "
              f"{minutes:.1f} | {ms:.3f} |")


if __name__ == "__main__":
    main()
