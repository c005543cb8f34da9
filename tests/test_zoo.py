"""The model zoo's script (benchmarks/zoo.py) end to end on the test gripper: a recipe trained in two
sessions to its budget, judged against the shipped model and shipped with its sessions."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import torch

from gripper_cvae.model.pretrained import shipped_joint_model

ZOO = Path(__file__).resolve().parents[1] / "benchmarks" / "zoo.py"

TINY = """model: {point_widths: [16, 32], joint_widths: [32], decoder_widths: [64], latent_dim: 4, best_of: 4,
        lr_schedule: cosine}
data: {num_points: 64, batch_size: 32, batches_per_epoch: 4, val_size: 64, test_size: 64}
trainer:
  enable_model_summary: false
  logger: {class_path: lightning.pytorch.loggers.CSVLogger, init_args: {save_dir: outputs}}
"""


def zoo(root: Path, *args: str) -> str:
    done = subprocess.run([sys.executable, str(ZOO), "--root", str(root), *args], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def test_a_recipe_trains_across_sessions_and_ships_when_it_is_better(pincer, tmp_path):
    (tmp_path / "configs/zoo").mkdir(parents=True)
    (tmp_path / "configs/tiny.yaml").write_text(TINY)
    (tmp_path / "configs/zoo/pincer-dense.yaml").write_text(
        "configs: [configs/tiny.yaml]\ngripper: pincer\ncloud: dense\nseed: 0\nmax_steps: 12\n")
    assert "| pincer-dense | 0 / 12 | - | - | not started |" in zoo(tmp_path)
    # two sessions of a few steps each, as machines come and go: the state stays in training/
    first = zoo(tmp_path, "--minutes", "5", "--steps", "5", "--foreground")
    assert "zoo: pincer-dense: from step 0 of 12" in first and "step 5 of 12" in first
    steps = torch.load(tmp_path / "training/pincer-dense/last.ckpt", weights_only=True)["global_step"]
    assert steps == 5 and "| pincer-dense | 5 / 12 |" in zoo(tmp_path)
    second = zoo(tmp_path, "--minutes", "5", "--foreground", "--held-out", "200")
    assert f"from step {steps} of 12" in second and "zoo: shipped" in second
    shipped = torch.load(pincer / "pretrained/dense.ckpt", weights_only=True)
    record = shipped["gripper_cvae"]["zoo"]
    assert record["recipe"] == "pincer-dense" and record["steps"] == 12
    assert [s["steps"] for s in record["sessions"]] == [[0, steps], [steps, 12]]
    assert "optimizer_states" not in shipped  # weights only
    assert not (tmp_path / "training/pincer-dense").exists()
    assert json.loads(json.dumps(record["figures"]))["evenly_spread_rad"] > 0
    # shipped: a recipe done, not one to start again from step 0
    assert "| pincer-dense | 12 / 12 | - |" in zoo(tmp_path) and "shipped:" in zoo(tmp_path)
    third = zoo(tmp_path, "--minutes", "5", "--foreground")
    assert "from step" not in third and not (tmp_path / "training/pincer-dense").exists()
    # a continuation that starts from the shipped model and replaces it: the recipe it replaced stays done
    (tmp_path / "configs/zoo/pincer-dense-long.yaml").write_text(
        "configs: [configs/tiny.yaml]\ngripper: pincer\ncloud: dense\nseed: 1\nmax_steps: 4\n"
        f"options: {{model.init_from: {pincer / 'pretrained/dense.ckpt'}}}\n")
    # --only: the other recipes wait, whatever their order; a name that is no recipe is refused
    assert "from step" not in zoo(tmp_path, "--minutes", "5", "--foreground", "--only", "pincer-dense")
    wrong = subprocess.run([sys.executable, str(ZOO), "--root", str(tmp_path), "--minutes", "5", "--only",
                            "pincer-dense-lnog"], capture_output=True, text=True, timeout=600)
    assert wrong.returncode != 0 and "--only: no recipe pincer-dense-lnog" in wrong.stderr
    assert "pincer-dense-long" in wrong.stderr and not (tmp_path / "training/pincer-dense-long").exists()
    script = _zoo_module(tmp_path)
    long = next(r for r in script.recipes() if r.name == "pincer-dense-long")
    script.train(long, 5)
    assert script._ship(long, script.best_path(long), {"evenly_spread_rad": 0.1})  # as a better judge would
    record = torch.load(pincer / "pretrained/dense.ckpt", weights_only=True)["gripper_cvae"]["zoo"]
    assert record["recipe"] == "pincer-dense-long" and [e["recipe"] for e in record["earlier"]] == ["pincer-dense"]
    assert record["earlier"][0]["steps"] == 12 and len(record["earlier"][0]["sessions"]) == 2
    report = zoo(tmp_path)
    assert "| pincer-dense | 12 / 12 |" in report and "| pincer-dense-long | 4 / 4 |" in report
    assert "from step" not in zoo(tmp_path, "--minutes", "5", "--foreground")
    # a recipe judged not better: its record stays, its checkpoints go, and it is not trained again
    (tmp_path / "configs/zoo/pincer-dense-worse.yaml").write_text(
        "configs: [configs/tiny.yaml]\ngripper: pincer\ncloud: dense\nseed: 2\nmax_steps: 4\n")
    worse = next(r for r in _zoo_module(tmp_path).recipes() if r.name == "pincer-dense-worse")
    script.train(worse, 5)
    script._retire(worse, {"evenly_spread_rad": 0.3}, {"evenly_spread_rad": 0.2})
    assert [p.name for p in worse.folder.iterdir()] == ["judged.json"]
    judged = json.loads(worse.judged.read_text())
    assert judged["steps"] == 4 and judged["shipped_figures"] == {"evenly_spread_rad": 0.2} and judged["sessions"]
    assert "| pincer-dense-worse | 4 / 4 |" in zoo(tmp_path) and "judged, not shipped" in zoo(tmp_path)
    assert "from step" not in zoo(tmp_path, "--minutes", "5", "--foreground")


def _zoo_module(root: Path):
    """benchmarks/zoo.py imported, its recipes and states under ``root``."""
    spec = importlib.util.spec_from_file_location("zoo_script", ZOO)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    module.use_root(root)
    return module


def test_an_any_frame_recipe_is_judged_on_its_sensors_clouds_and_on_complete_ones(pincer, tmp_path):
    (tmp_path / "configs/zoo").mkdir(parents=True)
    (tmp_path / "configs/tiny.yaml").write_text(TINY)
    (tmp_path / "configs/view.yaml").write_text(
        "model: {pose: true}\ndata: {sensor: {camera: true, pinhole: true, view: true, share: 0.5}}\n")
    (tmp_path / "configs/zoo/pincer-dense-any-frame.yaml").write_text(
        "configs: [configs/tiny.yaml, configs/view.yaml]\ngripper: pincer\ncloud: dense\nframe: any\nseed: 0\n"
        "max_steps: 6\n")
    out = zoo(tmp_path, "--minutes", "5", "--foreground", "--held-out", "64")
    assert "sensor_rotation_deg" in out and "zoo: shipped" in out  # nothing shipped before: it ships
    record = torch.load(pincer / "pretrained/dense-any-frame.ckpt", weights_only=True)["gripper_cvae"]["zoo"]
    assert set(record["figures"]) == {"sensor_rotation_deg", "complete_rotation_deg", "raycast_refined_rotation_deg"}
    assert all(0 < v <= 180 for v in record["figures"].values())
    # a view reader: judged by the joints of views answered with that model's pose, refined; the gripper
    # ships no root-frame model that reads views today, so it ships, and a camera's view is read through it
    (tmp_path / "configs/reader.yaml").write_text(
        "data: {sensor: {camera: true, root_frame: true, pinhole: true, view: true, share: 0.75}}\n")
    (tmp_path / "configs/zoo/pincer-dense-view.yaml").write_text(
        "configs: [configs/tiny.yaml, configs/reader.yaml]\ngripper: pincer\ncloud: dense\nframe: view\nseed: 0\n"
        "max_steps: 6\n")
    out = zoo(tmp_path, "--minutes", "5", "--foreground", "--only", "pincer-dense-view", "--held-out", "64")
    assert re.search(r"trained \(.*\): raycast_refined_joint_rad \d\.\d+, sensor_refined_joint_rad \d\.\d+", out), out
    assert "zoo: shipped" in out and not (tmp_path / "training/pincer-dense-view").exists()
    record = torch.load(pincer / "pretrained/dense-view.ckpt", weights_only=True)["gripper_cvae"]["zoo"]
    assert set(record["figures"]) == {"raycast_refined_joint_rad", "sensor_refined_joint_rad"}
    assert shipped_joint_model("pincer", "dense", "origin") == pincer / "pretrained/dense-view.ckpt"
    assert shipped_joint_model("pincer", "dense") is None  # complete clouds: the model of the cloud kind, none here
    # a recipe of scenes with a wide table, judged against that model, which never saw one and refuses
    # the scenes that are mostly table: both are scored on the clouds both accept, the refusals counted;
    # a model with a hand mask is judged on prepared ray-cast scenes too
    (tmp_path / "configs/table.yaml").write_text(
        "model: {pose: true, segment: true}\ndata: {sensor: {camera: true, pinhole: true, view: true, share: 0.5, object: any, "
        "table: true, table_extent_m: 0.4}}\n")
    (tmp_path / "configs/zoo/pincer-dense-table-any-frame.yaml").write_text(
        "configs: [configs/tiny.yaml, configs/table.yaml]\ngripper: pincer\ncloud: dense\nframe: any\nseed: 0\n"
        "max_steps: 6\n")
    out = zoo(tmp_path, "--minutes", "5", "--foreground", "--held-out", "64")
    scored = re.search(r"sensor_rotation_deg: (\d+) of 64 clouds scored \(refused: trained (\d+), shipped (\d+)\)", out)
    assert scored, out
    both, trained, shipped = (int(g) for g in scored.groups())
    assert trained == 0 and 0 < shipped < 64 and both == 64 - shipped
    assert "complete_rotation_deg: 64 of 64 clouds scored (refused: trained 0, shipped 0)" in out
    assert "raycast_refined_rotation_deg: 16 of 16 clouds scored (refused: trained 0, shipped 0)" in out  # a quarter
    assert re.search(r"raycast_scene_refined_rotation_deg: \d+ of 16 clouds scored \(refused: trained 0, shipped \d+\)", out)
    assert re.search(r"shipped \(.*\): sensor_rotation_deg \d+\.\d+, complete_rotation_deg \d+\.\d+, "
                     r"raycast_refined_rotation_deg \d+\.\d+, raycast_scene_refined_rotation_deg \d+\.\d+", out)


def test_a_stopped_zoo_records_the_session_its_fit_trained_and_starts_nothing_more(pincer, tmp_path):
    import os
    import signal
    import time

    (tmp_path / "configs/zoo").mkdir(parents=True)
    (tmp_path / "configs/tiny.yaml").write_text(TINY)
    for name in ("pincer-dense", "pincer-handprint"):
        (tmp_path / f"configs/zoo/{name}.yaml").write_text(
            f"configs: [configs/tiny.yaml]\ngripper: pincer\ncloud: {name.split('-')[1]}\nseed: 0\nmax_steps: 100000\n")
    log = tmp_path / "zoo.log"
    with log.open("w") as out:
        child = subprocess.Popen([sys.executable, str(ZOO), "--root", str(tmp_path), "--minutes", "5", "--foreground"],
                                 stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.monotonic() + 120
    while "gripper-cvae: validation at step" not in log.read_text() and time.monotonic() < deadline and child.poll() is None:
        time.sleep(0.5)  # the fit is training
    os.killpg(child.pid, signal.SIGTERM)  # as `kill -- -PGID` stops a detached zoo
    assert child.wait(timeout=120) == 0, log.read_text()
    text = log.read_text()
    assert "zoo: stopped; the session is recorded" in text and "pincer-handprint" not in text
    sessions = json.loads((tmp_path / "training/pincer-dense/sessions.json").read_text())
    steps = torch.load(tmp_path / "training/pincer-dense/last.ckpt", weights_only=True)["global_step"]
    assert len(sessions) == 1 and sessions[0]["steps"] == [0, steps] and steps > 0
