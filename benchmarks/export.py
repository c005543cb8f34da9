"""Exported inference: onnxruntime against PyTorch, batch 1 and batch 100, one thread.

Usage: python benchmarks/export.py [--ckpt PATH] [--rounds 3]

Exports the checkpoint (default: the shipped Allegro dense model) to ONNX, checks that
onnxruntime's joints equal PyTorch's (largest difference printed), then times ``model(points)``
in PyTorch (inference mode, BatchNorm folded) and ``session.run`` in onnxruntime on one
intra-op thread each, in turns over ``--rounds`` rounds, and prints the medians and their ratio.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

import numpy as np
from common import add_model_arguments, model_and_clouds

from gripper_cvae.evaluation.table import inference_ms
from gripper_cvae.inference.export import export, onnx_session
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.timing import median_ms


def onnx_ms(session, points: np.ndarray, repeats: int) -> float:
    return median_ms(lambda: session.run(None, {"points": points}), repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_model_arguments(parser, clouds=100)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    model, _, points = model_and_clouds(args)
    with tempfile.TemporaryDirectory() as folder:
        session = onnx_session(export(model, Path(folder) / "model.onnx"), threads=1)
    expected = Predictor(model).predict(points).joints.numpy()
    diff = np.abs(session.run(None, {"points": points.numpy()})[0] - expected).max()
    print(f"{model.gripper.name} {model.hparams.cloud}: largest |onnxruntime - PyTorch| = {diff:.2e} rad")
    results = {(b, name): [] for b in (1, 100) for name in ("torch", "onnx")}
    for _ in range(args.rounds):
        for b in (1, 100):
            results[b, "torch"].append(inference_ms(model, points, b, 200 if b == 1 else 30))
            results[b, "onnx"].append(onnx_ms(session, points[:b].numpy(), 200 if b == 1 else 30))
    for b in (1, 100):
        t, o = (statistics.median(results[b, n]) for n in ("torch", "onnx"))
        print(f"batch {b:3d}: PyTorch {t:7.3f} ms, onnxruntime {o:7.3f} ms  (PyTorch / onnxruntime = {t / o:.2f})")


if __name__ == "__main__":
    main()
