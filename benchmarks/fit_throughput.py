"""Training throughput of the real loop beside the model alone, in one run.

Usage: python benchmarks/fit_throughput.py [--config configs/default.yaml] [--steps 3000]
       [--alone-steps 600] [--rounds 3] [--threads 2] [--busy 0] [FIT OPTION ...]

Options it does not know go to the fit command (e.g. ``--trainer.logger false``).

1. The model alone: the config's model trained for ``--alone-steps`` full steps (forward,
   backward, Adam; bf16 autocast when the config says so) on batches made beforehand, at the
   config's batch size.
2. The CLI: ``gripper-cvae fit --config CONFIG --trainer.max_steps STEPS`` exactly as a user
   runs it (its logger, W&B offline by default, its callbacks, on-the-fly data, validation
   every epoch), timed by Lightning's own ``Timer`` over the whole training stage: every
   step, every validation, every checkpoint.
3. The model alone again, so that a change of the machine's load during the run shows.

The OpenMP spin count is the command's (:func:`gripper_cvae.cli.main.thread_defaults`, set
before torch loads unless the environment sets it or ``OMP_WAIT_POLICY``). Steps 2 and 3 repeat ``--rounds`` times. ``--busy N`` runs all of it beside N other busy processes
(each a Python loop keeping one core busy, started first and stopped at the end): what a fit costs
on a machine shared with another job. It prints samples/s of each run, each fit's share of
the mean of the two model-alone runs around it, and the medians: on a shared VM, separate runs
of the same fit differ by 15% or more, so one round says little.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gripper_cvae.cli.main import thread_defaults  # torch-free

thread_defaults()  # the OpenMP spin count the command sets, before torch loads

import torch  # noqa: E402
from lightning.pytorch.callbacks import Timer  # noqa: E402

from common import optimiser_of, train_step  # noqa: E402

from gripper_cvae.allocator import keep_freed_memory  # noqa: E402
from gripper_cvae.cli.lightning import configured, run_lightning_cli  # noqa: E402
from gripper_cvae.data.sampling import PairSampler, seeded_generator  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def model_alone(config: Path, steps: int, extra: list[str]) -> tuple[float, str]:
    """Samples/s of the config's model (with the fit's options ``extra``) trained on fixed batches
    (made beforehand) at its batch size, and its precision."""
    cli = configured(["--config", str(config), *extra])
    model, batch_size = cli.model.train(), cli.config.data.batch_size
    bf16 = "bf16" in str(cli.config.trainer.precision)
    sampler = PairSampler(model.gripper, cli.config.data.cloud, cli.config.data.num_points)
    batches = [sampler.sample(batch_size, seeded_generator(0, i)) for i in range(16)]
    optimiser = optimiser_of(model)

    for i in range(20):  # warm-up
        train_step(model, optimiser, batches[i % len(batches)], bf16)
    start = time.perf_counter()
    for i in range(steps):
        train_step(model, optimiser, batches[i % len(batches)], bf16)
    return steps * batch_size / (time.perf_counter() - start), str(cli.config.trainer.precision)


def cli_fit(config: Path, steps: int, extra: list[str]) -> tuple[float, int]:
    """Samples/s of ``gripper-cvae fit`` over its whole training stage, and its batch size."""
    with tempfile.TemporaryDirectory() as folder:
        logger = [] if any(a.startswith("--trainer.logger") for a in extra) else ["--trainer.logger.save_dir", folder]
        cli = run_lightning_cli(["fit", "--config", str(config), "--trainer.max_steps", str(steps),
                                 "--trainer.default_root_dir", folder, *logger,
                                 "--trainer.enable_progress_bar", "false", *extra])
        timer = next(c for c in cli.trainer.callbacks if isinstance(c, Timer))
        batch_size = cli.datamodule.batch_size
        return cli.trainer.global_step * batch_size / timer.time_elapsed("train"), batch_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="configs/default.yaml")
    parser.add_argument("--steps", type=int, default=3000, help="CLI training steps")
    parser.add_argument("--alone-steps", type=int, default=600, help="model-alone steps, before and after each fit")
    parser.add_argument("--rounds", type=int, default=3, help="fits, each between two model-alone runs")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--busy", type=int, default=0, help="other busy processes beside every run")
    args, extra = parser.parse_known_args()
    config = Path(args.config) if Path(args.config).exists() else ROOT / args.config
    os.environ.setdefault("WANDB_SILENT", "true")
    torch.set_num_threads(args.threads)
    keep_freed_memory()  # as the CLI does
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.busy)]
    try:
        rate, precision = model_alone(config, args.alone_steps, extra)
        alone = [rate]
        fits = []
        for _ in range(args.rounds):
            fit, batch_size = cli_fit(config, args.steps, extra)
            torch.set_num_threads(args.threads)
            fits.append(fit)
            alone.append(model_alone(config, args.alone_steps, extra)[0])
    finally:
        for process in busy:
            process.kill()
            process.wait()
    shares = [fit / ((a + b) / 2) for fit, a, b in zip(fits, alone, alone[1:])]
    print(f"{config.name} {' '.join(extra)}, batch {batch_size}, {args.threads} threads, {args.rounds} rounds, "
          f"{args.busy} other busy processes, precision {precision}, OMP_WAIT_POLICY "
          f"{os.environ.get('OMP_WAIT_POLICY', 'unset')}, GOMP_SPINCOUNT {os.environ.get('GOMP_SPINCOUNT', 'unset')}")
    print("model alone (samples/s): " + ", ".join(f"{a:.0f}" for a in alone))
    print(f"gripper-cvae fit, {args.steps} steps, validation included (samples/s): "
          + ", ".join(f"{f:.0f}" for f in fits))
    print("share of the model alone around each fit: " + ", ".join(f"{100 * s:.0f}%" for s in shares))
    print(f"median: fit {statistics.median(fits):.0f} samples/s, {100 * statistics.median(shares):.0f}% "
          f"of the model alone ({statistics.median(alone):.0f} samples/s)")


if __name__ == "__main__":
    main()
