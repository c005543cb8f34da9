"""CVAE speed: training samples/s and inference latency, for the models of given configs.

Usage: python benchmarks/train.py [CONFIG[+KEY=VALUE...] ...] [--batch 500] [--threads 2]
       [--rounds 3] [--fp32] [--compile] [--system-malloc]

e.g. ``configs/default.yaml configs/default.yaml+model.shared_pointnet=false``. Each config's
``model:`` section, with the overrides after ``+``, builds a model (``trainer.precision: bf16-mixed``, or unset on bf16 hardware, turns on
bf16 autocast for its training step, ``--fp32`` turns it off). Training: full steps
(forward, backward, Adam) at ``--batch`` on real clouds from the data pipeline, the data made
beforehand so only the model is timed. Inference: ``model(points)`` at batch 1 and 100 with
one intra-op thread, as a controller would call it. The models are timed in turns over
``--rounds`` rounds and the medians printed, so host noise hits every row alike.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import torch

from common import optimiser_of, train_step

from gripper_cvae.allocator import keep_freed_memory
from gripper_cvae.cli.lightning import configured
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.model.cvae import GripperCVAE
from gripper_cvae.timing import median_ms

ROOT = Path(__file__).resolve().parents[1]


def timed(fn, repeats: int) -> float:
    """Seconds of the median call of ``fn``."""
    return median_ms(fn, repeats) / 1e3


def build(spec: str, args) -> tuple[GripperCVAE, bool]:
    """The model ``gripper-cvae fit --config FILE --KEY=VALUE ...`` builds (the CLI's own parser)."""
    path, *overrides = spec.split("+")
    file = Path(path) if Path(path).exists() else ROOT / path
    cli = configured(["--config", str(file), *(f"--{o}" for o in overrides), "--data.num_points",
                      str(args.num_points), "--model.compile", str(args.compile).lower()])
    bf16 = not args.fp32 and "bf16" in str(cli.config.trainer.precision)
    return cli.model, bf16


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("configs", nargs="*", default=["configs/default.yaml"],
                        help="config files (relative to the repository root or the working folder)")
    parser.add_argument("--batch", type=int, default=500)
    parser.add_argument("--num-points", type=int, default=512)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=5, help="training steps per round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--fp32", action="store_true", help="no bf16 autocast, whatever the config says")
    parser.add_argument("--compile", action="store_true", help="torch.compile the model's networks")
    parser.add_argument("--system-malloc", action="store_true",
                        help="leave glibc malloc's defaults (the CLI keeps freed memory: gripper_cvae.allocator)")
    args = parser.parse_args()
    if not args.system_malloc:
        keep_freed_memory()
    models = {config: build(config, args) for config in args.configs}
    gripper = next(iter(models.values()))[0].gripper
    batch = PairSampler(gripper, num_points=args.num_points).sample(args.batch, seeded_generator(0))
    train: dict[str, list[float]] = {c: [] for c in models}
    latency: dict[tuple[str, int], list[float]] = {(c, b): [] for c in models for b in (1, 100)}
    optimisers = {c: optimiser_of(m) for c, (m, _) in models.items()}

    for _ in range(args.rounds):
        for config, (model, bf16) in models.items():
            def step(model=model, bf16=bf16, opt=optimisers[config]):
                train_step(model, opt, batch, bf16)

            torch.set_num_threads(args.threads)
            model.train()
            train[config].append(timed(step, args.steps))
            torch.set_num_threads(1)
            model.eval()
            for b in (1, 100):
                points = batch["points"][:b]
                with torch.inference_mode():
                    latency[config, b].append(timed(lambda: model(points), 300 if b == 1 else 20))

    print(f"{gripper.name}, {args.num_points} points, training at batch {args.batch} on {args.threads} threads, "
          f"inference on 1 thread; medians of {args.rounds} rounds"
          f"{', compiled' if args.compile else ''}{', system malloc' if args.system_malloc else ''}")
    width = max(len(c) for c in models)
    print(f"{'config':{width}s} {'parameters':>10s} {'precision':>9s} {'train samples/s':>16s} {'batch-1 ms':>11s} "
          f"{'batch-100 ms/cloud':>19s}")
    for config, (model, bf16) in models.items():
        params = sum(p.numel() for p in model.parameters())
        print(f"{config:{width}s} {params:10,d} {'bf16' if bf16 else 'fp32':>9s} "
              f"{args.batch / statistics.median(train[config]):16.0f} "
              f"{statistics.median(latency[config, 1]) * 1e3:11.3f} "
              f"{statistics.median(latency[config, 100]) * 1e3 / min(100, args.batch):19.4f}")


if __name__ == "__main__":
    main()
