"""``gripper-cvae export [--ckpt_path PATH] --format onnx|torch-export``: the inference path for controllers.

The graph is :func:`~gripper_cvae.inference.export.export`'s; this module is its command line.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    """Add the ``export`` verb to the top-level ``sub`` parsers."""
    ex = sub.add_parser("export", help="export the inference path (cloud [, z] -> joints) for controllers",
                        parents=[common])
    ex.add_argument("--ckpt_path", help="checkpoint to export; default: the gripper's shipped model of --cloud")
    ex.add_argument("--gripper", help="whose shipped model to export without --ckpt_path (default allegro); with "
                                      "it, the gripper folder of a checkpoint trained on one")
    ex.add_argument("--cloud", default="dense", help="which shipped model (dense, handprint, cluster)")
    ex.add_argument("--format", choices=["onnx", "torch-export"], default="onnx")
    ex.add_argument("--latent", action="store_true", help="take z (B, Z) as a second input (default: z = 0)")
    ex.add_argument("-o", "--output", help="output file (default: outputs/export/<checkpoint name>.onnx or .pt2)")
    ex.set_defaults(fn=run)


def run(args) -> int:
    from ..inference.export import FORMATS, export
    from ..model.cvae import load_model
    from ..model.pretrained import pretrained_checkpoint

    ckpt = args.ckpt_path or pretrained_checkpoint(args.gripper or "allegro", args.cloud)
    output = Path(args.output or Path("outputs/export") / (Path(ckpt).stem + FORMATS[args.format]))
    path = export(load_model(ckpt, gripper=args.gripper), output, args.format, latent=args.latent,
                  inputs=[ckpt])
    inputs = "points (B, N, 3) metres" + (" and z (B, Z)" if args.latent else "")
    print(f"gripper-cvae: wrote {path} ({args.format}): {inputs} -> joints (B, J) radians")
    return 0
