"""CVAE speed: training samples/s and inference latency.

Usage: python benchmarks/train.py [--gripper allegro] [--batch 500] [--threads 2] [--compile] [--bf16]
       [--point-widths 64 128 256] [--latent 32]

Training: full steps (forward, backward, Adam) on real clouds from the data pipeline,
the data generated beforehand so only the model is timed. Inference: ``model(points)``
at batch 1 and batch 100 with one intra-op thread, as a controller would call it.
"""

from __future__ import annotations

import argparse
import contextlib
import time

import torch

from gripper_cvae.model import GripperCVAE
from gripper_cvae.sampling import PairSampler, seeded_generator


def timed(fn, repeats: int) -> float:
    fn()
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gripper", default="allegro")
    parser.add_argument("--batch", type=int, default=500)
    parser.add_argument("--num-points", type=int, default=512)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--bf16", action="store_true", help="bf16 autocast for the training step")
    parser.add_argument("--compile", action="store_true", help="torch.compile the model's networks")
    parser.add_argument("--shared", action="store_true", help="one PointNet for encoder and decoder")
    parser.add_argument("--point-widths", type=int, nargs="+", default=None)
    parser.add_argument("--latent", type=int, default=None)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    kwargs = {}
    if args.point_widths:
        kwargs["point_widths"] = tuple(args.point_widths)
    if args.latent:
        kwargs["latent_dim"] = args.latent
    model = GripperCVAE(args.gripper, num_points=args.num_points, compile=args.compile, shared_pointnet=args.shared,
                        **kwargs)
    batch = PairSampler(model.gripper, num_points=args.num_points).sample(args.batch, seeded_generator(0))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    autocast = torch.autocast("cpu", dtype=torch.bfloat16) if args.bf16 else contextlib.nullcontext()

    def step():
        with autocast:
            loss = model.losses(batch)["loss"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    train = timed(step, args.steps)
    print(f"{model.gripper.name}: {sum(p.numel() for p in model.parameters()):,} parameters, point widths "
          f"{model.hparams.point_widths}, latent {model.hparams.latent_dim}, {args.threads} threads"
          f"{', bf16 autocast' if args.bf16 else ''}{', compiled' if args.compile else ''}"
          f"{', shared PointNet' if args.shared else ''}")
    print(f"train step, batch {args.batch}: {train * 1e3:8.1f} ms  ->  {args.batch / train:8.0f} samples/s")

    torch.set_num_threads(1)
    model.eval()
    for b in (1, 100):
        points = batch["points"][:b]
        with torch.inference_mode():
            latency = timed(lambda: model(points), 200 if b == 1 else 20)
        print(f"inference, batch {b:>3}, 1 thread: {latency * 1e3:8.3f} ms per call ({latency * 1e3 / b:.4f} ms per cloud)")


if __name__ == "__main__":
    main()
