"""Refinement (Gauss-Newton through FK) and its use by ``Predictor.predict``, on the toy pincer."""

from __future__ import annotations

import pytest
import torch

from gripper_cvae import GripperError, load_gripper
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.gripper.collision import SelfCollision
from gripper_cvae.inference import Predictor
from gripper_cvae.inference.reductions import blocked_max, blocked_min
from gripper_cvae.inference.refinement import Refiner
from gripper_cvae.model.cvae import GripperCVAE
from tests.helpers import MANIFEST, TINY, write_gripper



@pytest.fixture
def pincer_gripper(pincer):
    return load_gripper(pincer, log=lambda *_: None)


def test_refinement_recovers_the_joints_from_a_perturbed_start(pincer_gripper):
    g = pincer_gripper
    batch = PairSampler(g, num_points=256).sample(20, seeded_generator(0, 9))
    k = g.kinematics
    start = (batch["joints"] + 0.15 * torch.randn(20, 3, generator=torch.Generator().manual_seed(1)))
    start = torch.maximum(torch.minimum(start, k.upper), k.lower)
    refined = Refiner(g, iterations=8, match_every=1)(batch["points"], start)
    before = (start - batch["joints"]).abs().mean()
    after = (refined - batch["joints"]).abs().mean()
    assert after < 0.2 * before
    assert torch.all(refined >= k.lower) and torch.all(refined <= k.upper)


def test_penalties_push_out_of_collision_and_back_into_the_limits(tmp_path):
    # fingertips 5 cm apart at rest: a 6 cm threshold makes half the configurations collide
    g = load_gripper(write_gripper(tmp_path / "close", manifest=MANIFEST.replace("delta: 0.02", "delta: 0.06")),
                     log=lambda *_: None)
    collision, k = SelfCollision(g), g.kinematics
    q = PairSampler(g).uniform_joints(4000, seeded_generator(0, 5))
    colliding = q[collision(g.keypoints_of(q)) > 0.005][:8]
    assert len(colliding) == 8
    far = torch.full((8, 16, 3), 10.0)  # no observed point within reach: only the penalties act
    refiner = Refiner(g, iterations=5, collision_weight=1.0)
    moved = refiner(far, colliding)
    assert (collision(g.keypoints_of(moved)) < 0.5 * collision(g.keypoints_of(colliding))).all()
    limits_only = Refiner(g, collision_weight=0.0)
    outside = k.upper[None].repeat(8, 1) + 0.2
    frames, d = limits_only._frames_and_derivatives(outside)
    step = limits_only._step(outside, far, limits_only._match(far, frames), frames, d)
    # the Gauss-Newton step of the quadratic limit penalty lands on the limit (up to the damping)
    assert step == pytest.approx(torch.full_like(step, -0.2 / (1 + limits_only.damping)), abs=1e-5)


def test_predict_selects_one_of_its_samples_and_refines(pincer):
    model = GripperCVAE(str(pincer), **TINY).eval()
    predictor = Predictor(model)
    batch = PairSampler(model.gripper, num_points=64).sample(6, seeded_generator(0, 4))
    samples = predictor.predict(batch["points"], 5, torch.Generator().manual_seed(0)).joints
    chosen = predictor.predict(batch["points"], 5, torch.Generator().manual_seed(0), select=True).joints
    assert chosen.shape == (6, 3)
    assert all(any(torch.equal(c, s) for s in candidates) for c, candidates in zip(chosen, samples))
    refined = predictor.predict(batch["points"], refine=4).joints
    plain = predictor.predict(batch["points"]).joints
    assert refined.shape == (6, 3) and not torch.allclose(refined, plain)
    assert (refined - batch["joints"]).abs().mean() < (plain - batch["joints"]).abs().mean()
    with pytest.raises(GripperError, match="refine needs one answer per cloud"):
        predictor.predict(batch["points"], 3, refine=2)


def _posed(g, n: int, seed: int, degrees: float, metres: float):
    """Clouds of ``g`` moved into random frames, and starts ``degrees`` / ``metres`` off their poses."""
    from pytorch_kinematics.transforms import so3_exp_map

    batch = PairSampler(g, num_points=256).sample(n, seeded_generator(0, seed))
    gen = torch.Generator().manual_seed(seed)
    pose = torch.eye(4).repeat(n, 1, 1)
    pose[:, :3, :3] = so3_exp_map(torch.randn(n, 3, generator=gen))
    pose[:, :3, 3] = torch.randn(n, 3, generator=gen) * 0.3
    cloud = batch["points"] @ pose[:, :3, :3].transpose(1, 2) + pose[:, None, :3, 3]
    axis = torch.nn.functional.normalize(torch.randn(n, 3, generator=gen), dim=-1)
    start = pose.clone()
    start[:, :3, :3] = so3_exp_map(axis * torch.deg2rad(torch.tensor(degrees))) @ pose[:, :3, :3]
    start[:, :3, 3] += torch.nn.functional.normalize(torch.randn(n, 3, generator=gen), dim=-1) * metres
    k = g.kinematics
    q0 = batch["joints"] + 0.1 * torch.randn(n, g.num_joints, generator=gen)
    return cloud, batch["joints"], pose, torch.maximum(torch.minimum(q0, k.upper), k.lower), start


def _pose_errors(estimate, truth):
    """Rotation error (degrees) and translation error (mm), ``(B,)`` each."""
    from gripper_cvae.model.pose import rotation_error_deg, translation_error_mm

    return rotation_error_deg(estimate, truth), translation_error_mm(estimate, truth)


def test_pose_and_joints_are_recovered_from_a_start_tens_of_degrees_off(pincer_gripper):
    g = pincer_gripper
    cloud, joints, pose, q0, start = _posed(g, 12, 3, degrees=30, metres=0.01)
    refiner = Refiner(g, iterations=12, robust_scale=0.003, robust_start=0.05, rigid_steps=6)
    q, found = refiner.refine_pose(cloud, q0, start)
    degrees, mm = _pose_errors(found, pose)
    assert degrees.max() < 0.5 and mm.max() < 1.0
    assert (q - joints).abs().mean() < 0.2 * (q0 - joints).abs().mean()
    assert torch.allclose(found[:, 3], torch.tensor([0.0, 0.0, 0.0, 1.0]).expand(12, 4))
    # no steps: the same pose back (the inverse taken and undone), the joints clamped
    same_q, same = refiner.refine_pose(cloud, q0, start, iterations=0)
    assert torch.allclose(same, start, atol=1e-6) and torch.equal(same_q, q0)


def test_a_refinement_split_in_two_spans_continues_one_schedule(pincer_gripper):
    """The second span goes on with the first's robust scale and rigid steps (the split falls inside
    them), so the two halves answer as the whole; a span outside the schedule is refused by name."""
    g = pincer_gripper
    cloud, joints, pose, q0, start = _posed(g, 6, 5, degrees=20, metres=0.01)
    refiner = Refiner(g, iterations=8, robust_scale=0.003, robust_start=0.05, rigid_steps=3)
    whole_q, whole = refiner.refine_pose(cloud, q0, start)
    for split in (2, 5):
        half_q, half = refiner.refine_pose(cloud, q0, start, span=(0, split))
        rest_q, rest = refiner.refine_pose(cloud, half_q, half, span=(split, 8))
        assert torch.allclose(rest, whole, atol=1e-5) and torch.allclose(rest_q, whole_q, atol=1e-5)
    # not the same as restarting the schedule: the second half at the first steps' wide scale and rigid
    restart_q, _ = refiner.refine_pose(cloud, *refiner.refine_pose(cloud, q0, start, span=(0, 5)), iterations=3)
    assert not torch.allclose(restart_q, whole_q, atol=1e-3)
    root = (cloud - pose[:, None, :3, 3]) @ pose[:, :3, :3]  # the joints-only steps read the root frame
    joint_steps = Refiner(g, iterations=6)
    rest_q = joint_steps(root, joint_steps(root, q0, span=(0, 3)), span=(3, 6))
    assert torch.allclose(rest_q, joint_steps(root, q0), atol=1e-5)
    with pytest.raises(GripperError, match=r"span \(3, 9\) is not a part of a 8-step refinement"):
        refiner.refine_pose(cloud, q0, start, span=(3, 9))


def test_the_robust_loss_keeps_foreign_points_from_pulling_the_hand(pincer_gripper):
    g = pincer_gripper
    cloud, joints, pose, q0, start = _posed(g, 12, 4, degrees=10, metres=0.005)
    # a third of the points replaced by a ball of 2 cm radius beside the hand (a grasped object)
    gen = torch.Generator().manual_seed(5)
    ball = torch.nn.functional.normalize(torch.randn(12, 128, 3, generator=gen), dim=-1) * 0.02
    centre = cloud.mean(1, keepdim=True) + (pose[:, :3, :3] @ torch.tensor([0.0, 0.0, 0.04]))[:, None]
    cloud = torch.cat([cloud[:, 128:], centre + ball], 1)
    robust = Refiner(g, iterations=12, robust_scale=0.003, robust_start=0.05, rigid_steps=6)
    plain = Refiner(g, iterations=12, max_distance=0.05, rigid_steps=6)
    degrees, mm = _pose_errors(robust.refine_pose(cloud, q0, start)[1], pose)
    plain_degrees, plain_mm = _pose_errors(plain.refine_pose(cloud, q0, start)[1], pose)
    # measured: 0.75 degrees, 3.5 mm (the ball touches the fingers: its nearest points still count)
    assert degrees.mean() < 1.0 and mm.mean() < 4.5
    assert plain_degrees.mean() > 5 * degrees.mean() and plain_mm.mean() > 2.5 * mm.mean()  # measured 9.6, 13.1


def test_on_one_view_the_hand_the_camera_would_see_is_drawn_to_it(pincer_gripper):
    """A camera's view (the project's sensor, the camera at the origin), starts 30 degrees and 1 cm
    off: with the camera the visible hand is drawn to the observed points too, and what the view
    hides is not; measured 3.8 degrees, 1.5 mm, 0.086 rad against 8.7 degrees, 4.6 mm, 0.126 rad
    without the camera, and 0.132 rad with nothing hidden (``occluder=0``: the fingers behind the
    others drawn to what hides them)."""
    from pytorch_kinematics.transforms import so3_exp_map

    from gripper_cvae.data.sensor import Sensor

    g, n = pincer_gripper, 24
    batch = PairSampler(g, num_points=256, sensor=Sensor(camera=True, view=True)).sample(n, seeded_generator(0, 3))
    cloud, joints, pose = batch["points"], batch["joints"], batch["pose"]
    gen = torch.Generator().manual_seed(3)
    axis = torch.nn.functional.normalize(torch.randn(n, 3, generator=gen), dim=-1)
    start = pose.clone()
    start[:, :3, :3] = so3_exp_map(axis * torch.deg2rad(torch.tensor(30.0))) @ pose[:, :3, :3]
    start[:, :3, 3] += torch.nn.functional.normalize(torch.randn(n, 3, generator=gen), dim=-1) * 0.01
    q0 = joints + 0.1 * torch.randn(n, g.num_joints, generator=gen)
    q0 = torch.maximum(torch.minimum(q0, g.kinematics.upper), g.kinematics.lower)
    schedule = dict(iterations=8, robust_scale=0.003, robust_start=0.05, rigid_steps=3)
    camera = torch.zeros(3)
    q, found = Refiner(g, **schedule).refine_pose(cloud, q0, start, camera=camera)
    plain_q, plain = Refiner(g, **schedule).refine_pose(cloud, q0, start)
    unhidden_q, _ = Refiner(g, occluder=0.0, **schedule).refine_pose(cloud, q0, start, camera=camera)
    degrees, mm = _pose_errors(found, pose)
    plain_degrees, plain_mm = _pose_errors(plain, pose)
    assert degrees.mean() < 0.6 * plain_degrees.mean() and mm.mean() < 0.5 * plain_mm.mean()
    error = (q - joints).abs().mean()
    assert error < 0.8 * (plain_q - joints).abs().mean() and error < 0.8 * (unhidden_q - joints).abs().mean()
    # no weight on the view's term: the refinement without a camera, step for step
    unweighted = Refiner(g, visible_weight=0.0, **schedule).refine_pose(cloud, q0, start, camera=camera)
    assert torch.allclose(unweighted[1], plain, atol=1e-5) and torch.allclose(unweighted[0], plain_q, atol=1e-5)


def test_the_blocked_min_and_max_are_min_and_max_with_the_first_index_as_argmin_and_argmax_find_it():
    gen = torch.Generator().manual_seed(3)
    ties = torch.randint(0, 4, (5, 7, 256), generator=gen).float()  # many equal minima in every row
    spread = torch.randn(2, 300, 1024, generator=gen)
    odd = torch.randn(3, 100, generator=gen)  # not a multiple of the block: min itself
    for d in (ties, spread, odd):
        value, index = blocked_min(d)
        assert torch.equal(index, d.argmin(-1)) and torch.equal(value, d.amin(-1))
        value, index = blocked_max(d)
        assert torch.equal(index, d.argmax(-1)) and torch.equal(value, d.amax(-1))


@pytest.mark.slow
def test_a_compiled_refiner_answers_as_the_eager_one(pincer_gripper):
    """``compile=True`` runs the same steps through torch.compile (a minute or so to build)."""
    g = pincer_gripper
    cloud, joints, pose, q0, start = _posed(g, 3, 3, degrees=10, metres=0.005)
    settings = dict(iterations=4, robust_scale=0.003, robust_start=0.02, rigid_steps=1)
    eager, compiled = Refiner(g, **settings), Refiner(g, compile=True, **settings)
    for a, b in zip(eager.refine_pose(cloud, q0, start), compiled.refine_pose(cloud, q0, start)):
        assert torch.allclose(a, b, atol=1e-5)
    assert torch.allclose(eager(cloud, q0), compiled(cloud, q0), atol=1e-5)  # the joints-only steps too


def test_compile_without_a_cpp_compiler_is_refused_by_name(pincer_gripper, monkeypatch):
    monkeypatch.setenv("CXX", "no-such-compiler-here")
    with pytest.raises(GripperError, match="no-such-compiler-here"):
        Refiner(pincer_gripper, compile=True)


def test_a_camera_view_is_refined_against_all_its_points(pincer):
    """One view is one side of the hand, and each of its points holds a joint: the refinement of a
    camera's view (``viewpoint="origin"``) fits all ``N`` of them, a complete cloud 256, and
    ``refine_points`` chooses. Refined from the true joints and pose, all 256 points of these views
    drift to 0.050 rad, half of them to 0.078 (measured)."""
    from gripper_cvae.data.sensor import Sensor

    model = GripperCVAE(str(pincer), pose=True, **{**TINY, "num_points": 256}).eval()
    assert Predictor(model, viewpoint="origin").observed_points() == 256
    assert Predictor(model).observed_points() == 256 and Predictor(model, refine_points=100).observed_points() == 100
    small = GripperCVAE(str(pincer), pose=True, **TINY).eval()  # 64 points
    assert Predictor(small, viewpoint="origin").observed_points() == 64 and Predictor(small).observed_points() == 256
    sensor = Sensor(camera=True, view=True, pinhole=True, range_noise_mm=1.0)
    batch = PairSampler(model.gripper, num_points=256, sensor=sensor).sample(24, seeded_generator(0, 3))
    errors = {}
    for points in (None, 128):
        predictor = Predictor(model, viewpoint="origin", refine_points=points)
        assert predictor.refiner().observed_points == predictor.observed_points()
        with torch.no_grad():
            q, _ = predictor.refiner().refine_pose(batch["points"], batch["joints"], batch["pose"], iterations=8,
                                                   camera=torch.zeros(3))
        errors[points] = (q - batch["joints"]).abs().mean()
    assert errors[None] < 0.8 * errors[128]
    with pytest.raises(GripperError, match="refine_points must be >= 1"):
        Predictor(model, refine_points=0)
