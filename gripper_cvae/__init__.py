"""gripper-cvae: joint configurations of multi-fingered grippers from point clouds.

Use::

    from gripper_cvae import Predictor, load_gripper, load_model
    predictor = Predictor(load_model("BEST.ckpt"))
    joints = predictor.predict(points)       # (B, N, 3) metres -> (B, J) radians

The subpackages, each importing only those before it: :mod:`.gripper` (a gripper from its
plugin folder), :mod:`.data` (clouds and configurations on the fly), :mod:`.model` (the CVAE
and its metrics), :mod:`.inference` (answers, refinement, export), :mod:`.evaluation`
(Table I) and :mod:`.cli` (the ``gripper-cvae`` command); beside them the shared modules
:mod:`.errors`, :mod:`.transforms`, :mod:`.checkpoints`, :mod:`.timing`, :mod:`.allocator`,
:mod:`.plotting`, and ``gripper_cvae.callbacks`` (the Lightning callbacks).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from pathlib import Path

from .errors import GripperError

_LAZY = {"GripperCVAE": "model", "load_model": "model", "Predictor": "inference", "GripperDataModule": "data",
         "Gripper": "gripper", "load_gripper": "gripper"}
"""Public names whose subpackage imports torch (and Lightning): loaded on first use, so that
``import gripper_cvae`` and ``gripper-cvae --help`` stay light."""

__all__ = ["Gripper", "GripperCVAE", "GripperDataModule", "GripperError", "Predictor", "load_gripper", "load_model"]
__version__ = "0.1.0"


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _CheckoutCallbacks(importlib.abc.MetaPathFinder):
    """``gripper_cvae.callbacks`` in a source checkout (editable install).

    The callbacks live in the repository's top-level ``callbacks/`` folder, beside
    ``grippers/``; the wheel carries that folder inside the package (pyproject.toml,
    ``force-include``), and in a checkout this finder maps the same name onto it.
    """

    folder = Path(__file__).resolve().parent.parent / "callbacks"

    def find_spec(self, fullname, path, target=None):
        if fullname != f"{__name__}.callbacks":
            return None
        return importlib.util.spec_from_file_location(fullname, self.folder / "__init__.py",
                                                      submodule_search_locations=[str(self.folder)])


if not (Path(__file__).resolve().parent / "callbacks").is_dir() and _CheckoutCallbacks.folder.is_dir():
    sys.meta_path.append(_CheckoutCallbacks())
