"""Models shipped inside a gripper's plugin folder: ``<gripper>/pretrained/<cloud kind>.ckpt``.

A gripper folder may carry trained checkpoints, one per cloud kind (the built-in Allegro
ships dense, handprint and cluster; docs/pretrained.md is their model card), and any-frame
models named ``<cloud kind>-any-frame.ckpt``. ``gripper-cvae predict --gripper allegro`` uses
the dense one when no ``--ckpt_path`` is given (``--frame any``: the any-frame one), and
``gripper-cvae evaluate --gripper allegro`` evaluates all of them.
"""

from __future__ import annotations

from pathlib import Path

from ..data.point_clouds import CloudKind
from ..errors import GripperError
from ..gripper.registry import find

FOLDER = "pretrained"
ANY_FRAME = "-any-frame"
"""Suffix of a shipped any-frame model's name: ``dense-any-frame.ckpt``."""


def pretrained_checkpoints(gripper: str | Path) -> dict[str, Path]:
    """Cloud kind -> checkpoint shipped with the gripper, in CloudKind order (empty when it ships none)."""
    folder = find(gripper) / FOLDER
    found = {p.stem: p for p in folder.glob("*.ckpt")} if folder.is_dir() else {}
    kinds = [k.value for k in CloudKind]
    return dict(sorted(found.items(), key=lambda item: (kinds.index(item[0]) if item[0] in kinds else len(kinds),
                                                        item[0])))


def pretrained_checkpoint(gripper: str | Path, cloud: str = "dense", frame: str = "root") -> Path:
    """The shipped checkpoint of one cloud kind: ``<cloud>.ckpt`` for clouds in the root frame, or
    ``<cloud>-any-frame.ckpt`` (``frame="any"``) for the any-frame model; a clear error when there is none."""
    if frame not in ("root", "any"):
        raise GripperError(f"frame must be root or any, got {frame!r}")
    shipped = pretrained_checkpoints(gripper)
    name = cloud if frame == "root" else f"{cloud}{ANY_FRAME}"
    if name not in shipped:
        folder = find(gripper) / FOLDER
        how = "fit" if frame == "root" else "fit --config configs/default.yaml --config configs/any-frame.yaml"
        raise GripperError(f"gripper '{gripper}' ships no pretrained '{name}' model (found {sorted(shipped)} in "
                           f"{folder}); train one with `gripper-cvae {how} --gripper {gripper}` and pass "
                           f"--ckpt_path")
    return shipped[name]
