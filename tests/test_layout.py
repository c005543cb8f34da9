"""The package's layout: subpackages in a stack, each importing only those below it; the public names."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "gripper_cvae"

STACK = ["gripper", "grasps", "data", "model", "inference", "evaluation", "viewer", "cli"]
"""The subpackages, lowest first: each may import the ones before it and the shared modules."""

SHARED = {"errors", "transforms", "checkpoints", "timing", "allocator", "provenance", "outputs"}
"""Modules every subpackage may use; they import no subpackage (``plotting`` and the callbacks
draw a gripper and sit above it)."""


def imported_modules(path: Path) -> set[str]:
    """Absolute ``gripper_cvae.*`` names a module imports, relative imports resolved (lazy ones too)."""
    package = path.relative_to(PACKAGE.parent).with_suffix("").parts[:-1]  # the module's own package
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = list(package[:len(package) - node.level + 1]) if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            names.add(module)
            names.update(f"{module}.{a.name}" for a in node.names)  # from . import assets
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return {n for n in names if n.startswith("gripper_cvae.")}


def layer(module: str) -> str:
    """``gripper_cvae.data.sampling`` -> ``data``; shared modules are their own name."""
    return module.split(".")[1]


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_subpackage_above_its_own(path):
    own = layer("gripper_cvae." + ".".join(path.relative_to(PACKAGE).with_suffix("").parts))
    for target in imported_modules(path):
        other = layer(target)
        if other in ("__init__",) or other == own:
            continue
        if own in SHARED:
            assert other in SHARED, f"shared module {path.name} imports {target}"
        elif own in STACK and other in STACK:
            assert STACK.index(other) < STACK.index(own), f"{path.relative_to(PACKAGE)} imports {target} (above it)"


def test_the_public_names_import_from_the_top_and_lightning_loads_only_when_needed():
    code = ("import sys, gripper_cvae; light = 'lightning' not in sys.modules; "
            "from gripper_cvae import GripperCVAE, GripperDataModule, GripperError, Predictor, load_gripper, "
            "load_model; print(light, sorted(gripper_cvae.__all__) == sorted(['Gripper', 'GripperCVAE', "
            "'GripperDataModule', 'GripperError', 'Predictor', 'load_gripper', 'load_model']))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["True", "True"]


def test_the_callbacks_import_from_the_top_level_folder():
    import gripper_cvae.callbacks as callbacks

    assert Path(callbacks.__file__).resolve().parent.name == "callbacks"
    assert {"BetaSchedule", "FitLimit", "LastCheckpoint", "PredictionWriter", "Throughput",
            "ValidationPlots"} <= set(dir(callbacks))


def test_the_command_line_parser_loads_without_torch():
    """``gripper-cvae --help`` and the argparse verbs' parsing start without importing torch or Lightning
    (torch alone takes seconds to import on a CPU)."""
    code = ("import sys\nfrom gripper_cvae.cli.main import build_parser\nparser = build_parser()\n"
            "for verb in ('evaluate', 'export', 'view', 'grippers'):\n"
            "    try:\n        parser.parse_args([verb, '--help'])\n    except SystemExit:\n        pass\n"
            "print('torch' in sys.modules, 'lightning' in sys.modules, file=sys.stderr)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stderr.split()[-2:] == ["False", "False"]
