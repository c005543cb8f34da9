"""Grasp datasets' layouts read through the Shadow's joint maps, checked by FK against the other models' own
numbers (DexGraspNet's MJCF, BODex's URDF), and their files read without running code."""

from __future__ import annotations

import copy
import dataclasses
import json
import os

import numpy as np
import pytest
import torch

from gripper_cvae import load_gripper
from gripper_cvae.errors import GripperError
from gripper_cvae.grasps.joint_map import JointMap
from gripper_cvae.grasps.layouts import read_grasps
from gripper_cvae.grasps.safe_numpy import read_numpy


def save_pickled(path, value) -> None:
    """Write a grasp file as its dataset's own code does, numpy saving Python objects: a pickle that the
    reader under test must read without running code. A write only; no test loads a pickle this way."""
    if isinstance(value, list):
        array = np.empty(len(value), dtype=object)
        array[:] = value
        value = array
    np.save(path, value, allow_pickle=True)


@pytest.fixture(scope="module")
def shadow():
    return load_gripper("shadow", log=lambda *a: None)


def rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def chain(steps: list[tuple[tuple[float, float, float], np.ndarray]], point) -> np.ndarray:
    """A point through a chain of (body position in its parent, the joint's rotation) steps, root first."""
    out = np.asarray(point, dtype=float)
    for position, rotation in reversed(steps):
        out = np.asarray(position) + rotation @ out
    return out


# DexGraspNet's MJCF (grasp_generation/mjcf/shadow_hand_wrist_free.xml), transcribed: each finger's
# bodies from the palm, each joint's axis, and the fingertip site in the distal body
def mjcf_tip(finger: str, a: dict[str, float]) -> np.ndarray:
    """The fingertip site of ``finger`` in DexGraspNet's palm frame (metres) at its joint values ``a``."""
    j = lambda n: a[f"robot0:{n}"]  # noqa: E731
    if finger in ("FF", "MF", "RF"):
        knuckle = {"FF": (0.033, 0, 0.095), "MF": (0.011, 0, 0.099), "RF": (-0.011, 0, 0.095)}[finger]
        return chain([(knuckle, rot("y", j(f"{finger}J3"))), ((0, 0, 0), rot("x", j(f"{finger}J2"))),
                      ((0, 0, 0.045), rot("x", j(f"{finger}J1"))), ((0, 0, 0.025), rot("x", j(f"{finger}J0")))],
                     (0, 0, 0.026))
    if finger == "LF":
        axis = np.array([0.570977, 0, 0.820966])
        axis /= np.linalg.norm(axis)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        about = np.eye(3) + np.sin(j("LFJ4")) * k + (1 - np.cos(j("LFJ4"))) * k @ k  # Rodrigues
        return chain([((-0.017, 0, 0.044), about), ((-0.017, 0, 0.044), rot("y", j("LFJ3"))),
                      ((0, 0, 0), rot("x", j("LFJ2"))), ((0, 0, 0.045), rot("x", j("LFJ1"))),
                      ((0, 0, 0.025), rot("x", j("LFJ0")))], (0, 0, 0.026))
    return chain([((0.034, -0.009, 0.029), rot("y", np.pi / 4) @ rot("z", -j("THJ4"))),
                  ((0, 0, 0), rot("x", j("THJ3"))), ((0, 0, 0.038), rot("x", j("THJ2"))),
                  ((0, 0, 0), rot("y", j("THJ1"))), ((0, 0, 0.032), rot("y", j("THJ0")))], (0, 0, 0.0275))


OUR_TIPS = {"FF": ("index_finger_distal", 0.026), "MF": ("middle_finger_distal", 0.026),
            "RF": ("ring_finger_distal", 0.026), "LF": ("little_finger_distal", 0.026),
            "TH": ("thumb_distal", 0.0275)}
"""The same fingertips on this project's URDF: the distal link and the tip's height on its z axis."""

TOLERANCE = {"FF": 1e-4, "MF": 1e-4, "RF": 1e-4, "LF": 3e-3, "TH": 1e-3}
"""Metres: the two models share the first three fingers' numbers; the thumb's base differs by 0.5 mm
and the little finger's metacarpal by 1.5 mm (a sign error moves a tip by centimetres)."""


def link_point(gripper, q: torch.Tensor, root_pose: torch.Tensor, link: str, point=(0.0, 0.0, 0.0)) -> np.ndarray:
    """``(3,)`` a point fixed in ``link`` (metres in its frame) in the object's frame, by our FK at ``q``
    ``(1, J)`` and the root pose ``(1, 4, 4)``."""
    k = gripper.kinematics
    pose = root_pose[0].double() @ k(q.float()).double()[0, k.link_names.index(link)]
    return (pose @ torch.tensor([*point, 1.0], dtype=torch.float64))[:3].numpy()


def our_tips(gripper, q: torch.Tensor, root_pose: torch.Tensor) -> dict[str, np.ndarray]:
    """Each fingertip in the object's frame, by our FK at ``q`` (1, J) and the root pose (1, 4, 4)."""
    return {f: link_point(gripper, q, root_pose, link, (0, 0, h)) for f, (link, h) in OUR_TIPS.items()}


def dexgraspnet_grasps(seed: int, count: int) -> list[dict]:
    """DexGraspNet-style grasp dicts: joints within the MJCF's ranges, a pose in the object's frame."""
    rng = np.random.default_rng(seed)
    ranges = {f"robot0:{f}J3": (-0.349, 0.349) for f in ("FF", "MF", "RF")}
    ranges.update({f"robot0:{f}J{i}": (0, 1.571) for f in ("FF", "MF", "RF", "LF") for i in (2, 1, 0)})
    ranges.update({"robot0:LFJ4": (0, 0.785), "robot0:LFJ3": (-0.349, 0.349), "robot0:THJ4": (-1.047, 1.047),
                   "robot0:THJ3": (0, 1.222), "robot0:THJ2": (-0.209, 0.209), "robot0:THJ1": (-0.524, 0.524),
                   "robot0:THJ0": (-1.571, 0)})
    grasps = []
    for i in range(count):
        qpos = {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in ranges.items()}
        qpos.update(WRJTx=float(rng.uniform(-0.2, 0.2)), WRJTy=float(rng.uniform(-0.2, 0.2)),
                    WRJTz=float(rng.uniform(-0.2, 0.2)), WRJRx=float(rng.uniform(-np.pi, np.pi)),
                    WRJRy=float(rng.uniform(-1.5, 1.5)), WRJRz=float(rng.uniform(-np.pi, np.pi)))
        grasps.append({"qpos": qpos, "scale": 0.08, "object_code": f"core-mug-{i}"})
    return grasps


def dexgraspnet_palm(qpos: dict) -> tuple[np.ndarray, np.ndarray]:
    """DexGraspNet's palm pose: transforms3d's euler2mat(x, y, z) (static axes x, then y, then z), the translation."""
    rotation = rot("z", qpos["WRJRz"]) @ rot("y", qpos["WRJRy"]) @ rot("x", qpos["WRJRx"])
    return rotation, np.array([qpos["WRJTx"], qpos["WRJTy"], qpos["WRJTz"]])


def test_dexgraspnet_joints_and_pose_agree_with_its_mjcf_by_fk(shadow, tmp_path):
    grasps = dexgraspnet_grasps(0, 6)
    path = tmp_path / "core-mug.npy"
    save_pickled(path, grasps)
    read = read_grasps(path, shadow)
    assert read.layout == "dexgraspnet" and read.joints.shape == (6, 22) and read.poses.shape == (6, 4, 4)
    assert read.objects == [f"core-mug-{i}" for i in range(6)]
    for i, grasp in enumerate(grasps):
        rotation, translation = dexgraspnet_palm(grasp["qpos"])
        ours = our_tips(shadow, torch.from_numpy(read.joints[i:i + 1]), read.poses[i:i + 1])
        for finger, tip in ours.items():
            theirs = rotation @ mjcf_tip(finger, grasp["qpos"]) + translation
            assert np.linalg.norm(tip - theirs) < TOLERANCE[finger], (i, finger, tip, theirs)


def test_a_flipped_sign_in_the_map_moves_the_tips_and_fails_the_range_check(shadow, tmp_path):
    manifest = copy.deepcopy(shadow.manifest)
    manifest.aliases["dexgraspnet"].joints["robot0:THJ0"].sign = 1.0
    flipped = dataclasses.replace(shadow, manifest=manifest)
    problems = JointMap.of(flipped, "dexgraspnet").range_problems(flipped)
    assert len(problems) == 1 and "robot0:THJ0 -> thumb_joint5" in problems[0] and "covers 0%" in problems[0]
    assert JointMap.of(shadow, "dexgraspnet").range_problems(shadow) == []
    assert JointMap.of(shadow, "bodex").range_problems(shadow) == []


def test_unidexgrasp_npz_is_one_dexgraspnet_grasp(shadow, tmp_path):
    grasp = dexgraspnet_grasps(1, 1)[0]
    np.savez(tmp_path / "00000.npz", qpos=grasp["qpos"], scale=np.float64(0.06), plane=np.array([0, 0, 1, -0.1]))
    save_pickled(tmp_path / "same.npy", [grasp])
    uni, dgn = read_grasps(tmp_path / "00000.npz", shadow), read_grasps(tmp_path / "same.npy", shadow)
    assert uni.layout == "unidexgrasp" and uni.joints.shape == (1, 22)
    np.testing.assert_array_equal(uni.joints, dgn.joints)
    torch.testing.assert_close(uni.poses, dgn.poses)


# BODex's right_sim.urdf names, the thumb's five first as its files list them
BODEX_NAMES = ([f"rh_THJ{i}" for i in (5, 4, 3, 2, 1)]
               + [f"rh_{f}J{i}" for f in ("FF", "MF", "RF") for i in (4, 3, 2, 1)]
               + [f"rh_LFJ{i}" for i in (5, 4, 3, 2, 1)])
BODEX_AS_OURS = dict(zip(BODEX_NAMES, [f"thumb_joint{i}" for i in range(1, 6)]
                         + [f"{f}_finger_joint{i}" for f in ("index", "middle", "ring") for i in range(1, 5)]
                         + [f"little_finger_joint{i}" for i in range(1, 6)]))
"""Which of our joints each BODex joint is: the Shadow's own numbering, J1 at the tip (its URDF's chains)."""


def test_bodex_joints_by_name_and_its_palm_pose(shadow, tmp_path):
    rng = np.random.default_rng(2)
    n = 5
    k = shadow.kinematics
    q = k.denormalise(torch.rand(n, 22, generator=torch.Generator().manual_seed(3))).double().numpy()
    theirs = np.stack([q[:, shadow.joint_names.index(BODEX_AS_OURS[name])] for name in BODEX_NAMES], 1)
    quaternion = rng.normal(size=(n, 4))
    quaternion /= np.linalg.norm(quaternion, axis=1, keepdims=True)
    translation = rng.uniform(-0.3, 0.3, size=(n, 3))
    stages = np.zeros((1, n, 3, 7 + 22), dtype=np.float32)
    stages[0, :, 1] = np.concatenate([translation, quaternion, theirs], 1)  # the grasp stage
    stages[0, :, 0, 3] = stages[0, :, 2, 3] = 1  # pregrasp and squeeze: identity quaternions, never read
    save_pickled(tmp_path / "scale100_pose000_grasp.npy", {"robot_pose": stages, "joint_names": BODEX_NAMES})
    read = read_grasps(tmp_path / "scale100_pose000_grasp.npy", shadow)
    assert read.layout == "bodex"
    np.testing.assert_allclose(read.joints, q, atol=1e-6)
    palm = read.poses @ k(torch.from_numpy(read.joints).float()).double()[:, k.link_names.index("palm")]
    for i in range(n):
        w, x, y, z = quaternion[i]
        rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                             [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                             [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(palm[i, :3, :3].numpy(), rotation, atol=1e-5)
        np.testing.assert_allclose(palm[i, :3, 3].numpy(), translation[i], atol=1e-5)


def test_layout_problems_are_named(shadow, tmp_path):
    grasps = dexgraspnet_grasps(4, 2)
    del grasps[1]["qpos"]["robot0:LFJ4"]
    grasps[1]["qpos"]["robot0:LFJ5"] = 0.1
    save_pickled(tmp_path / "renamed.npy", grasps)
    with pytest.raises(GripperError, match=r"renamed.npy: its joint names do not match aliases.dexgraspnet.*"
                                           r"missing \['robot0:LFJ4'\], unknown \['robot0:LFJ5'\]"):
        read_grasps(tmp_path / "renamed.npy", shadow)
    grasps = dexgraspnet_grasps(4, 1)
    del grasps[0]["qpos"]["WRJRz"]
    save_pickled(tmp_path / "no_pose.npy", grasps)
    with pytest.raises(GripperError, match=r"field '\[0\].qpos': has no hand pose entries \['WRJRz'\]"):
        read_grasps(tmp_path / "no_pose.npy", shadow)
    save_pickled(tmp_path / "bodex.npy", {"robot_pose": np.zeros((1, 2, 3, 29))})
    with pytest.raises(GripperError, match="has no 'joint_names'"):
        read_grasps(tmp_path / "bodex.npy", shadow)
    save_pickled(tmp_path / "other.npy", {"poses": np.zeros(3)})
    with pytest.raises(GripperError, match=r"a dict with keys \['poses'\], in none of the grasp layouts"):
        read_grasps(tmp_path / "other.npy", shadow)


class _RunsCode:
    def __reduce__(self):
        return os.system, ("touch ran",)


def test_pickled_files_are_read_without_running_code(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    save_pickled("grasps.npy", [{"qpos": {"a": np.float32(0.5), "b": [1, 2]}, "arr": np.eye(2)}])
    (record,) = read_numpy("grasps.npy")
    assert record["qpos"] == {"a": 0.5, "b": [1, 2]} and np.array_equal(record["arr"], np.eye(2))
    save_pickled("evil.npy", [_RunsCode()])
    with pytest.raises(GripperError, match=r"evil.npy: holds a pickle that names posix.system.*nothing in it was run"):
        read_numpy("evil.npy")
    assert not (tmp_path / "ran").exists()
    np.save("plain.npy", np.arange(6.0).reshape(2, 3))
    np.testing.assert_array_equal(read_numpy("plain.npy"), np.arange(6.0).reshape(2, 3))
    (tmp_path / "short.npy").write_bytes(b"\x93NUMPY")
    with pytest.raises(GripperError, match="short.npy: is not a readable .npy array"):
        read_numpy("short.npy")


def test_the_package_pickles_plain_data_only(tmp_path):
    from gripper_cvae.grasps.safe_numpy import save_numpy

    with pytest.raises(TypeError, match=r"records \[1\] hold other objects"):
        save_numpy(tmp_path / "answers.npy", [{"qpos": {"a": 0.5}}, {"qpos": _RunsCode()}])
    assert not (tmp_path / "answers.npy").exists()
    save_numpy(tmp_path / "answers.npy", [{"qpos": {"a": 0.5, "b": [1, 2]}, "object_code": "mug"}])
    assert read_numpy(tmp_path / "answers.npy")[0] == {"qpos": {"a": 0.5, "b": [1, 2]}, "object_code": "mug"}


def test_evaluate_scores_a_dexgraspnet_file_of_shadow_grasps(shadow, tmp_path, capsys):
    from gripper_cvae.cli.main import main
    from gripper_cvae.model.pretrained import pretrained_checkpoint

    save_pickled(tmp_path / "core-mug.npy", dexgraspnet_grasps(5, 20))
    out = tmp_path / "eval"
    rc = main(["evaluate", "--ckpt_path", str(pretrained_checkpoint("shadow", "dense")), "--joints",
               str(tmp_path / "core-mug.npy"), "--baseline-clouds", "0", "--predictor.refine_steps", "0",
               "--best-of", "2", "-o", str(out)])
    assert rc == 0 and "| Mean joint error (rad) |" in capsys.readouterr().out
    table = json.loads((out / "table.json").read_text())
    assert table["dataset"]["layout"] == "dexgraspnet" and table["dataset"]["poses"] is True
    assert table["dataset"]["configurations"] == 20 and table["gripper"] == "shadow"
    assert 0 < table["columns"]["dense"]["joint/rad"] < 0.15  # 0.100 rad measured: a 2x worse model fails


def test_multidex_and_cmap_records_give_their_poses(pincer, tmp_path):
    g = load_gripper(pincer, log=lambda *a: None)
    rng = np.random.default_rng(6)
    n = 6
    q = g.kinematics.denormalise(torch.rand(n, 3, generator=torch.Generator().manual_seed(6)))
    translation = rng.uniform(-0.2, 0.2, size=(n, 3))
    angles = rng.uniform(-1.5, 1.5, size=(n, 3))
    # DRO-Grasp's virtual joints turn about x, then the turned y, then the twice-turned z (intrinsic)
    rotation = np.stack([rot("x", a) @ rot("y", b) @ rot("z", c) for a, b, c in angles])
    columns = np.concatenate([rotation[:, :, 0], rotation[:, :, 1]], 1)  # MultiDex's rot6d: the first two columns
    torch.save({"info": {}, "metadata": [(torch.tensor(np.r_[t, c, j]), "mug", "pincer")
                                         for t, c, j in zip(translation, columns, q.double().numpy())]},
               tmp_path / "pincer.pt")
    torch.save({"metadata": [(torch.tensor(np.r_[t, a, j]), "mug", "pincer")
                             for t, a, j in zip(translation, angles, q.double().numpy())]}, tmp_path / "cmap.pt")
    for file, layout in (("pincer.pt", "multidex"), ("cmap.pt", "cmap")):
        grasps = read_grasps(tmp_path / file, g)
        assert grasps.layout == layout and grasps.objects == ["mug"] * n
        np.testing.assert_allclose(grasps.joints, q.double().numpy(), atol=1e-6)
        np.testing.assert_allclose(grasps.poses[:, :3, :3].numpy(), rotation, atol=1e-9)
        np.testing.assert_allclose(grasps.poses[:, :3, 3].numpy(), translation, atol=1e-9)


@pytest.mark.parametrize("layout", ["dexgraspnet", "multidex", "cmap"])
def test_answers_written_in_a_layout_read_back(shadow, tmp_path, layout):
    from gripper_cvae.grasps.layouts import WRITERS, write_grasps

    q = shadow.kinematics.denormalise(torch.rand(4, 22, generator=torch.Generator().manual_seed(7)))
    poses = read_grasps(_dexgraspnet_file(tmp_path), shadow).poses
    path = tmp_path / f"answers{WRITERS[layout]}"
    write_grasps(path, layout, shadow, q, poses, [f"cloud[{i}]" for i in range(4)])
    back = read_grasps(path, shadow)
    assert back.layout == layout and back.objects == [f"cloud[{i}]" for i in range(4)]
    np.testing.assert_allclose(back.joints, q.double().numpy(), atol=1e-5)
    torch.testing.assert_close(back.poses, poses, atol=1e-5, rtol=0)
    if layout == "dexgraspnet":  # DexGraspNet's own names and its palm's pose, by the MJCF's numbers
        (record,) = read_numpy(path)[:1]
        rotation, translation = dexgraspnet_palm(record["qpos"])
        ours = our_tips(shadow, q[:1], poses[:1])
        np.testing.assert_allclose(rotation @ mjcf_tip("FF", record["qpos"]) + translation, ours["FF"], atol=1e-4)


def _dexgraspnet_file(folder):
    path = folder / "four.npy"
    save_pickled(path, dexgraspnet_grasps(8, 4))
    return path


def test_predict_writes_its_answers_in_dexgraspnets_layout(shadow, tmp_path, monkeypatch, capsys):
    from gripper_cvae.cli.main import main
    from gripper_cvae.data.held_out import held_out_clouds
    from tests.helpers import CSV

    monkeypatch.chdir(tmp_path)
    q = shadow.kinematics.denormalise(torch.rand(3, 22, generator=torch.Generator().manual_seed(9)))
    np.save("clouds.npy", held_out_clouds(shadow, q, "dense", 512).numpy())
    assert main(["predict", "--gripper", "shadow", "--data.path", "clouds.npy", "--predictions.layout", "dexgraspnet",
                 *CSV]) == 0
    assert "and in the dexgraspnet layout to clouds.dexgraspnet.npy" in capsys.readouterr().out
    back = read_grasps(tmp_path / "clouds.dexgraspnet.npy", shadow)
    np.testing.assert_allclose(back.joints, np.load("clouds.joints.npy"), atol=1e-5)
    assert back.objects == ["clouds.npy[0]", "clouds.npy[1]", "clouds.npy[2]"]
    torch.testing.assert_close(back.poses, torch.eye(4, dtype=torch.float64).expand(3, 4, 4), atol=1e-6, rtol=0)
    assert main(["predict", "--gripper", "shadow", "--data.path", "clouds.npy", "--predictions.layout", "bodex",
                 *CSV]) == 2
    assert "predictions.layout" in capsys.readouterr().err


def test_evaluate_scores_an_any_frame_model_on_the_files_poses(shadow, tmp_path, capsys):
    from gripper_cvae.cli.main import main
    from gripper_cvae.model.pretrained import pretrained_checkpoint

    save_pickled(tmp_path / "core-mug.npy", dexgraspnet_grasps(10, 24))
    out = tmp_path / "eval"
    rc = main(["evaluate", "--ckpt_path", str(pretrained_checkpoint("shadow", "dense")), "--ckpt_path",
               str(pretrained_checkpoint("shadow", "dense", frame="any")), "--joints", str(tmp_path / "core-mug.npy"),
               "--baseline-clouds", "0", "--predictor.refine_steps", "4", "--refine-clouds", "24", "--best-of", "2",
               "-o", str(out)])
    assert rc == 0
    table = json.loads((out / "any_frame.json").read_text())
    assert list(table["cases"]) == ["the file's grasps, complete, in the object's frame"]
    (alone, refined) = table["columns"].values()
    # measured: 5.81 and 3.11 degrees, 27.1 and 12.8 mm (the shipped any-frame Shadow, 16 hypotheses, 4 steps)
    assert alone["pose/rotation_deg"] < 7.5 and refined["pose/rotation_deg"] < 4.1
    assert refined["pose/translation_mm"] < 16.6 and refined["pose/converged_pct"] > 90


def test_grippers_check_prints_each_map_and_its_range_problems(shadow, tmp_path):
    from gripper_cvae.cli.grippers import check_gripper

    lines = []
    assert check_gripper("shadow", configs=200, out=lines.append) == []
    assert "aliases.dexgraspnet: 22 joints, pose of link 'palm'; 22 of 22 stated ranges agree with the URDF's" in lines
    assert "aliases.bodex: 22 joints, pose of link 'palm'; 22 of 22 stated ranges agree with the URDF's" in lines


def urdf_joint(xyz, rpy, angle: float, axis: str = "z", sign: float = 1.0) -> tuple[tuple, np.ndarray]:
    """One URDF joint as a :func:`chain` step: its origin (fixed-axis roll, pitch, yaw), then its turn."""
    roll, pitch, yaw = rpy
    return xyz, rot("z", yaw) @ rot("y", pitch) @ rot("x", roll) @ rot(axis, sign * angle)


HALF = np.pi / 2
# The LEAP's own URDF (leap-hand/LEAP_Hand_Sim assets/leap_hand/robot.urdf, DRO-Grasp's leaphand), transcribed:
# the index finger's and the thumb's joints from palm_lower (every axis -z), and the far end of each
# fingertip mesh in its last link's frame
LEAP_CHAINS = {
    "index": ([("1", (-0.0070952, 0.0230578, -0.0187224), (HALF, HALF, 0)), ("0", (-0.0122, 0.0381, 0.0145), (-HALF, 0, HALF)),
               ("2", (0.015, 0.0143, -0.013), (HALF, -HALF, 0)), ("3", (0, -0.0361, 0.0002), (0, 0, 0))],
              (-0.00943, -0.04846, 0.02088)),
    "thumb": ([("12", (-0.0693952, -0.0012422, -0.0216224), (0, HALF, 0)), ("13", (0, 0.0143, -0.013), (HALF, -HALF, 0)),
               ("14", (0, 0.0145, -0.017), (-HALF, 0, 0)), ("15", (0, 0.0466, 0.0002), (0, 0, np.pi))],
              (-0.00943, -0.06185, -0.01838)),
}
LEAP_TIPS = {"index": ("tip_soft_2", (0.01536, 0.03136, 0.00684)), "thumb": ("xc330_t288_t_3", (-0.00952, -0.06177, -0.015))}
"""The same two points on ghand's LEAP: the link and the point in its frame (metres)."""


def test_cmap_leap_grasps_agree_with_the_leaps_own_urdf_by_fk(tmp_path):
    leap = load_gripper("leap", log=lambda *a: None)
    joint_map = JointMap.of(leap, "cmap")
    names = joint_map.names  # DRO-Grasp's order: pytorch-kinematics' chain of the LEAP's URDF
    assert names == ["1", "0", "2", "3", "5", "4", "6", "7", "9", "8", "10", "11", "12", "13", "14", "15"]
    assert JointMap.of(leap, "multidex").names == names and joint_map.robot == "leaphand"
    limits = {**{str(4 * f + i): r for f in range(3) for i, r in enumerate(
        [(-1.047, 1.047), (-0.314, 2.23), (-0.506, 1.885), (-0.366, 2.042)])},
        "12": (-0.349, 2.094), "13": (-0.47, 2.443), "14": (-1.2, 1.9), "15": (-1.34, 1.88)}
    rng = np.random.default_rng(11)
    records, truth = [], []
    for i in range(6):
        values = {n: rng.uniform(*limits[n]) for n in names}
        xyz, angles = rng.uniform(-0.2, 0.2, 3), rng.uniform(-1.5, 1.5, 3)
        palm = rot("x", angles[0]) @ rot("y", angles[1]) @ rot("z", angles[2])  # the virtual joints, in turn
        records.append((torch.tensor(np.r_[xyz, angles, [values[n] for n in names]]), f"ball-{i}", "leaphand"))
        truth.append((values, palm, xyz))
    torch.save({"info": {}, "metadata": records}, tmp_path / "leap.pt")
    grasps = read_grasps(tmp_path / "leap.pt", leap)
    assert grasps.layout == "cmap" and grasps.joints.shape == (6, 16)
    for i, (values, palm, xyz) in enumerate(truth):
        for finger, (steps, tip) in LEAP_CHAINS.items():
            theirs = palm @ chain([urdf_joint(o, r, values[n], sign=-1) for n, o, r in steps], tip) + xyz
            ours = link_point(leap, torch.from_numpy(grasps.joints[i:i + 1]), grasps.poses[i:i + 1], *LEAP_TIPS[finger])
            # measured within 0.4 mm (the KAIZEN export's parts differ that much); a flipped sign or a
            # swapped finger moves a tip by centimetres
            assert np.linalg.norm(ours - theirs) < 6e-4, (i, finger, ours, theirs)


def test_multidex_allegro_is_this_urdf_joint_for_joint(tmp_path):
    allegro = load_gripper("allegro", log=lambda *a: None)
    joint_map = JointMap.of(allegro, "multidex")
    assert joint_map.names == [f"joint_{i}.0" for i in range(16)] and joint_map.base == "base_link"
    assert joint_map.range_problems(allegro) == [] and np.isfinite(joint_map.ranges).all()
    q = allegro.kinematics.denormalise(torch.rand(3, 16, generator=torch.Generator().manual_seed(12))).double()
    translation = np.array([[0.1, -0.05, 0.2], [0.0, 0.1, -0.1], [-0.2, 0.0, 0.05]])
    rotation = np.stack([rot("x", 0.3) @ rot("y", -1.0) @ rot("z", 2.0), np.eye(3), rot("z", -0.7)])
    columns = np.concatenate([rotation[:, :, 0], rotation[:, :, 1]], 1)
    torch.save({"info": {"allegro": {}}, "metadata": [(torch.tensor(np.r_[t, c, j]), "mug", "allegro")
                                                      for t, c, j in zip(translation, columns, q.numpy())]},
               tmp_path / "allegro.pt")
    grasps = read_grasps(tmp_path / "allegro.pt", allegro)
    for i, a in enumerate(q.numpy()):
        # GenDexGrasp's allegro_hand_description_right.urdf, transcribed: the index finger from base_link
        theirs = rotation[i] @ chain([urdf_joint((0, 0.0435, -0.001542), (-0.0872665, 0, 0), a[0]),
                                      urdf_joint((0, 0, 0.0164), (0, 0, 0), a[1], "y"),
                                      urdf_joint((0, 0, 0.054), (0, 0, 0), a[2], "y"),
                                      urdf_joint((0, 0, 0.0384), (0, 0, 0), a[3], "y")], (0, 0, 0.0267)) + translation[i]
        ours = link_point(allegro, torch.from_numpy(grasps.joints[i:i + 1]), grasps.poses[i:i + 1], "link_3.0_tip")
        np.testing.assert_allclose(ours, theirs, atol=2e-6)
