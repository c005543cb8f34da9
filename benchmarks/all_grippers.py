"""Every built-in gripper's shipped dense model (or a brief fit of each): one table.

Usage: python benchmarks/all_grippers.py [--grippers allegro shadow ...] [--held-out 1000]
       [--per-joint] [--train-minutes M [--config configs/default.yaml]]

For each gripper (default: every one ``gripper-cvae grippers list`` shows) it prints the
actuated joints, the share of uniform configurations passing the self-collision filter and
the cloud kinds that can be built, then scores the gripper's shipped dense model
(``<gripper>/pretrained/dense.ckpt``) on ``--held-out`` held-out configurations: mean joint
error (rad; beside it the mid-range guess and their ratio), mean Cartesian keypoint error over
the moving keypoints (mm, and % of each keypoint's reach), the steps it was trained, batch-1
inference time on one thread and the checkpoint's size. ``--per-joint`` also prints each
joint's error beside its mid-range guess: which joints the clouds reveal and which they leave
ambiguous.

``--train-minutes M`` instead trains each gripper for M minutes exactly as ``gripper-cvae fit
--config CONFIG --gripper NAME --data.cloud dense`` does (the same CLI, its callbacks and beta
schedule included; no logger, checkpoints under ``outputs/all_grippers/NAME``) and scores the
best checkpoint.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from gripper_cvae.cli.lightning import run_lightning_cli
from gripper_cvae.data.point_clouds import CloudKind, CloudSampler, SurfaceSamples
from gripper_cvae.data.sampling import PairSampler
from gripper_cvae.errors import GripperError
from gripper_cvae.data.held_out import held_out_clouds, held_out_joints
from gripper_cvae.evaluation.table import inference_ms, score
from gripper_cvae.gripper.gripper import load_gripper
from gripper_cvae.gripper.registry import discover
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.checkpoints import read_checkpoint
from gripper_cvae.model.cvae import GripperCVAE, load_model
from gripper_cvae.model.pretrained import pretrained_checkpoint

ROOT = Path(__file__).resolve().parents[1]


def trained(name: str, config: Path, minutes: float) -> tuple[GripperCVAE, int, Path | None]:
    """Fit ``name`` for ``minutes`` through the CLI: (best model, steps trained, best checkpoint)."""
    budget_min, budget_s = divmod(round(minutes * 60), 60)
    duration = f"00:{budget_min // 60:02d}:{budget_min % 60:02d}:{budget_s:02d}"  # Lightning's DD:HH:MM:SS
    # the user's own command: the config's trainer, model, data and beta schedule
    cli = run_lightning_cli([
        "fit", "--config", str(config), "--gripper", name, "--data.cloud", "dense", "--trainer.max_steps", "-1",
        "--trainer.max_time", duration, "--trainer.logger", "false",
        "--trainer.enable_progress_bar", "false", "--trainer.enable_model_summary", "false",
        "--trainer.default_root_dir", f"outputs/all_grippers/{name}"])
    best = cli.trainer.checkpoint_callback.best_model_path  # empty if the budget ended before a validation
    model = load_model(best) if best else cli.model.eval()
    return model, cli.trainer.global_step, Path(best) if best else None


def shipped(name: str) -> tuple[GripperCVAE, int, Path]:
    """The gripper's shipped dense model: (model, steps it was trained, its file)."""
    path = pretrained_checkpoint(name, "dense")
    return load_model(path), int(read_checkpoint(path).get("global_step", 0)), path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grippers", nargs="*", help="default: every discovered gripper")
    parser.add_argument("--held-out", type=int, default=1000)
    parser.add_argument("--per-joint", action="store_true", help="print every joint's error and mid-range guess")
    parser.add_argument("--train-minutes", type=float, help="train each gripper this long instead of scoring "
                                                            "its shipped model")
    parser.add_argument("--config", default="configs/default.yaml", help="with --train-minutes: the config")
    args = parser.parse_args()
    config = Path(args.config) if Path(args.config).exists() else ROOT / args.config
    rows = []
    for name in args.grippers or sorted(discover()):
        g = load_gripper(name, log=lambda *_: None)
        acceptance = PairSampler(g).acceptance_rate(10_000)
        model, steps, path = trained(name, config, args.train_minutes) if args.train_minutes else shipped(name)
        surface, kinds = SurfaceSamples(g), []
        for kind in CloudKind:
            try:
                CloudSampler(g, surface, kind, model.hparams.num_points)
                kinds.append(kind.value)
            except GripperError:
                pass
        joints = held_out_joints(g, args.held_out)
        points = held_out_clouds(model.gripper, joints, *model.cloud_spec)
        predictor = Predictor(model)
        numbers = score(predictor, points, joints, best_of=1)[""]
        k = g.kinematics
        mid = ((k.lower + k.upper) / 2 - joints).abs().mean().item()
        if args.per_joint:
            with torch.inference_mode():
                pred = torch.cat([predictor.predict(p, fit=False).joints for p in points.split(500)])
            err, guess = (pred - joints).abs().mean(0), ((k.lower + k.upper) / 2 - joints).abs().mean(0)
            print(f"{name} per joint, error / mid-range guess (rad): "
                  + ", ".join(f"{n} {e:.3f}/{m:.3f}" for n, e, m in zip(k.joint_names, err, guess)), flush=True)
        size = path.stat().st_size / 1e6 if path else float("nan")
        rows.append((name, k.num_joints, acceptance, "/".join(kinds), numbers["joint/rad"], mid,
                     numbers["cartesian/mm"], numbers["cartesian/pct"], steps, inference_ms(model, points, 1, 200),
                     size))
        print(f"{name}: done ({steps} steps)", flush=True)
    what = f"{args.train_minutes:g} minutes of training each ({config.name})" if args.train_minutes else \
        "the shipped dense models"
    print(f"\n{what}, dense clouds; {args.held_out} held-out configurations")
    print("| gripper | joints | collision-free | cloud kinds | joint error (rad) | mid-range guess (rad) | ratio "
          "| Cartesian error (mm) | Cartesian (% of reach) | steps | batch-1 (ms) | file (MB) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, j, acc, kinds, err, mid, mm, pct, steps, ms, size in rows:
        print(f"| {name} | {j} | {acc:.0%} | {kinds} | {err:.3f} | {mid:.3f} | {err / mid:.2f} | {mm:.2f} | "
              f"{pct:.2f}% | {steps} | {ms:.3f} | {size:.1f} |")


if __name__ == "__main__":
    main()
