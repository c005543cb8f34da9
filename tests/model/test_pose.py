"""Any-frame models: the pose math against pytorch-kinematics, the pose metric, training and answering."""

from __future__ import annotations

import csv
import shutil

import numpy as np
import pytest
import torch
from pytorch_kinematics.transforms import Transform3d, so3_exp_map, so3_relative_angle

from gripper_cvae import GripperError
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.inference import Answer, Predictor
from gripper_cvae.model.cvae import GripperCVAE
from gripper_cvae.model.metrics import PoseError
from gripper_cvae.model.pose import (apply, canonical, compose, invert, perturb, pose_matrix, rotation_error_deg,
                                     translation_error_mm, turns)
from tests.helpers import CSV, TINY, tiny



def random_poses(n: int, seed: int = 0) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    return pose_matrix(so3_exp_map(torch.randn(n, 3, generator=gen) * 2), torch.randn(n, 3, generator=gen))


def test_pose_math_agrees_with_pytorch_kinematics():
    pose, points = random_poses(5), torch.randn(5, 7, 3)
    moved = Transform3d(matrix=pose).transform_points(points)
    assert torch.allclose(apply(pose, points), moved, atol=1e-5)
    assert torch.allclose(canonical(apply(pose, points), pose), points, atol=1e-5)
    assert torch.allclose(compose(pose, invert(pose)), torch.eye(4).expand(5, 4, 4), atol=1e-5)
    other = random_poses(5, 1)
    # rotation error: the library's angle where its arc cosine is precise (large angles)
    assert torch.allclose(rotation_error_deg(pose, other), torch.rad2deg(so3_relative_angle(
        pose[:, :3, :3], other[:, :3, :3])), atol=1e-2)
    small = compose(pose, pose_matrix(so3_exp_map(torch.tensor([[1e-4, 0.0, 0.0]]).expand(5, 3)), torch.zeros(5, 3)))
    assert torch.allclose(rotation_error_deg(small, pose), torch.full((5,), float(np.degrees(1e-4))), rtol=1e-3)
    moved = perturb(pose, 20.0, 0.01, torch.Generator().manual_seed(2))
    assert (rotation_error_deg(moved, pose) <= 20 + 1e-4).all() and (translation_error_mm(moved, pose) <= 10.001).all()


def test_pose_error_scores_a_known_offset(pincer):
    from gripper_cvae import load_gripper

    g = load_gripper(pincer, log=lambda *_: None)
    q = PairSampler(g, num_points=64).sample(4, seeded_generator(0, 1))["joints"]
    truth = random_poses(4)
    turned = compose(truth, pose_matrix(so3_exp_map(torch.tensor([[0.0, 0.0, float(np.radians(30.0))]]).expand(4, 3)),
                                        torch.zeros(4, 3)))
    turned[:, :3, 3] += torch.tensor([0.003, 0.0, 0.004])  # 5 mm
    metric = PoseError(g)
    metric.update(q, turned, q, truth)
    out = metric.compute()
    assert out["rotation_deg"].item() == pytest.approx(30.0, abs=1e-3)
    assert out["translation_mm"].item() == pytest.approx(5.0, abs=1e-3) and out["converged_pct"].item() == 0.0
    exact = PoseError(g)
    exact.update(q, truth, q, truth)
    assert exact.compute()["keypoint_mm"].item() < 1e-3 and exact.compute()["converged_pct"].item() == 100.0


def test_an_any_frame_model_trains_on_posed_batches_and_answers_with_the_pose(pincer):
    model = GripperCVAE(str(pincer), pose=True, **TINY)
    sampler = PairSampler(model.gripper, num_points=64, sensor=Sensor(camera=True))
    batch = sampler.sample(16, seeded_generator(0, 2))
    out = model.losses(batch)
    assert {"pose_coarse", "pose_residual", "rmse", "kl"} <= set(out) and torch.isfinite(out["loss"])
    out["loss"].backward()
    head = model.pose_head
    assert head.coarse.head[-1].weight.grad.abs().sum() > 0 and head.residual.head[-1].weight.grad is not None
    with pytest.raises(GripperError, match="set --data.sensor.camera true"):
        model.losses({k: v for k, v in batch.items() if k != "pose"})
    predictor = Predictor(model.eval())
    answer = predictor.predict(batch["points"])
    assert isinstance(answer, Answer) and answer.estimated_pose
    assert answer.joints.shape == (16, 3) and answer.pose.shape == (16, 4, 4)
    # the clouds sit half a metre from the camera: an any-frame model does not refuse them
    refined = predictor.predict(batch["points"], refine=4)
    assert not torch.allclose(refined.pose, answer.pose)
    assert torch.allclose(refined.pose[:, :3, :3] @ refined.pose[:, :3, :3].transpose(1, 2), torch.eye(3), atol=1e-5)
    # the predictor's pose refiner (robust, rigid first steps) from starts 15 degrees and 2 cm off
    start = perturb(batch["pose"], 15.0, 0.02, torch.Generator().manual_seed(0))
    _, pose = predictor.refiner().refine_pose(batch["points"], batch["joints"], start, iterations=8)
    assert rotation_error_deg(pose, batch["pose"]).mean() < 0.1 * rotation_error_deg(start, batch["pose"]).mean()


def test_predict_writes_the_poses_of_an_any_frame_model(pincer, tmp_path, monkeypatch, capsys):
    from gripper_cvae import load_model
    from gripper_cvae.cli.main import main

    monkeypatch.chdir(tmp_path)
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "2", "--model.pose", "true",
                              "--data.sensor.camera", "true", *CSV)]) == 0
    ckpt = str(tmp_path / "outputs/version_0/checkpoints/last.ckpt")
    clouds = PairSampler(load_model(ckpt).gripper, num_points=64, sensor=Sensor(camera=True)).sample(
        5, seeded_generator(0, 3))["points"]
    np.save(tmp_path / "cam.npy", clouds.numpy())
    assert main(["predict", "--ckpt_path", ckpt, "--data.path", "cam.npy", *CSV]) == 0
    expected = Predictor(load_model(ckpt)).predict(clouds)
    assert np.allclose(np.load(tmp_path / "cam.joints.npy"), expected.joints.numpy(), atol=1e-5)
    assert np.allclose(np.load(tmp_path / "cam.poses.npy"), expected.pose.numpy(), atol=1e-5)
    rows = list(csv.reader((tmp_path / "cam.joints.csv").open()))
    assert rows[0][-7:] == ["x", "y", "z", "qw", "qx", "qy", "qz"] and len(rows) == 6
    xyz = np.array([r[-7:-4] for r in rows[1:]], dtype=np.float64)
    assert np.allclose(xyz, expected.pose[:, :3, 3].numpy(), atol=1e-5)
    quaternion = np.array([r[-4:] for r in rows[1:]], dtype=np.float64)
    assert np.allclose(np.linalg.norm(quaternion, axis=1), 1.0, atol=1e-6)
    # a gripper's shipped any-frame model: predict --frame any, without --ckpt_path
    assert main(["predict", "--gripper", str(pincer), "--frame", "any", "--data.path", "cam.npy", *CSV]) == 2
    assert "ships no pretrained 'dense-any-frame' model" in capsys.readouterr().err
    (pincer / "pretrained").mkdir()
    shutil.copy(ckpt, pincer / "pretrained/dense-any-frame.ckpt")
    assert main(["predict", "--gripper", str(pincer), "--frame", "any", "--data.path", "cam.npy", *CSV]) == 0
    assert np.allclose(np.load(tmp_path / "cam.poses.npy"), expected.pose.numpy(), atol=1e-5)
    # with a shipped root-frame model of the same clouds too, that model answers the joints
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "2", *CSV)]) == 0
    root = sorted(tmp_path.glob("outputs/version_*/checkpoints/last.ckpt"))[-1]
    shutil.copy(root, pincer / "pretrained/dense.ckpt")
    paired = Predictor(load_model(ckpt), joint_model=load_model(root)).predict(clouds)
    assert not np.allclose(paired.joints.numpy(), expected.joints.numpy(), atol=1e-3)
    assert main(["predict", "--gripper", str(pincer), "--frame", "any", "--data.path", "cam.npy", *CSV]) == 0
    assert np.allclose(np.load(tmp_path / "cam.joints.npy"), paired.joints.numpy(), atol=1e-5)
    assert np.allclose(np.load(tmp_path / "cam.poses.npy"), paired.pose.numpy(), atol=1e-5)
    assert main(["predict", "--gripper", str(pincer), "--frame", "any", "--joints_ckpt_path", "none",
                 "--data.path", "cam.npy", *CSV]) == 0
    assert np.allclose(np.load(tmp_path / "cam.joints.npy"), expected.joints.numpy(), atol=1e-5)
    # with a view reader shipped too, a camera's view (viewpoint origin) is read by it, a complete cloud is not
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "2", "--seed_everything", "7", *CSV)]) == 0
    reader = sorted(tmp_path.glob("outputs/version_*/checkpoints/last.ckpt"), key=lambda p: p.stat().st_mtime)[-1]
    shutil.copy(reader, pincer / "pretrained/dense-view.ckpt")
    viewed = Predictor(load_model(ckpt), joint_model=load_model(reader), viewpoint="origin").predict(clouds)
    assert not np.allclose(viewed.joints.numpy(), paired.joints.numpy(), atol=1e-3)
    assert main(["predict", "--gripper", str(pincer), "--frame", "any", "--predictor.viewpoint", "origin",
                 "--data.path", "cam.npy", *CSV]) == 0
    assert np.allclose(np.load(tmp_path / "cam.joints.npy"), viewed.joints.numpy(), atol=1e-5)
    assert main(["predict", "--gripper", str(pincer), "--frame", "any", "--data.path", "cam.npy", *CSV]) == 0
    assert np.allclose(np.load(tmp_path / "cam.joints.npy"), paired.joints.numpy(), atol=1e-5)
    # a joint model that cannot read the any-frame model's clouds is refused, naming why
    assert main(["predict", "--ckpt_path", ckpt, "--joints_ckpt_path", ckpt, "--data.path", "cam.npy", *CSV]) == 2
    assert "joint_model must be a root-frame model" in capsys.readouterr().err


def test_a_joint_model_and_pose_hypotheses_are_checked(pincer):
    any_frame = GripperCVAE(str(pincer), pose=True, **TINY).eval()
    root = GripperCVAE(str(pincer), **TINY).eval()
    with pytest.raises(GripperError, match="the model is a root-frame model"):
        Predictor(root, joint_model=root)
    with pytest.raises(GripperError, match="joint_model must be a root-frame model"):
        Predictor(any_frame, joint_model=any_frame)
    with pytest.raises(GripperError, match="joint_model reads 'handprint' clouds, the any-frame model 'dense' ones"):
        Predictor(any_frame, joint_model=GripperCVAE(str(pincer), cloud="handprint", **TINY))
    with pytest.raises(GripperError, match="pose_hypotheses must be >= 1, got 0"):
        Predictor(any_frame, pose_hypotheses=0)


def test_turns_are_uniform_rotations():
    r = turns(4001, seed=3)
    assert torch.allclose(torch.linalg.det(r), torch.ones(4001), atol=1e-5) and torch.equal(turns(5, 3), r[:5])
    # uniform over SO(3): the mean of a uniform rotation matrix is zero, its angle's density (1 - cos) / pi
    assert r[1:].mean(0).abs().max() < 0.05
    angle = rotation_error_deg(r[1:], torch.eye(3).expand(4000, 3, 3))
    assert (angle > 90).float().mean().item() == pytest.approx(0.5 + 1 / np.pi, abs=0.03)


def test_pose_hypotheses_of_many_clouds_are_read_in_bounded_passes(pincer, monkeypatch):
    import gripper_cvae.inference.steps as steps_module

    model = GripperCVAE(str(pincer), pose=True, **TINY).eval()
    points = PairSampler(model.gripper, num_points=64, sensor=Sensor(camera=True)).sample(
        10, seeded_generator(0, 4))["points"]
    whole = Predictor(model, pose_hypotheses=4).predict(points)
    monkeypatch.setattr(steps_module, "POSE_BATCH", 8)  # two clouds' four readings per pass
    chunked = Predictor(model, pose_hypotheses=4).predict(points)
    assert torch.allclose(chunked.pose, whole.pose, atol=1e-5) and torch.allclose(chunked.joints, whole.joints, atol=1e-5)
