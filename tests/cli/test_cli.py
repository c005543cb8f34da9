"""The `gripper-cvae` LightningCLI: fit/validate/test/predict, logging, checkpoints, faults, DDP."""

from __future__ import annotations

import csv
import glob
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from gripper_cvae.cli.main import main
from gripper_cvae.gripper.registry import discover
from gripper_cvae.precision import fastest_precision
from tests.helpers import CSV, pincer_clouds, run_cli, tiny, write_bag


def test_fit_validate_test_with_csv_logger(pincer, tmp_path, monkeypatch, capsys, caplog):
    monkeypatch.chdir(tmp_path)
    with caplog.at_level("INFO", logger="lightning.pytorch"):
        assert main(["fit", *tiny(pincer, "--trainer.max_epochs", "2", *CSV, precision=None)]) == 0
    assert "`weights_only` was not set" not in caplog.text  # last.ckpt says what it saves: the full state
    out = capsys.readouterr().out
    assert "best checkpoint outputs/version_0/checkpoints/best-" in out
    # no precision given: the hardware's fastest, said at start and recorded in the run's config
    chosen, why = fastest_precision()
    assert f"gripper-cvae: training at precision {chosen}: {why}" in out
    last = tmp_path / "outputs/version_0/checkpoints/last.ckpt"
    assert last.is_file()
    # one last.ckpt beside the best one: not a last-v1.ckpt from a second callback
    assert sorted(p.name.split("-")[0] for p in last.parent.iterdir()) == ["best", "last.ckpt"]
    rows = list(csv.DictReader((tmp_path / "outputs/version_0/metrics.csv").open()))
    keys = set(rows[0])
    for key in ("train/loss", "train/rmse", "train/kl", "train/beta", "train/samples_per_s", "val/joint_rad",
                "val/joint_pct", "val/cartesian_mm", "val/joint_best_rad", "val/cartesian_best_mm",
                "val/joint_left_prox_rad", "val/cartesian_right_prox_mm"):
        assert key in keys, key
    ckpt = torch.load(last, weights_only=True)
    assert ckpt["global_step"] == 8 and "BetaSchedule" in str(list(ckpt["callbacks"]))
    assert main(["test", *tiny(pincer, *CSV), "--ckpt_path", str(last)]) == 0
    assert "test/joint_rad" in capsys.readouterr().out
    # each run's config lies in its own folder, none in a shared one
    assert "max_epochs: 2" in (tmp_path / "outputs/version_0/config.yaml").read_text()
    assert f"precision: {chosen}" in (tmp_path / "outputs/version_0/config.yaml").read_text()
    assert f"ckpt_path: {last}" in (tmp_path / "outputs/version_1/config.yaml").read_text()
    assert not (tmp_path / "outputs/config.yaml").exists()


def test_step_values_are_logged_only_on_the_steps_the_logger_writes(pincer, tmp_path, monkeypatch):
    from gripper_cvae.model.cvae import GripperCVAE

    monkeypatch.chdir(tmp_path)
    calls = []
    log = GripperCVAE.log
    monkeypatch.setattr(GripperCVAE, "log", lambda self, name, *a, **kw: (calls.append(name), log(self, name, *a, **kw)))
    args = tiny(pincer, "--trainer.max_steps", "9", *CSV)
    args[args.index("--trainer.log_every_n_steps") + 1] = "3"
    assert main(["fit", *args]) == 0
    # no log call on the steps whose values the logger would throw away (each costs ~0.5 ms)
    assert calls.count("train/loss") == 3 and calls.count("train/samples_per_s") == 3
    rows = list(csv.DictReader((tmp_path / "outputs/version_0/metrics.csv").open()))
    # Lightning writes step values every third step: the rows are those steps, each with every value
    for key in ("train/loss", "train/rmse", "train/kl", "train/beta", "train/lr", "train/samples_per_s"):
        assert [int(r["step"]) for r in rows if r.get(key)] == [2, 5, 8], key


def test_print_config_links_the_gripper(pincer, capsys):
    with pytest.raises(SystemExit):
        main(["fit", "--gripper", str(pincer), "--print_config"])
    out = capsys.readouterr().out
    assert f"gripper: {pincer}" in out and "beta:" in out and "WandbLogger" in out


def test_default_logger_writes_an_offline_wandb_run(pincer, tmp_path):
    proc = run_cli(["fit", *tiny(pincer, "--trainer.max_epochs", "1")], tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    runs = glob.glob(str(tmp_path / "outputs/wandb/offline-run-*/run-*.wandb"))
    assert len(runs) == 1
    data = Path(runs[0]).read_bytes()
    for key in (b"train/loss", b"train/beta", b"val/joint_rad", b"val/cartesian_mm"):
        assert key in data, key  # the logged history is in the run file, ready for `wandb sync`
    assert "WandbLogger run in outputs/wandb/offline-run-" in proc.stdout
    images = glob.glob(str(tmp_path / "outputs/wandb/offline-run-*/files/media/images/val/*.png"))
    assert {Path(p).name.split("_")[0] for p in images} >= {"keypoints", "joint"}


def test_wandb_disabled_still_trains(pincer, tmp_path):
    proc = run_cli(["fit", *tiny(pincer, "--trainer.max_steps", "2")], tmp_path, env={"WANDB_MODE": "disabled"},
                   timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert not (tmp_path / "outputs/wandb").exists() or not glob.glob(str(tmp_path / "outputs/wandb/offline-run-*"))


def test_predict_writes_named_joints_and_rejects_bad_clouds(pincer, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "4", *CSV)]) == 0
    ckpt = str(tmp_path / "outputs/version_0/checkpoints/last.ckpt")
    np.save(tmp_path / "clouds.npy", pincer_clouds(pincer, 10).numpy())
    assert main(["predict", *tiny(pincer, *CSV), "--ckpt_path", ckpt, "--data.path", "clouds.npy"]) == 0
    joints = np.load(tmp_path / "clouds.joints.npy")
    assert joints.shape == (10, 3)
    rows = list(csv.reader((tmp_path / "clouds.joints.csv").open()))
    assert rows[0] == ["cloud", "time", "points", "nan_dropped", "fit_mm", "fit", "left_base", "left_tip",
                       "right_base"]
    assert len(rows) == 11 and rows[3][:4] == ["clouds.npy[2]", "", "64", "0"]
    assert np.allclose(np.array([r[6:] for r in rows[1:]], dtype=np.float32), joints)
    # self-selected best of 4 latent samples, then 2 refinement steps: the Python API's answer
    assert main(["predict", *tiny(pincer, *CSV), "--ckpt_path", ckpt, "--data.path", "clouds.npy",
                 "--predictor.select_of", "4", "--predictor.refine_steps", "2"]) == 0
    from gripper_cvae import Predictor, load_model
    expected = Predictor(load_model(ckpt)).predict(np.load(tmp_path / "clouds.npy"), 4, torch.Generator().manual_seed(0),
                                                   select=True, refine=2)
    assert np.allclose(np.load(tmp_path / "clouds.joints.npy"), expected.joints.numpy(), atol=1e-5)
    capsys.readouterr()
    np.save(tmp_path / "bad.npy", np.full((2, 64, 3), np.nan, dtype=np.float32))
    assert main(["predict", *tiny(pincer, *CSV), "--ckpt_path", ckpt, "--data.path", "bad.npy"]) == 2
    assert "NaN" in capsys.readouterr().err
    config = (tmp_path / "clouds.joints.config.yaml").read_text()  # beside the joints it made
    assert "select_of: 4" in config
    # the checkpoint knows its gripper: no --gripper needed, and the answers are the same
    assert main(["predict", "--ckpt_path", ckpt, "--data.path", "clouds.npy", *CSV]) == 0
    expected = Predictor(load_model(ckpt)).predict(np.load(tmp_path / "clouds.npy")).joints.numpy()
    assert np.allclose(np.load(tmp_path / "clouds.joints.npy"), expected, atol=1e-5)
    config = (tmp_path / "clouds.joints.config.yaml").read_text()
    assert main(["validate", *tiny("barrett", *CSV), "--ckpt_path", ckpt]) == 2
    assert "trained on gripper 'pincer'" in capsys.readouterr().err
    np.save(tmp_path / "empty.npy", np.zeros((0, 64, 3), dtype=np.float32))
    assert main(["predict", *tiny(pincer, *CSV), "--ckpt_path", ckpt, "--data.path", "empty.npy"]) == 2
    assert "empty.npy: holds no clouds" in capsys.readouterr().err
    assert (tmp_path / "clouds.joints.config.yaml").read_text() == config  # failed runs write no config
    # inference options are the predictor's, not the model's: checkpoints do not carry them
    state = torch.load(ckpt, weights_only=True)
    assert not {"select_of", "refine_steps"} & set(state["hyper_parameters"])
    state["hyper_parameters"]["select_of"] = 4  # as an older gripper-cvae wrote them
    torch.save(state, tmp_path / "older.ckpt")
    assert main(["predict", "--ckpt_path", str(tmp_path / "older.ckpt"), "--data.path", "clouds.npy", *CSV]) == 2
    err = capsys.readouterr().err
    assert "older.ckpt: holds the hyperparameters select_of of an older gripper-cvae" in err
    assert "--predictor.select_of" in err and "Traceback" not in err
    assert torch.equal(Predictor(load_model(tmp_path / "older.ckpt")).predict(np.load(tmp_path / "clouds.npy")).joints,
                       Predictor(load_model(ckpt)).predict(np.load(tmp_path / "clouds.npy")).joints)


def test_predict_answers_in_float32_where_fit_trains_in_bf16(pincer, tmp_path, monkeypatch):
    """On a CPU with bf16 units ``fit`` trains in bf16 autocast, the hardware's fastest; ``predict`` with no
    precision given still answers as the Python API does, in float32 (here the hardware's rule is made to
    say bf16, as it does on such a CPU, so that the check holds on every machine)."""
    import gripper_cvae.cli.lightning as lightning
    from gripper_cvae import Predictor, load_model

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(lightning, "fastest_precision", lambda accelerator=None: ("bf16-mixed", "bf16 units"))
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "2", *CSV, precision=None)]) == 0
    ckpt = str(tmp_path / "outputs/version_0/checkpoints/last.ckpt")
    assert "precision: bf16-mixed" in (tmp_path / "outputs/version_0/config.yaml").read_text()
    np.save(tmp_path / "clouds.npy", pincer_clouds(pincer, 6).numpy())
    assert main(["predict", "--ckpt_path", ckpt, "--data.path", "clouds.npy", *CSV]) == 0
    expected = Predictor(load_model(ckpt)).predict(np.load(tmp_path / "clouds.npy")).joints.numpy()
    assert np.allclose(np.load(tmp_path / "clouds.joints.npy"), expected, atol=1e-5)
    assert "precision: 32-true" in (tmp_path / "clouds.joints.config.yaml").read_text()


def test_predict_answers_the_files_users_have_at_any_point_count(pincer, tmp_path, monkeypatch, capsys):
    import trimesh
    from pypcd4 import PointCloud

    from gripper_cvae import Predictor, load_model

    monkeypatch.chdir(tmp_path)
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "2", *CSV)]) == 0
    ckpt = str(tmp_path / "outputs/version_0/checkpoints/last.ckpt")
    clouds = pincer_clouds(pincer, 3)  # (3, 64, 3): the model's count
    dense = torch.cat([clouds[0], clouds[0] + 1e-4])  # 128 points: resampled down
    sparse = torch.cat([clouds[1][:40], torch.full((5, 3), float("nan"))])  # 40 points and 5 missing returns
    (tmp_path / "scans").mkdir()
    trimesh.PointCloud(dense.numpy()).export(tmp_path / "scans/a.ply")
    PointCloud.from_xyz_points(sparse.numpy()).save(tmp_path / "scans/b.pcd")
    capsys.readouterr()
    assert main(["predict", "--ckpt_path", ckpt, "--data.path", "scans", *CSV]) == 0
    assert "resampled 2 cloud(s) of 40-128 points to the model's 64; dropped 5 NaN" in capsys.readouterr().out
    rows = list(csv.reader((tmp_path / "scans.joints.csv").open()))
    mtime = f"{(tmp_path / 'scans/a.ply').stat().st_mtime:.9f}"
    assert [r[:4] for r in rows[1:]] == [["a.ply", mtime, "128", "0"], ["b.pcd", rows[2][1], "40", "5"]]
    expected = Predictor(load_model(ckpt)).predict([dense, sparse])  # the Python API: the same rule
    assert np.allclose(np.load(tmp_path / "scans.joints.npy"), expected.joints.numpy(), atol=1e-5)
    assert expected.counts.tolist() == [128, 40] and expected.dropped.tolist() == [0, 5]
    # a ROS 2 bag in millimetres: one answer per message, stamped
    bag = write_bag(tmp_path / "grasp", [c.numpy() * 1000 for c in clouds[1:]], [1700000000.5, 1700000001.0])
    assert main(["predict", "--ckpt_path", ckpt, "--data.path", str(bag), "--data.units", "mm", *CSV]) == 0
    rows = list(csv.reader((tmp_path / "grasp.joints.csv").open()))
    assert [r[:4] for r in rows[1:]] == [["grasp:/camera/points[0]", "1700000000.500000000", "64", "0"],
                                         ["grasp:/camera/points[1]", "1700000001.000000000", "64", "0"]]
    assert np.allclose(np.load(tmp_path / "grasp.joints.npy"),
                       Predictor(load_model(ckpt)).predict(clouds[1:]).joints.numpy(), atol=1e-4)


@pytest.mark.parametrize("name", [pytest.param(n, marks=() if n == "allegro" else pytest.mark.slow)
                                  for n in sorted(discover())])
def test_predict_and_evaluate_without_a_checkpoint_use_the_shipped_model(name, tmp_path, monkeypatch, capsys):
    from gripper_cvae import Predictor, load_gripper, load_model
    from gripper_cvae.data.held_out import held_out_clouds, held_out_joints
    from gripper_cvae.model.pretrained import pretrained_checkpoint

    monkeypatch.chdir(tmp_path)
    g = load_gripper(name, log=lambda *_: None)
    model = load_model(pretrained_checkpoint(name, "dense"))
    joints = held_out_joints(g, 8)
    points = held_out_clouds(model.gripper, joints, *model.cloud_spec)
    np.save(tmp_path / "clouds.npy", points.numpy())
    assert main(["predict", "--gripper", name, "--data.path", "clouds.npy", *CSV]) == 0
    pred = np.load(tmp_path / "clouds.joints.npy")
    assert pred.shape == (8, g.num_joints)
    assert np.allclose(pred, Predictor(model).predict(points).joints.numpy(), atol=1e-5)
    mid = (g.kinematics.lower + g.kinematics.upper).numpy() / 2
    # a trained model, well below the mid-range guess
    assert np.abs(pred - joints.numpy()).mean() < 0.6 * np.abs(mid - joints.numpy()).mean()
    capsys.readouterr()
    assert main(["evaluate", "--gripper", name, "--num-samples", "50", "--best-of", "2", "--refine-clouds", "5",
                 "--predictor.refine_steps", "1", "--baseline-clouds", "2", "--baseline-steps", "1", "-o", "eval"]) == 0
    # the table's z = 0 cell is the plain mean absolute error of the shipped model's answers on the
    # first 50 held-out configurations, and the printed table shows it
    held = held_out_joints(g, 50)
    answers = Predictor(model).predict(held_out_clouds(model.gripper, held, *model.cloud_spec)).joints
    cell = json.loads((tmp_path / "eval/table.json").read_text())["columns"]["dense"]["joint/rad"]
    assert cell == pytest.approx((answers - held).abs().mean().item(), rel=1e-4)
    assert f"| Mean joint error (rad) | {cell:.3f} ± " in capsys.readouterr().out


def test_a_run_killed_in_its_first_epoch_resumes_with_ckpt_path_last(pincer, tmp_path):
    # one long epoch, last.ckpt every 20 steps within it
    args = ["fit", *tiny(pincer, "--trainer.max_epochs", "1", "--data.batches_per_epoch", "400",
                         "--save_every_n_steps", "20", *CSV)]
    assert run_cli([*args, "--ckpt_path", "last"], tmp_path, timeout=600).returncode == 2  # nothing to resume yet
    proc = subprocess.Popen([sys.executable, "-m", "gripper_cvae", *args], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    last = tmp_path / "outputs/version_0/checkpoints/last.ckpt"
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if last.is_file() and torch.load(last, weights_only=True)["global_step"] >= 40:
            break
        time.sleep(0.1)
    assert proc.poll() is None, "training ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = torch.load(last, weights_only=True)
    assert killed_at["epoch"] == 0 and killed_at["global_step"] % 20 == 0 and killed_at["global_step"] < 400
    resumed = run_cli([*args, "--ckpt_path", "last"], tmp_path, timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert "resuming from outputs/version_0/checkpoints/last.ckpt" in resumed.stdout
    # the resumed run trained each remaining step of the epoch once, from where the checkpoint was
    rows = list(csv.DictReader((tmp_path / "outputs/version_1/metrics.csv").open()))
    trained = [int(r["step"]) for r in rows if r.get("train/loss")]
    assert trained == list(range(killed_at["global_step"], 400))
    done = torch.load(last, weights_only=True)  # the resumed run goes on in the run's own checkpoints/
    assert done["global_step"] == 400
    assert done["GripperDataModule"]["consumed"] == 400  # the on-the-fly stream continued, not replayed


def test_ckpt_path_last_without_a_run_is_a_clear_error(pincer, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["fit", *tiny(pincer, *CSV), "--ckpt_path", "last"]) == 2
    assert "--ckpt_path last: no readable last*.ckpt of gripper 'pincer' with dense clouds under 'outputs'" in \
        capsys.readouterr().err


def test_ddp_on_two_cpu_processes(pincer, tmp_path):
    proc = run_cli(["fit", *tiny(pincer, "--trainer.max_epochs", "1", "--trainer.strategy", "ddp",
                                 "--trainer.devices", "2", "--trainer.accelerator", "cpu", *CSV)], tmp_path,
                   timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ckpt = torch.load(tmp_path / "outputs/version_0/checkpoints/last.ckpt", weights_only=True)
    assert ckpt["global_step"] == 2  # 4 global batches per epoch shared by 2 ranks
    # the data module's stream position was saved for the rank that wrote the checkpoint
    assert ckpt["GripperDataModule"]["consumed"] == 2


def test_one_parser_lists_every_verb_and_shares_its_options(pincer, tmp_path, monkeypatch, capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    listed = capsys.readouterr().out
    for verb in ("fit", "validate", "test", "predict", "evaluate", "export", "grippers", "view"):
        assert f"    {verb} " in listed, verb
    # --assets before or after any verb, the Lightning ones included
    for args in (["--assets", str(tmp_path), "grippers", "list"], ["grippers", "list", "--assets", str(tmp_path)],
                 ["fit", "--assets", str(tmp_path), "--gripper", str(pincer), "--print_config"]):
        monkeypatch.delenv("GRIPPER_CVAE_ASSETS", raising=False)
        try:
            main(args)
        except SystemExit:  # --print_config ends the run after printing
            pass
        assert os.environ["GRIPPER_CVAE_ASSETS"] == str(tmp_path), args
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(["grippers", "list", "--no-such-option"])
    assert "unrecognized arguments: --no-such-option" in capsys.readouterr().err


def test_configs_interpolate_and_scripts_build_what_fit_builds(pincer, tmp_path, capsys):
    from gripper_cvae.cli.lightning import configured

    (tmp_path / "linked.yaml").write_text("data:\n  batch_size: 48\nmodel:\n  latent_dim: ${data.batch_size}\n")
    with pytest.raises(SystemExit):
        main(["fit", "--gripper", str(pincer), "--config", str(tmp_path / "linked.yaml"), "--print_config"])
    assert "latent_dim: 48" in capsys.readouterr().out  # OmegaConf resolved the interpolation
    cli = configured(["--config", "configs/default.yaml", "--model.latent_dim=8"])
    assert list(cli.model.hparams.point_widths) == [32, 64] and cli.model.hparams.latent_dim == 8
    assert cli.model.gripper.name == "allegro" and cli.trainer.logger is None
    # the default's precision is the hardware's; an explicit one is kept
    assert cli.config.trainer.precision == fastest_precision("auto")[0]
    for given in ("bf16-mixed", "32-true"):
        assert configured(["--config", "configs/default.yaml", "--trainer.precision", given]).config.trainer.precision \
            == given


def test_view_export_and_evaluate_spell_the_model_options_as_predict_does_and_keep_the_old_spellings(capsys):
    from gripper_cvae.cli.main import build_parser

    parser = build_parser()
    args = parser.parse_args(["evaluate", "--ckpt_path", "a.ckpt", "--predictor.refine_steps", "3",
                              "--predictor.pose_hypotheses", "4", "--frame", "any", "--joints_ckpt_path", "none"])
    assert (args.ckpt_path, args.refine_steps, args.pose_hypotheses, args.frame, args.joints_ckpt_path) == \
        (["a.ckpt"], 3, 4, "any", "none")
    assert capsys.readouterr().err == ""
    old = parser.parse_args(["evaluate", "--ckpt", "a.ckpt", "--ckpt", "b.ckpt", "--refine-steps", "2",
                             "--pose-hypotheses", "5"])
    assert (old.ckpt_path, old.refine_steps, old.pose_hypotheses) == (["a.ckpt", "b.ckpt"], 2, 5)
    assert "warning: --ckpt is deprecated: use --ckpt_path" in capsys.readouterr().err
    for verb in ("view", "export"):
        new = parser.parse_args([verb, "--data.cloud", "handprint", "--frame", "any"])
        assert (new.cloud, new.frame) == ("handprint", "any")
        assert parser.parse_args([verb, "--cloud", "cluster"]).cloud == "cluster"
        assert "--cloud is deprecated: use --data.cloud" in capsys.readouterr().err
    assert parser.parse_args(["view", "c.npy", "--units", "mm", "--data.topic", "/points"]).units == "mm"
    assert "--units is deprecated: use --data.units" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # an old spelling keeps its checks
        parser.parse_args(["view", "--units", "inch"])


def test_frame_any_picks_the_shipped_any_frame_model_in_view_export_and_evaluate(tmp_path, monkeypatch, capsys):
    from gripper_cvae import Predictor, load_model
    from gripper_cvae.data.sampling import PairSampler, seeded_generator
    from gripper_cvae.data.sensor import Sensor
    from gripper_cvae.inference.export import onnx_session
    from gripper_cvae.model.pretrained import pretrained_checkpoint
    from gripper_cvae.viewer import read_recording

    monkeypatch.chdir(tmp_path)
    pair = Predictor(load_model(pretrained_checkpoint("allegro", "dense", "any")),
                     joint_model=load_model(pretrained_checkpoint("allegro", "dense")))
    cam = PairSampler(pair.model.gripper, num_points=512, sensor=Sensor(camera=True)).sample(2, seeded_generator(0, 31))
    np.save(tmp_path / "cam.npy", cam["points"].numpy())
    answer = pair.predict(cam["points"])
    # view --rerun: the hand where the answer puts it, its joints the shipped root-frame model's
    assert main(["view", "cam.npy", "--frame", "any", "--rerun", "cam.rrd"]) == 0
    link = pair.model.gripper.cloud_links[0]
    batches = [b for b in read_recording(tmp_path / "cam.rrd")[f"/hand/{link}"] if "cloud" in b.schema.names]
    logged = np.array([t for b in batches for t in b.column("Transform3D:translation").to_pylist()]).reshape(-1, 3)
    assert np.allclose(logged, np.stack([answer.link_frames(pair.model.gripper, i)[0, :, 3].numpy()
                                         for i in range(2)]), atol=1e-5)
    # export: the any-frame model's graph, its pose output the model's own reading of the cloud
    assert main(["export", "--frame", "any", "-o", "any.onnx"]) == 0
    joints, pose = onnx_session(tmp_path / "any.onnx").run(None, {"points": cam["points"].numpy()})
    own = pair.model.estimate(cam["points"])
    assert np.abs(pose - own.pose.detach().numpy()).max() < 1e-4
    # evaluate: only the shipped any-frame model, its joints by the shipped dense model
    capsys.readouterr()
    assert main(["evaluate", "--frame", "any", "--num-samples", "8", "--predictor.refine_steps", "0",
                 "--predictor.pose_hypotheses", "2", "-o", "eval"]) == 0
    import json

    columns = json.loads((tmp_path / "eval/any_frame.json").read_text())["columns"]
    assert columns and all(c.startswith("dense-any-frame (joints: dense)") for c in columns)
    assert not (tmp_path / "eval/table.json").exists()  # no root-frame table: --frame any


def test_the_command_shortens_openmp_spinning_unless_the_environment_says_otherwise(tmp_path):
    # the default fit ran 7.2x slower beside one busy process with libgomp's ~3 ms spin at each barrier,
    # 1.8x with ~0.1 ms (docs/training.md, "Threads and workers"); set before torch loads, never over the user's
    probe = ("import os, sys; from gripper_cvae.cli.main import main; main(['grippers', 'list']); "
             "print(os.environ.get('GOMP_SPINCOUNT'), 'torch' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k not in ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")}
    for extra, expected in (({}, "10000"), ({"GOMP_SPINCOUNT": "300000"}, "300000"),
                            ({"OMP_WAIT_POLICY": "PASSIVE"}, "None")):
        out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=tmp_path,
                             env={**env, **extra})
        assert out.stdout.split()[-2:] == [expected, "False"], (extra, out.stderr)
