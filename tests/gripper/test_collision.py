"""The paper's keypoint self-collision filter."""

from __future__ import annotations

import pytest
import torch

from gripper_cvae import load_gripper
from gripper_cvae.data.sampling import PairSampler
from gripper_cvae.gripper.collision import SelfCollision


@pytest.fixture(scope="module")
def allegro():
    return load_gripper("allegro")


def test_open_hand_is_free(allegro):
    col = SelfCollision(allegro)
    kp = allegro.keypoints_of(allegro.q_zero[None])
    assert col(kp).item() == 0.0 and col.free(kp).item()


def test_index_and_middle_folded_into_each_other_collide(allegro):
    col = SelfCollision(allegro)
    q = allegro.q_zero.clone()
    q[0], q[4] = -0.47, 0.47  # index and middle spread towards each other ...
    q[1] = q[5] = 1.2  # ... and flexed
    kp = allegro.keypoints_of(q[None])
    assert col(kp).item() > 0 and not col.free(kp).item()
    q[0], q[4] = 0.47, -0.47  # spread apart: free again
    assert col.free(allegro.keypoints_of(q[None])).item()


def test_cost_is_the_papers_sum_of_each_pairs_shortfall(allegro):
    """Keypoints laid out by hand, 1 m apart on a line, then a few moved: the cost is the sum over
    the tested pairs of (0.025 m - distance), the built-in Allegro's delta, where that is positive."""
    col = SelfCollision(allegro)
    names = allegro.cloud_links
    kp = (torch.arange(len(names), dtype=torch.float32)[:, None] * torch.tensor([1.0, 0.0, 0.0]))[None].repeat(3, 1, 1)
    index_tip, middle_tip, ring_tip = (names.index(f"link_{n}.0_tip") for n in (3, 7, 11))
    kp[0, middle_tip] = kp[0, index_tip] + torch.tensor([0.0, 0.010, 0.0])  # 15 mm inside the margin
    kp[0, ring_tip] = kp[0, middle_tip] + torch.tensor([0.0, 0.0, 0.020])  # 5 mm inside; 22.4 mm from the index tip
    kp[1, middle_tip] = kp[1, index_tip] + torch.tensor([0.0, 0.030, 0.0])  # outside the margin
    kp[2, names.index("link_3.0")] = kp[2, index_tip]  # a link and its own tip: never a pair
    index_to_ring = (0.010 ** 2 + 0.020 ** 2) ** 0.5
    expected = torch.tensor([0.015 + 0.005 + (0.025 - index_to_ring), 0.0, 0.0])
    assert torch.allclose(col(kp), expected, atol=1e-6)
    assert col.free(kp).tolist() == [False, True, True]


def test_neighbours_on_the_chain_are_not_tested(allegro):
    col = SelfCollision(allegro)
    pairs = {frozenset((allegro.cloud_links[i], allegro.cloud_links[j])) for i, j in col.pairs.tolist()}
    assert frozenset(("link_1.0", "link_2.0")) not in pairs  # parent and child
    assert frozenset(("link_3.0", "link_3.0_tip")) not in pairs  # rigidly attached tip
    assert frozenset(("link_0.0", "link_4.0")) not in pairs  # finger bases on the palm
    assert frozenset(("link_3.0_tip", "link_7.0_tip")) in pairs


def test_acceptance_rate_on_uniform_configurations(allegro):
    # the paper's filter with delta = 0.025 m keeps about three quarters of uniform Allegro configurations
    rate = PairSampler(allegro).acceptance_rate(10_000)
    assert 0.6 < rate < 0.9


def test_pair_override_disables_a_pair(tmp_path):
    from tests.helpers import write_gripper

    manifest = ("model: {urdf: pincer.urdf}\ncollision:\n  delta: 0.02\n"
                "  pairs:\n    - {links: [left_dist, right_dist], delta: 0.0}\n")
    g = load_gripper(write_gripper(tmp_path / "g", manifest=manifest))
    names = {frozenset((g.cloud_links[i], g.cloud_links[j])) for i, j in SelfCollision(g).pairs.tolist()}
    assert frozenset(("left_dist", "right_dist")) not in names
    assert frozenset(("left_dist", "right_prox")) in names
