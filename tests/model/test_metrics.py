"""Metrics: the torchmetrics classes agree with their functional twins and with hand computations."""

from __future__ import annotations

import pytest
import torch

from gripper_cvae import load_gripper
from gripper_cvae.model.metrics import CartesianError, JointError, cartesian_error, joint_error


def test_joint_error_against_hand_computation():
    lower, upper = torch.tensor([0.0, -1.0]), torch.tensor([1.0, 1.0])
    pred = torch.tensor([[0.5, 0.0], [0.2, 0.4], [0.0, -0.2]])
    target = torch.tensor([[0.4, 0.2], [0.2, 0.0], [0.1, 0.0]])
    m = JointError(lower, upper, {"first": [0], "second": [1]})
    m.update(pred[:2], target[:2])
    m.update(pred[2:], target[2:])  # accumulates across batches
    out = m.compute()
    per_sample = torch.tensor([0.15, 0.2, 0.15])
    assert out["rad"].item() == pytest.approx(per_sample.mean().item())
    assert out["rad_std"].item() == pytest.approx(per_sample.std(unbiased=False).item(), abs=1e-6)
    assert out["first_rad"].item() == pytest.approx(0.2 / 3)
    assert out["second_rad"].item() == pytest.approx(0.8 / 3)
    # % of range: joint 0 range 1, joint 1 range 2
    assert out["pct"].item() == pytest.approx(100 * ((0.1 + 0.0 + 0.1) / 1 + (0.2 + 0.4 + 0.2) / 2) / 6)
    assert torch.allclose(joint_error(pred, target), per_sample)


def test_best_of_k_picks_the_lowest_error_candidate():
    target = torch.zeros(2, 2)
    cands = torch.tensor([[[0.5, 0.5], [0.1, 0.1], [0.3, 0.0]],
                          [[0.0, 0.2], [0.9, 0.9], [0.4, 0.4]]])
    m = JointError(torch.zeros(2), torch.ones(2))
    m.update(cands, target)
    assert m.compute()["rad"].item() == pytest.approx((0.1 + 0.1) / 2)


@pytest.fixture(scope="module")
def allegro():
    return load_gripper("allegro")


def test_cartesian_error_is_zero_for_perfect_predictions(allegro):
    q = allegro.kinematics.denormalise(torch.rand(16, 16, generator=torch.Generator().manual_seed(0)))
    m = CartesianError(allegro)
    m.update(q, q)
    assert m.compute()["mm"].item() == pytest.approx(0.0, abs=1e-4)


def test_cartesian_error_in_millimetres_and_percent(allegro):
    q = allegro.q_zero[None].repeat(4, 1)
    moved = q.clone()
    moved[:, 3] += 0.1  # index distal joint: only the keypoints of link_3.0 and its tip move
    moving = [allegro.cloud_links.index("link_3.0"), allegro.cloud_links.index("link_3.0_tip")]
    m = CartesianError(allegro, {"index_tip": moving})
    m.update(moved, q)
    out = m.compute()
    expected = cartesian_error(allegro.keypoints_of(moved), allegro.keypoints_of(q), moving)
    assert out["index_tip_mm"].item() == pytest.approx(expected[0].item() * 1000, rel=1e-4)
    assert 0.5 < out["index_tip_mm"].item() < 5.0  # levers of a few cm turned by 0.1 rad
    assert out["mm"].item() == pytest.approx(out["index_tip_mm"].item() * 2 / len(allegro.cloud_links), rel=1e-3)
    extent = m._scale[0].item()
    assert 0.1 < extent < 0.4  # the largest keypoint displacement of a hand, in metres
    assert out["pct"].item() == pytest.approx(100 * out["mm"].item() / 1000 / extent, rel=1e-3)
