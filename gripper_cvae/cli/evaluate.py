"""``gripper-cvae evaluate [--ckpt_path PATH ...]``: the paper's Table I (Markdown, CSV, JSON, figures, W&B).

The table is :func:`~gripper_cvae.evaluation.evaluate`'s; this module is its command line. The
options it shares with ``predict`` are spelt as ``predict`` spells them (``--ckpt_path``,
``--frame``, ``--joints_ckpt_path``, ``--predictor.refine_steps``, ``--predictor.pose_hypotheses``);
the old spellings (``--ckpt``, ``--refine-steps``, ``--pose-hypotheses``) still work, with a warning.
"""

from __future__ import annotations

import argparse

from ..allocator import keep_freed_memory
from ..errors import GripperError
from .options import add_model_options, count, positive, renamed


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    """Add the ``evaluate`` verb to the top-level ``sub`` parsers."""
    ev = sub.add_parser("evaluate", help="the paper's Table I for trained checkpoints, beside a fitting baseline",
                        parents=[common])
    add_model_options(ev, several=True, cloud=False)
    ev.add_argument("--joints", metavar="FILE",
                    help="evaluate on these configurations instead of held-out ones: a grasp dataset's file "
                         "(DexGraspNet or BODex .npy, UniDexGrasp .npz, MultiDex or CMap .pt; docs/evaluation.md), "
                         "a .csv with a header of joint names or a .npy of (M, J) radians")
    ev.add_argument("--robot-name", help="MultiDex and CMap files with several robots: the records to keep "
                                         "(default: the gripper's own)")
    ev.add_argument("--joint-names", type=_names, metavar="NAME,NAME,...",
                    help="the order of an unnamed joint file's columns (MultiDex or CMap .pt, plain .npy); default: "
                         "the gripper's map for the layout, else the URDF chain order (.pt) or the gripper's own "
                         "order (.npy)")
    ev.add_argument("--num-samples", type=positive, default=5000, help="held-out configurations (default 5000)")
    ev.add_argument("--best-of", type=positive, default=16,
                    help="K latent samples for the best-of-K rows, with and without ground truth (default 16)")
    ev.add_argument("--predictor.refine_steps", dest="refine_steps", type=count, default=8,
                    help="Gauss-Newton steps of the refinement column (0 skips it; default 8)")
    ev.add_argument("--refine-clouds", type=count, default=500, help="clouds refined (default 500)")
    ev.add_argument("--predictor.pose_hypotheses", dest="pose_hypotheses", type=positive, default=16,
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
    for old, new in (("--ckpt", "--ckpt_path"), ("--refine-steps", "--predictor.refine_steps"),
                     ("--pose-hypotheses", "--predictor.pose_hypotheses")):
        renamed(ev, old, new)
    ev.set_defaults(fn=run)


def run(args) -> int:
    from ..evaluation.table import evaluate  # torch and Lightning load only when the verb runs
    from ..gripper.registry import DEFAULT_GRIPPER
    from ..model.pretrained import (ANY_FRAME, pretrained_checkpoints, resolve_checkpoint, shipped_joint_model,
                                    shipped_role)

    keep_freed_memory()
    checkpoints, joints_checkpoint, gripper = args.ckpt_path, args.joints_ckpt_path, args.gripper
    if checkpoints:  # each read and checked, its gripper by the rule every verb follows
        resolved = [resolve_checkpoint(path, args.gripper) for path in checkpoints]
        checkpoints, gripper = [path for path, _ in resolved], resolved[0][1]
    else:  # the gripper's shipped models of --frame (default: every one but its view readers, which read views)
        gripper = args.gripper or DEFAULT_GRIPPER
        shipped = pretrained_checkpoints(gripper)
        checkpoints = [path for name, path in shipped.items() if shipped_role(name) != "view"
                       and (args.frame is None or shipped_role(name) == args.frame)]
        if not checkpoints:
            which = "" if args.frame is None else f" for --frame {args.frame}"
            raise GripperError(f"gripper '{gripper}' ships no pretrained models{which} (found {sorted(shipped)}); "
                               f"pass --ckpt_path PATH (one per cloud kind)")
        if args.frame == "any" and joints_checkpoint is None:  # joints from the shipped model of the cloud kind
            kinds = {name.removesuffix(ANY_FRAME) for name in shipped if shipped_role(name) == "any"}
            joints_checkpoint = next((shipped_joint_model(gripper, k) for k in sorted(kinds)
                                      if shipped_joint_model(gripper, k)), None)
    table = evaluate(checkpoints, args.joints, num_samples=args.num_samples, best_of=args.best_of,
                     baseline_clouds=args.baseline_clouds, baseline_steps=args.baseline_steps,
                     refine_steps=args.refine_steps, refine_clouds=args.refine_clouds, sensors=args.sensor,
                     seed=args.seed, output=args.output, robot_name=args.robot_name, joint_names=args.joint_names,
                     pose_hypotheses=args.pose_hypotheses, gripper=gripper, joints_checkpoint=joints_checkpoint)
    print(table.markdown())
    return 0


def _names(text: str) -> list[str]:
    """``--joint-names 'a,b,c'`` -> ``["a", "b", "c"]``."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated joint names, got {text!r}")
    return names


def _sensor(text: str):
    """``--sensor 'noise_mm=1,view=true'`` -> a :class:`~gripper_cvae.data.sensor.Sensor` (:meth:`Sensor.from_text`)."""
    try:
        from ..data.sensor import Sensor  # torch loads only when a verb runs

        return Sensor.from_text(text)
    except GripperError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
