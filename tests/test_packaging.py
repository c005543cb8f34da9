"""The built-in gripper folders and callbacks ship inside the wheel, so `pip install .` elsewhere finds them."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_carries_the_builtin_grippers(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w",
                    str(tmp_path), str(ROOT)], check=True, capture_output=True)
    (wheel,) = tmp_path.glob("gripper_cvae-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = [f for f in (ROOT / "grippers").rglob("*") if f.is_file()]
    assert any(f.suffix == ".ckpt" for f in shipped)  # the pretrained models travel too
    for f in shipped:
        assert f"gripper_cvae/_builtin_grippers/{f.relative_to(ROOT / 'grippers').as_posix()}" in names
    assert "gripper_cvae/gripper/registry.py" in names
    for f in (ROOT / "callbacks").glob("*.py"):  # callbacks/ ships inside the package
        assert f"gripper_cvae/callbacks/{f.name}" in names
