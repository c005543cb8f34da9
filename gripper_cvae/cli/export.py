"""``gripper-cvae export [--ckpt_path PATH] --format onnx|torch-export``: the inference path for controllers.

The graph is :func:`~gripper_cvae.inference.export.export`'s; this module is its command line.
The model options are ``predict``'s (:func:`~gripper_cvae.cli.options.add_model_options`):
``--frame any`` exports the gripper's shipped model that reads any frame.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import add_model_options, chosen_model, renamed


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    """Add the ``export`` verb to the top-level ``sub`` parsers."""
    ex = sub.add_parser("export", help="export the inference path (cloud [, z] -> joints, pose) for controllers",
                        parents=[common])
    add_model_options(ex, joints=False)
    renamed(ex, "--cloud", "--data.cloud")
    ex.add_argument("--format", choices=["onnx", "torch-export"], default="onnx")
    ex.add_argument("--latent", action="store_true", help="take z (B, Z) as a second input (default: z = 0)")
    ex.add_argument("-o", "--output", help="output file (default: outputs/export/<checkpoint name>.onnx or .pt2)")
    ex.set_defaults(fn=run)


def run(args) -> int:
    from ..inference.export import FORMATS, export

    model, ckpt, _ = chosen_model(args)
    output = Path(args.output or Path("outputs/export") / (Path(ckpt).stem + FORMATS[args.format]))
    path = export(model, output, args.format, latent=args.latent, inputs=[ckpt])
    inputs = "points (B, N, 3) metres" + (" and z (B, Z)" if args.latent else "")
    print(f"gripper-cvae: wrote {path} ({args.format}): {inputs} -> joints (B, J) radians and pose (B, 4, 4)")
    return 0
