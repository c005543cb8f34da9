"""Metrics: the torchmetrics classes and their functional twins, each against hand computations or
an independent reading of the URDF."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import yourdfpy

from gripper_cvae import load_gripper
from gripper_cvae.model.metrics import CartesianError, JointError, cartesian_error, joint_error, keypoint_reach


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
    assert torch.allclose(joint_error(pred, target), per_sample)  # the functional twin, against the same hand values


def test_best_of_k_picks_the_lowest_error_candidate():
    target = torch.zeros(2, 2)
    cands = torch.tensor([[[0.5, 0.5], [0.1, 0.1], [0.3, 0.0]],
                          [[0.0, 0.2], [0.9, 0.9], [0.4, 0.4]]])
    m = JointError(torch.zeros(2), torch.ones(2))
    m.update(cands, target)
    assert m.compute()["rad"].item() == pytest.approx((0.1 + 0.1) / 2)


def functional_error_mm(gripper, pred, target, links) -> float:
    """The functional twin's mean Cartesian error over ``links``, mm (its first cloud)."""
    return 1000 * cartesian_error(gripper.keypoints_of(pred), gripper.keypoints_of(target), links)[0].item()


@pytest.fixture(scope="module")
def allegro():
    return load_gripper("allegro")


def test_cartesian_error_is_zero_for_perfect_predictions(allegro):
    q = allegro.kinematics.denormalise(torch.rand(16, 16, generator=torch.Generator().manual_seed(0)))
    m = CartesianError(allegro)
    m.update(q, q)
    assert m.compute()["mm"].item() == pytest.approx(0.0, abs=1e-4)


def test_cartesian_error_in_millimetres_is_a_mean_over_the_keypoints_that_move(allegro):
    q = allegro.q_zero[None].repeat(4, 1)
    moved = q.clone()
    moved[:, 3] += 0.1  # index distal joint: only the keypoints of link_3.0 and its tip move
    moving = [allegro.cloud_links.index("link_3.0"), allegro.cloud_links.index("link_3.0_tip")]
    m = CartesianError(allegro, {"index_tip": moving})
    m.update(moved, q)
    out = m.compute()
    # the reference from the URDF as yourdfpy reads it, not from our FK: each keypoint turns about
    # the joint's axis (through link_3.0's origin), so it moves a chord 2 rho sin(0.1 / 2), rho its
    # distance from the axis
    urdf = yourdfpy.URDF.load(str(allegro.urdf_path), load_meshes=False, build_scene_graph=True)
    axis = np.asarray(urdf.joint_map[allegro.kinematics.joint_names[3]].axis, dtype=float)
    chords = []
    for i in moving:
        to_joint_child = urdf.get_transform(allegro.cloud_links[i], "link_3.0")
        p = to_joint_child[:3, :3] @ allegro.keypoints_local[i].double().numpy() + to_joint_child[:3, 3]
        chords.append(2 * np.linalg.norm(p - (p @ axis) * axis) * math.sin(0.05))
    assert out["index_tip_mm"].item() == pytest.approx(1000 * np.mean(chords), rel=1e-4)
    assert functional_error_mm(allegro, moved, q, moving) == pytest.approx(1000 * np.mean(chords), rel=1e-4)
    # the palm and the three finger bases, whose keypoints sit on their joints' axes, never move
    still = {n for n, r in zip(allegro.cloud_links, keypoint_reach(allegro)) if r < 1e-4}
    assert still == {"base_link", "link_0.0", "link_4.0", "link_8.0"}
    n_moving = len(allegro.cloud_links) - len(still)
    assert out["mm"].item() == pytest.approx(out["index_tip_mm"].item() * 2 / n_moving, rel=1e-3)


HINGES = """<?xml version="1.0"?>
<robot name="hinges">
  <link name="palm"><visual><geometry><box size="0.1 0.02 0.04"/></geometry></visual></link>
  <link name="a"><visual><origin xyz="0 0 0.03"/><geometry><box size="0.01 0.01 0.01"/></geometry></visual></link>
  <link name="b"><visual><origin xyz="0 0 0.03"/><geometry><box size="0.01 0.01 0.01"/></geometry></visual></link>
  <joint name="ja" type="revolute"><parent link="palm"/><child link="a"/><origin xyz="-0.03 0 0.05"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="1.5707963267948966" effort="1" velocity="1"/></joint>
  <joint name="jb" type="revolute"><parent link="palm"/><child link="b"/><origin xyz="0.03 0 0.05"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="1.0471975511965976" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.fixture
def hinges(tmp_path):
    """Two one-link fingers: keypoints 3 cm from their hinges, ranges pi/2 and pi/3 (reach = their chords)."""
    from tests.helpers import MANIFEST, write_gripper

    return load_gripper(write_gripper(tmp_path / "hinges", MANIFEST, HINGES), log=lambda *_: None)


def test_keypoint_reach_is_the_chord_of_each_keypoints_arc(hinges):
    reach = keypoint_reach(hinges)
    a, b, palm = (hinges.cloud_links.index(n) for n in ("a", "b", "palm"))
    assert reach[a].item() == pytest.approx(2 * 0.03 * math.sin(math.pi / 4), rel=1e-5)
    assert reach[b].item() == pytest.approx(2 * 0.03 * math.sin(math.pi / 6), rel=1e-5)
    assert reach[palm].item() == pytest.approx(0.0, abs=1e-7)


def test_cartesian_percent_divides_each_keypoint_by_its_own_reach(hinges):
    q = torch.tensor([[0.5, 0.5]])
    pred = q + torch.tensor([[0.2, 0.0]])  # only hinge a is off: its keypoint moves a 0.2 rad chord
    m = CartesianError(hinges)
    m.update(pred, q)
    out = m.compute()
    err_a = 2 * 0.03 * math.sin(0.1)
    # the palm is left out: the mean is over a and b only
    assert out["mm"].item() == pytest.approx(1000 * err_a / 2, rel=1e-4)
    # a mean of per-keypoint ratios, each over its own reach (not the mean error over one scale)
    assert out["pct"].item() == pytest.approx(100 * (err_a / (0.06 * math.sin(math.pi / 4)) + 0.0) / 2, rel=1e-4)


def test_lowest_error_per_batch_follows_the_stream_across_updates():
    m = JointError(torch.zeros(1), torch.full((1,), 2.0), batch=5)
    errors = torch.tensor([0.9, 0.4, 0.7, 0.8, 0.6, 0.5, 0.3])  # batches [0.9 0.4 0.7 0.8 0.6] and [0.5 0.3]
    m.update(errors[:3, None], torch.zeros(3, 1))  # updates that do not line up with the batches
    m.update(errors[3:, None], torch.zeros(4, 1))
    out = m.compute()
    assert out["batchmin_rad"].item() == pytest.approx((0.4 + 0.3) / 2)
    assert out["batchmin_rad_std"].item() == pytest.approx(0.05, abs=1e-6)
    assert out["batchmin_pct"].item() == pytest.approx(100 * (0.4 + 0.3) / 2 / 2.0)
    assert out["rad"].item() == pytest.approx(errors.mean().item())
