"""No confident garbage: clouds in the wrong unit or frame are refused, answers stay inside the limits."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gripper_cvae import GripperError
from gripper_cvae.cli.main import main
from gripper_cvae.data.input_checks import InputRange
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.data.held_out import held_out_clouds, held_out_joints
from gripper_cvae.inference import Predictor
from gripper_cvae.model.cvae import GripperCVAE, load_model
from gripper_cvae.model.pretrained import pretrained_checkpoint


@pytest.fixture(scope="module")
def allegro():
    model = load_model(pretrained_checkpoint("allegro", "dense"))
    joints = held_out_joints(model.gripper, 64)
    return Predictor(model), held_out_clouds(model.gripper, joints, *model.cloud_spec), joints


def test_millimetres_are_named_and_units_mm_reads_them(allegro):
    predictor, points, _ = allegro
    with pytest.raises(GripperError, match=r"this looks like millimetres: pass `--data.units mm`"):
        predictor.predict(points * 1000)
    in_mm = predictor.predict(points * 1000, units="mm").joints
    assert torch.allclose(in_mm, predictor.predict(points).joints, atol=1e-5)


@pytest.mark.parametrize("shift", [[0.5, 0, 0], [0, 0, -0.3], [0.15, 0.15, 0]])
def test_a_cloud_outside_the_root_frame_is_refused(allegro, shift):
    predictor, points, _ = allegro
    moved = points.clone()
    moved[5] += torch.tensor(shift)
    with pytest.raises(GripperError, match=r"cloud 5 is centred .* not in the gripper's root frame, or much of it is not the hand"):
        predictor.predict(moved)


def test_accepts_marks_exactly_the_clouds_check_refuses(allegro):
    """One cloud each: in millimetres, moved out of the root frame, shrunk to a unit's millimetre, and as
    it was: ``accepts`` is False for the three ``check`` names, in either frame mode."""
    predictor, points, _ = allegro
    limits = predictor.training_range()
    clouds = points[:4].clone()
    clouds[0] *= 1000
    clouds[1] += torch.tensor([0.5, 0.0, 0.0])
    clouds[2] *= 0.001
    assert limits.accepts(clouds).tolist() == [False, False, False, True]
    assert limits.accepts(clouds, frame=False).tolist() == [False, True, False, True]  # the extent alone
    for i, frame in ((0, True), (1, True), (2, False)):
        with pytest.raises(GripperError):
            limits.check(clouds[i:i + 1], frame=frame)
    limits.check(clouds[1:2], frame=False)
    limits.check(clouds[3:4])


def test_what_a_sensor_does_to_a_cloud_still_passes(allegro):
    """The margins admit one view, noise and outliers (evaluate's sensor columns use them)."""
    predictor, points, _ = allegro
    for sensor in (Sensor(view=True), Sensor(outliers=0.05), Sensor(view=True, noise_mm=2, dropout=0.5)):
        assert predictor.predict(sensor(points, torch.Generator().manual_seed(0))).joints.shape == (64, 16)


def test_fit_records_the_training_range_in_the_checkpoint(pincer, tmp_path, monkeypatch):
    from tests.helpers import CSV, tiny

    monkeypatch.chdir(tmp_path)
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "2", *CSV)]) == 0
    ckpt = torch.load(tmp_path / "outputs/version_0/checkpoints/last.ckpt", weights_only=True)
    recorded = InputRange.from_dict(ckpt["gripper_cvae"]["input_range"])
    model = load_model(tmp_path / "outputs/version_0/checkpoints/last.ckpt")
    assert model.input_range == recorded == Predictor(model).training_range()
    # the validation clouds of the run it came from: 64 of the test gripper's (about 0.16 m across)
    assert 0.1 < recorded.extent_min <= recorded.extent_median <= recorded.extent_max < 0.25


def test_answers_are_clamped_onto_the_limits_and_counted(pincer):
    model = GripperCVAE(str(pincer), point_widths=(16, 32), joint_widths=(32,), decoder_widths=(64,), latent_dim=4,
                        num_points=64).eval()
    with torch.no_grad():
        model.decoder[-1].bias.copy_(torch.tensor([3.0, -2.0, 0.5]))  # normalised: far above, far below, inside
        model.decoder[-1].weight.zero_()
    from tests.helpers import pincer_clouds

    predictor = Predictor(model)
    answer = predictor.predict(pincer_clouds(pincer, 4))
    q, k = answer.joints, model.kinematics
    assert torch.equal(q[:, 0], k.upper[0].expand(4)) and torch.equal(q[:, 1], k.lower[1].expand(4))
    assert answer.clamped.tolist() == [4, 4, 0]
    assert ((q >= k.lower) & (q <= k.upper)).all()


def test_the_cli_reads_mm_refuses_what_it_cannot_answer_and_keeps_older_results(allegro, tmp_path, monkeypatch,
                                                                                  capsys):
    predictor, points, _ = allegro
    monkeypatch.chdir(tmp_path)
    np.save("mm.npy", (points[:8] * 1000).numpy())
    assert main(["predict", "--data.path", "mm.npy"]) == 2
    assert "this looks like millimetres: pass `--data.units mm`" in capsys.readouterr().err
    assert not (tmp_path / "mm.joints.npy").exists()
    assert main(["predict", "--data.path", "mm.npy", "--data.units", "mm"]) == 0
    import wandb

    import os

    assert wandb.run is None  # the command's W&B run is finished: the next command gets its own
    assert "WANDB_SERVICE" not in os.environ  # and so is its service: a child process starts its own
    out = capsys.readouterr().out
    assert np.allclose(np.load("mm.joints.npy"), predictor.predict(points[:8]).joints.numpy(), atol=1e-5)
    assert "URDF joint limits" in out  # the clamping report
    # an empty file is refused and the earlier answer is left as it was
    written = np.load("mm.joints.npy")
    np.save("mm.npy", np.zeros((0, 512, 3), dtype=np.float32))
    assert main(["predict", "--data.path", "mm.npy", "--data.units", "mm"]) == 2
    assert "holds no clouds" in capsys.readouterr().err
    assert np.array_equal(np.load("mm.joints.npy"), written)
