"""Scene preparation (crop, voxel grid, the table's plane, outliers) on scenes built here, and its use by
``Predictor`` and ``predict``."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gripper_cvae import GripperError
from gripper_cvae.data.preparation import ScenePreparation, voxel_grid
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.gripper.gripper import load_gripper


def scene(pincer, tilt_degrees: float = 25.0):
    """The pincer's complete cloud half a metre in front of a camera, a 0.6 m table 15 mm under its lowest
    point (tilted, 1 mm noise), and 40 stray points; the parts' masks."""
    g = load_gripper(pincer, log=lambda *_: None)
    hand = PairSampler(g, num_points=512).sample(1, seeded_generator(0, 3))["points"][0] + torch.tensor([0, 0, 0.5])
    gen = torch.Generator().manual_seed(4)
    angle = math.radians(tilt_degrees)
    normal = torch.tensor([0.0, math.sin(angle), -math.cos(angle)])  # facing the camera at the origin
    u = torch.nn.functional.normalize(torch.linalg.cross(normal, torch.tensor([1.0, 0, 0])), dim=0)
    v = torch.linalg.cross(normal, u)
    height = (hand @ normal).max() + 0.015  # the table's plane: normal . x = height, beyond the hand
    ab = (torch.rand(4000, 2, generator=gen) - 0.5) * 0.6
    table = height * normal + ab[:, :1] * u + ab[:, 1:] * v + 0.001 * torch.randn(4000, 3, generator=gen)
    table = table + (hand.mean(0) - (hand.mean(0) @ normal) * normal)  # centred under the hand
    strays = torch.rand(40, 3, generator=gen) * torch.tensor([0.4, 0.4, 0.1]) + torch.tensor([-0.2, -0.2, 0.15])
    points = torch.cat([hand, table, strays])
    part = torch.cat([torch.zeros(len(hand)), torch.ones(len(table)), 2 * torch.ones(len(strays))]).long()
    return points, part, normal


def test_the_plane_is_found_and_no_hand_point_is_lost_to_it(pincer):
    points, part, normal = scene(pincer)
    prepared = ScenePreparation(plane_mm=5)(points)
    n = prepared.plane[:3]
    assert math.degrees(math.acos(min(1.0, abs(float(n @ normal))))) < 2.0  # the table's own plane
    kept = {tuple(p) for p in prepared.points.tolist()}
    hand_kept = sum(tuple(p) in kept for p in points[part == 0].tolist())
    table_kept = sum(tuple(p) in kept for p in points[part == 1].tolist())
    assert hand_kept == int((part == 0).sum()) and table_kept < 0.02 * int((part == 1).sum())
    assert prepared.removed == {"plane": len(points) - len(prepared.points)}


def test_a_palm_is_not_a_table(pincer):
    points, part, _ = scene(pincer)
    hand = points[part == 0]
    prepared = ScenePreparation(plane_mm=5)(hand)  # the hand alone: its flattest part is a hand's width
    assert prepared.removed == {"plane": 0} and prepared.plane is None and len(prepared.points) == len(hand)


def test_outliers_and_the_crop_remove_strays_and_report_counts(pincer):
    points, part, _ = scene(pincer)
    prepared = ScenePreparation(plane_mm=5, outlier_std=2.0)(points)
    kept = {tuple(p) for p in prepared.points.tolist()}
    strays_kept = sum(tuple(p) in kept for p in points[part == 2].tolist())
    hand_kept = sum(tuple(p) in kept for p in points[part == 0].tolist())
    assert strays_kept <= 4 and hand_kept >= 0.99 * int((part == 0).sum())
    assert sum(prepared.removed.values()) == len(points) - len(prepared.points) and set(prepared.removed) == {
        "plane", "outliers"}
    box = ScenePreparation(crop=(-10, -10, 0.3, 10, 10, 10))(points)  # nearer than 0.3 m: the 40 strays, by design
    assert box.removed == {"crop": 40} and len(box.points) == int((part < 2).sum())


def test_the_voxel_grid_keeps_one_point_per_occupied_voxel():
    gen = torch.Generator().manual_seed(0)
    points = torch.rand(20000, 3, generator=gen) * 0.05
    grid = voxel_grid(points, 0.005)
    occupied = {tuple(c) for c in np.floor(points.numpy() / 0.005).astype(np.int64).tolist()}
    assert len(grid) == len(occupied) and len(grid) <= 1000  # 10 x 10 x 10 voxels at most
    # each kept point is a mean of its voxel's points: it lies in that voxel
    assert {tuple(c) for c in np.floor(grid.numpy() / 0.005).astype(np.int64).tolist()} == occupied
    prepared = ScenePreparation(voxel_mm=5)(points)
    assert prepared.removed == {"voxel": 20000 - len(grid)}


def test_bad_settings_and_an_empty_result_are_named(pincer):
    with pytest.raises(GripperError, match=r"scene.crop must be \[xmin, ymin, zmin, xmax, ymax, zmax\]"):
        ScenePreparation(crop=(0, 0, 0, -1, 1, 1))
    with pytest.raises(GripperError, match="scene.voxel_mm must be 0"):
        ScenePreparation(voxel_mm=-1)
    points, _, _ = scene(pincer)
    with pytest.raises(GripperError, match=r"scan\[2\]: 0 points are left after scene preparation \(removed: crop "):
        ScenePreparation(crop=(5, 5, 5, 6, 6, 6))(points, "scan[2]")


def test_a_camera_scene_is_answered_after_preparation_where_it_was_refused(tmp_path, monkeypatch, capsys):
    from gripper_cvae import Predictor, load_model
    from gripper_cvae.cli.main import main
    from gripper_cvae.data.sensor import Sensor
    from gripper_cvae.model.pretrained import pretrained_checkpoint
    from tests.helpers import CSV

    pair = Predictor(load_model(pretrained_checkpoint("allegro", "dense", "any")), pose_hypotheses=4)
    cam = PairSampler(pair.model.gripper, num_points=512, sensor=Sensor(camera=True)).sample(1, seeded_generator(0, 8))
    hand = cam["points"][0]
    gen = torch.Generator().manual_seed(5)
    # a wall behind the hand, 2 m wide, facing the camera: wider than twice the largest training cloud
    # of the shipped model, which saw tables (0.84 m across)
    far = (hand.norm(dim=1).max() + 0.05).item()
    axis = torch.nn.functional.normalize(hand.mean(0), dim=0)
    u = torch.nn.functional.normalize(torch.linalg.cross(axis, torch.tensor([1.0, 0, 0])), dim=0)
    v = torch.linalg.cross(axis, u)
    ab = (torch.rand(6000, 2, generator=gen) - 0.5) * 2.0
    wall = far * axis + ab[:, :1] * u + ab[:, 1:] * v
    cloud = torch.cat([hand, wall])
    with pytest.raises(GripperError, match="across"):  # the wall's extent: unlike any training cloud
        pair.predict(cloud[None])
    prepared = Predictor(pair.model, pose_hypotheses=4, scene=ScenePreparation(plane_mm=5))
    answer = prepared.predict(cloud[None])
    assert prepared.pipeline().names[0] == "prepare_scene" and answer.removed["plane"].item() >= 5900
    assert answer.counts.item() <= len(hand) + 100 and answer.joints.shape == (1, 16)
    # the command line: --data.scene.* prepares each cloud as it is read, and says what it removed
    monkeypatch.chdir(tmp_path)
    np.save(tmp_path / "scene.npy", cloud.numpy())
    assert main(["predict", "--frame", "any", "--joints_ckpt_path", "none", "--predictor.pose_hypotheses", "4",
                 "--data.path", "scene.npy", "--data.scene.plane_mm", "5", *CSV]) == 0
    out = capsys.readouterr().out
    assert f"scene preparation removed plane {answer.removed['plane'].item()} from 1 cloud(s)" in out
    assert np.allclose(np.load(tmp_path / "scene.joints.npy"), answer.joints.numpy(), atol=1e-5)
