"""Cloud files: .npy/.npz, .ply, .pcd, ROS 1 and ROS 2 bags, folders; NaN dropping; the resampling rule."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from gripper_cvae import GripperError
from gripper_cvae.data.cloud_files import model_clouds, read_clouds, resample
from tests.helpers import write_bag

RNG = np.random.default_rng(0)
CLOUD = RNG.uniform(-0.05, 0.05, (300, 3)).astype(np.float32)


def test_arrays_ply_and_pcd_read_as_the_same_points(tmp_path):
    import trimesh
    from pypcd4 import PointCloud

    np.save(tmp_path / "a.npy", CLOUD)
    np.savez(tmp_path / "b.npz", points=np.stack([CLOUD, CLOUD[::-1]]))
    trimesh.PointCloud(CLOUD).export(tmp_path / "c.ply")
    PointCloud.from_xyz_points(CLOUD).save(tmp_path / "d.pcd")
    frames = list(read_clouds(tmp_path))
    assert [f.label for f in frames] == ["a.npy", "b.npz[0]", "b.npz[1]", "c.ply", "d.pcd"]
    for f in frames:
        expected = CLOUD[::-1] if f.label == "b.npz[1]" else CLOUD
        assert torch.allclose(f.points, torch.from_numpy(expected.copy()), atol=1e-6), f.label
    assert frames[0].time == pytest.approx(os.path.getmtime(tmp_path / "a.npy"))  # a folder's files: their mtime
    assert frames[1].time is None  # the clouds of one array have no time of their own
    mm = next(read_clouds(tmp_path / "a.npy", units="mm"))
    assert torch.allclose(mm.points, torch.from_numpy(CLOUD) / 1000)


def test_nan_points_are_dropped_and_counted(tmp_path):
    cloud = CLOUD.copy()
    cloud[[3, 7, 8]] = np.nan
    np.save(tmp_path / "n.npy", cloud)
    (frame,) = read_clouds(tmp_path / "n.npy")
    assert frame.dropped == 3 and len(frame.points) == 297 and torch.isfinite(frame.points).all()
    np.save(tmp_path / "all.npy", np.full((5, 3), np.nan, np.float32))
    with pytest.raises(GripperError, match="all.npy: all.npy: no finite points"):
        list(read_clouds(tmp_path / "all.npy"))


@pytest.mark.parametrize("ros", [1, 2])
def test_a_bag_gives_one_cloud_per_message_with_its_stamp(tmp_path, ros):
    clouds = [CLOUD, CLOUD[:120] * 2]
    stamps = [1700000000.25, 1700000000.75]
    path = write_bag(tmp_path / ("grasp.bag" if ros == 1 else "grasp"), clouds, stamps, ros)
    frames = list(read_clouds(path))  # one PointCloud2 topic: no --topic needed
    assert [len(f.points) for f in frames] == [300, 120]
    for f, c, s in zip(frames, clouds, stamps):
        assert torch.allclose(f.points, torch.from_numpy(c.copy()), atol=1e-6)  # either byte order
        assert f.time == pytest.approx(s)
    assert frames[0].label == f"{path.name}:/camera/points[0]"
    with pytest.raises(GripperError, match="has no PointCloud2 topic '/depth'"):
        list(read_clouds(path, topic="/depth"))


def test_resampling_keeps_an_even_spread_or_repeats_points():
    big = torch.from_numpy(RNG.uniform(-1, 1, (5000, 3)).astype(np.float32))
    small = resample(big, 64, seed=0)
    assert small.shape == (64, 3) and torch.equal(small, resample(big, 64, seed=0))
    # farthest points spread out: their closest pair is far apart compared with a random subset's
    spread = torch.pdist(small).min()
    random = torch.pdist(big[torch.randperm(5000, generator=torch.Generator().manual_seed(0))[:64]]).min()
    assert spread > 3 * random
    few = torch.from_numpy(CLOUD[:10])
    grown = resample(few, 64, seed=1)
    assert grown.shape == (64, 3) and torch.equal(grown[:10], few)
    assert all(any(torch.equal(p, q) for q in few) for p in grown)
    with pytest.raises(GripperError, match="no finite points"):
        resample(torch.zeros(0, 3), 64)


def test_model_clouds_drop_missing_returns_and_resample_each_cloud_by_the_same_rule():
    exact = torch.from_numpy(CLOUD[:64]).expand(2, 64, 3)
    same, dropped = model_clouds(exact, 64)
    assert same is exact and dropped.tolist() == [0, 0]  # the model's count, all finite: untouched
    holed = torch.from_numpy(CLOUD.copy())
    holed[[0, 5]] = float("nan")
    points, dropped = model_clouds([holed, torch.from_numpy(CLOUD[:20])], 64)
    assert points.shape == (2, 64, 3) and dropped.tolist() == [2, 0]
    assert torch.equal(points[0], resample(holed[torch.isfinite(holed).all(-1)], 64, seed=0))
    assert torch.equal(points[1], resample(torch.from_numpy(CLOUD[:20]), 64, seed=1))
    with pytest.raises(GripperError, match=r"cloud 1 has no finite points \(3 points"):
        model_clouds([CLOUD, np.full((3, 3), np.nan)], 64)


def test_unknown_and_broken_files_are_named(tmp_path):
    (tmp_path / "x.txt").write_text("1 2 3")
    with pytest.raises(GripperError, match="x.txt: is not a cloud file this tool reads"):
        list(read_clouds(tmp_path / "x.txt"))
    (tmp_path / "bad.pcd").write_text("not a pcd")
    with pytest.raises(GripperError, match="bad.pcd: is not a readable PCD file"):
        list(read_clouds(tmp_path / "bad.pcd"))
    np.save(tmp_path / "flat.npy", np.zeros((4, 2)))
    with pytest.raises(GripperError, match=r"expected clouds of shape \(N, P, 3\) or \(P, 3\), got \(4, 2\)"):
        list(read_clouds(tmp_path / "flat.npy"))
    with pytest.raises(GripperError, match="missing: not found"):
        list(read_clouds(tmp_path / "missing"))
