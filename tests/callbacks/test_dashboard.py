"""W&B dashboards: the 3D panels, the worst-cloud table, per-joint curves and the run summary,
read back from an offline run's own files (``gripper_cvae.dashboard``, ``ValidationPlots``,
``RunSummary``)."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from gripper_cvae import load_gripper
from gripper_cvae.dashboard import AXIS_MM, cloud_errors, panel_data
from gripper_cvae.model.pose import pose_matrix
from tests.helpers import run_cli, tiny, wandb_records


def test_the_skeleton_joins_each_link_to_its_nearest_ancestor_with_geometry():
    g = load_gripper("allegro", log=lambda *_: None)
    bones = {(g.cloud_links[a], g.cloud_links[b]) for a, b in g.skeleton}
    assert len(bones) == len(g.cloud_links) - 1  # a tree over all 21 keypoints
    assert {("base_link", "link_0.0"), ("link_0.0", "link_1.0"), ("link_3.0", "link_3.0_tip"),
            ("base_link", "link_12.0")} <= bones


def test_a_panel_holds_the_cloud_both_hands_their_bones_and_the_root_axes(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    q = torch.zeros(1, g.num_joints).clamp(g.kinematics.lower, g.kinematics.upper)
    kp = g.keypoints_of(q)[0]
    pose = pose_matrix(torch.eye(3)[None], torch.tensor([[0.0, 0.0, 0.5]]))[0]
    data = panel_data(g, torch.zeros(10, 3), kp, kp + 0.001, pose)
    c = len(g.cloud_links)
    assert data["type"] == "lidar/beta" and data["points"].shape == (10 + 2 * c, 6)
    assert (data["points"][:10, 3:] == [150, 150, 150]).all() and (data["points"][10:10 + c, 3:] == [44, 160, 44]).all()
    assert abs(data["points"][10 + c, 0] - (kp[0, 0].item() + 0.001) * 1e3) < 1e-6  # millimetres
    assert len(data["vectors"]) == 2 * len(g.skeleton) + 3
    x_axis = data["vectors"][-3]
    assert x_axis["start"] == [0.0, 0.0, 500.0] and x_axis["end"] == [AXIS_MM, 0.0, 500.0]


def test_cloud_errors_name_each_clouds_worst_joint(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    true = torch.zeros(3, g.num_joints).clamp(g.kinematics.lower, g.kinematics.upper)
    pred = true.clone()
    pred[1, 2] += 0.3
    pred[2, 0] += 0.1
    errors = cloud_errors(g, true, pred)
    assert errors["joint"].tolist() == [0.0, torch.tensor(0.3 / g.num_joints).item(), torch.tensor(0.1 / g.num_joints).item()]
    assert errors["worst"][1:].tolist() == [2, 0] and errors["cartesian"][0] == 0 and errors["cartesian"][1] > 0


def test_an_offline_fit_logs_3d_panels_the_worst_clouds_per_joint_curves_and_a_summary(pincer, tmp_path):
    # W&B stages a table's artifact (its 3D panels) under its data folder until `wandb sync`: keep it here
    proc = run_cli(["fit", *tiny(pincer, "--trainer.max_epochs", "2", "--plots.worst", "5")], tmp_path, timeout=600,
                   env={"WANDB_DATA_DIR": str(tmp_path / "wandb-data")})
    assert proc.returncode == 0, proc.stderr[-2000:]
    (run,) = (tmp_path / "outputs/wandb").glob("offline-run-*")
    records = wandb_records(next(run.glob("run-*.wandb")))
    g = load_gripper(pincer, log=lambda *_: None)
    c, bones = len(g.cloud_links), len(g.skeleton)

    def check_panel(panel: dict) -> None:
        assert panel["type"] == "lidar/beta" and len(panel["points"]) == 64 + 2 * c and len(panel["points"][0]) == 6
        assert len(panel["vectors"]) == 2 * bones and set(panel["vectors"][0]) == {"start", "end"}

    hands = sorted((run / "files/media/object3D/val").glob("hands_*.pts.json"))
    assert len(hands) == 2  # two clouds at the first validation (every 10th after it: none in 2 epochs)
    for path in hands:
        check_panel(json.loads(path.read_text()))

    (artifact,) = [r.artifact for r in records if r.WhichOneof("record_type") == "artifact"]
    assert artifact.type == "run_table"
    files = {e.path: Path(e.local_path) for e in artifact.manifest.contents}
    table = json.loads(files.pop("val/worst_clouds.table.json").read_text())
    assert table["columns"] == ["cloud", "joint error (rad)", "Cartesian error (mm)", "worst joint",
                                "worst joint error (rad)", "hand"]
    assert len(table["data"]) == 5 and len(files) == 5  # a panel per row
    errors = [row[1] for row in table["data"]]
    assert errors == sorted(errors, reverse=True) and all(row[3] in g.joint_names for row in table["data"])
    assert {row[5]["path"] for row in table["data"]} == set(files)
    for path in files.values():
        check_panel(json.loads(path.read_text()))

    rows = [{item.key or "/".join(item.nested_key): json.loads(item.value_json) for item in r.history.item}
            for r in records if r.WhichOneof("record_type") == "history"]
    assert {f"val/joint_rad/{name}" for name in g.joint_names} <= {k for row in rows for k in row}  # a curve per joint
    summary = {item.key or "/".join(item.nested_key): json.loads(item.value_json)
               for r in records if r.WhichOneof("record_type") == "summary" for item in r.summary.update}
    assert summary["gripper"] == str(pincer) and summary["cloud"] == "dense" and summary["precision"] == "32-true"
    validations = {row["trainer/global_step"]: row["val/joint_rad"] for row in rows if "val/joint_rad" in row}
    assert len(validations) == 2 and summary["best/val/joint_rad"] == min(validations.values())
    # Lightning logs a validation at its last training step's index; the summary counts the steps done
    assert validations[summary["best/step"] - 1] == summary["best/val/joint_rad"]
    assert summary["steps_per_s"] > 0


def test_an_any_frame_fit_draws_its_root_axes_and_scores_rotations(pincer, tmp_path):
    proc = run_cli(["fit", *tiny(pincer, "--trainer.max_steps", "4", "--model.pose", "true", "--data.sensor.camera",
                                 "true", "--plots.worst", "3")],
                   tmp_path, timeout=600, env={"WANDB_DATA_DIR": str(tmp_path / "wandb-data")})
    assert proc.returncode == 0, proc.stderr[-2000:]
    (run,) = (tmp_path / "outputs/wandb").glob("offline-run-*")
    bones = len(load_gripper(pincer, log=lambda *_: None).skeleton)
    for path in (run / "files/media/object3D/val").glob("hands_*.pts.json"):
        assert len(json.loads(path.read_text())["vectors"]) == 2 * bones + 3  # the skeletons and three axes
    (artifact,) = [r.artifact for r in wandb_records(next(run.glob("run-*.wandb")))
                   if r.WhichOneof("record_type") == "artifact"]
    table = json.loads(Path(next(e.local_path for e in artifact.manifest.contents if e.path.endswith(".table.json")))
                       .read_text())
    assert table["columns"][3] == "rotation error (deg)" and len(table["data"]) == 3
    assert all(0 <= row[3] <= 180 for row in table["data"])
