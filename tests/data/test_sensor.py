"""Sensor-like corruption of clouds: views, dropout, noise, outliers, and their use in the data."""

from __future__ import annotations

import pytest
import torch

from gripper_cvae import GripperError, load_gripper
from gripper_cvae.data.datamodule import GripperDataModule
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.data.scene import camera_directions, object_points, table_points
from gripper_cvae.data.sensor import Sensor, choose_index, farthest_index, refill, visible_from, visible_from_camera


def two_walls(n: int = 400) -> torch.Tensor:
    """``(1, 2n, 3)``: a 6 cm square at z = 0 and the same square 2 cm behind it (z = -0.02)."""
    xy = torch.rand(n, 2, generator=torch.Generator().manual_seed(0)) * 0.06
    front = torch.cat([xy, torch.zeros(n, 1)], 1)
    back = torch.cat([xy, torch.full((n, 1), -0.02)], 1)
    return torch.cat([front, back])[None]


def test_a_camera_sees_the_front_wall_and_not_the_one_behind():
    points = two_walls()
    seen = visible_from(points, torch.tensor([[0.0, 0.0, 1.0]]), pixel=0.004, tolerance=0.006)[0]
    assert seen[:400].float().mean() > 0.95 and seen[400:].float().mean() < 0.05
    from_behind = visible_from(points, torch.tensor([[0.0, 0.0, -1.0]]), pixel=0.004, tolerance=0.006)[0]
    assert from_behind[:400].float().mean() < 0.05 and from_behind[400:].float().mean() > 0.95


def square(side: float, z: float, n: int = 2500) -> torch.Tensor:
    """``(n, 3)``: a grid over a ``side``-metre square centred on the optical axis at depth ``z``."""
    a = torch.linspace(-side / 2, side / 2, int(n ** 0.5))
    x, y = torch.meshgrid(a, a, indexing="ij")
    return torch.stack([x.flatten(), y.flatten(), torch.full((x.numel(),), z)], -1)


def test_a_pinhole_sees_in_perspective_within_its_field_of_view():
    # a 10 cm square at 0.3 m covers the same angles as a 20 cm square at 0.6 m: it hides all of it,
    # where an orthographic view along z would hide only the far square's middle quarter
    near, far = square(0.1, 0.3), square(0.2, 0.6)
    points = torch.cat([near, far])[None]
    seen = visible_from_camera(points, pixel=0.008, tolerance=0.006)[0]
    assert seen[:len(near)].float().mean() > 0.99 and seen[len(near):].float().mean() < 0.02
    ortho = visible_from(points, torch.tensor([[0.0, 0.0, -1.0]]), pixel=0.004, tolerance=0.006)[0]
    assert 0.6 < ortho[len(near):].float().mean() < 0.8  # 3/4, less the splat's pixel around the near square
    # behind the camera or outside a 60-degree field of view: not seen
    aside = torch.tensor([[[0.0, 0.0, -0.5], [0.5, 0.0, 0.5], [0.25, 0.0, 0.5]]])  # tan 45 > tan 30 > tan 26.6
    assert visible_from_camera(aside, 0.008, 0.006, fov_degrees=60.0)[0].tolist() == [False, False, True]


def test_pinhole_range_noise_lies_along_each_points_ray_and_grows_with_depth():
    wide = torch.cat([square(0.4, 0.0, 400), square(0.4, 0.0, 400)[:, [0, 2, 1]]])[None]  # two crossed planes
    sensor = Sensor(camera=True, pinhole=True, range_noise_mm=2.0, distance_m=(0.5, 0.5))
    noisy, clean = (s.observe(wide.clone(), torch.Generator().manual_seed(1)) for s in
                    (sensor, Sensor(camera=True, pinhole=True, distance_m=(0.5, 0.5))))
    assert torch.equal(noisy["pose"], clean["pose"])  # the same camera drawn
    shift = noisy["points"][0] - clean["points"][0]
    ray = torch.nn.functional.normalize(clean["points"][0], dim=-1)
    along = (shift * ray).sum(-1)
    assert torch.linalg.cross(shift, ray).norm(dim=-1).max() < 1e-6  # along the ray from the camera
    depth = clean["points"][0].norm(dim=-1)
    assert along.div((depth / 0.5) ** 2).std().item() == pytest.approx(0.002, rel=0.1)
    # off-axis rays are not the optical axis: the noise is not along one direction
    assert torch.linalg.matrix_rank(shift, atol=1e-6) == 3


def test_refill_keeps_the_point_count_and_copies_only_kept_points():
    points = torch.arange(2 * 10 * 3, dtype=torch.float32).view(2, 10, 3)
    keep = torch.zeros(2, 10, dtype=torch.bool)
    keep[0, :3] = True  # cloud 1 keeps nothing: its first point survives
    out = refill(points, keep, torch.Generator().manual_seed(0))
    assert out.shape == points.shape
    assert torch.equal(out[0, :3], points[0, :3])
    assert all(any(torch.equal(p, q) for q in points[0, :3]) for p in out[0])
    assert (out[1] == points[1, 0]).all()


def test_noise_dropout_and_outliers_have_their_sizes():
    points = torch.rand(8, 2000, 3, generator=torch.Generator().manual_seed(0)) * 0.1
    gen = lambda: torch.Generator().manual_seed(1)  # noqa: E731
    noisy = Sensor(noise_mm=2.0)(points, gen())
    assert (noisy - points).std().item() == pytest.approx(0.002, rel=0.05)
    dropped = Sensor(dropout=0.5)(points, gen())
    distinct = torch.tensor([len(torch.unique(c, dim=0)) for c in dropped]).float().mean() / 2000
    assert distinct.item() == pytest.approx(0.5, abs=0.05)
    swapped = Sensor(outliers=0.1)(points, gen())
    assert (swapped != points).any(-1).float().mean().item() == pytest.approx(0.1, abs=0.02)
    assert Sensor()(points) is points and not Sensor().active
    assert Sensor(view=True, outliers=0.05).label == "view, outliers 5%"


@pytest.mark.parametrize("field, value, message", [
    ("dropout", 1.0, "sensor.dropout must be in"), ("outliers", -0.1, "sensor.outliers must be in"),
    ("noise_mm", -1.0, "sensor.noise_mm must be >= 0"), ("pixel_mm", 0.0, "sensor.pixel_mm must be > 0"),
    ("object", "teapot", "sensor.object must be one of none, any, sphere, cylinder, box; got 'teapot'"),
    ("distance_m", (0.5, 0.2), r"sensor.distance_m must be \[low, high\]"), ("cone_degrees", 0.0, "cone_degrees"),
    ("toward", (0.0, 0.0, 0.0), "sensor.toward must be a non-zero"),
    ("pinhole", True, "sensor.pinhole needs sensor.camera true"), ("fov_degrees", 180.0, "sensor.fov_degrees"),
    ("table_extent_m", -0.1, "sensor.table_extent_m must be >= 0"), ("foreign_share", 1.5, "sensor.foreign_share"),
    ("table_chance", -0.5, "sensor.table_chance must be in"),
    ("oversample", 0, "sensor.oversample must be a whole number >= 1"),
    ("occlusion", "exact", "sensor.occlusion must be zbuffer or mesh"), ("occlusion", "mesh", "sensor.occlusion mesh needs"),
    ("root_frame", True, "sensor.root_frame needs sensor.camera true"),
    ("root_error_deg", 5.0, "sensor.root_error_deg and root_error_mm need sensor.root_frame true"),
    ("root_error_mm", -1.0, "sensor.root_error_mm must be >= 0"),
])
def test_bad_sensor_settings_are_clear(field, value, message):
    with pytest.raises(GripperError, match=message):
        Sensor(**{field: value})


def test_the_data_module_corrupts_its_clouds_reproducibly(pincer):
    settings = dict(num_points=64, batch_size=16, batches_per_epoch=2, val_size=16, test_size=16)
    clean = GripperDataModule(str(pincer), **settings)
    viewed = GripperDataModule(str(pincer), sensor=Sensor(view=True, noise_mm=1.0), **settings)
    again = GripperDataModule(str(pincer), sensor=Sensor(view=True, noise_mm=1.0), **settings)
    batches = [next(iter(dm.train_dataloader())) for dm in (clean, viewed, again)]
    assert torch.equal(batches[0]["joints"], batches[1]["joints"])  # same configurations
    assert not torch.allclose(batches[0]["points"], batches[1]["points"])
    assert torch.equal(batches[1]["points"], batches[2]["points"])  # seeded
    assert viewed.hparams["sensor"]["view"] is True  # plain values in the checkpointed hyperparameters


def test_a_camera_around_the_hand_gives_its_frame_and_the_pose_that_undoes_it(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    clean = PairSampler(g, num_points=64).sample(32, seeded_generator(0, 1))
    seen = PairSampler(g, num_points=64, sensor=Sensor(camera=True, distance_m=(0.4, 0.6))).sample(
        32, seeded_generator(0, 1))
    pose = seen["pose"]
    assert torch.equal(seen["joints"], clean["joints"]) and "hand" not in seen
    back = (seen["points"] - pose[:, None, :3, 3]) @ pose[:, :3, :3]  # R^T (p - t)
    assert torch.allclose(back, clean["points"], atol=1e-6)
    assert torch.allclose(pose[:, :3, :3] @ pose[:, :3, :3].transpose(1, 2), torch.eye(3).expand(32, 3, 3), atol=1e-6)
    assert torch.linalg.det(pose[:, :3, :3]).sub(1).abs().max() < 1e-5  # rotations, not reflections
    depth = seen["points"].mean(1)[:, 2]  # the hand's centre on the optical axis, 0.4-0.6 m ahead
    assert torch.allclose(seen["points"].mean(1)[:, :2], torch.zeros(32, 2), atol=1e-6)
    assert depth.min() >= 0.4 - 1e-6 and depth.max() <= 0.6 + 1e-6 and depth.std() > 0.03


def test_a_camera_view_given_back_in_the_root_frame_is_the_same_view_without_its_pose(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    view = dict(camera=True, pinhole=True, view=True, range_noise_mm=1.0)
    seen = PairSampler(g, num_points=64, sensor=Sensor(**view)).sample(32, seeded_generator(0, 2))
    root = PairSampler(g, num_points=64, sensor=Sensor(**view, root_frame=True)).sample(32, seeded_generator(0, 2))
    assert "pose" not in root and Sensor(**view, root_frame=True).label.startswith("camera (root frame), pinhole view")
    pose = seen["pose"]
    back = (seen["points"] - pose[:, None, :3, 3]) @ pose[:, :3, :3]  # R^T (p - t): the camera's view, undone
    assert torch.allclose(root["points"], back, atol=1e-6) and torch.equal(root["joints"], seen["joints"])
    complete = PairSampler(g, num_points=64).sample(32, seeded_generator(0, 2))["points"]
    near = torch.cdist(complete, root["points"]).amin(2)  # complete points a view has nearby: one side
    assert 0.5 < (near < 0.004).float().mean() < 0.8  # measured 0.67


def test_a_root_frame_given_back_with_an_error_is_the_same_view_moved_rigidly_within_the_error(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    view = dict(camera=True, pinhole=True, view=True, range_noise_mm=1.0, root_frame=True)
    exact = PairSampler(g, num_points=64, sensor=Sensor(**view)).sample(64, seeded_generator(0, 2))
    sensor = Sensor(**view, root_error_deg=10.0, root_error_mm=8.0)
    off = PairSampler(g, num_points=64, sensor=sensor).sample(64, seeded_generator(0, 2))
    assert "off by up to 10 degrees and 8 mm" in sensor.label and torch.equal(off["joints"], exact["joints"])
    # the rigid motion taking each exact view onto its moved one (Kabsch on the same points, in order)
    a, b = exact["points"] - exact["points"].mean(1, keepdim=True), off["points"] - off["points"].mean(1, keepdim=True)
    u, _, vt = torch.linalg.svd(a.transpose(1, 2) @ b)
    rotation = (u @ vt).transpose(1, 2)  # b = a R^T
    assert torch.allclose(a @ rotation.transpose(1, 2), b, atol=1e-5)  # rigid: the view itself is unchanged
    angle = torch.rad2deg(torch.arccos(((rotation.diagonal(dim1=1, dim2=2).sum(-1) - 1) / 2).clamp(-1, 1)))
    centre, moved = exact["points"].mean(1, keepdim=True), off["points"].mean(1, keepdim=True)
    shift = (moved - centre @ rotation.transpose(1, 2))[:, 0]  # where the root frame's origin went
    assert angle.max() <= 10.0 + 1e-3 and angle.min() < 2.0 and angle.mean() == pytest.approx(5.0, abs=1.0)
    assert shift.norm(dim=-1).max() <= 0.008 + 1e-6 and shift.norm(dim=-1).mean() == pytest.approx(0.004, abs=0.001)


def test_camera_directions_fill_their_cone_and_range_noise_grows_with_depth():
    gen = torch.Generator().manual_seed(0)
    d = camera_directions(20000, gen, toward=(0.0, 1.0, 0.0), cone_degrees=60.0)
    cos = d[:, 1]
    assert torch.allclose(d.norm(dim=-1), torch.ones(20000), atol=1e-6)
    assert cos.min() >= 0.5 - 1e-6
    assert cos.mean().item() == pytest.approx(0.75, abs=0.01)  # uniform in solid angle: mean cos = (1 + 0.5) / 2
    flat = torch.zeros(1, 4000, 3)
    near = Sensor(range_noise_mm=2.0, distance_m=(0.25, 0.25)).observe(flat.clone(), torch.Generator().manual_seed(1))
    far = Sensor(range_noise_mm=2.0, distance_m=(1.0, 1.0)).observe(flat.clone(), torch.Generator().manual_seed(1))
    # 2 mm at 0.5 m: 0.5 mm at 0.25 m and 8 mm at 1 m, along the camera's ray
    assert near["points"].square().sum(-1).mean().sqrt().item() == pytest.approx(0.0005, rel=0.05)
    assert far["points"].square().sum(-1).mean().sqrt().item() == pytest.approx(0.008, rel=0.05)
    assert torch.linalg.matrix_rank(far["points"][0]) == 1  # along one ray direction only


def test_objects_and_tables_are_surfaces_where_they_belong():
    gen = torch.Generator().manual_seed(2)
    centre, size = torch.tensor([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0]]), torch.tensor([0.02, 0.03])
    ball = object_points(centre, size, 500, "sphere", gen)
    assert torch.allclose((ball - centre[:, None]).norm(dim=-1), size[:, None].expand(2, 500), atol=1e-6)
    for shape in ("cylinder", "box"):
        pts = object_points(centre, size, 500, shape, gen) - centre[:, None]
        reach = pts.norm(dim=-1)
        # a cylinder within radius s and half-height 2 s, a box within half-extents s: inside sqrt(5) s / sqrt(3) s
        assert (reach <= size[:, None] * (5 ** 0.5 if shape == "cylinder" else 3 ** 0.5) + 1e-6).all()
        assert reach.min() > 0.2 * size.min()  # on the surface, not inside near the centre
    hand = torch.rand(2, 300, 3, generator=gen) * 0.1
    direction = torch.tensor([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    table = table_points(hand, direction, 400, gen)
    centred = table - table.mean(1, keepdim=True)
    normal = torch.linalg.svd(centred).Vh[:, -1]  # the plane's normal: the direction of least spread
    assert torch.linalg.svdvals(centred)[:, -1].max() < 1e-5  # flat
    normal = normal * torch.sign((normal * direction).sum(-1, keepdim=True))
    tilt = torch.rad2deg(torch.acos((normal * direction).sum(-1)))
    assert ((tilt > 30 - 1e-3) & (tilt < 75 + 1e-3)).all()  # the camera sees its top, obliquely
    below = ((hand - table.mean(1, keepdim=True)) * normal[:, None]).sum(-1)
    assert (below >= -1e-6).all() and (below.amin(1) <= 0.02 + 1e-6).all()  # under the hand, within 2 cm


def test_a_grasped_object_and_a_table_join_the_cloud_labelled_and_hide_what_is_behind(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    clean = PairSampler(g, num_points=256).sample(16, seeded_generator(0, 3))
    sensor = Sensor(view=True, object="any", table=True)
    seen = PairSampler(g, num_points=256, sensor=sensor).sample(16, seeded_generator(0, 3))
    assert seen["points"].shape == (16, 256, 3) and seen["hand"].shape == (16, 256)
    # every point labelled as the hand's is one of the clean cloud's points, and no other is
    near = torch.cdist(seen["points"], clean["points"], compute_mode="donot_use_mm_for_euclid_dist").amin(-1) < 1e-7
    assert torch.equal(near, seen["hand"])
    foreign = 1 - seen["hand"].float().mean(1)
    assert (foreign > 0.05).all() and (foreign < 0.95).all()
    # the view: fewer distinct hand points than the clean cloud's 256
    assert all(len(torch.unique(p[h], dim=0)) < 200 for p, h in zip(seen["points"], seen["hand"]))


def test_views_with_and_without_foreign_points_mix(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    clean = PairSampler(g, num_points=128).sample(200, seeded_generator(0, 5))
    sensor = Sensor(camera=True, pinhole=True, view=True, object="any", table=True, foreign_share=0.4)
    seen = PairSampler(g, num_points=128, sensor=sensor).sample(200, seeded_generator(0, 5))
    alone = seen["hand"].all(1)
    assert alone.float().mean().item() == pytest.approx(0.6, abs=0.08)
    assert (1 - seen["hand"][~alone].float().mean(1)).min() > 0.05  # the others hold foreign points
    # a view of the hand alone is still a view: points of the clean cloud, one side of it
    back = (seen["points"] - seen["pose"][:, None, :3, 3]) @ seen["pose"][:, :3, :3]
    near, source = torch.cdist(back[alone], clean["points"][alone], compute_mode="donot_use_mm_for_euclid_dist").min(-1)
    assert near.max() < 1e-5
    seen_points = torch.tensor([len(torch.unique(c)) for c in source]).float()
    assert seen_points.mean() < 100  # copies of the points it sees, not all 128
    assert sensor.label.endswith("table (in 40% of them)")


def test_table_chance_leaves_some_objects_without_their_table(pincer):
    g = load_gripper(pincer, log=lambda *_: None)

    def tableless(chance):  # the share of the scenes whose foreign points all lie on the object
        sensor = Sensor(camera=True, pinhole=True, view=True, object="any", table=True, table_chance=chance)
        seen = PairSampler(g, num_points=128, sensor=sensor).sample(200, seeded_generator(0, 5))
        centre, spread = g.grasp_region(g.cloud_frames(seen["joints"]))
        back = (seen["points"] - seen["pose"][:, None, :3, 3]) @ seen["pose"][:, :3, :3]
        reach = (back - centre[:, None]).norm(dim=-1) / spread[:, None]  # in tip spreads: an object's within 2.3
        scenes = (~seen["hand"]).any(1)  # the object seen (a view may hide it behind the hand)
        assert scenes.float().mean() > 0.8
        return float((reach.masked_fill(seen["hand"], 0).amax(1) < 2.3)[scenes].float().mean()), sensor

    assert tableless(1.0)[0] < 0.05
    share, sensor = tableless(0.4)
    assert share == pytest.approx(0.6, abs=0.1)
    assert sensor.label.endswith("table (with 40% of the objects)")


def test_choose_index_takes_only_kept_points_and_all_of_them_when_few():
    keep = torch.zeros(2, 50, dtype=torch.bool)
    keep[0, ::2] = True  # 25 kept: 10 chosen, distinct
    keep[1, :3] = True  # 3 kept: all of them, then repeats
    idx = choose_index(keep, 10, torch.Generator().manual_seed(0))
    assert keep.gather(1, idx).all()
    assert len(set(idx[0].tolist())) == 10 and set(idx[1].tolist()) == {0, 1, 2}


def test_evaluate_reads_every_kind_of_sensor_field():
    import argparse

    from gripper_cvae.cli.evaluate import _sensor

    assert _sensor("object=any,table=true,distance_m=0.3:0.6,toward=1:0:0,range_noise_mm=1") == Sensor(
        object="any", table=True, distance_m=(0.3, 0.6), toward=(1.0, 0.0, 0.0), range_noise_mm=1.0)
    with pytest.raises(argparse.ArgumentTypeError, match="sensor field distance_m takes numbers joined by ':'"):
        _sensor("distance_m=near")
    with pytest.raises(argparse.ArgumentTypeError, match="sensor.object must be one of"):
        _sensor("object=teapot")


def test_a_share_of_the_clouds_stays_complete_and_clean(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    clean = PairSampler(g, num_points=64).sample(200, seeded_generator(0, 4))
    mixed = PairSampler(g, num_points=64, sensor=Sensor(view=True, object="sphere", noise_mm=1.0, share=0.3)).sample(
        200, seeded_generator(0, 4))
    untouched = (mixed["points"] == clean["points"]).all(-1).all(-1)
    assert untouched.float().mean().item() == pytest.approx(0.7, abs=0.08)
    assert mixed["hand"][untouched].all() and not mixed["hand"][~untouched].all()
    assert Sensor(view=True, share=0.5).label == "view (on 50% of the clouds)"


def test_an_oversampled_view_is_a_farthest_point_thinning_of_what_a_dense_cloud_shows(pincer):
    """``oversample 4``: 4 N hand points drawn for the view test, N farthest-point samples of the seen
    ones given; complete clean clouds thinned the same way (how much hidden surface a view lets through is
    measured against ray-cast views by benchmarks/sensor_vs_raycast.py)."""
    g = load_gripper(pincer, log=lambda *_: None)
    with pytest.raises(GripperError, match="sensor.oversample needs sensor.view true"):
        Sensor(oversample=2)
    dense = PairSampler(g, num_points=256).sample(40, seeded_generator(0, 6))  # the 4 x 64 points drawn
    sensor = Sensor(camera=True, pinhole=True, view=True, oversample=4, pixel_mm=3.0, object="sphere", table=True,
                    foreign_share=0.5, share=0.75)
    seen = PairSampler(g, num_points=64, sensor=sensor).sample(40, seeded_generator(0, 6))
    assert seen["points"].shape == (40, 64, 3) and seen["hand"].shape == (40, 64)
    assert "view of 4x dense samples" in sensor.label
    back = (seen["points"] - seen["pose"][:, None, :3, 3]) @ seen["pose"][:, :3, :3]  # the root frame
    near = torch.cdist(back, dense["points"], compute_mode="donot_use_mm_for_euclid_dist").amin(-1) < 1e-5
    assert torch.equal(near, seen["hand"])  # the hand's points are of the dense cloud, the others are not
    complete = seen["hand"].all(1) & (torch.tensor([len(torch.unique(p, dim=0)) for p in back]) == 64)
    assert complete.float().mean() > 0.15  # the clean quarter (and views that saw 64 points or more)
    # evenly spread: the smallest gap between chosen points is far above a random choice's
    gaps = torch.stack([torch.pdist(p).min() for p in back[complete]])
    random = torch.stack([torch.pdist(p[torch.randperm(256, generator=torch.Generator().manual_seed(i))[:64]]).min()
                          for i, p in enumerate(dense["points"][complete])])
    assert gaps.median() > 2 * random.median()


def test_farthest_index_spreads_its_choice_over_the_kept_points_and_repeats_when_few():
    points = torch.rand(3, 600, 3, generator=torch.Generator().manual_seed(0))
    keep = torch.rand(3, 600, generator=torch.Generator().manual_seed(1)) < 0.1  # ~60: all candidates (FARTHEST_POOL)
    keep[2] = False
    keep[2, :5] = True  # 5 kept: all of them, then repeats
    idx = farthest_index(points, keep, 32, torch.Generator().manual_seed(0))
    assert idx.shape == (3, 32) and keep.gather(1, idx).all()
    assert len(set(idx[0].tolist())) == 32 and set(idx[2].tolist()) == {0, 1, 2, 3, 4}
    # each chosen point is the kept point farthest from those chosen before it
    assert int(keep[0].sum()) <= 64
    chosen, rest = points[0, idx[0]], points[0, keep[0]]
    for k in range(1, 32):
        farthest = torch.cdist(rest, chosen[:k]).amin(1).max()
        assert torch.isclose(torch.cdist(chosen[k:k + 1], chosen[:k]).min(), farthest)
