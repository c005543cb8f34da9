"""Refinement (Gauss-Newton through FK) and its use by ``Predictor.predict``, on the toy pincer."""

from __future__ import annotations

import pytest
import torch

from gripper_cvae import GripperError, load_gripper
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.gripper.collision import SelfCollision
from gripper_cvae.inference import Predictor
from gripper_cvae.inference.refinement import Refiner
from gripper_cvae.model.cvae import GripperCVAE
from tests.helpers import MANIFEST, write_gripper

TINY = dict(point_widths=(16, 32), joint_widths=(32,), decoder_widths=(64,), latent_dim=4, best_of=4, num_points=64)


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
    samples = predictor.predict(batch["points"], 5, torch.Generator().manual_seed(0))
    chosen = predictor.predict(batch["points"], 5, torch.Generator().manual_seed(0), select=True)
    assert chosen.shape == (6, 3)
    assert all(any(torch.equal(c, s) for s in candidates) for c, candidates in zip(chosen, samples))
    refined = predictor.predict(batch["points"], refine=4)
    plain = predictor.predict(batch["points"])
    assert refined.shape == (6, 3) and not torch.allclose(refined, plain)
    assert (refined - batch["joints"]).abs().mean() < (plain - batch["joints"]).abs().mean()
    with pytest.raises(GripperError, match="refine needs one answer per cloud"):
        predictor.predict(batch["points"], 3, refine=2)
