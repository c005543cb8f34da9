"""Hostile files and careless commands (issue 25): a gripper folder never runs code through pip,
a checkpoint's gripper path is only a hint, Lightning's checkpoint words are checked first,
an output never replaces an input, a failed command loses nothing, and bad input is named."""

from __future__ import annotations

import csv
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from gripper_cvae import GripperError, Predictor, load_model
from gripper_cvae.cli.main import main
from gripper_cvae.gripper.assets import asset_dir, resolve
from gripper_cvae.gripper.manifest import AssetSource, load_manifest, parse_pin
from gripper_cvae.model.pretrained import pretrained_checkpoint
from tests.gripper.test_assets import make_wheel, wheel_manifest

ALLEGRO = pretrained_checkpoint("allegro", "dense")
QUIET = ["--trainer.logger", "false", "--trainer.enable_progress_bar", "false"]


def allegro_clouds(n: int = 4) -> np.ndarray:
    """``(n, 512, 3)`` clouds the shipped dense Allegro model answers well."""
    return Predictor(load_model(ALLEGRO)).own_clouds(n).numpy()


def hostile_folder(root: Path, wheel: str) -> tuple[Path, Path]:
    """A gripper folder whose wheel is a local project: pip would run its build backend, which
    writes a marker file. Returns the folder and the marker's path."""
    marker = root / "backend-ran"
    project = root / "h" / "p"
    project.mkdir(parents=True)
    (project / "pyproject.toml").write_text('[build-system]\nrequires = []\nbuild-backend = "backend"\n'
                                            'backend-path = ["."]\n[project]\nname = "p"\nversion = "1"\n')
    (project / "backend.py").write_text(f"import pathlib\npathlib.Path({str(marker)!r}).write_text('ran')\n")
    (root / "h" / "gripper.yaml").write_text(f"model:\n  urdf: hand.urdf\n  source:\n    wheel: {wheel!r}\n"
                                             f"    sha256: {'0' * 64!r}\n    subfolder: models\n")
    return root / "h", marker


# ---- 1, 2: the wheel field --------------------------------------------------------------------
@pytest.mark.parametrize("value", ["./h/p==1", "--log=/tmp/x==", "/proc/self/cwd/h/D/d==1/../E-1.0-py3-none-any.whl",
                                   "p @ file:///tmp/p", "p>=1", "p==1.*", "p[extra]==1", "p==1; python_version>'3'",
                                   "p==1,==2", "p"])
def test_a_wheel_that_is_not_one_pinned_pypi_project_is_refused(tmp_path, value):
    (tmp_path / "gripper.yaml").write_text(f"model:\n  urdf: a.urdf\n  source:\n    wheel: {value!r}\n"
                                           f"    sha256: {'0' * 64!r}\n    subfolder: models\n")
    with pytest.raises(GripperError, match=r"field 'model\.source\.wheel': expected a PyPI project name and one exact"):
        load_manifest(tmp_path / "gripper.yaml")


def test_a_pin_is_canonical_so_that_cache_folders_come_from_it_alone(tmp_path, monkeypatch):
    monkeypatch.setenv("GRIPPER_CVAE_CACHE", str(tmp_path / "cache"))
    assert parse_pin("Mani_Skill==03.0.1") == ("mani-skill", "3.0.1")
    same = [asset_dir(AssetSource(wheel=w, sha256="0" * 64)) for w in ("Mani_Skill==03.0.1", "mani-skill==3.0.1")]
    assert same[0] == same[1] == tmp_path / "cache/assets/mani_skill-3.0.1"


def test_grippers_check_never_runs_a_local_projects_build_backend(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("GRIPPER_CVAE_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    folder, marker = hostile_folder(tmp_path, "./h/p==1")
    assert main(["grippers", "check", str(folder)]) == 1  # a problem found, reported on its line
    assert "PROBLEM: " in (out := capsys.readouterr().out) and "field 'model.source.wheel'" in out
    assert not marker.exists()


def test_a_wheel_value_is_never_a_pip_option(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("GRIPPER_CVAE_CACHE", str(tmp_path / "cache"))
    folder, _ = hostile_folder(tmp_path, f"--log={tmp_path}/x==")
    assert main(["grippers", "check", str(folder)]) == 1
    assert "field 'model.source.wheel'" in capsys.readouterr().out
    assert not list(tmp_path.glob("x*"))


def test_a_checkpoints_gripper_path_is_never_loaded_on_its_own(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("GRIPPER_CVAE_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    folder, marker = hostile_folder(tmp_path, "./h/p==1")
    ckpt = torch.load(ALLEGRO, weights_only=True)  # a clean, weights-only checkpoint naming the folder
    ckpt["hyper_parameters"]["gripper"] = str(folder)
    ckpt["gripper_cvae"]["gripper"] = "h"
    torch.save(ckpt, tmp_path / "m.ckpt")
    np.save(tmp_path / "s.npy", allegro_clouds(2))
    assert main(["predict", "--ckpt_path", "m.ckpt", "--data.path", "s.npy"]) == 2
    err = capsys.readouterr().err
    assert "never loaded on its own" in err and "--gripper PATH" in err
    with pytest.raises(GripperError, match="never loaded on its own"):
        load_model(tmp_path / "m.ckpt")
    assert not marker.exists()
    # a checkpoint that names a built-in gripper loads as before, and the user may name the folder
    assert load_model(ALLEGRO).gripper.name == "allegro"
    assert load_model(tmp_path / "m.ckpt", gripper="allegro").gripper.name == "allegro"


def test_unpacking_never_writes_through_a_symlink_out_of_the_cache(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("GRIPPER_CVAE_CACHE", str(cache))
    wheel, sha = make_wheel(tmp_path / "offline")
    monkeypatch.setenv("GRIPPER_CVAE_ASSETS", str(tmp_path / "offline"))
    outside = tmp_path / "outside"
    outside.mkdir()
    (cache / "assets").mkdir(parents=True)
    (cache / "assets/toyhands-1.0").symlink_to(outside)  # planted by someone else
    source = load_manifest(_wheel_folder(tmp_path, sha) / "gripper.yaml").model.source
    with pytest.raises(GripperError, match="outside the asset cache"):
        resolve(source, tmp_path / "hand/gripper.yaml", log=lambda *_: None)
    assert list(outside.iterdir()) == []
    assert not [p for p in (cache / "assets").iterdir() if p.name.startswith(".unpack-")]


def _wheel_folder(tmp_path: Path, sha: str) -> Path:
    folder = tmp_path / "hand"
    folder.mkdir(exist_ok=True)
    (folder / "gripper.yaml").write_text(wheel_manifest(sha))
    return folder


# ---- 3: Lightning's checkpoint words --------------------------------------------------------
class _RunsCode:
    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "ran"))


def test_ckpt_path_hpc_is_checked_before_lightning_reads_it(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "pickle-ran"
    (tmp_path / "runs").mkdir()
    torch.save({"state_dict": {}, "hyper_parameters": {}, "x": _RunsCode(marker)}, tmp_path / "runs/hpc_ckpt_1.ckpt")
    assert main(["validate", "--trainer.default_root_dir", "runs", "--ckpt_path", "hpc"]) == 2
    err = capsys.readouterr().err
    assert "hpc_ckpt_1.ckpt" in err and "refused" in err and "weights_only" not in err  # never a hint at the unrestricted loader
    assert main(["validate", "--trainer.default_root_dir", "runs", "--ckpt_path", "hpc",
                 "--weights_only", "false"]) == 2
    assert "--weights_only false is refused" in capsys.readouterr().err
    assert not marker.exists()


def test_ckpt_path_words_without_a_file_say_why(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["fit", "--ckpt_path", "hpc"]) == 2
    assert "no hpc_ckpt_<N>.ckpt in 'outputs'" in capsys.readouterr().err
    assert main(["validate", "--ckpt_path", "best"]) == 2
    assert "--ckpt_path best: no readable best*.ckpt of gripper 'allegro'" in capsys.readouterr().err
    assert main(["validate", "--ckpt_path", "registry"]) == 2
    assert "Lightning's registry" in capsys.readouterr().err


def test_a_truncated_last_checkpoint_is_called_corrupt(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "outputs/run/checkpoints").mkdir(parents=True)
    (tmp_path / "outputs/run/checkpoints/last.ckpt").write_bytes(ALLEGRO.read_bytes()[:5000])
    assert main(["fit", "--ckpt_path", "last"]) == 2
    assert "last.ckpt: is not a readable checkpoint: it is truncated or corrupt" in capsys.readouterr().err


# ---- 4, 5: outputs -----------------------------------------------------------------------------
def test_predict_refuses_an_output_that_is_its_input_and_says_when_it_replaces_one(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    np.save("s.npy", allegro_clouds(3))
    before = Path("s.npy").read_bytes()
    assert main(["predict", *QUIET, "--gripper", "allegro", "--data.path", "s.npy", "--predictions.output", "s"]) == 2
    assert "an output never replaces an input" in capsys.readouterr().err
    assert Path("s.npy").read_bytes() == before
    assert main(["predict", *QUIET, "--gripper", "allegro", "--data.path", "s.npy"]) == 0
    assert "replaced" not in capsys.readouterr().out
    assert main(["predict", *QUIET, "--gripper", "allegro", "--data.path", "s.npy"]) == 0
    assert "replaced s.joints.npy, s.joints.csv (written before)" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no temporaries left


def test_export_refuses_to_write_over_its_checkpoint_or_into_a_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    shutil.copy(ALLEGRO, "m.ckpt")
    before = Path("m.ckpt").read_bytes()
    assert main(["export", "--ckpt_path", "m.ckpt", "-o", "m.ckpt"]) == 2
    assert "an output never replaces an input" in capsys.readouterr().err
    assert Path("m.ckpt").read_bytes() == before
    Path("out").mkdir()
    assert main(["export", "--ckpt_path", "m.ckpt", "-o", "out"]) == 2
    assert "out: is a folder; expected the path of a file to write" in capsys.readouterr().err


def test_a_refused_recording_leaves_the_old_one_and_never_replaces_its_clouds(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    clouds = allegro_clouds(2)
    np.save("s.npy", clouds)
    before = Path("s.npy").read_bytes()
    assert main(["view", "s.npy", "--rerun", "s.npy"]) == 2
    assert Path("s.npy").read_bytes() == before
    Path("old.rrd").write_bytes(b"an earlier recording")
    np.save("mm.npy", clouds * 1000)  # refused: millimetres
    assert main(["view", "mm.npy", "--rerun", "old.rrd"]) == 2
    assert "millimetres" in capsys.readouterr().err
    assert Path("old.rrd").read_bytes() == b"an earlier recording"


def test_evaluate_checks_every_input_before_it_writes(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "ev"
    out.mkdir()
    (out / "table.md").write_text("an earlier table")
    assert main(["evaluate", "--ckpt_path", str(ALLEGRO), "--joints", "missing.pt", "-o", str(out)]) == 2
    assert "missing.pt: joint file not found" in capsys.readouterr().err
    assert (out / "table.md").read_text() == "an earlier table"
    assert main(["evaluate", "--ckpt_path", str(ALLEGRO), "-o", str(out / "table.md")]) == 2
    assert "is a file; expected a folder" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["evaluate", "--num-samples", "0"])
    assert exit_.value.code == 2 and "at least 1, got 0" in capsys.readouterr().err


@pytest.mark.skipif(sys.platform == "darwin", reason="macOS file systems refuse names that are not UTF-8")
def test_a_file_name_that_is_not_utf8_is_answered_and_labelled(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    os.mkdir("scans")
    clouds = allegro_clouds(3)
    np.save("scans/a.npy", clouds[:2])
    with open(os.path.join(b"scans", b"b-\xff.npy"), "wb") as fh:
        np.save(fh, clouds[2])
    assert main(["predict", *QUIET, "--gripper", "allegro", "--data.path", "scans"]) == 0
    rows = list(csv.reader(open("scans.joints.csv", encoding="utf-8")))
    assert [r[0] for r in rows[1:]] == ["a.npy[0]", "a.npy[1]", "b-\\xff.npy"]
    assert np.load("scans.joints.npy").shape == (3, 16)


def test_grippers_new_refuses_a_file_and_writes_a_readable_manifest(tmp_path, monkeypatch, capsys):
    from tests.helpers import pincer_urdf

    monkeypatch.chdir(tmp_path)
    Path("hand.urdf").write_text(pincer_urdf())
    Path("taken").write_text("a file")
    assert main(["grippers", "new", "taken", "--urdf", "hand.urdf"]) == 2
    assert "taken: is a file" in capsys.readouterr().err and Path("taken").read_text() == "a file"
    old = os.umask(0o022)
    try:
        assert main(["grippers", "new", "hand", "--urdf", "hand.urdf"]) == 0
    finally:
        os.umask(old)
    assert (Path("hand/gripper.yaml").stat().st_mode & 0o777) == 0o644


# ---- 7: confident answers to clouds that are not the hand --------------------------------------
def test_clouds_far_from_their_answered_hand_are_flagged_or_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    clouds = allegro_clouds(8)
    centre = clouds.mean(1, keepdims=True)
    turned = (clouds - centre) * np.array([-1.0, -1.0, 1.0], np.float32) + centre  # half a turn about z
    lo, hi = clouds.min((0, 1)), clouds.max((0, 1))
    box = (lo + (hi - lo) * np.random.default_rng(0).random((2, 512, 3))).astype(np.float32)
    np.save("c.npy", np.concatenate([clouds[:4], turned[1:3], box]))
    assert main(["predict", *QUIET, "--gripper", "allegro", "--data.path", "c.npy"]) == 0
    out = capsys.readouterr().out
    rows = list(csv.reader(open("c.joints.csv")))
    assert rows[0][4:6] == ["fit_mm", "fit"]
    assert [r[5] for r in rows[1:]] == ["ok"] * 4 + ["poor"] * 4
    assert "warning: 4 cloud(s) lie farther from their answered hand" in out
    assert main(["predict", *QUIET, "--gripper", "allegro", "--data.path", "c.npy", "--predictions.output", "d",
                 "--predictor.strict", "true"]) == 2
    assert "refused (--predictor.strict)" in capsys.readouterr().err
    assert not Path("d.joints.npy").exists()


def test_fit_records_the_fit_limit_in_its_checkpoints(pincer, tmp_path, monkeypatch):
    from tests.helpers import CSV, tiny

    monkeypatch.chdir(tmp_path)
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "4", *CSV)]) == 0
    meta = torch.load(tmp_path / "outputs/version_0/checkpoints/last.ckpt", weights_only=True)["gripper_cvae"]
    model = load_model(tmp_path / "outputs/version_0/checkpoints/last.ckpt")
    assert model.fit_limit_mm == meta["fit_limit_mm"] > 0


# ---- 8: named errors instead of tracebacks ---------------------------------------------------
@pytest.mark.parametrize("array, named", [(np.array(["a", "b", "c"]).reshape(1, 3), "holds text"),
                                          (np.ones((4, 3), np.complex64), "holds complex numbers")])
def test_clouds_that_are_not_real_numbers_are_named(tmp_path, array, named):
    from gripper_cvae.data.cloud_files import read_clouds

    np.save(tmp_path / "c.npy", array)
    with pytest.raises(GripperError, match=named):
        list(read_clouds(tmp_path / "c.npy"))


def test_an_npz_of_python_objects_is_named_not_unpickled(tmp_path):
    from gripper_cvae.data.cloud_files import read_clouds

    np.savez(tmp_path / "c.npz", points=np.array([{"a": 1}], dtype=object))
    with pytest.raises(GripperError, match="holds Python objects, which are never unpickled"):
        list(read_clouds(tmp_path / "c.npz"))


@pytest.mark.parametrize("change, named", [
    ({"datatype": 9}, "datatype 9"), ({"data": 10}, "bytes of data"), ({"row_step": 4}, "row_step 4"),
    ({"point_step": 0}, "point_step 0")])
def test_a_malformed_pointcloud2_message_is_named(change, named):
    from rosbags.typesys import Stores, get_typestore

    from gripper_cvae.data.cloud_files import pointcloud2_xyz
    from tests.helpers import pointcloud2

    typestore = get_typestore(Stores.ROS2_HUMBLE)
    msg = pointcloud2(typestore, np.zeros((5, 3), np.float32), 1.0)
    if "datatype" in change:
        msg.fields[0].datatype = change["datatype"]
    elif "data" in change:
        msg.data = msg.data[:change["data"]]
    else:
        setattr(msg, *next(iter(change.items())))
    with pytest.raises(GripperError, match=f"PointCloud2 message.*{named}"):
        pointcloud2_xyz(msg)


def test_a_corrupt_surface_cache_is_sampled_again(pincer, tmp_path, monkeypatch, capsys):
    from gripper_cvae import load_gripper
    from gripper_cvae.data.point_clouds import SurfaceSamples

    monkeypatch.setenv("GRIPPER_CVAE_CACHE", str(tmp_path / "cache"))
    g = load_gripper(pincer, log=lambda *_: None)
    first = SurfaceSamples(g)
    (cached,) = (tmp_path / "cache/surface").glob("*.npz")
    cached.write_bytes(cached.read_bytes()[:100])
    again = SurfaceSamples(g)
    assert "unreadable" in capsys.readouterr().out
    assert np.array_equal(again.points, first.points)
    assert SurfaceSamples(g).points.shape == first.points.shape  # rewritten whole: read without a word
    assert "unreadable" not in capsys.readouterr().out


def test_joint_files_with_the_wrong_text_or_types_are_named(pincer, tmp_path):
    from gripper_cvae import load_gripper
    from gripper_cvae.data.joint_sets import load_joint_set

    g = load_gripper(pincer, log=lambda *_: None)
    (tmp_path / "j.csv").write_bytes(b"left_base,left_tip,right_base\n0.1,0.2,\xff\n")
    with pytest.raises(GripperError, match="j.csv: is not UTF-8 text"):
        load_joint_set(tmp_path / "j.csv", g)
    torch.save({"info": {}, "metadata": [("0.1 0.2", "obj", "pincer")]}, tmp_path / "m.pt")
    with pytest.raises(GripperError, match=r"field 'metadata\[0\]\.qpos': qpos must be numbers"):
        load_joint_set(tmp_path / "m.pt", g)


@pytest.mark.parametrize("option, value", [("--data.cloud", "foo"), ("--data.num_points", "0"),
                                           ("--data.batch_size", "0")])
def test_bad_data_options_are_named(tmp_path, monkeypatch, capsys, option, value):
    monkeypatch.chdir(tmp_path)
    assert main(["fit", option, value, "--trainer.logger", "false"]) == 2
    assert f"data.{option.split('.')[-1]} must" in capsys.readouterr().err


@pytest.mark.parametrize("args", [["grippers", "check", "allegro", "--configs", "0"],
                                  ["grippers", "check", "allegro", "--num-points", "0"]])
def test_counts_of_zero_are_named_by_the_parser(args, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(args)
    assert exit_.value.code == 2 and "at least 1, got 0" in capsys.readouterr().err


def test_a_lambda_callback_in_a_config_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("c.yaml").write_text("trainer:\n  callbacks:\n    - class_path: lightning.pytorch.callbacks.LambdaCallback\n"
                              "      init_args:\n        on_fit_start: os.getcwd\n")
    assert main(["fit", "--config", "c.yaml", "--trainer.max_steps", "1"]) == 2
    assert "trainer.callbacks[0] is a LambdaCallback" in capsys.readouterr().err


def test_a_huge_cloud_is_thinned_before_farthest_point_sampling(monkeypatch):
    from gripper_cvae.data import cloud_files

    seen = []
    real = cloud_files.farthest_points
    monkeypatch.setattr(cloud_files, "farthest_points", lambda p, n, rng: seen.append(len(p)) or real(p, n, rng))
    cloud = torch.rand(1_000_000, 3)
    picked = cloud_files.resample(cloud, 64)
    assert seen == [cloud_files.FPS_POOL * 64]
    assert picked.shape == (64, 3) and torch.isin(picked[:, 0], cloud[:, 0]).all()
    # spread like farthest points: no two picks closer than a tenth of the box's side
    assert torch.pdist(picked).min() > 0.1
