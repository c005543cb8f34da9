"""Export of the inference path (ONNX through onnxruntime, and torch.export) against PyTorch."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gripper_cvae import GripperError
from gripper_cvae.cli.main import main
from gripper_cvae.inference import Predictor
from gripper_cvae.inference.export import InferenceGraph, export, onnx_session
from gripper_cvae.model.cvae import GripperCVAE
from tests.helpers import TINY



@pytest.fixture
def model(pincer):
    m = GripperCVAE(str(pincer), **TINY)
    with torch.no_grad():  # BatchNorm statistics that are not the identity, so folding is exercised
        for bn in (x for x in m.modules() if isinstance(x, torch.nn.BatchNorm1d)):
            bn.running_mean.uniform_(-0.5, 0.5)
            bn.running_var.uniform_(0.5, 2.0)
    return m.eval()


def clouds(model, batch=7):
    """Clouds of the model's gripper at random configurations (the model refuses clouds unlike them)."""
    from gripper_cvae.data.sampling import PairSampler, seeded_generator

    return PairSampler(model.gripper, num_points=64).sample(batch, seeded_generator(1))["points"]


def test_onnx_matches_pytorch_at_any_batch_size(model, tmp_path):
    path = export(model, tmp_path / "m.onnx")
    session = onnx_session(path)
    for batch in (1, 7):
        x = clouds(model, batch)
        out, pose = session.run(None, {"points": x.numpy()})  # every model answers the pose: here the identity
        assert out.shape == (batch, 3) and np.array_equal(pose, np.broadcast_to(np.eye(4), (batch, 4, 4)))
        assert np.abs(out - Predictor(model).predict(x).joints.numpy()).max() < 1e-5


def test_latent_input_and_torch_export_match_pytorch(model, tmp_path):
    x, z = clouds(model), torch.randn(7, 4, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        k = model.kinematics
        expected = k.denormalise(model.decode(model.decoder_points(model.normalise_points(x)), z)).clamp(k.lower,
                                                                                                          k.upper)
        joints, pose = InferenceGraph(model, latent=True)(x, z)
        assert torch.allclose(joints, expected, atol=1e-6) and torch.equal(pose, torch.eye(4).expand(7, 4, 4))
    session = onnx_session(export(model, tmp_path / "mz.onnx", latent=True))
    assert np.abs(session.run(None, {"points": x.numpy(), "z": z.numpy()})[0] - expected.numpy()).max() < 1e-5
    program = torch.export.load(export(model, tmp_path / "m.pt2", "torch-export"))
    assert (program.module()(x)[0] - Predictor(model).predict(x).joints).abs().max() < 1e-5
    with pytest.raises(GripperError, match="export format must be one of"):
        export(model, tmp_path / "m.tflite", "tflite")


def test_an_any_frame_model_exports_its_pose_too(pincer, tmp_path):
    from gripper_cvae.data.sampling import PairSampler, seeded_generator
    from gripper_cvae.data.sensor import Sensor

    model = GripperCVAE(str(pincer), pose=True, **TINY).eval()
    x = PairSampler(model.gripper, num_points=64, sensor=Sensor(camera=True)).sample(5, seeded_generator(1))["points"]
    expected = Predictor(model, pose_hypotheses=1).predict(x)  # the exported graph: one reading of the cloud
    joints, pose = onnx_session(export(model, tmp_path / "pose.onnx")).run(None, {"points": x.numpy()})
    assert np.abs(joints - expected.joints.numpy()).max() < 1e-5 and np.abs(pose - expected.pose.numpy()).max() < 1e-5


def test_export_command_writes_a_runnable_file(model, tmp_path, capsys):
    import lightning as L

    ckpt = tmp_path / "m.ckpt"
    trainer = L.Trainer(max_steps=0, logger=False, enable_checkpointing=False, enable_progress_bar=False)
    trainer.strategy.connect(model)
    trainer.save_checkpoint(ckpt)
    assert main(["export", "--ckpt_path", str(ckpt), "--format", "onnx", "-o", str(tmp_path / "cli.onnx")]) == 0
    assert "points (B, N, 3) metres -> joints (B, J) radians" in capsys.readouterr().out
    x = clouds(model, 2)
    out = onnx_session(tmp_path / "cli.onnx").run(None, {"points": x.numpy()})[0]
    assert np.abs(out - Predictor(model).predict(x).joints.numpy()).max() < 1e-5
    assert main(["export", "--ckpt_path", str(tmp_path / "missing.ckpt")]) == 2
    assert "checkpoint file not found" in capsys.readouterr().err
