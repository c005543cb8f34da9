"""The three cloud kinds: points on the meshes, palm-facing handprints, clusters within R."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from gripper_cvae import load_gripper
from gripper_cvae.data.point_clouds import CloudKind, CloudSampler, SurfaceSamples, cluster_centres, farthest_walk
from tests.helpers import LOCK_LOG, wait_until_blocked


@pytest.fixture(scope="module", params=["allegro", "barrett"])
def setup(request):
    g = load_gripper(request.param)
    return g, SurfaceSamples(g)


def posed(g, n=6, seed=0):
    q = g.kinematics.denormalise(torch.rand(n, g.num_joints, generator=torch.Generator().manual_seed(seed)))
    return g.cloud_frames(q)


@pytest.mark.parametrize("kind", list(CloudKind))
def test_every_point_lies_on_its_link_mesh(setup, kind):
    g, surface = setup
    cs = CloudSampler(g, surface, kind, 256)
    frames = posed(g, 3)
    pts = cs(frames, torch.Generator().manual_seed(0))
    assert pts.shape == (3, 256, 3)
    for c, link in enumerate(g.cloud_links):
        slots = (cs.slot_link == c).nonzero().flatten()
        if len(slots) == 0:
            continue
        for b in range(3):
            local = (pts[b, slots] - frames[b, c, :, 3]) @ frames[b, c, :, :3]  # back into the link frame
            _, dist, _ = trimesh.proximity.closest_point(g.meshes[link], local.double().numpy())
            assert dist.max() < 1e-4, (link, dist.max())


def test_handprint_points_face_the_palm_side(setup):
    g, surface = setup
    cs = CloudSampler(g, surface, CloudKind.HANDPRINT, 512)
    rot0 = g.cloud_frames(g.q_zero[None])[..., :3]
    # every pool sample's normal at q = 0 faces its link's handprint direction
    pool = cs.pool.numpy()
    owner = cs.slot_link.numpy()
    for c in np.unique(owner):
        link_pts = surface.points[surface.link == c]
        link_nrm = surface.normals[surface.link == c]
        starts, sizes = cs.cell_start[cs.slot_link == c], cs.cell_size[cs.slot_link == c].long()
        rows = torch.cat([torch.arange(s, s + n) for s, n in zip(starts.tolist(), sizes.tolist())]).numpy()
        for p in pool[rows]:
            normal = link_nrm[np.linalg.norm(link_pts - p, axis=1).argmin()]
            world = rot0[0, c].numpy() @ normal
            assert world @ g.handprint_dirs[c].numpy() > 0
    dense = CloudSampler(g, surface, CloudKind.DENSE, 512)
    assert len(cs.pool) < 0.6 * len(dense.pool)  # roughly the inner half of the hand


def test_cluster_points_lie_within_r_of_their_centre(setup):
    g, surface = setup
    cs = CloudSampler(g, surface, CloudKind.CLUSTER, 252)
    local = cs.sample_local(4, torch.Generator().manual_seed(0))
    counts = torch.bincount(cs.slot_link, minlength=len(g.cloud_links))
    assert counts.max() - counts.min() <= 1  # shared evenly between links
    centres = torch.tensor(cluster_centres(g, surface))
    for c in range(len(g.cloud_links)):
        pts = local[:, cs.slot_link == c].reshape(-1, 3)
        radius = g.manifest.clouds.cluster_ratio * g.radius[c]
        assert (pts - centres[c]).norm(dim=-1).max() <= radius + 1e-6


def test_same_seed_same_clouds_other_seed_other_clouds(setup):
    g, surface = setup
    cs = CloudSampler(g, surface, CloudKind.DENSE, 512)
    frames = posed(g, 4)
    a = cs(frames, torch.Generator().manual_seed(7))
    b = cs(frames, torch.Generator().manual_seed(7))
    c = cs(frames, torch.Generator().manual_seed(8))
    assert torch.equal(a, b)
    assert not torch.allclose(a, c)
    assert torch.equal(torch.tensor(SurfaceSamples(g).points), torch.tensor(surface.points))  # cached, stable


def test_dense_points_are_evenly_spread(setup):
    g, surface = setup
    cs = CloudSampler(g, surface, CloudKind.DENSE, 512)
    pts = cs(posed(g, 1), torch.Generator().manual_seed(0))[0]
    d = torch.cdist(pts, pts) + torch.eye(512)
    # one point per Voronoi cell: no two points coincide, unlike i.i.d. draws from the pool
    assert (d.min(dim=1).values > 1e-4).float().mean() > 0.98


def test_uniform_share_draws_that_share_of_the_clouds_anywhere_on_each_link(setup):
    g, surface = setup
    mixed = CloudSampler(g, surface, CloudKind.DENSE, 512, uniform_share=0.5)
    index = {tuple(p): i for i, p in enumerate(mixed.pool.tolist())}
    draws = mixed.sample_local(400, torch.Generator().manual_seed(0))
    rows = torch.tensor([[index[tuple(p)] for p in cloud] for cloud in draws.tolist()])  # (400, N) pool rows
    in_link = (rows >= mixed.link_start) & (rows < mixed.link_start + mixed.link_size.long())
    in_cell = (rows >= mixed.cell_start) & (rows < mixed.cell_start + mixed.cell_size.long())
    assert in_link.all()  # always on the slot's own link
    even_draws = in_cell.all(1).float().mean().item()
    assert 0.4 < even_draws < 0.6  # about half the draws keep one point per cell, the rest do not
    # an area-uniform cloud is clumped: its points' nearest neighbours are closer than an even cloud's
    frames = posed(g, 1)

    def nearest(cloud: torch.Tensor) -> float:
        return (torch.cdist(cloud, cloud) + torch.eye(len(cloud))).min(1).values.mean().item()

    even = CloudSampler(g, surface, CloudKind.DENSE, 512)(frames, torch.Generator().manual_seed(0))[0]
    anywhere = CloudSampler(g, surface, CloudKind.DENSE, 512, uniform_share=1.0)(frames,
                                                                              torch.Generator().manual_seed(0))[0]
    assert nearest(anywhere) < 0.9 * nearest(even)  # measured 0.83 (Allegro)


def test_a_second_process_waits_for_the_surface_cache_lock(pincer, tmp_path, monkeypatch):
    """While one process holds the cache file's lock, another neither samples nor writes; once
    it is released, the other finishes and leaves one file, no temporary."""
    import os
    import subprocess
    import sys

    from filelock import FileLock

    monkeypatch.setenv("GRIPPER_CVAE_CACHE", str(tmp_path / "cache"))
    g = load_gripper(pincer, log=lambda *_: None)
    reference = SurfaceSamples(g, 7)  # the counts, and the points the other process must find
    path = SurfaceSamples.cache_file(g, 7, np.bincount(reference.link))
    assert path.is_file()
    path.unlink()
    code = LOCK_LOG + ("import sys, numpy as np; from gripper_cvae import load_gripper; "
            "from gripper_cvae.data.point_clouds import SurfaceSamples; "
            "np.save(sys.argv[2], SurfaceSamples(load_gripper(sys.argv[1], log=lambda *_: None), 7).points)")
    with FileLock(str(path.with_suffix(".lock"))) as lock:
        proc = subprocess.Popen([sys.executable, "-c", code, str(pincer), str(tmp_path / "points.npy")],
                                env={**os.environ}, stderr=subprocess.PIPE, text=True)
        wait_until_blocked(proc, Path(lock.lock_file))
        assert not path.exists()  # it waits on the lock, having written nothing
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-2000:]
    assert sorted(p.name for p in path.parent.iterdir()) == sorted([path.name, path.with_suffix(".lock").name])
    assert np.array_equal(np.load(tmp_path / "points.npy"), reference.points)


def test_farthest_walk_takes_each_cloud_alone_as_one_cloud_and_never_a_padded_slot():
    rng = np.random.default_rng(0)
    clouds = rng.normal(size=(3, 400, 3)).astype(np.float32)
    sizes = [400, 250, 37]  # the last rows padded: their slots must never be chosen
    dist = np.where(np.arange(400) < np.array(sizes)[:, None], np.float32(np.inf), np.float32(-1.0))
    start = np.array([5, 0, 36])
    batched = farthest_walk(np.ascontiguousarray(clouds.transpose(2, 0, 1)), dist, start, 32)
    for row, (cloud, size) in enumerate(zip(clouds, sizes)):
        assert (batched[row] < size).all() and len(set(batched[row].tolist())) == 32
        alone = farthest_walk(np.ascontiguousarray(cloud[:size].T[:, None]), np.full((1, size), np.inf, np.float32),
                              start[row:row + 1], 32)[0]
        assert np.array_equal(batched[row], alone)
        # each point is the one farthest from those chosen before it
        chosen = cloud[batched[row]]
        for k in range(1, 32):
            gap = np.linalg.norm(cloud[:size, None] - chosen[None, :k], axis=-1).min(1)
            assert np.isclose(np.linalg.norm(chosen[k] - chosen[:k], axis=-1).min(), gap.max())
