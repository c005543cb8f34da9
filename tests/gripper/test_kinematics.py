"""Batched FK against yourdfpy (and pytorch-kinematics) for every built-in gripper."""

from __future__ import annotations

import numpy as np
import pytest
import pytorch_kinematics as pk
import torch
import yourdfpy

from gripper_cvae import load_gripper
from gripper_cvae.gripper.meshes import _declare_prefixes
from gripper_cvae.gripper.registry import discover


@pytest.fixture(scope="module", params=sorted(discover()))
def gripper(request):
    return load_gripper(request.param)


def test_fk_matches_yourdfpy(gripper):
    k = gripper.kinematics
    ref = yourdfpy.URDF.load(str(gripper.urdf_path), build_scene_graph=True, load_meshes=False)
    q = k.denormalise(torch.rand(8, k.num_joints, generator=torch.Generator().manual_seed(1)))
    poses = k(q)
    assert poses.shape == (8, len(k.link_names), 4, 4)
    root = k.link_names[0]
    # yourdfpy applies <mimic> itself but not a mimic of a mimic (it takes 0 + offset; the
    # Inspire's thumb IP follows its MCP, which follows CMC pitch): links below such a joint
    # are checked against pytorch-kinematics only (the next test)
    joints = {j.child: j for j in ref.robot.joints}
    chained = {j.child for j in ref.robot.joints
               if j.mimic is not None and ref.joint_map[j.mimic.joint].mimic is not None}

    def below_chained(link):
        while link in joints:
            if link in chained:
                return True
            link = joints[link].parent
        return False

    compared = [i for i, link in enumerate(k.link_names) if not below_chained(link)]
    assert len(compared) > len(k.link_names) // 2
    worst = 0.0
    for b in range(len(q)):
        cfg = {name: 0.0 for name in ref.actuated_joint_names}
        cfg.update(gripper.manifest.joints.fixed)
        cfg.update(dict(zip(k.joint_names, q[b].tolist())))
        ref.update_cfg(cfg)
        for i in compared:
            worst = max(worst, np.abs(ref.get_transform(k.link_names[i], root) - poses[b, i].double().numpy()).max())
    assert worst < 1e-5


def test_fk_matches_pytorch_kinematics_on_the_full_joint_vector(gripper):
    k = gripper.kinematics
    # with the placeholder namespaces our loader adds (the 2F-85's <drake:...> elements)
    chain = pk.build_chain_from_urdf(_declare_prefixes(gripper.urdf_path.read_bytes()))
    q = k.denormalise(torch.rand(16, k.num_joints, generator=torch.Generator().manual_seed(2)))
    # pytorch-kinematics ignores <mimic>: give it our expansion of every movable joint
    full = k.link_joint_values(q)  # (B, L) one value per link's joint
    child_of = {}
    for link in chain.get_frame_names(exclude_fixed=False):
        frame = chain.find_frame(link)
        if frame.joint.joint_type != "fixed":
            child_of[frame.joint.name] = link
    th = torch.stack([full[:, k.link_names.index(child_of[name])] for name in chain.get_joint_parameter_names()], 1)
    ref = chain.forward_kinematics(th)
    ours = k(q)
    for i, link in enumerate(k.link_names):
        assert torch.allclose(ref[link].get_matrix(), ours[:, i], atol=1e-5)


def test_normalisation_round_trip(gripper):
    k = gripper.kinematics
    u = torch.rand(32, k.num_joints, generator=torch.Generator().manual_seed(3))
    q = k.denormalise(u)
    assert torch.all(q >= k.lower) and torch.all(q <= k.upper)
    assert torch.allclose(k.normalise(q), u, atol=1e-6)
    assert torch.allclose(k.normalise(k.lower[None]), torch.zeros(1, k.num_joints))
    assert torch.allclose(k.normalise(k.upper[None]), torch.ones(1, k.num_joints))


def test_mimic_joints_are_expanded(pincer):
    g = load_gripper(pincer)
    k = g.kinematics
    q = torch.tensor([[0.2, 0.8, -0.1]])  # left_base, left_tip, right_base
    rot = k.frames(q)[..., :3]
    dist = k.link_names.index("right_dist")
    prox = k.link_names.index("right_prox")
    rel = rot[0, prox].T @ rot[0, dist]  # right_tip = 0.5 * left_tip + 0.1 = 0.5 rad about -x
    assert torch.acos(rel[1, 1]).item() == pytest.approx(0.5, abs=1e-5)


def test_keypoints_shape_and_units(gripper):
    q = gripper.q_zero[None].repeat(3, 1)
    kp = gripper.keypoints_of(q)
    assert kp.shape == (3, len(gripper.cloud_links), 3)
    # metres: every built-in hand reaches 5-50 cm from its root (in cm or mm it would read 5-500)
    assert 0.05 < kp.norm(dim=-1).max() < 0.5


def _central_difference(k, q, links, h=1e-6):
    """``(B, L', J, 3, 4)`` numerical derivatives of the frames, in float64."""
    k64 = k.double()
    cols = []
    for j in range(q.shape[1]):
        e = torch.zeros_like(q)
        e[:, j] = h
        cols.append((k64.frames(q + e, links) - k64.frames(q - e, links)) / (2 * h))
    k.float()
    return torch.stack(cols, dim=2)


def test_frame_derivatives_match_finite_differences(gripper):
    k = gripper.kinematics
    q = k.denormalise(torch.rand(4, k.num_joints, generator=torch.Generator().manual_seed(0)))
    links = gripper.cloud_link_index
    frames, d = k.frame_derivatives(q, links)
    assert d.shape == (4, len(links), k.num_joints, 3, 4)
    assert torch.allclose(frames, k.frames(q, links), atol=1e-6)
    assert torch.allclose(d.double(), _central_difference(k, q.double(), links), atol=1e-4)


def test_frame_derivatives_with_mimic_and_prismatic_joints(tmp_path):
    from tests.helpers import pincer_urdf, write_gripper  # a prismatic right base, a mimicking right tip
    urdf = pincer_urdf().replace('name="right_base" type="revolute"', 'name="right_base" type="prismatic"')
    k = load_gripper(write_gripper(tmp_path / "slider", urdf=urdf)).kinematics
    q = torch.tensor([[0.2, 0.8, 0.01], [-0.1, 0.3, 0.05]])
    _, d = k.frame_derivatives(q)
    numeric = _central_difference(k, q.double(), None)
    assert numeric.abs().amax() > 0.1  # the joints move the links: a real comparison
    assert torch.allclose(d.double(), numeric, atol=1e-4)
