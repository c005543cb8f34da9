"""What trained a checkpoint: the code's version and commit, and the full config of the run.

``gripper-cvae fit`` records one entry per fit session in the model's checkpoints, under
``checkpoint["gripper_cvae"]["provenance"]`` (a run resumed with ``--ckpt_path`` adds its own
entry after the earlier ones). Every value is a plain string, number or bool, so the
checkpoint still loads with ``torch.load(weights_only=True)``.

>>> entry = fit_entry("trainer:\\n  max_steps: 10\\n")
>>> sorted(entry)
['command', 'commit', 'config', 'modified', 'started', 'version']
"""

from __future__ import annotations

import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent.parent
"""The folder that holds the ``gripper_cvae`` package: a git checkout's root when installed editable."""


def code_version() -> dict:
    """``{"version", "commit", "modified"}``: the installed version, and where the code is a git
    checkout, its ``HEAD`` commit and whether tracked files differ from it (``None`` elsewhere,
    e.g. in an installed wheel)."""
    try:
        version = metadata.version("gripper-cvae")
    except metadata.PackageNotFoundError:
        version = None
    commit = modified = None
    if (PACKAGE_ROOT / ".git").exists():
        try:
            commit = _git("rev-parse", "HEAD")
            modified = bool(_git("status", "--porcelain", "--untracked-files=no"))
        except (OSError, subprocess.SubprocessError):
            pass  # no git program: the version alone
    return {"version": version, "commit": commit, "modified": modified}


def fit_entry(config_yaml: str) -> dict:
    """One fit session's record: :func:`code_version`, the config as YAML, the command line and the
    start time (UTC, ISO 8601)."""
    return {**code_version(), "config": config_yaml, "command": " ".join(sys.argv),
            "started": datetime.now(timezone.utc).isoformat(timespec="seconds")}


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(PACKAGE_ROOT), *args], capture_output=True, text=True, check=True,
                          timeout=10).stdout.strip()
