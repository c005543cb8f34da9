"""``gripper-cvae evaluate [--ckpt PATH ...]``: the paper's Table I (Markdown, CSV, JSON, figures, W&B).

The table is :func:`~gripper_cvae.evaluation.evaluate`'s; this module is its command line.
"""

from __future__ import annotations

import argparse
import dataclasses

from ..allocator import keep_freed_memory
from ..data.sensor import Sensor
from ..errors import GripperError
from .options import count, positive


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    """Add the ``evaluate`` verb to the top-level ``sub`` parsers."""
    ev = sub.add_parser("evaluate", help="the paper's Table I for trained checkpoints, beside a fitting baseline",
                        parents=[common])
    ev.add_argument("--ckpt", action="append", metavar="PATH",
                    help="a checkpoint (repeat, one per cloud kind); default: the gripper's pretrained models")
    ev.add_argument("--gripper", help="whose pretrained models to use without --ckpt (default allegro); with "
                                      "--ckpt, the gripper folder of checkpoints trained on one")
    ev.add_argument("--joints", metavar="FILE",
                    help="evaluate on these configurations (MultiDex .pt, .csv, .npy) instead of held-out ones")
    ev.add_argument("--robot-name", help="MultiDex files with several robots: the records to keep")
    ev.add_argument("--joint-names", type=_names, metavar="NAME,NAME,...",
                    help="the order of an unnamed joint file's columns (MultiDex .pt, plain .npy); default: the "
                         "URDF chain order (MultiDex) or the gripper's own order (.npy)")
    ev.add_argument("--num-samples", type=positive, default=5000, help="held-out configurations (default 5000)")
    ev.add_argument("--best-of", type=positive, default=16,
                    help="K latent samples for the best-of-K rows, with and without ground truth (default 16)")
    ev.add_argument("--refine-steps", type=count, default=8,
                    help="Gauss-Newton steps of the refinement column (0 skips it; default 8)")
    ev.add_argument("--refine-clouds", type=count, default=500, help="clouds refined (default 500)")
    ev.add_argument("--pose-hypotheses", type=positive, default=16,
                    help="any-frame models: poses estimated per cloud, from it and K - 1 turns of it; the one "
                         "that matches best is kept (default 16; 1: the cloud as it comes)")
    ev.add_argument("--sensor", action="append", default=[], metavar="FIELD=VALUE[,...]", type=_sensor,
                    help="add columns for clouds corrupted like a sensor's, e.g. 'noise_mm=1', 'view=true', "
                         "'dropout=0.5', 'outliers=0.05' (repeat for several)")
    ev.add_argument("--baseline-clouds", type=count, default=100,
                    help="clouds fitted by the chamfer baseline (0 skips it; default 100)")
    ev.add_argument("--baseline-steps", type=count, default=100, help="Adam steps of the baseline (default 100)")
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("-o", "--output", default="outputs/evaluate", help="folder for the table, figures and W&B run")
    ev.set_defaults(fn=run)


def run(args) -> int:
    from ..evaluation.table import evaluate  # torch and Lightning load only when the verb runs
    from ..model.pretrained import pretrained_checkpoints

    keep_freed_memory()
    checkpoints = args.ckpt or list(pretrained_checkpoints(args.gripper or "allegro").values())
    if not checkpoints:
        raise GripperError(f"gripper '{args.gripper or 'allegro'}' ships no pretrained models; pass --ckpt PATH "
                           f"(one per cloud kind)")
    table = evaluate(checkpoints, args.joints, num_samples=args.num_samples, best_of=args.best_of,
                     baseline_clouds=args.baseline_clouds, baseline_steps=args.baseline_steps,
                     refine_steps=args.refine_steps, refine_clouds=args.refine_clouds, sensors=args.sensor,
                     seed=args.seed, output=args.output, robot_name=args.robot_name, joint_names=args.joint_names,
                     pose_hypotheses=args.pose_hypotheses, gripper=args.gripper if args.ckpt else None)
    print(table.markdown())
    return 0


def _names(text: str) -> list[str]:
    """``--joint-names 'a,b,c'`` -> ``["a", "b", "c"]``."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated joint names, got {text!r}")
    return names


def _sensor(text: str):
    """``--sensor 'noise_mm=1,view=true'`` -> a :class:`~gripper_cvae.data.sensor.Sensor`."""
    fields = {f.name: f.type for f in dataclasses.fields(Sensor)}
    values = {}
    for item in filter(None, text.split(",")):
        name, _, value = item.partition("=")
        name = name.strip()
        if name not in fields:
            raise argparse.ArgumentTypeError(f"unknown sensor field {name!r} in {text!r}; fields: {', '.join(fields)}")
        if fields[name] == "bool":
            if value.strip().lower() not in ("true", "false", "1", "0", ""):
                raise argparse.ArgumentTypeError(f"sensor field {name} takes true or false, got {value!r}")
            values[name] = value.strip().lower() in ("true", "1", "")
        elif fields[name] == "str":
            values[name] = value.strip()
        elif fields[name].startswith("tuple"):  # e.g. distance_m=0.3:0.7, toward=1:0:0
            try:
                values[name] = tuple(float(v) for v in value.split(":"))
            except ValueError:
                raise argparse.ArgumentTypeError(f"sensor field {name} takes numbers joined by ':', got {value!r}") \
                    from None
        else:
            try:
                values[name] = float(value)
            except ValueError:
                raise argparse.ArgumentTypeError(f"sensor field {name} takes a number, got {value!r}") from None
    try:
        return Sensor(**values)
    except GripperError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
