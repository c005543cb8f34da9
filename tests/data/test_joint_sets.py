"""External joint files: MultiDex .pt, .csv and .npy, written here in those formats."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gripper_cvae import load_gripper
from gripper_cvae.data.joint_sets import load_joint_set
from gripper_cvae.grasps.joint_map import chain_joint_order
from gripper_cvae.grasps.layouts import POSE_VALUES
from gripper_cvae.errors import GripperError
from gripper_cvae.gripper.collision import SelfCollision


@pytest.fixture
def gripper(pincer):
    return load_gripper(pincer, log=lambda *_: None)


def uniform(gripper, n, seed=0):
    k = gripper.kinematics
    return k.denormalise(torch.rand(n, k.num_joints, generator=torch.Generator().manual_seed(seed)))


def write_multidex(path, joints, robots=None, objects=None):
    """GenDexGrasp's layout: {'info': ..., 'metadata': [(qpos, object_name, robot_name), ...]}."""
    pose = torch.cat([torch.tensor([0.1, -0.2, 0.3]), torch.tensor([1.0, 0, 0, 0, 1.0, 0])])  # translation, rot6d
    robots = robots or ["pincer"] * len(joints)
    objects = objects or [f"object_{i % 3}" for i in range(len(joints))]
    metadata = [(torch.cat([pose, q]), o, r) for q, o, r in zip(joints, objects, robots)]
    torch.save({"info": {"pincer": {"num_total": len(joints)}}, "metadata": metadata}, path)
    return path


def test_multidex_keeps_the_joints_in_chain_order_and_the_object_names(gripper, tmp_path):
    assert chain_joint_order(gripper) == gripper.joint_names  # mimic joints dropped
    q = uniform(gripper, 20)
    js = load_joint_set(write_multidex(tmp_path / "pincer.pt", q), gripper)
    assert torch.allclose(js.joints, q, atol=1e-6)
    assert js.objects[:4] == ["object_0", "object_1", "object_2", "object_0"]
    assert js.out_of_limits == {}


def test_multidex_in_another_joint_order_is_reordered(gripper, tmp_path):
    q = uniform(gripper, 5)
    order = [2, 0, 1]
    file = write_multidex(tmp_path / "pincer.pt", q[:, order])
    js = load_joint_set(file, gripper, joint_names=[gripper.joint_names[i] for i in order])
    assert torch.allclose(js.joints, q, atol=1e-6)


def test_multidex_record_problems_are_named(gripper, tmp_path):
    q = uniform(gripper, 4)
    mixed = write_multidex(tmp_path / "mixed.pt", q, robots=["pincer", "pincer", "shadowhand", "pincer"])
    # several robots: the gripper's own records by default (its name, or its map's robot name)
    assert torch.allclose(load_joint_set(mixed, gripper).joints, q[[0, 1, 3]], atol=1e-6)
    assert len(load_joint_set(mixed, gripper, robot_name="shadowhand").joints) == 1
    with pytest.raises(GripperError, match=r"no records of robot 'allegro'; it holds \['pincer', 'shadowhand'\]"):
        load_joint_set(mixed, gripper, robot_name="allegro")
    torch.save({"info": {}, "metadata": [(torch.zeros(POSE_VALUES["multidex"] + 5), "cup", "pincer")]}, tmp_path / "long.pt")
    with pytest.raises(GripperError, match=r"holds records of \[14\] values, where gripper 'pincer' has 3 joints: "
                                           r"MultiDex records hold 9 \+ 3.*CMap records 6 \+ 3"):
        load_joint_set(tmp_path / "long.pt", gripper)
    torch.save([1, 2], tmp_path / "list.pt")
    with pytest.raises(GripperError, match="list.pt: holds a list, in none of the grasp layouts"):
        load_joint_set(tmp_path / "list.pt", gripper)


def test_values_outside_the_limits_are_reported_and_clamped(gripper, tmp_path):
    q = uniform(gripper, 20)
    name = gripper.joint_names[1]
    upper = float(gripper.kinematics.upper[1])
    q[3, 1], q[7, 1] = upper + 0.1, upper + 0.02
    js = load_joint_set(write_multidex(tmp_path / "p.pt", q), gripper)
    count, excess = js.out_of_limits[name]
    assert count == 2 and excess == pytest.approx(0.1, abs=1e-5)
    assert js.joints[3, 1].item() == pytest.approx(upper) and js.joints[7, 1].item() == pytest.approx(upper)
    assert js.statistics(gripper)["values_outside_limits"] == 2


def test_a_wrong_joint_order_is_an_error(gripper, tmp_path):
    q = uniform(gripper, 40)
    q[:, 1] = gripper.kinematics.upper[1] + 0.5  # every value of one joint out of range: a permuted file
    with pytest.raises(GripperError, match=r"joints \['left_tip'\] lie outside their URDF limits.*--joint-names"):
        load_joint_set(write_multidex(tmp_path / "p.pt", q), gripper)


def test_a_named_log_beyond_the_limits_is_clamped_and_reported_per_joint(gripper, tmp_path):
    """Real hardware logs: most values of one joint a little past the URDF limit (a calibration
    offset). The header states the order, so the file is read, clamped and reported."""
    q = uniform(gripper, 40)
    q[:30, 1] = gripper.kinematics.upper[1] + torch.linspace(0.01, 0.03, 30)
    rows = [",".join(gripper.joint_names)] + [",".join(f"{v:.7f}" for v in row.tolist()) for row in q]
    (tmp_path / "log.csv").write_text("\n".join(rows) + "\n")
    loaded = load_joint_set(tmp_path / "log.csv", gripper)
    assert loaded.out_of_limits == {"left_tip": (30, pytest.approx(0.03, abs=1e-5))}
    assert torch.allclose(loaded.joints[:30, 1], gripper.kinematics.upper[1].expand(30))
    assert torch.allclose(loaded.joints[30:], q[30:], atol=1e-6)
    # an unnamed array in the same state is still refused, and naming its columns admits it
    np.save(tmp_path / "plain.npy", q.numpy())
    with pytest.raises(GripperError, match="--joint-names"):
        load_joint_set(tmp_path / "plain.npy", gripper)
    assert load_joint_set(tmp_path / "plain.npy", gripper, joint_names=gripper.joint_names).out_of_limits


def test_an_empty_joint_names_option_is_refused(capsys):
    from gripper_cvae.cli.main import main

    with pytest.raises(SystemExit):
        main(["evaluate", "--joints", "q.npy", "--joint-names", ","])
    assert "expected comma-separated joint names" in capsys.readouterr().err


def test_csv_with_a_header_in_any_order(gripper, tmp_path):
    q = uniform(gripper, 6)
    names = gripper.joint_names[::-1]
    rows = [",".join(names)] + [",".join(f"{v:.7f}" for v in row.flip(0).tolist()) for row in q]
    (tmp_path / "q.csv").write_text("\n".join(rows) + "\n")
    assert torch.allclose(load_joint_set(tmp_path / "q.csv", gripper).joints, q, atol=1e-6)
    (tmp_path / "bad.csv").write_text("left_base,left_tip,thumb\n0,0,0\n")
    with pytest.raises(GripperError, match=r"bad.csv: joint names do not match.*missing \['right_base'\], "
                                           r"unknown \['thumb'\]"):
        load_joint_set(tmp_path / "bad.csv", gripper)
    (tmp_path / "text.csv").write_text(",".join(gripper.joint_names) + "\n0,zero,0\n")
    with pytest.raises(GripperError, match="text.csv: has a value that is not a number"):
        load_joint_set(tmp_path / "text.csv", gripper)


def test_npy_plain_and_structured(gripper, tmp_path):
    q = uniform(gripper, 6)
    np.save(tmp_path / "plain.npy", q.numpy())
    assert torch.allclose(load_joint_set(tmp_path / "plain.npy", gripper).joints, q)
    fields = np.zeros(6, dtype=[(n, "f8") for n in gripper.joint_names[::-1]])
    for i, n in enumerate(gripper.joint_names):
        fields[n] = q[:, i].numpy()
    np.save(tmp_path / "named.npy", fields)
    assert torch.allclose(load_joint_set(tmp_path / "named.npy", gripper).joints, q, atol=1e-6)
    np.save(tmp_path / "nan.npy", np.full((2, 3), np.nan))
    with pytest.raises(GripperError, match="2 configuration.*NaN.*row 0"):
        load_joint_set(tmp_path / "nan.npy", gripper)
    with pytest.raises(GripperError, match="unknown joint file type '.txt'"):
        (tmp_path / "q.txt").write_text("0 0 0")
        load_joint_set(tmp_path / "q.txt", gripper)
    with pytest.raises(GripperError, match="missing.npy: joint file not found"):
        load_joint_set(tmp_path / "missing.npy", gripper)


def test_statistics_are_the_papers(gripper, tmp_path):
    q = uniform(gripper, 4000)
    np.save(tmp_path / "u.npy", q.numpy())
    stats = load_joint_set(tmp_path / "u.npy", gripper).statistics(gripper, delta=0.06)
    assert stats["normalised_std"] == pytest.approx(12 ** -0.5, abs=0.01)  # uniform on [0, 1]
    free = SelfCollision(gripper, 0.06).free(gripper.keypoints_of(q)).float().mean().item()
    assert stats["collision_free_share"] == pytest.approx(free) and 0 < free < 1
    assert stats["configurations"] == 4000


def test_a_pt_whose_metadata_is_not_records_is_named(gripper, tmp_path):
    torch.save({"info": {}, "metadata": 3}, tmp_path / "odd.pt")
    with pytest.raises(GripperError, match=r"odd.pt, field 'metadata': expected a list of records"):
        load_joint_set(tmp_path / "odd.pt", gripper)
