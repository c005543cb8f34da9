"""Every built-in gripper, trained briefly with the same budget: one table.

Usage: python benchmarks/all_grippers.py [--minutes 2] [--config configs/default.yaml]
       [--grippers allegro shadow ...] [--held-out 1000]

For each gripper (default: every one ``gripper-cvae grippers list`` shows) it prints the
actuated joints, the share of uniform configurations passing the self-collision filter, the
cloud kinds that can be built, then trains the config's model on dense on-the-fly clouds for
``--minutes`` (Lightning, no logger) and scores it on ``--held-out`` held-out configurations:
mean joint error (rad; beside it the mid-range guess), mean Cartesian keypoint error (mm),
training steps, and batch-1 inference time on one thread.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import lightning as L
from omegaconf import OmegaConf

from gripper_cvae.allocator import keep_freed_memory
from gripper_cvae.datamodule import GripperDataModule
from gripper_cvae.errors import GripperError
from gripper_cvae.evaluation import clouds_of, held_out_joints, inference_ms, score
from gripper_cvae.gripper import load_gripper
from gripper_cvae.model import GripperCVAE
from gripper_cvae.point_clouds import CloudKind, CloudSampler, SurfaceSamples
from gripper_cvae.registry import discover
from gripper_cvae.sampling import PairSampler

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=2.0)
    parser.add_argument("--config", default="configs/default.yaml")
    parser.add_argument("--grippers", nargs="*", help="default: every discovered gripper")
    parser.add_argument("--held-out", type=int, default=1000)
    args = parser.parse_args()
    keep_freed_memory()
    config = Path(args.config) if Path(args.config).exists() else ROOT / args.config
    cfg = OmegaConf.to_container(OmegaConf.load(config), resolve=True)
    model_args, data_args = dict(cfg.get("model") or {}), dict(cfg.get("data") or {})
    precision = (cfg.get("trainer") or {}).get("precision", "32-true")
    rows = []
    for name in args.grippers or sorted(discover()):
        g = load_gripper(name, log=lambda *_: None)
        surface = SurfaceSamples(g)
        kinds = []
        for kind in CloudKind:
            try:
                CloudSampler(g, surface, kind, data_args.get("num_points", 512))
                kinds.append(kind.value)
            except GripperError:
                pass
        acceptance = PairSampler(g).acceptance_rate(10_000)
        model = GripperCVAE(gripper=name, cloud="dense", num_points=data_args.get("num_points", 512), **model_args)
        data = GripperDataModule(name, cloud="dense", **{k: v for k, v in data_args.items() if k != "cloud"})
        trainer = L.Trainer(max_time={"minutes": args.minutes}, logger=False, enable_checkpointing=False,
                            enable_progress_bar=False, enable_model_summary=False, precision=precision,
                            accelerator="cpu", default_root_dir="outputs/all_grippers",
                            val_check_interval=cfg.get("trainer", {}).get("val_check_interval", 1.0))
        start = time.perf_counter()
        trainer.fit(model, data)
        minutes = (time.perf_counter() - start) / 60
        model.eval()
        joints = held_out_joints(g, args.held_out)
        points = clouds_of(model, joints)
        numbers = score(model, points, joints, best_of=1)[""]
        k = g.kinematics
        mid = ((k.lower + k.upper) / 2 - joints).abs().mean().item()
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
