"""Discovery of gripper folders and the `gripper-cvae grippers` commands."""

from __future__ import annotations

import subprocess
import sys

import pytest

from gripper_cvae import GripperError, load_gripper
from gripper_cvae.cli.main import main
from gripper_cvae.gripper.registry import discover, find
from tests.helpers import write_gripper


def test_builtins_are_found_by_name():
    found = discover()
    assert {"allegro", "shadow", "barrett", "ability", "inspire", "leap", "robotiq_2f85", "robotiq_3f",
            "ezgripper"} <= set(found)
    assert find("barrett") == found["barrett"]


def test_folder_by_path_and_extra_search_path(tmp_path, monkeypatch):
    folder = write_gripper(tmp_path / "hands" / "pincer")
    assert find(str(folder)) == folder
    with pytest.raises(GripperError, match="no gripper named 'pincer'"):
        find("pincer")
    monkeypatch.setenv("GRIPPER_CVAE_PATH", str(tmp_path / "hands"))
    assert find("pincer") == folder


def test_name_clash_is_an_error(tmp_path, monkeypatch):
    write_gripper(tmp_path / "a" / "pincer")
    write_gripper(tmp_path / "b" / "pincer")
    monkeypatch.setenv("GRIPPER_CVAE_PATH", f"{tmp_path / 'a'}:{tmp_path / 'b'}")
    with pytest.raises(GripperError, match="two grippers are named 'pincer'"):
        discover()


def test_clash_with_builtin_via_manifest_name(tmp_path, monkeypatch):
    write_gripper(tmp_path / "x" / "myhand", manifest="name: allegro\nmodel:\n  urdf: pincer.urdf\n")
    monkeypatch.setenv("GRIPPER_CVAE_PATH", str(tmp_path / "x"))
    with pytest.raises(GripperError, match="two grippers are named 'allegro'"):
        discover()


def test_missing_folder(tmp_path):
    with pytest.raises(GripperError, match="does not exist"):
        find(str(tmp_path / "nope"))


def test_grippers_list_command():
    """``grippers list`` counts the joints from the URDF and manifest, without torch, as loading does."""
    code = ("import sys\nfrom gripper_cvae.cli.main import main\nmain(['grippers', 'list'])\n"
            "print('torch' in sys.modules, file=sys.stderr)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stderr.split()[-1] == "False"
    lines = {line.split()[0]: line.split() for line in result.stdout.splitlines()[1:]}
    assert lines["barrett"][1] == "4" and lines["barrett"][2] == "folder"
    assert lines["allegro"][2:4] == ["wheel", "mani-skill==3.0.1"]
    assert "shadow" in lines
    for name in ("barrett", "robotiq_3f", "allegro"):  # a folder with mimic joints, a wheel's hand
        if lines[name][-2] == "yes":
            assert lines[name][1] == str(load_gripper(name, log=lambda *_: None).num_joints)


def test_grippers_check_prints_facts(pincer, capsys):
    assert main(["grippers", "check", str(pincer), "--configs", "2000"]) == 0
    out = capsys.readouterr().out
    for fact in ("joints (3 actuated)", "left_base", "[-0.3000, +1.2000]", "keypoints", "dense      512 points",
                 "handprint", "cluster", "uniform configurations are collision-free", "OK"):
        assert fact in out


def test_grippers_check_fails_on_problems(tmp_path, capsys):
    # delta of 1 m: every configuration collides
    folder = write_gripper(tmp_path / "g", manifest="model:\n  urdf: pincer.urdf\ncollision:\n  delta: 1.0\n")
    assert main(["grippers", "check", str(folder), "--configs", "500"]) == 1
    assert "PROBLEM" in capsys.readouterr().out


def test_grippers_show_writes_a_png(pincer, tmp_path):
    out = tmp_path / "pincer.png"
    assert main(["grippers", "show", str(pincer), "-o", str(out), "--configs", "2", "--num-points", "64"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


@pytest.mark.parametrize("name", sorted(discover()))
def test_every_builtin_gripper_checks(name, capsys):
    assert main(["grippers", "check", name]) == 0
    out = capsys.readouterr().out
    assert "collision-free" in out and out.rstrip().endswith("OK")
