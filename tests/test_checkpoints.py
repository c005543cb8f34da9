"""No file runs code: every checkpoint and .pt entry point refuses a pickle that would, with a clear error."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch

from gripper_cvae import GripperError
from gripper_cvae.checkpoints import read_checkpoint, read_torch_file
from gripper_cvae.cli.main import main
from gripper_cvae.data.joint_sets import load_joint_set
from gripper_cvae.evaluation.table import beta_over_training
from gripper_cvae.model.cvae import load_model
from gripper_cvae.model.pretrained import pretrained_checkpoint
from tests.helpers import CSV, tiny


class WritesAFile:
    """Unpickling this calls ``open(path, "w")``: the file appears if the loader runs code."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return open, (self.path, "w")


@pytest.fixture
def hostile(tmp_path):
    """A checkpoint-shaped and a MultiDex-shaped file that each create ``marker`` when unpickled."""
    marker = tmp_path / "code-ran"
    ckpt, pt = tmp_path / "model.ckpt", tmp_path / "grasps.pt"
    torch.save({"state_dict": {}, "hyper_parameters": {"gripper": "allegro"}, "x": WritesAFile(marker)}, ckpt)
    torch.save({"info": {}, "metadata": [(torch.zeros(25), WritesAFile(marker), "allegro")]}, pt)
    return ckpt, pt, marker


def test_the_python_api_refuses_a_pickle_that_runs_code(hostile):
    ckpt, pt, marker = hostile
    from gripper_cvae import load_gripper

    for load in (lambda: load_model(ckpt), lambda: beta_over_training(ckpt), lambda: read_checkpoint(ckpt),
                 lambda: load_joint_set(pt, load_gripper("allegro", log=lambda *_: None))):
        with pytest.raises(GripperError, match=r"refused: the file asks to load the Python object 'io.open'"):
            load()
    assert not marker.exists()


@pytest.mark.parametrize("verb", ["fit", "validate", "test", "predict", "export", "evaluate", "evaluate-joints"])
def test_every_cli_verb_refuses_a_pickle_that_runs_code(verb, hostile, tmp_path, monkeypatch, capsys):
    ckpt, pt, marker = hostile
    monkeypatch.chdir(tmp_path)
    np.save(tmp_path / "clouds.npy", np.zeros((1, 512, 3), dtype=np.float32))
    args = {"export": ["export", "--ckpt_path", str(ckpt)],
            "evaluate": ["evaluate", "--ckpt_path", str(ckpt)],
            "evaluate-joints": ["evaluate", "--ckpt_path", str(pretrained_checkpoint("allegro", "dense")), "--joints",
                                str(pt), "--num-samples", "10"],
            }.get(verb, [verb, "--ckpt_path", str(ckpt), "--data.path", "clouds.npy"])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "refused: the file asks to load the Python object 'io.open'" in err
    assert str(pt if verb == "evaluate-joints" else ckpt) in err
    assert not marker.exists()


@pytest.mark.parametrize("content,reason", [
    (lambda good: good[: len(good) // 2], "truncated or corrupt"),
    (lambda good: os.urandom(4096), "not a file written by torch.save"),
    (lambda good: b"", "truncated or corrupt"),
])
def test_a_broken_checkpoint_is_named_without_a_traceback(content, reason, tmp_path, capsys):
    good = pretrained_checkpoint("allegro", "dense").read_bytes()
    bad = tmp_path / "bad.ckpt"
    bad.write_bytes(content(good))
    with pytest.raises(GripperError, match=reason) as info:
        load_model(bad)
    assert str(bad) in str(info.value) and "weights_only" not in str(info.value)
    assert main(["predict", "--ckpt_path", str(bad), "--data.path", "x.npy"]) == 2
    err = capsys.readouterr().err
    assert reason in err and "Traceback" not in err and "weights_only" not in err
    with pytest.raises(GripperError, match="checkpoint file not found"):
        load_model(tmp_path / "missing.ckpt")


def test_a_torch_file_that_is_not_a_checkpoint_is_named(tmp_path):
    torch.save({"weights": torch.zeros(3)}, tmp_path / "other.ckpt")
    with pytest.raises(GripperError, match="is not a gripper-cvae checkpoint: it has no state_dict or hyper_param"):
        load_model(tmp_path / "other.ckpt")
    assert read_torch_file(tmp_path / "other.ckpt")["weights"].shape == (3,)


def test_checkpoints_written_by_fit_and_the_shipped_ones_load_restricted(pincer, tmp_path, monkeypatch):
    """What gripper-cvae writes holds only what the restricted unpickler admits."""
    from tests.helpers import CSV, tiny

    monkeypatch.chdir(tmp_path)
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "2", *CSV)]) == 0
    written = torch.load(tmp_path / "outputs/version_0/checkpoints/last.ckpt", weights_only=True)
    assert written["gripper_cvae"]["gripper"] == "pincer"
    for kind in ("dense", "handprint", "cluster"):
        assert "state_dict" in torch.load(pretrained_checkpoint("allegro", kind), weights_only=True)


def test_a_fit_checkpoint_records_the_commit_and_config_of_every_session(pincer, tmp_path, monkeypatch):
    import subprocess

    from tests.helpers import CSV, tiny

    monkeypatch.chdir(tmp_path)
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "2", *CSV)]) == 0
    first = tmp_path / "outputs/version_0/checkpoints/last.ckpt"
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "4", "--ckpt_path", str(first), *CSV)]) == 0
    resumed = torch.load(first, weights_only=True)  # the resumed session goes on in the run's folder
    entries = resumed["gripper_cvae"]["provenance"]
    assert len(entries) == 2  # the first session, then the resumed one
    assert "max_steps: 2" in entries[0]["config"] and "max_steps: 4" in entries[1]["config"]
    repo = Path(__file__).resolve().parents[1]
    if (repo / ".git").exists():  # a checkout: the commit is git's HEAD
        head = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
        assert entries[1]["commit"] == head.strip()
        assert isinstance(entries[1]["modified"], bool)
    assert load_model(first).provenance == entries
    # a fine-tune from those weights lists the sessions that trained them, then its own
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "1", "--model.init_from", str(first), *CSV)]) == 0
    tuned = torch.load(tmp_path / "outputs/version_2/checkpoints/last.ckpt", weights_only=True)
    chain = tuned["gripper_cvae"]["provenance"]
    assert chain[:2] == entries and len(chain) == 3 and f"init_from: {first}" in chain[2]["config"]


def test_a_resumed_fit_keeps_its_best_across_sessions_in_the_run_folder(pincer, tmp_path, monkeypatch):
    import csv
    import shutil

    from tests.helpers import CSV, tiny

    monkeypatch.chdir(tmp_path)
    run = tmp_path / "outputs/version_0/checkpoints"
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "8", *CSV)]) == 0  # validates at steps 4, 8
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "16", "--ckpt_path", str(run / "last.ckpt"), *CSV)]) == 0
    assert not (tmp_path / "outputs/version_1/checkpoints").exists()  # the logs are version_1's, the checkpoints the run's
    best = [p.name for p in run.glob("best-*.ckpt")]
    val = [(float(r["val/joint_rad"]), int(r["epoch"])) for v in ("version_0", "version_1")
           for r in csv.DictReader(open(tmp_path / "outputs" / v / "metrics.csv")) if r.get("val/joint_rad")]
    assert len(val) == 4 and len(best) == 1  # top-1 over both sessions' four validations
    assert best[0].startswith(f"best-epoch={min(val)[1]}-")
    # a checkpoint moved out of its run resumes into a new folder, and the old run's files stay as they were
    before = {p.name: p.stat().st_mtime_ns for p in run.iterdir()}
    (tmp_path / "elsewhere").mkdir()
    moved = shutil.copy(run / "last.ckpt", tmp_path / "elsewhere" / "x.ckpt")
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "20", "--ckpt_path", str(moved), *CSV)]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in run.iterdir()} == before
    assert (tmp_path / "outputs/version_2/checkpoints/last.ckpt").exists()


def test_a_checkpoint_for_inference_answers_as_the_full_one(pincer, tmp_path, monkeypatch):
    from gripper_cvae import Predictor
    from gripper_cvae.checkpoints import for_inference
    from tests.helpers import CSV, pincer_clouds, tiny

    monkeypatch.chdir(tmp_path)
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "2", *CSV)]) == 0
    full = tmp_path / "outputs/version_0/checkpoints/last.ckpt"
    slim = for_inference(full, tmp_path / "slim" / "model.ckpt")
    kept = torch.load(slim, weights_only=True)
    assert not {"optimizer_states", "lr_schedulers"} & set(kept) and kept["gripper_cvae"]["provenance"]
    assert slim.stat().st_size < 0.6 * full.stat().st_size
    points = pincer_clouds(pincer, 4)
    assert torch.equal(Predictor(load_model(slim)).predict(points).joints, Predictor(load_model(full)).predict(points).joints)


def test_a_fit_stopped_by_its_session_limit_resumes_bit_for_bit(pincer, tmp_path, monkeypatch):
    """The model zoo's mechanism (benchmarks/zoo.py): a run stopped mid-epoch by --session.steps and
    resumed from its last.ckpt ends with the weights and optimiser state of an uninterrupted run."""
    monkeypatch.chdir(tmp_path)
    run = tiny(pincer, "--trainer.max_steps", "10", "--model.lr_schedule", "cosine", "--trainer.max_time", "null",
               "--seed_everything", "3", "--trainer.enable_progress_bar", "false", *CSV)
    assert main(["fit", *run, "--last.dirpath", "whole", "--checkpoint.dirpath", "whole"]) == 0
    assert main(["fit", *run, "--last.dirpath", "parts", "--checkpoint.dirpath", "parts", "--session.steps", "5"]) == 0
    assert torch.load("parts/last.ckpt", weights_only=True)["global_step"] == 5  # stopped mid-epoch (4 a epoch)
    assert main(["fit", *run, "--last.dirpath", "parts", "--checkpoint.dirpath", "parts",
                 "--ckpt_path", "parts/last.ckpt"]) == 0
    whole, parts = (torch.load(f"{d}/last.ckpt", weights_only=True) for d in ("whole", "parts"))
    assert whole["global_step"] == parts["global_step"] == 10
    assert whole["state_dict"].keys() == parts["state_dict"].keys()
    for key, value in whole["state_dict"].items():
        assert torch.equal(value, parts["state_dict"][key]), key
    moments = [(w["exp_avg"], p["exp_avg"]) for w, p in zip(whole["optimizer_states"][0]["state"].values(),
                                                            parts["optimizer_states"][0]["state"].values())]
    assert moments and all(torch.equal(w, p) for w, p in moments)
