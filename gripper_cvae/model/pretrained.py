"""Models shipped inside a gripper's plugin folder: ``<gripper>/pretrained/<cloud kind>.ckpt``.

A gripper folder may carry trained checkpoints, one per cloud kind (the built-in Allegro
ships dense, handprint and cluster; docs/pretrained.md is their model card), and any-frame
models named ``<cloud kind>-any-frame.ckpt``. ``gripper-cvae predict --gripper allegro`` uses
the dense one when no ``--ckpt_path`` is given (``--frame any``: the any-frame one), and
``gripper-cvae evaluate --gripper allegro`` evaluates all of them. A view reader,
``<cloud kind>-view.ckpt``, is a root-frame model trained on camera views (configs/view-reader.yaml):
it reads the joints of a camera's cloud (``--predictor.viewpoint origin``) once the any-frame model
has moved it into the root frame (:func:`shipped_joint_model`); it is no model of its own.

:func:`resolve_checkpoint` is the one rule every command (``predict``, ``view``, ``export``,
``evaluate``) follows to find its model: the path given, else the gripper's shipped model of the
cloud kind and frame; and the gripper: the one given, else the known gripper the checkpoint names,
else :data:`~gripper_cvae.gripper.registry.DEFAULT_GRIPPER`.
"""

from __future__ import annotations

from pathlib import Path

from ..checkpoints import read_checkpoint
from ..data.point_clouds import CloudKind
from ..errors import GripperError
from ..gripper.registry import DEFAULT_GRIPPER, checkpoint_gripper, find

FOLDER = "pretrained"
ANY_FRAME = "-any-frame"
"""Suffix of a shipped any-frame model's name: ``dense-any-frame.ckpt``."""
VIEW_READER = "-view"
"""Suffix of a shipped view reader's name: ``dense-view.ckpt`` (module docstring)."""


def shipped_role(name: str) -> str:
    """What a shipped checkpoint's name (its stem) says it is: ``any`` (an any-frame model), ``view`` (a view
    reader) or ``root`` (a root-frame model of its cloud kind)."""
    return "any" if name.endswith(ANY_FRAME) else "view" if name.endswith(VIEW_READER) else "root"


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


def resolve_checkpoint(ckpt_path: str | Path | None, gripper: str | Path | None = None, cloud: str = "dense",
                       frame: str = "root") -> tuple[Path, str]:
    """The checkpoint a command reads and the gripper it is for.

    Args:
        ckpt_path: a checkpoint file; ``None``: the gripper's shipped model of ``cloud`` and ``frame``
            (:func:`pretrained_checkpoint`).
        gripper: a name or folder; ``None``: the known gripper the checkpoint names
            (:func:`~gripper_cvae.gripper.registry.checkpoint_gripper`: a folder path recorded in a
            checkpoint is never loaded on its own), or :data:`DEFAULT_GRIPPER` for a shipped model.

    Returns:
        the checkpoint's path, read and checked (``torch.load(weights_only=True)``), and the gripper.
    """
    if ckpt_path is None:
        gripper = str(gripper) if gripper is not None else DEFAULT_GRIPPER
        return pretrained_checkpoint(gripper, cloud, frame), gripper
    path = Path(ckpt_path)
    checkpoint = read_checkpoint(path)  # a missing, corrupt or code-carrying file is refused with its name
    return path, str(gripper) if gripper is not None else checkpoint_gripper(checkpoint, path)


def shipped_joint_model(gripper: str | Path, cloud: str, viewpoint: str = "none") -> Path | None:
    """The shipped root-frame model that answers a shipped any-frame model's joints, if the gripper has one:
    for a camera's view (``viewpoint="origin"``) its view reader ``<cloud>-view.ckpt`` where it ships one,
    else (and for complete clouds) its model of the cloud kind, ``<cloud>.ckpt``."""
    shipped = pretrained_checkpoints(gripper)
    return (viewpoint == "origin" and shipped.get(f"{cloud}{VIEW_READER}")) or shipped.get(cloud)
