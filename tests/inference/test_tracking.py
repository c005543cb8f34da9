"""Tracking a stream: each frame from the last answer, a lost track answered in full again."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from gripper_cvae import GripperError, Predictor, load_model
from gripper_cvae.cli.main import main
from gripper_cvae.data.sampling import PairSampler
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.evaluation.sequences import moving_hand
from gripper_cvae.inference import Tracker
from gripper_cvae.model.pose import rotation_error_deg, translation_error_mm
from gripper_cvae.model.pretrained import pretrained_checkpoint
from tests.helpers import CSV

FRAMES, JUMP = 30, 15
MEASURED = {"rotation": 0.30, "translation": 0.48, "joints": 0.0493}
"""The tracked sequence's worst frame (degrees, mm, rad; `pytest tests/inference/test_tracking.py -s -k jump`, an
Intel Xeon with AVX-512, 2026-12-19): its bars are 1.3x these."""


@pytest.fixture(scope="module")
def pair() -> Predictor:
    """The shipped Allegro any-frame pair, on complete clouds in a camera's frame (what it reads well)."""
    return Predictor(load_model(pretrained_checkpoint("allegro", "dense", "any")),
                     joint_model=load_model(pretrained_checkpoint("allegro", "dense")))


@pytest.fixture(scope="module")
def jump(pair) -> dict[str, torch.Tensor]:
    """30 frames at 30 Hz, the hand turned by a further 90 degrees from frame 15 on."""
    sampler = PairSampler(pair.model.gripper, *pair.model.cloud_spec, sensor=Sensor(camera=True))
    return moving_hand(sampler, frames=FRAMES, waypoints=2, jump_at=JUMP, seed=1)


def test_a_track_follows_the_hand_and_is_answered_in_full_again_after_a_jump(pair, jump):
    tracker = Tracker(pair, refine=8)
    with torch.no_grad():
        answer = tracker(jump["points"])
    # the jump loses the track and that frame alone is answered in full; every other one follows the last
    assert tracker.lost == [JUMP]
    assert answer.tracked.tolist() == [False] + [True] * (JUMP - 1) + [False] + [True] * (FRAMES - JUMP - 1)
    rotation = rotation_error_deg(answer.pose, jump["pose"])
    translation = translation_error_mm(answer.pose, jump["pose"])
    joints = (answer.joints - jump["joints"]).abs().mean(-1)
    with torch.no_grad():
        alone = pair.predict(jump["points"], refine=8)
    print(f"tracked: rotation at most {rotation.max():.2f} degrees, mean {rotation.mean():.3f}; translation at most "
          f"{translation.max():.2f} mm; joints at most {joints.max():.4f} rad, mean {joints.mean():.4f}; each frame "
          f"in full: rotation mean {rotation_error_deg(alone.pose, jump['pose']).mean():.3f}, joints mean "
          f"{(alone.joints - jump['joints']).abs().mean():.4f}")
    # every frame, the jump's and the ones after it included, lies on the hand, the fingers closing in a second
    assert rotation.max() < MEASURED["rotation"] * 1.3 and translation.max() < MEASURED["translation"] * 1.3
    assert joints.max() < MEASURED["joints"] * 1.3
    # and about as close as answering each frame in full (8 steps) where a tracked frame takes 5
    assert joints.mean() < 1.3 * (alone.joints - jump["joints"]).abs().mean()
    assert rotation.mean() < 1.3 * rotation_error_deg(alone.pose, jump["pose"]).mean()


def test_a_tracked_frame_starts_at_the_last_answer(pair, jump):
    tracker = Tracker(pair)
    with torch.no_grad():
        answer = tracker(jump["points"][:2])
    pose, joints = tracker.start()
    assert torch.equal(pose, answer.pose[1:]) and torch.equal(joints, answer.joints[1:])
    # the shipped pair has a hand mask: it weights the tracked frame's refinement too
    assert tracker.pipeline().names == ["check_input", "warm_start", "hand_mask", "refine_pose", "fit_score",
                                        "fit_check"]
    tracker.reset()
    with pytest.raises(GripperError, match="answered no frame yet"):
        tracker.start()


def test_a_root_frame_model_tracks_the_joints_alone(pincer):
    from gripper_cvae.model import GripperCVAE

    predictor = Predictor(GripperCVAE(str(pincer), point_widths=(8, 16), joint_widths=(8,), decoder_widths=(16,),
                                      latent_dim=4).eval())
    tracker = Tracker(predictor, steps=2)
    answer = tracker(predictor.own_clouds(1).repeat(3, 1, 1))
    assert not answer.estimated_pose and answer.tracked.tolist() == [False, True, True]
    assert tracker.pipeline().names == ["check_input", "warm_start", "refine", "fit_score", "fit_check"]


def test_bad_tracker_options_are_refused(pair):
    with pytest.raises(GripperError, match="steps >= 1"):
        Tracker(pair, steps=0)
    with pytest.raises(GripperError, match="lost_mm must be a positive distance"):
        Tracker(pair, lost_mm=-1.0)


def test_predict_track_writes_which_frames_were_tracked(pair, jump, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    np.save(tmp_path / "stream.npy", jump["points"].numpy())
    assert main(["predict", "--frame", "any", "--data.path", "stream.npy", "--predictor.track", "true",
                 "--predictor.refine_steps", "8", *CSV]) == 0
    rows = list(csv.DictReader((tmp_path / "stream.joints.csv").open()))
    assert [r["track"] for r in rows] == ["first"] + ["tracked"] * (JUMP - 1) + ["reinitialised"] + \
        ["tracked"] * (FRAMES - JUMP - 1)
    assert f"tracked {FRAMES - 2} of {FRAMES} frames" in capsys.readouterr().out
    # the same answers as the Python API's tracker
    with torch.no_grad():
        answer = Tracker(pair, refine=8)(jump["points"])
    assert np.allclose(np.load(tmp_path / "stream.joints.npy"), answer.joints.numpy(), atol=1e-4)


def test_view_records_the_track_over_time(jump, tmp_path, monkeypatch):
    from gripper_cvae.viewer import read_recording

    monkeypatch.chdir(tmp_path)
    np.save(tmp_path / "stream.npy", jump["points"].numpy())
    assert main(["view", "stream.npy", "--frame", "any", "--predictor.track", "true", "--rerun", "stream.rrd"]) == 0
    batches = read_recording(tmp_path / "stream.rrd")["/tracked"]
    frames = [i for b in batches for i in b.column("cloud").to_pylist()]
    column = next(n for n in batches[0].schema.names if n.startswith("Scalars:"))
    tracked = [v[0] for b in batches for v in b.column(column).to_pylist()]
    assert [t for _, t in sorted(zip(frames, tracked))] == [0.0] + [1.0] * (JUMP - 1) + [0.0] + \
        [1.0] * (FRAMES - JUMP - 1)
    # a stream is answered for a recording: without --rerun the option is refused, named
    assert main(["view", "stream.npy", "--frame", "any", "--predictor.track", "true"]) == 2
