"""What the argparse verbs share: argument types (a bad number is named by argparse, exit 2, not a
traceback), the options that choose a model as ``predict`` spells them, and old spellings kept for a
release with a deprecation warning."""

from __future__ import annotations

import argparse
import sys


def positive(text: str) -> int:
    """An integer of at least 1 (``--configs``, ``--num-points``, ``--num-samples``)."""
    return _at_least(text, 1)


def count(text: str) -> int:
    """An integer of at least 0 (``--refine-steps 0`` skips a column)."""
    return _at_least(text, 0)


def _at_least(text: str, least: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least {least}, got {value}")
    return value


REMOVED_IN = "0.3"
"""The release that drops the old spellings :class:`Renamed` still takes."""


class Renamed(argparse.Action):
    """An option's old spelling: it stores (``append``: appends) into the new option's ``dest`` and
    warns on stderr that ``new`` is its name now."""

    def __init__(self, option_strings, dest, new: str, append: bool = False, **kwargs):
        super().__init__(option_strings, dest, **kwargs)
        self.new, self.append = new, append

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"gripper-cvae: warning: {option_string} is deprecated: use {self.new} (the old spelling goes in "
              f"gripper-cvae {REMOVED_IN})", file=sys.stderr)
        if self.append:
            values = [*(getattr(namespace, self.dest, None) or []), values]
        setattr(namespace, self.dest, values)


def renamed(parser: argparse.ArgumentParser, old: str, new: str, **kwargs) -> None:
    """Add ``old`` as a deprecated spelling of the option ``new`` already in ``parser`` (same ``dest``)."""
    action = next(a for a in parser._actions if new in a.option_strings)  # argparse keeps its actions there
    parser.add_argument(old, action=Renamed, dest=action.dest, new=new, type=action.type, choices=action.choices,
                        append=isinstance(action, argparse._AppendAction), metavar=action.metavar,
                        help=argparse.SUPPRESS, **kwargs)


def add_model_options(parser: argparse.ArgumentParser, several: bool = False, cloud: bool = True,
                      joints: bool = True) -> None:
    """The options that choose a model, spelt as ``predict`` spells them: ``--ckpt_path`` (``several``:
    repeatable), ``--gripper``, ``--data.cloud`` (``cloud``), ``--frame``, ``--joints_ckpt_path``
    (``joints``); resolved by :func:`chosen_model` (:func:`~gripper_cvae.model.pretrained.resolve_checkpoint`)."""
    parser.add_argument("--ckpt_path", action="append" if several else "store", metavar="PATH",
                        help="a checkpoint" + (" (repeat for several)" if several else "") +
                             "; default: the gripper's shipped model" + ("s" if several else " of --data.cloud"))
    parser.add_argument("--gripper", help="built-in name or folder; default: the checkpoint's, else allegro")
    if cloud:
        parser.add_argument("--data.cloud", dest="cloud", default="dense",
                            help="which shipped model without --ckpt_path: dense, handprint or cluster (default dense)")
    parser.add_argument("--frame", choices=["root", "any"], default=None if several else "root",
                        help="without --ckpt_path: the shipped model for clouds in the root frame (root) or in any "
                             "frame, a camera's (any: it answers the root frame's pose too)"
                             + ("; default: every shipped model but its view readers" if several else "; default root"))
    if not joints:
        return
    parser.add_argument("--joints_ckpt_path", metavar="PATH",
                        help="a model that reads any frame answers its joints through this root-frame model of the "
                             "same gripper and cloud kind (default with --frame any: the gripper's shipped one; "
                             "'none': its own decoder)")


def chosen_model(args: argparse.Namespace):
    """The model :func:`add_model_options`' options name (one ``--ckpt_path`` at most), its checkpoint,
    and its joint model (``None`` unless one is named, or ``--frame any`` picks the shipped one)."""
    from ..model.cvae import load_model  # torch and Lightning load only when a verb runs
    from ..model.pretrained import resolve_checkpoint, shipped_joint_model

    path, gripper = resolve_checkpoint(args.ckpt_path, args.gripper, args.cloud, args.frame)
    model = load_model(path, gripper=gripper)  # a checkpoint of another gripper than --gripper is refused
    joints = getattr(args, "joints_ckpt_path", None)
    if joints is None and args.ckpt_path is None and args.frame == "any":
        joints = shipped_joint_model(gripper, args.cloud)
    joint_model = None if joints in (None, "none") else load_model(joints, gripper=gripper)
    return model, path, joint_model
