"""``Predictor``: the pipeline it assembles from a model's capabilities and the options, and the one
``Answer`` every call returns, on the toy pincer."""

from __future__ import annotations

import pytest
import torch

from gripper_cvae import GripperError
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.inference import Answer, Predictor
from gripper_cvae.inference.predictor import FIT_MARGIN
from gripper_cvae.model.cvae import GripperCVAE
from tests.helpers import TINY


@pytest.fixture
def root(pincer):
    return Predictor(GripperCVAE(str(pincer), **TINY).eval())


@pytest.fixture
def any_frame(pincer):
    return GripperCVAE(str(pincer), pose=True, **TINY).eval()


def test_the_pipeline_follows_the_models_capabilities_and_the_options(root, any_frame):
    assert root.pipeline().names == ["check_input", "read", "decode", "fit_score", "fit_check"]
    assert root.pipeline(8, select=True, refine=2, fit=False).names == ["check_input", "read", "decode", "select",
                                                                         "refine"]
    posed = Predictor(any_frame)
    assert posed.pipeline(refine=3).names == ["check_input", "pose_hypotheses", "decode", "refine_pose", "fit_score",
                                              "fit_check"]
    paired = Predictor(any_frame, joint_model=root.model)
    assert paired.pipeline(fit=False).names == ["check_input", "pose_hypotheses", "read", "decode"]
    assert paired.pipeline().steps[2].model is root.model  # the joint model reads the cloud in the estimated frame
    with pytest.raises(GripperError, match="refine needs one answer per cloud"):
        root.pipeline(4, refine=2)


def test_every_call_returns_one_answer_with_the_pose_and_the_fit(root):
    g = root.model.gripper
    batch = PairSampler(g, num_points=64).sample(5, seeded_generator(0, 8))
    answer = root.predict(batch["points"])
    assert isinstance(answer, Answer) and answer.joints.shape == (5, 3) and len(answer) == 5
    assert torch.equal(answer.pose, torch.eye(4).expand(5, 4, 4)) and not answer.estimated_pose
    assert answer.hand is None and answer.score.shape == (5,) and answer.fit_limit == root.model.fit_limit_mm
    assert answer.clamped.shape == (3,) and answer.dropped.tolist() == [0] * 5 and answer.counts.tolist() == [64] * 5
    assert answer.poor_fit.dtype == torch.bool
    # K samples: one answer per sample, no fit score for them
    samples = root.predict(batch["points"], 4, torch.Generator().manual_seed(0))
    assert samples.joints.shape == (5, 4, 3) and samples.score is None and samples.poor_fit is None
    # the hand's frames in the cloud's frame: the FK frames, the pose being the identity
    assert torch.allclose(answer.link_frames(g, 2), g.cloud_frames(answer.joints[2:3])[0])


def test_the_fit_limit_is_measured_once_on_its_own_clouds_and_kept(root, monkeypatch):
    assert root.model.fit_limit_mm is None
    limit = root.fit_limit()
    scores = root.predict(root.own_clouds(128)).score
    # FIT_MARGIN times the 99% quantile of those clouds: one or two of the 128 above the quantile, none near the limit
    assert (scores > limit / FIT_MARGIN + 1e-6).sum() <= 2 and scores.max() < limit / 2
    monkeypatch.setattr(root, "own_clouds", lambda n: pytest.fail("measured again"))
    assert root.model.fit_limit_mm == limit and root.fit_limit() == limit  # kept on the model


def test_a_predict_step_answers_with_its_options_and_strict_refuses_poor_fits(root):
    g = root.model.gripper
    batch = PairSampler(g, num_points=64).sample(4, seeded_generator(0, 9))
    step = Predictor(root.model, select_of=3)({"points": batch["points"]}, batch_idx=2)
    expected = root.predict(batch["points"], 3, torch.Generator().manual_seed(2), select=True)
    assert torch.equal(step.joints, expected.joints) and step.score is not None
    root.model.fit_limit_mm = 1e-6  # nothing fits this closely
    flagged = Predictor(root.model)({"points": batch["points"]}, 0)
    assert flagged.poor_fit.all()
    with pytest.raises(GripperError, match=r"predict batch 5: cloud 0 \(and 3 more\)"):
        Predictor(root.model, strict=True)({"points": batch["points"]}, 5)


def test_an_any_frame_answer_carries_the_pose_it_read(any_frame):
    predictor = Predictor(any_frame, pose_hypotheses=2)
    cam = PairSampler(any_frame.gripper, num_points=64, sensor=Sensor(camera=True)).sample(3, seeded_generator(0, 1))
    answer = predictor.predict(cam["points"])
    assert answer.estimated_pose and answer.pose.shape == (3, 4, 4) and not torch.allclose(answer.pose, torch.eye(4))
    # the answered hand's frames sit where the pose puts the FK frames
    frames = answer.link_frames(any_frame.gripper, 1)
    fk = any_frame.gripper.cloud_frames(answer.joints[1:2])[0]
    assert torch.allclose(frames[:, :, 3], fk[:, :, 3] @ answer.pose[1, :3, :3].T + answer.pose[1, :3, 3], atol=1e-6)
    assert torch.allclose(answer.to_root_frame(answer.to_cloud_frame(cam["points"])), cam["points"], atol=1e-6)


def test_bad_options_are_refused(root):
    with pytest.raises(GripperError, match="select_of and refine_steps must be >= 0"):
        Predictor(root.model, select_of=-1)
    with pytest.raises(GripperError, match="num_samples must be >= 1"):
        root.pipeline(0)
