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
``gripper-cvae view [CLOUDS] [--gripper NAME]`` 3D viewer in the browser (clouds and predicted hands, or a gripper)

One module per verb: :mod:`.lightning` (the Lightning four), :mod:`.grippers`, :mod:`.evaluate`,
:mod:`.export`, :mod:`.view`; each non-Lightning one adds its own sub-parser (``add_parser``).

A :class:`~gripper_cvae.errors.GripperError` (a user mistake) is printed without a
traceback and exits with status 2.

Before any verb loads torch, the command sets ``GOMP_SPINCOUNT=10000`` unless the environment sets
it or ``OMP_WAIT_POLICY`` (:func:`thread_defaults`): torch's OpenMP threads then spin about 0.1 ms
at a barrier before they sleep, where libgomp's default is about 3 ms. Beside another busy process
on the same cores the spinning threads fought it for every core: on the project's 2-core Xeon the
default fit ran 7.2x slower than on a quiet machine, 1.8x with the shorter spin, at 6.5% of its
quiet speed (1.5x and 22% with ``OMP_WAIT_POLICY=PASSIVE``; docs/training.md, "Threads and
workers"). The spin count changes no result: each thread still computes what it did.
"""

from __future__ import annotations

import argparse
import os
import sys

from ..errors import GripperError
from . import evaluate, export, grippers, view

LIGHTNING_VERBS = {
    "fit": "train a model (gripper-cvae fit --help lists LightningCLI's options)",
    "validate": "the validation metrics of a checkpoint",
    "test": "the test metrics of a checkpoint",
    "predict": "joints for clouds in files, folders or ROS bags (--data.path clouds.npy)",
}
"""Verbs run by :func:`~gripper_cvae.cli.lightning.run_lightning_cli`; the rest are argparse verbs."""

SPIN_COUNT = "10000"
"""libgomp's busy-wait spins at a barrier before a thread sleeps (about 0.1 ms): see the module docstring."""


def thread_defaults(environ=os.environ) -> None:
    """Set ``GOMP_SPINCOUNT`` in ``environ`` before torch loads, unless the user chose a wait policy or a count."""
    if "GOMP_SPINCOUNT" not in environ and "OMP_WAIT_POLICY" not in environ:
        environ["GOMP_SPINCOUNT"] = SPIN_COUNT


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
    for verb in (grippers, evaluate, export, view):
        verb.add_parser(sub, common)
    return parser


def main(argv: list[str] | None = None) -> int:
    thread_defaults()  # read by OpenMP when torch loads, which no verb has done yet
    parser = build_parser()
    args, rest = parser.parse_known_args(sys.argv[1:] if argv is None else list(argv))
    if args.command not in LIGHTNING_VERBS and rest:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    if args.assets:
        os.environ["GRIPPER_CVAE_ASSETS"] = args.assets
    try:
        if args.command in LIGHTNING_VERBS:
            from .lightning import run_lightning_cli

            run_lightning_cli([args.command, *rest])
            return 0
        return args.fn(args)
    except GripperError as exc:
        print(f"gripper-cvae: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
