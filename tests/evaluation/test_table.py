"""Table I (``gripper-cvae evaluate``) and the chamfer-fitting baseline, on the toy pincer."""

from __future__ import annotations

import json

import lightning as L
import numpy as np
import pytest
import torch

from gripper_cvae import load_gripper
from gripper_cvae.callbacks import BetaSchedule
from gripper_cvae.cli.main import main
from gripper_cvae.data.datamodule import GripperDataModule
from gripper_cvae.data.point_clouds import CloudSampler, SurfaceSamples
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.data.held_out import held_out_clouds, held_out_joints
from gripper_cvae.evaluation.table import ROWS, beta_over_training, evaluate
from gripper_cvae.inference import Predictor
from gripper_cvae.inference.fitting import ChamferFit, HandCloud, chamfer, select_by_chamfer
from gripper_cvae.model.cvae import GripperCVAE, load_model
from tests.helpers import TINY, wandb_records



def train_checkpoint(pincer, folder, cloud="dense"):
    model = GripperCVAE(str(pincer), cloud=cloud, **TINY)
    beta = BetaSchedule(mode="sigmoid", ramp_start=1, ramp_end=3)
    trainer = L.Trainer(max_epochs=4, logger=False, enable_progress_bar=False, enable_model_summary=False,
                        default_root_dir=folder, accelerator="cpu", limit_val_batches=0, callbacks=[beta],
                        enable_checkpointing=False)
    trainer.fit(model, GripperDataModule(str(pincer), cloud=cloud, num_points=64, batch_size=16, batches_per_epoch=2))
    path = folder / f"{cloud}.ckpt"
    trainer.save_checkpoint(path)
    return path


def test_chamfer_is_zero_on_itself_and_symmetric():
    a, b = torch.rand(2, 10, 3), torch.rand(2, 7, 3)
    assert torch.allclose(chamfer(a, a), torch.zeros(2), atol=1e-6)
    assert torch.allclose(chamfer(a, b), chamfer(b, a), atol=1e-6)
    brute = ((a[:, :, None] - b[:, None]) ** 2).sum(-1)
    assert torch.allclose(chamfer(a, b), brute.min(2).values.mean(-1) + brute.min(1).values.mean(-1), atol=1e-6)


def test_baseline_fit_recovers_joints_far_better_than_its_mid_range_start(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    q = held_out_joints(g, 16)
    clouds = CloudSampler(g, SurfaceSamples(g), "dense", 128)
    points = clouds(g.cloud_frames(q), torch.Generator().manual_seed(1))
    fit = ChamferFit(HandCloud(g, clouds), steps=150, lr=0.05)
    fitted = fit(points)
    mid = g.kinematics.denormalise(torch.full_like(q, 0.5))
    assert fitted.shape == q.shape
    assert ((fitted >= g.kinematics.lower - 1e-6) & (fitted <= g.kinematics.upper + 1e-6)).all()
    assert (fitted - q).abs().mean() < 0.3 * (mid - q).abs().mean()
    # a given start is used: a few steps from the truth stay far nearer it than from mid-range
    short = ChamferFit(HandCloud(g, clouds), steps=5, lr=0.05)
    assert (short(points, init=q) - q).abs().mean() < 0.5 * (short(points) - q).abs().mean()


def test_select_by_chamfer_picks_the_true_configuration_among_decoys(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    q = held_out_joints(g, 8)
    clouds = CloudSampler(g, SurfaceSamples(g), "dense", 128)
    points = clouds(g.cloud_frames(q), torch.Generator().manual_seed(2))
    decoys = g.kinematics.denormalise(torch.rand(8, 4, 3, generator=torch.Generator().manual_seed(3)))
    candidates = torch.cat([decoys[:, :2], q[:, None], decoys[:, 2:]], dim=1)  # the truth at index 2
    assert torch.equal(select_by_chamfer(HandCloud(g, clouds), points, candidates), q)


def test_evaluate_writes_table_one_in_every_format(pincer, tmp_path):
    dense, cluster = train_checkpoint(pincer, tmp_path, "dense"), train_checkpoint(pincer, tmp_path, "cluster")
    out = tmp_path / "eval"
    settings = dict(num_samples=60, best_of=4, baseline_clouds=6, baseline_steps=10, refine_steps=3,
                    refine_clouds=20, sensors=[Sensor(noise_mm=2.0)], log=lambda *_: None)
    table = evaluate([dense, cluster], output=out, **settings)
    groups = list(load_gripper(pincer, log=lambda *_: None).finger_groups)
    expected = ["dense", *(f"dense: {g}" for g in groups), "dense, noise 2 mm",
                "cluster", *(f"cluster: {g}" for g in groups), "cluster, noise 2 mm",
                "dense + refinement (3 steps, 20 clouds)", "chamfer fit (dense, 6 clouds)"]
    assert list(table.columns) == expected
    # the dense column is the plain mean absolute error of the model's z = 0 answers
    model = load_model(dense)
    predictor = Predictor(model)
    joints = held_out_joints(model.gripper, 60)
    with torch.inference_mode():
        pred = predictor.predict(held_out_clouds(model.gripper, joints, *model.cloud_spec)).joints
    assert table.columns["dense"]["joint/rad"] == pytest.approx((pred - joints).abs().mean().item(), rel=1e-4)
    best, plain = table.columns["dense"]["joint_best/rad"], table.columns["dense"]["joint/rad"]
    assert 0 < best <= plain * 1.2  # best of 4 samples, picked with the truth
    chosen = table.columns["dense"]["joint_select/rad"]  # of the same 4 samples, picked without it
    assert best <= chosen
    refined = table.columns["dense + refinement (3 steps, 20 clouds)"]
    with torch.inference_mode():
        clouds = held_out_clouds(model.gripper, joints, *model.cloud_spec)
        start = (predictor.predict(clouds[:20]).joints - joints[:20]).abs().mean().item()
    assert refined["joint/rad"] < start  # the refinement improves the same model's answers
    assert table.columns["dense, noise 2 mm"]["joint/rad"] != plain
    assert table.columns["dense"]["time/batch1"] > 0 and table.columns["dense"]["time/batch"] > 0
    assert "joint_best/rad" not in table.columns["chamfer fit (dense, 6 clouds)"]

    md = (out / "table.md").read_text()
    assert md.splitlines()[0] == "| Metric | " + " | ".join(expected) + " |"
    assert len(md.splitlines()) == 2 + len(ROWS) and "K = 4 samples" in md and " ± " in md
    saved = json.loads((out / "table.json").read_text())
    assert saved["columns"]["dense"]["joint/rad"] == table.columns["dense"]["joint/rad"]
    assert saved["dataset"]["name"] == "held-out uniform"
    assert (out / "table.csv").read_text().startswith("metric,dense,")
    for png in ("joint_distribution", "workspace", "keypoints", "beta_dense", "beta_cluster"):
        assert (out / f"{png}.png").stat().st_size > 5000
    runs = list((out / "wandb").glob("offline-run-*/run-*.wandb"))
    assert len(runs) == 1 and b"table_1" in runs[0].read_bytes()
    # each model's worst clouds, a table of 3D panels (W&B logs a table as a run_table artifact)
    entries = {e.path for r in wandb_records(runs[0]) if r.WhichOneof("record_type") == "artifact"
               for e in r.artifact.manifest.contents}
    assert {"worst_clouds/dense.table.json", "worst_clouds/cluster.table.json"} <= entries
    assert sum(path.endswith(".pts.json") for path in entries) == 16  # 8 rows each
    # seeded end to end: a second run gives the same errors (only the times differ)
    again = evaluate([dense, cluster], output=tmp_path / "again", **settings)
    for column, numbers in table.columns.items():
        assert {k: v for k, v in again.columns[column].items() if not k.startswith("time/")} == \
               {k: v for k, v in numbers.items() if not k.startswith("time/")}


def test_beta_over_training_follows_the_checkpointed_schedule(pincer, tmp_path):
    values, unit = beta_over_training(train_checkpoint(pincer, tmp_path))
    reference = BetaSchedule(mode="sigmoid", ramp_start=1, ramp_end=3)
    assert unit == "epoch" and values == [reference.value(e) for e in range(5)]


def test_evaluate_on_an_external_file_reports_its_statistics(pincer, tmp_path, capsys):
    dense = train_checkpoint(pincer, tmp_path)
    g = load_gripper(pincer, log=lambda *_: None)
    q = g.kinematics.denormalise(torch.rand(30, 3, generator=torch.Generator().manual_seed(3)))
    q[0, 0] = g.kinematics.upper[0] + 0.05
    header = ",".join(g.joint_names)
    (tmp_path / "ext.csv").write_text(header + "\n" + "\n".join(",".join(map(str, r.tolist())) for r in q) + "\n")
    out = tmp_path / "eval"
    rc = main(["evaluate", "--ckpt_path", str(dense), "--joints", str(tmp_path / "ext.csv"), "--baseline-clouds", "0",
               "--best-of", "2", "-o", str(out)])
    printed = capsys.readouterr().out
    assert rc == 0 and "| Mean joint error (rad) |" in printed
    assert "1 joint values outside the URDF limits, clamped onto them: left_base: 1 (up to 0.0500 rad)" in printed
    data = json.loads((out / "table.json").read_text())["dataset"]
    assert data["configurations"] == 30 and data["values_outside_limits"] == 1
    assert data["outside_limits"]["left_base"]["count"] == 1
    assert data["outside_limits"]["left_base"]["largest_excess_rad"] == pytest.approx(0.05, abs=1e-5)
    assert 0 <= data["collision_free_share"] <= 1 and "clamped" in data["limit_rule"]
    # 30 clouds: the batched time row times (and says) a batch of 30, not "100"
    assert "| Time, batch of 30 (ms) |" in printed and "Time, batch of 100" not in printed
    assert json.loads((out / "table.json").read_text())["time_batch"] == 30
    # the same configurations as an unnamed array in reversed column order, named on the command line
    np.save(tmp_path / "reversed.npy", q.flip(1).numpy())
    rc = main(["evaluate", "--ckpt_path", str(dense), "--joints", str(tmp_path / "reversed.npy"), "--baseline-clouds",
               "0", "--best-of", "2", "--joint-names", ",".join(g.joint_names[::-1]), "-o", str(tmp_path / "rev")])
    assert rc == 0
    assert json.loads((tmp_path / "rev/table.json").read_text())["columns"]["dense"]["joint/rad"] == \
        json.loads((out / "table.json").read_text())["columns"]["dense"]["joint/rad"]


def test_evaluate_errors_are_clear(pincer, tmp_path, capsys):
    assert main(["evaluate", "--ckpt_path", str(tmp_path / "nope.ckpt")]) == 2
    assert "nope.ckpt: checkpoint file not found" in capsys.readouterr().err
    assert main(["evaluate", "--gripper", str(pincer)]) == 2
    assert "ships no pretrained models (found []); pass --ckpt_path" in capsys.readouterr().err


def test_an_any_frame_model_gets_the_any_frame_table(pincer, tmp_path):
    from gripper_cvae.data.sensor import Sensor as S
    from gripper_cvae.evaluation.pose_table import CASES, POSE_ROWS, posed_clouds
    from gripper_cvae.model.pose import rotation_error_deg

    model = GripperCVAE(str(pincer), pose=True, **TINY)
    trainer = L.Trainer(max_steps=3, logger=False, enable_progress_bar=False, enable_model_summary=False,
                        default_root_dir=tmp_path, accelerator="cpu", limit_val_batches=0, enable_checkpointing=False)
    trainer.fit(model, GripperDataModule(str(pincer), num_points=64, batch_size=16, batches_per_epoch=3,
                                         sensor=S(camera=True)))
    trainer.save_checkpoint(tmp_path / "any.ckpt")
    dense = train_checkpoint(pincer, tmp_path, "dense")
    out = tmp_path / "eval"
    table = evaluate([dense, tmp_path / "any.ckpt"], output=out, num_samples=24, best_of=2, baseline_clouds=0,
                     refine_steps=2, refine_clouds=8, log=lambda *_: None)
    assert "dense" in table.columns and not any("any" in c for c in table.columns)  # Table I: root-frame models
    saved = json.loads((out / "any_frame.json").read_text())
    # beside a root-frame model of its cloud kind, the any-frame model answers the joints through it
    expected = [f"any (joints: dense), {case}{suffix}" for case in CASES for suffix in ("", " + refinement (2 steps)")]
    assert list(saved["columns"]) == expected
    lines = (out / "any_frame.md").read_text().splitlines()
    assert len(lines) == 2 + len(POSE_ROWS) and lines[2].startswith("| Rotation error (degrees) |")
    # the first column is the pair's answer on the complete clouds, scored as the metric says
    predictor = Predictor(load_model(tmp_path / "any.ckpt"), joint_model=load_model(dense))
    clouds = posed_clouds(predictor, CASES["complete, random frame"], 24)
    with torch.inference_mode():
        answer = predictor.predict(clouds["points"])
    column = saved["columns"]["any (joints: dense), complete, random frame"]
    assert column["pose/rotation_deg"] == pytest.approx(rotation_error_deg(answer.pose, clouds["pose"]).mean().item(),
                                                        rel=1e-4)
    assert column["joint/rad"] == pytest.approx((answer.joints - clouds["joints"]).abs().mean().item(), rel=1e-4)
