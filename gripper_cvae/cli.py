"""The ``gripper-cvae`` command.

``gripper-cvae --help`` lists every verb; ``--assets DIR`` works with each, before or after it.

``gripper-cvae fit|validate|test|predict ...`` LightningCLI: ``--config``, ``--print_config``,
                                        ``--gripper NAME|PATH`` (sets data and model together)
``gripper-cvae grippers list``            name, actuated joints, asset source, cached?
``gripper-cvae grippers check NAME|PATH`` load a gripper, print its facts and problems
``gripper-cvae grippers show NAME|PATH``  PNG of the hand at a few configurations
``gripper-cvae grippers new PATH --urdf FILE`` a starter folder with every default derived from the URDF
``gripper-cvae evaluate [--ckpt PATH ...]`` the paper's Table I (Markdown, CSV, JSON, figures, W&B)
``gripper-cvae export [--ckpt_path PATH] --format onnx|torch-export`` the inference path for controllers

A :class:`~gripper_cvae.errors.GripperError` (a user mistake) is printed without a
traceback and exits with status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from . import assets
from .errors import GripperError
from .manifest import load_manifest


def _cmd_list(args) -> int:
    from .gripper import load_gripper
    from .registry import discover

    rows = []
    for name, folder in sorted(discover().items()):
        try:
            manifest = load_manifest(folder / "gripper.yaml")
        except GripperError as exc:
            rows.append((name, "?", "invalid manifest", "-", str(exc)))
            continue
        cached = assets.is_available(manifest.model.source)
        joints = str(load_gripper(folder, log=lambda *_: None).num_joints) if cached else "?"
        rows.append((name, joints, assets.describe(manifest.model.source), "yes" if cached else "no", str(folder)))
    header = ("name", "joints", "asset source", "cached", "folder")
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(5)]
    for row in [header, *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip())
    return 0


def _cmd_check(args) -> int:
    from .checks import check_gripper

    problems = check_gripper(args.gripper, num_points=args.num_points, configs=args.configs)
    return 1 if problems else 0


def _cmd_new(args) -> int:
    from .onboarding import new_gripper

    new_gripper(args.path, args.urdf, force=args.force)
    return 0


def _cmd_show(args) -> int:
    from .plotting import show_gripper

    out = show_gripper(args.gripper, Path(args.output) if args.output else None, num_points=args.num_points,
                       configs=args.configs, seed=args.seed)
    print(f"wrote {out}")
    return 0


def _cmd_evaluate(args) -> int:
    from .allocator import keep_freed_memory
    from .evaluation import evaluate
    from .pretrained import pretrained_checkpoints

    keep_freed_memory()
    checkpoints = args.ckpt or list(pretrained_checkpoints(args.gripper).values())
    if not checkpoints:
        raise GripperError(f"gripper '{args.gripper}' ships no pretrained models; pass --ckpt PATH (one per cloud "
                           f"kind)")
    table = evaluate(checkpoints, args.joints, num_samples=args.num_samples, best_of=args.best_of,
                     baseline_clouds=args.baseline_clouds, baseline_steps=args.baseline_steps,
                     refine_steps=args.refine_steps, refine_clouds=args.refine_clouds, sensors=args.sensor,
                     seed=args.seed, output=args.output, robot_name=args.robot_name, joint_names=args.joint_names)
    print(table.markdown())
    return 0


def _cmd_export(args) -> int:
    from .export import FORMATS, export
    from .model import load_model
    from .pretrained import pretrained_checkpoint

    ckpt = args.ckpt_path or pretrained_checkpoint(args.gripper, args.cloud)
    output = Path(args.output or Path("outputs/export") / (Path(ckpt).stem + FORMATS[args.format]))
    path = export(load_model(ckpt), output, args.format, latent=args.latent)
    inputs = "points (B, N, 3) metres" + (" and z (B, Z)" if args.latent else "")
    print(f"gripper-cvae: wrote {path} ({args.format}): {inputs} -> joints (B, J) radians")
    return 0


def _names(text: str) -> list[str]:
    """``--joint-names 'a,b,c'`` -> ``["a", "b", "c"]``."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated joint names, got {text!r}")
    return names


def _sensor(text: str):
    """``--sensor 'noise_mm=1,view=true'`` -> a :class:`~gripper_cvae.sensor.Sensor`."""
    import dataclasses

    from .sensor import Sensor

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
        else:
            try:
                values[name] = float(value)
            except ValueError:
                raise argparse.ArgumentTypeError(f"sensor field {name} takes a number, got {value!r}") from None
    try:
        return Sensor(**values)
    except GripperError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


LIGHTNING_VERBS = {
    "fit": "train a model (gripper-cvae fit --help lists LightningCLI's options)",
    "validate": "the validation metrics of a checkpoint",
    "test": "the test metrics of a checkpoint",
    "predict": "joints for clouds in a file (--data.path clouds.npy)",
}
"""Verbs run by :func:`~gripper_cvae.training.run_lightning_cli`; the rest are argparse verbs below."""


def _common_options(parser: argparse.ArgumentParser, default=None) -> None:
    """Options every verb takes, before or after the verb's name."""
    parser.add_argument("--assets", metavar="DIR", default=default,
                        help="folder with downloaded asset wheels or unpacked copies, for machines without "
                             "package-index access (same as GRIPPER_CVAE_ASSETS)")


def build_parser() -> argparse.ArgumentParser:
    """The one ``gripper-cvae`` parser: every verb, and the options all verbs share."""
    parser = argparse.ArgumentParser(prog="gripper-cvae", allow_abbrev=False,
                                     description="Joint configurations of multi-fingered grippers from point "
                                                 "clouds: train, evaluate, predict, export, manage grippers.")
    _common_options(parser)
    common = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    _common_options(common, default=argparse.SUPPRESS)  # a value given before the verb is kept
    sub = parser.add_subparsers(dest="command", required=True, metavar="VERB")
    for verb, text in LIGHTNING_VERBS.items():  # their own options are LightningCLI's, passed through
        sub.add_parser(verb, help=text, add_help=False, parents=[common], allow_abbrev=False)
    grippers = sub.add_parser("grippers", help="list, check and show gripper plugins", parents=[common])
    gsub = grippers.add_subparsers(dest="action", required=True)
    gsub.add_parser("list", help="every gripper found (built-ins and $GRIPPER_CVAE_PATH)",
                    parents=[common]).set_defaults(fn=_cmd_list)
    check = gsub.add_parser("check", help="load a gripper and report its facts and problems", parents=[common])
    check.add_argument("gripper", help="built-in name or folder path")
    check.add_argument("--num-points", type=int, default=512, help="points per cloud (default 512)")
    check.add_argument("--configs", type=int, default=10_000, help="uniform configurations for the acceptance rate")
    check.set_defaults(fn=_cmd_check)
    show = gsub.add_parser("show", help="write a PNG of the hand and its three cloud kinds", parents=[common])
    show.add_argument("gripper", help="built-in name or folder path")
    show.add_argument("-o", "--output", help="PNG path (default: <name>.png)")
    show.add_argument("--num-points", type=int, default=512)
    show.add_argument("--configs", type=int, default=3, help="random configurations shown")
    show.add_argument("--seed", type=int, default=0)
    show.set_defaults(fn=_cmd_show)
    new = gsub.add_parser("new", help="write a starter gripper folder with every default derived from a URDF",
                          parents=[common])
    new.add_argument("path", help="the folder to create")
    new.add_argument("--urdf", required=True, help="the gripper's URDF (it stays where it is; meshes resolve from it)")
    new.add_argument("--force", action="store_true", help="overwrite an existing gripper.yaml")
    new.set_defaults(fn=_cmd_new)
    ev = sub.add_parser("evaluate", help="the paper's Table I for trained checkpoints, beside a fitting baseline",
                        parents=[common])
    ev.add_argument("--ckpt", action="append", metavar="PATH",
                    help="a checkpoint (repeat, one per cloud kind); default: the gripper's pretrained models")
    ev.add_argument("--gripper", default="allegro", help="whose pretrained models to use without --ckpt")
    ev.add_argument("--joints", metavar="FILE",
                    help="evaluate on these configurations (MultiDex .pt, .csv, .npy) instead of held-out ones")
    ev.add_argument("--robot-name", help="MultiDex files with several robots: the records to keep")
    ev.add_argument("--joint-names", type=_names, metavar="NAME,NAME,...",
                    help="the order of an unnamed joint file's columns (MultiDex .pt, plain .npy); default: the "
                         "URDF chain order (MultiDex) or the gripper's own order (.npy)")
    ev.add_argument("--num-samples", type=int, default=5000, help="held-out configurations (default 5000)")
    ev.add_argument("--best-of", type=int, default=16,
                    help="K latent samples for the best-of-K rows, with and without ground truth (default 16)")
    ev.add_argument("--refine-steps", type=int, default=8,
                    help="Gauss-Newton steps of the refinement column (0 skips it; default 8)")
    ev.add_argument("--refine-clouds", type=int, default=500, help="clouds refined (default 500)")
    ev.add_argument("--sensor", action="append", default=[], metavar="FIELD=VALUE[,...]", type=_sensor,
                    help="add columns for clouds corrupted like a sensor's, e.g. 'noise_mm=1', 'view=true', "
                         "'dropout=0.5', 'outliers=0.05' (repeat for several)")
    ev.add_argument("--baseline-clouds", type=int, default=100,
                    help="clouds fitted by the chamfer baseline (0 skips it; default 100)")
    ev.add_argument("--baseline-steps", type=int, default=100, help="Adam steps of the baseline (default 100)")
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("-o", "--output", default="outputs/evaluate", help="folder for the table, figures and W&B run")
    ev.set_defaults(fn=_cmd_evaluate)

    ex = sub.add_parser("export", help="export the inference path (cloud [, z] -> joints) for controllers",
                        parents=[common])
    ex.add_argument("--ckpt_path", help="checkpoint to export; default: the gripper's shipped model of --cloud")
    ex.add_argument("--gripper", default="allegro", help="whose shipped model to export without --ckpt_path")
    ex.add_argument("--cloud", default="dense", help="which shipped model (dense, handprint, cluster)")
    ex.add_argument("--format", choices=["onnx", "torch-export"], default="onnx")
    ex.add_argument("--latent", action="store_true", help="take z (B, Z) as a second input (default: z = 0)")
    ex.add_argument("-o", "--output", help="output file (default: outputs/export/<checkpoint name>.onnx or .pt2)")
    ex.set_defaults(fn=_cmd_export)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, rest = parser.parse_known_args(sys.argv[1:] if argv is None else list(argv))
    if args.command not in LIGHTNING_VERBS and rest:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    if args.assets:
        os.environ["GRIPPER_CVAE_ASSETS"] = args.assets
    try:
        if args.command in LIGHTNING_VERBS:
            from .training import run_lightning_cli

            run_lightning_cli([args.command, *rest])
            return 0
        return args.fn(args)
    except GripperError as exc:
        print(f"gripper-cvae: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
