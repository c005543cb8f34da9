"""Finding gripper plugin folders: built-ins by name, any folder by path, extra search paths.

A gripper is a folder holding ``gripper.yaml``; its name is the manifest's ``name`` or,
by default, the folder's name. Search order: the built-in grippers shipped with the
package, then every folder listed in ``$GRIPPER_CVAE_PATH`` (separated by ``os.pathsep``),
each of which holds gripper folders. Two grippers with the same name are an error.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from ..errors import GripperError
from .manifest import MANIFEST_NAME

_PACKAGE_DIR = Path(__file__).resolve().parents[1]  # gripper_cvae/

DEFAULT_GRIPPER = "allegro"
"""The gripper every command, the model and the data module use when none is named: the paper's."""


def builtin_dir() -> Path:
    """The built-in gripper folders: inside the installed wheel, or ``grippers/`` in a checkout."""
    shipped = _PACKAGE_DIR / "_builtin_grippers"
    return shipped if shipped.is_dir() else _PACKAGE_DIR.parent / "grippers"


def search_dirs() -> list[Path]:
    extra = [Path(p).expanduser() for p in os.environ.get("GRIPPER_CVAE_PATH", "").split(os.pathsep) if p]
    for folder in extra:
        if not folder.is_dir():
            raise GripperError(f"GRIPPER_CVAE_PATH names '{folder}', which is not a folder; "
                               f"remove it or create it")
    return [builtin_dir(), *extra]


def gripper_name(folder: Path) -> str:
    """The name of the gripper in ``folder`` (manifest ``name``, else the folder name)."""
    try:
        data = yaml.safe_load((folder / MANIFEST_NAME).read_text())
    except (OSError, yaml.YAMLError):
        data = None  # a broken manifest is reported by `grippers check`, not by discovery
    name = data.get("name") if isinstance(data, dict) else None
    return name if isinstance(name, str) and name else folder.name


def discover() -> dict[str, Path]:
    """Every gripper on the search path: ``{name: folder}``."""
    found: dict[str, Path] = {}
    for root in search_dirs():
        for folder in sorted(p for p in root.iterdir() if (p / MANIFEST_NAME).is_file()):
            name = gripper_name(folder)
            if name in found and found[name].resolve() != folder.resolve():
                raise GripperError(f"two grippers are named '{name}': {found[name]} and {folder}; "
                                   f"rename one folder or set a distinct 'name' in its {MANIFEST_NAME}")
            found[name] = folder
    return found


def find(spec: str | Path) -> Path:
    """The folder of a gripper given by name or by path (``./my_hand``)."""
    path = Path(spec).expanduser()
    looks_like_path = isinstance(spec, Path) or os.sep in str(spec) or str(spec).startswith(".")
    if looks_like_path or path.is_dir():
        if not path.is_dir():
            raise GripperError(f"gripper folder '{spec}' does not exist")
        return path
    grippers = discover()
    if str(spec) not in grippers:
        raise GripperError(f"no gripper named '{spec}'; known grippers: {sorted(grippers)}. "
                           f"Pass a folder path, or add its parent folder to GRIPPER_CVAE_PATH")
    return grippers[str(spec)]


def checkpoint_gripper(checkpoint: dict, file: str | Path) -> str:
    """The gripper a checkpoint was trained on, when it names a known one (a built-in or one on
    ``GRIPPER_CVAE_PATH``): its ``gripper`` hyperparameter, else the name it records.

    A checkpoint is untrusted input, and a gripper folder can fetch a wheel: a folder path
    recorded inside one is a hint, never loaded on its own. The user passes that folder
    explicitly (``--gripper PATH``; Python: ``load_model(path, gripper=PATH)``) if they trust it.
    """
    recorded = [checkpoint.get("hyper_parameters", {}).get("gripper"),
                checkpoint.get("gripper_cvae", {}).get("gripper")]
    known = discover()
    for value in recorded:
        if isinstance(value, str) and value in known:
            return value
    hint = next((v for v in recorded if isinstance(v, str) and v), None)
    raise GripperError(f"was trained on the gripper {hint!r}, which is neither a built-in gripper nor one on "
                       f"GRIPPER_CVAE_PATH (known: {sorted(known)}); a gripper folder named inside a checkpoint is "
                       f"never loaded on its own: pass it yourself with --gripper PATH (Python: "
                       f"load_model(path, gripper=PATH)) if you trust that folder", file=file)
