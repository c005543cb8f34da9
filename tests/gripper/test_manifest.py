"""Bad gripper folders fail with messages that name the file, the field and the fix."""

from __future__ import annotations

import pytest
import torch

from gripper_cvae import GripperError, load_gripper
from gripper_cvae.cli.main import main
from tests.helpers import MANIFEST, pincer_urdf, write_gripper


def error_of(folder) -> str:
    with pytest.raises(GripperError) as info:
        load_gripper(folder)
    return str(info.value)


def test_valid_minimal_folder_derives_defaults(tmp_path):
    folder = write_gripper(tmp_path / "mini", manifest="model:\n  urdf: pincer.urdf\n")
    g = load_gripper(folder)
    assert g.name == "mini"
    assert g.joint_names == ["left_base", "left_tip", "right_base"]  # right_tip is a mimic joint
    assert g.palm_link == "palm"
    assert set(g.fingers) == {"left_prox", "right_prox"}
    # fingers flex about -x, so they close towards +y: the derived inward normal
    assert g.palm_normal[1] > 0.9
    assert g.keypoints_local.shape == (5, 3)
    assert g.keypoints_local[1].tolist() == pytest.approx([0, 0, 0.02], abs=1e-6)  # prox box centre
    assert g.radius[1].item() == pytest.approx(0.0075, abs=1e-6)  # half the median extent of 15x15x40 mm


def test_missing_manifest(tmp_path):
    (tmp_path / "empty").mkdir()
    msg = error_of(tmp_path / "empty")
    assert "gripper.yaml" in msg and "model: {urdf: FILE}" in msg


def test_malformed_yaml(tmp_path):
    msg = error_of(write_gripper(tmp_path / "g", manifest="model: [urdf: x\n"))
    assert "gripper.yaml" in msg and "not valid YAML" in msg


def test_unknown_field(tmp_path):
    msg = error_of(write_gripper(tmp_path / "g", manifest=MANIFEST + "colision: {delta: 0.1}\n"))
    assert "unknown field(s) ['colision']" in msg and "collision" in msg


def test_wrong_type_names_the_field(tmp_path):
    msg = error_of(write_gripper(tmp_path / "g", manifest=MANIFEST.replace("delta: 0.02", "delta: small")))
    assert "field 'collision.delta'" in msg and "expected a number" in msg and "'small'" in msg


def test_bad_vector(tmp_path):
    msg = error_of(write_gripper(tmp_path / "g", manifest=MANIFEST.replace("[0, 1, 0]", "[0, 1]")))
    assert "field 'palm.normal'" in msg and "3 numbers" in msg


def test_urdf_that_does_not_parse(tmp_path):
    msg = error_of(write_gripper(tmp_path / "g", urdf="<robot name='x'><link name='a'>"))
    assert "pincer.urdf" in msg and "not a valid URDF" in msg


def test_missing_urdf(tmp_path):
    folder = write_gripper(tmp_path / "g")
    (folder / "pincer.urdf").unlink()
    msg = error_of(folder)
    assert "field 'model.urdf'" in msg and "does not exist" in msg


def test_missing_mesh_file(tmp_path):
    urdf = pincer_urdf(palm_geometry='<mesh filename="package://pincer/meshes/palm.stl"/>')
    msg = error_of(write_gripper(tmp_path / "g", urdf=urdf))
    assert "link 'palm'" in msg and "package://pincer/meshes/palm.stl" in msg and "pincer.urdf" in msg


def test_manifest_joint_missing_from_urdf(tmp_path):
    manifest = MANIFEST + "joints:\n  actuated: [left_base, left_knuckle]\n"
    msg = error_of(write_gripper(tmp_path / "g", manifest=manifest))
    assert "field 'joints.actuated'" in msg and "'left_knuckle' is not in the URDF" in msg


def test_joint_without_limits(tmp_path):
    urdf = pincer_urdf().replace('<limit lower="-0.3" upper="1.2" effort="1" velocity="1"/>', "", 1)
    urdf = urdf.replace('name="left_base" type="revolute"', 'name="left_base" type="continuous"')
    msg = error_of(write_gripper(tmp_path / "g", urdf=urdf))
    assert "'left_base'" in msg and "limit" in msg and "joints.fixed" in msg


def test_unknown_link_in_manifest(tmp_path):
    msg = error_of(write_gripper(tmp_path / "g", manifest=MANIFEST + "links:\n  exclude: [forearm]\n"))
    assert "field 'links.exclude'" in msg and "'forearm'" in msg


def test_cli_reports_error_without_traceback(tmp_path, capsys):
    folder = write_gripper(tmp_path / "g", manifest=MANIFEST + "extra: 1\n")
    assert main(["grippers", "check", str(folder)]) == 1
    out = capsys.readouterr()
    assert "PROBLEM" in out.out and "unknown field(s) ['extra']" in out.out and "Traceback" not in out.err


def test_merge_fixed_joins_fixed_links_into_their_moving_body(tmp_path):
    pad = ('\n  <link name="left_pad"><visual><origin xyz="0 0 0.01"/><geometry><box size="0.01 0.01 0.02"/>'
           '</geometry></visual></link>\n  <joint name="pad_mount" type="fixed"><parent link="left_dist"/>'
           '<child link="left_pad"/><origin xyz="0 0 0.03"/></joint>\n</robot>')
    urdf = pincer_urdf().replace("</robot>", pad)
    separate = load_gripper(write_gripper(tmp_path / "a", urdf=urdf), log=lambda *_: None)
    merged = load_gripper(write_gripper(tmp_path / "b", MANIFEST + "links:\n  merge_fixed: true\n", urdf=urdf),
                          log=lambda *_: None)
    assert "left_pad" in separate.cloud_links and "left_pad" not in merged.cloud_links
    assert len(merged.cloud_links) == len(separate.cloud_links) - 1
    # the pad's box now lies in left_dist's frame, 3 to 5 cm up its axis
    assert merged.meshes["left_dist"].bounds[1, 2] == pytest.approx(0.05, abs=1e-6)
    assert merged.meshes["left_dist"].area == pytest.approx(
        separate.meshes["left_dist"].area + separate.meshes["left_pad"].area)
    assert set(merged.fingers) == set(separate.fingers)  # the body tree keeps one finger per branch


@pytest.mark.parametrize("file, content, reason", [
    ("palm.foo", b"garbage", "not supported"),                            # a format trimesh cannot read
    ("palm.stl", b"solid broken\nfacet normal x y z\n", "no triangles"),  # read by trimesh as empty
])
def test_an_unreadable_mesh_names_its_link_and_file(tmp_path, file, content, reason):
    folder = write_gripper(tmp_path / "g", urdf=pincer_urdf(f'<mesh filename="{file}"/>'))
    (folder / file).write_bytes(content)
    with pytest.raises(GripperError) as err:
        load_gripper(folder, log=lambda *_: None)
    msg = str(err.value)
    assert "could not read mesh of link 'palm'" in msg and file in msg and reason in msg


def test_joint_maps_are_checked_on_load_and_against_the_urdf(tmp_path):
    from gripper_cvae.grasps.joint_map import JointMap

    aliases = ("aliases:\n  other:\n    base: palm\n    joints:\n"
               "      L0: {joint: left_base, sign: %s, range: [-0.1, 1.5]}\n"
               "      L1: {joint: left_tip}\n      R0: {joint: %s}\n")
    msg = error_of(write_gripper(tmp_path / "a", manifest="model:\n  urdf: pincer.urdf\n" + aliases % (2, "right_base")))
    assert "aliases.other.joints.L0.sign" in msg and "expected 1 or -1, got 2.0" in msg
    g = load_gripper(write_gripper(tmp_path / "b", manifest="model:\n  urdf: pincer.urdf\n" + aliases % (1, "thumb")))
    with pytest.raises(GripperError, match=r"aliases.other.joints.*joints this gripper does not have: "
                                           r"\{'R0': 'thumb'\}"):
        JointMap.of(g, "other")
    g = load_gripper(write_gripper(tmp_path / "c", manifest="model:\n  urdf: pincer.urdf\n" + aliases % (-1, "right_base")))
    joint_map = JointMap.of(g, "other")
    assert joint_map.names == ["L0", "L1", "R0"] and joint_map.base == "palm"
    lower, upper = g.kinematics.lower[0].item(), g.kinematics.upper[0].item()
    (problem,) = joint_map.range_problems(g)  # [-0.1, 1.5] flipped covers none of the URDF's left_base range
    assert "L0 -> left_base" in problem and f"[{lower:.4f}, {upper:.4f}]" in problem


def test_a_joint_maps_origin_places_their_hand_frame_in_the_base_links(tmp_path):
    from gripper_cvae.grasps.joint_map import JointMap

    aliases = ("aliases:\n  other:\n    base: palm\n    origin: {xyz: %s, rpy: [0, 0, 1.5707963267948966]}\n"
               "    joints:\n      L0: {joint: left_base}\n      L1: {joint: left_tip}\n      R0: {joint: right_base}\n")
    msg = error_of(write_gripper(tmp_path / "a", manifest="model:\n  urdf: pincer.urdf\n" + aliases % "[0.01, 0]"))
    assert "aliases.other.origin.xyz" in msg and "expected 3 numbers" in msg
    g = load_gripper(write_gripper(tmp_path / "b", manifest="model:\n  urdf: pincer.urdf\n" + aliases % "[0.01, 0, 0]"))
    joint_map = JointMap.of(g, "other")
    q = torch.zeros(1, 3)
    assert torch.allclose(g.kinematics(q)[0, g.kinematics.link_names.index("palm")], torch.eye(4))
    # their frame is ours moved 10 mm along x and turned a quarter about z: seen from it, our root sits
    # 10 mm along its +y, turned a quarter back
    root = joint_map.root_pose(g, torch.eye(4, dtype=torch.float64)[None], q)[0]
    expected = torch.tensor([[0, 1, 0, 0], [-1, 0, 0, 0.01], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=torch.float64)
    torch.testing.assert_close(root, expected, atol=1e-9, rtol=0)
    torch.testing.assert_close(joint_map.base_pose(g, root[None], q)[0], torch.eye(4, dtype=torch.float64), atol=1e-9, rtol=0)
