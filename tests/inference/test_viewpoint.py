"""Hypothesis scores (``gripper_cvae.inference.viewpoint``): the whole-hand chamfer and the camera's view."""

from __future__ import annotations

import math

import pytest
import torch

from gripper_cvae import GripperError
from gripper_cvae.data.point_clouds import OWN_SEED, SurfaceSamples
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.gripper.gripper import load_gripper
from gripper_cvae.inference import Predictor
from gripper_cvae.inference.viewpoint import ViewScore
from gripper_cvae.model.cvae import GripperCVAE
from gripper_cvae.model.pose import compose, pose_matrix
from pytorch_kinematics.transforms import so3_exp_map
from tests.helpers import TINY


def views(g, n=12, seed=2, num_points=256):
    """One view of each of ``n`` hands in a camera's frame, with their true poses and joints."""
    sampler = PairSampler(g, num_points=num_points, sensor=Sensor(camera=True, view=True))
    return sampler.sample(n, seeded_generator(0, seed))


def about_centre(pose: torch.Tensor, points: torch.Tensor, degrees: float, seed: int) -> torch.Tensor:
    """``pose`` turned by ``degrees`` about a random axis through each cloud's centroid (in the cloud's frame)."""
    axis = torch.nn.functional.normalize(torch.randn(len(pose), 3, generator=torch.Generator().manual_seed(seed)), dim=1)
    turn = so3_exp_map(axis * math.radians(degrees))
    centre = points.mean(1)
    move = pose_matrix(turn, centre - (turn @ centre[..., None]).squeeze(-1))  # x -> R (x - c) + c
    return compose(move, pose)


def test_the_true_hypothesis_explains_its_view_best(pincer):
    g = load_gripper(pincer, log=lambda *_: None)
    batch = views(g)
    score = ViewScore(g, SurfaceSamples(g, OWN_SEED))
    wrong = [about_centre(batch["pose"], batch["points"], d, i) for i, d in enumerate((20, 45, 90, 180))]
    poses = torch.stack([batch["pose"], *wrong], 1)  # (B, 5, 4, 4): the truth first
    joints = batch["joints"][:, None].expand(-1, 5, -1)
    ranked = score(batch["points"], poses, joints)
    assert ranked.shape == (12, 5) and (ranked.argmin(1) == 0).float().mean() >= 0.9
    # the hand moved 3 cm toward the camera: where it stands the camera saw through it (free space)
    toward = batch["pose"].clone()
    toward[:, :3, 3] -= 0.03 * torch.nn.functional.normalize(batch["points"].mean(1), dim=1)
    pair = score(batch["points"], torch.stack([batch["pose"], toward], 1), joints[:, :2])
    assert torch.all(pair[:, 0] < pair[:, 1])


def test_a_viewpoint_needs_a_model_that_reads_any_frame_and_changes_the_ranking_steps(pincer):
    root = GripperCVAE(str(pincer), **TINY).eval()
    with pytest.raises(GripperError, match="viewpoint origin .* needs a model that reads any frame"):
        Predictor(root, viewpoint="origin")
    with pytest.raises(GripperError, match="viewpoint must be none or origin"):
        Predictor(root, viewpoint="camera")
    any_frame = GripperCVAE(str(pincer), pose=True, **TINY).eval()
    predictor = Predictor(any_frame, viewpoint="origin", pose_hypotheses=3)
    steps = predictor.pipeline(4, select=True).steps
    assert isinstance(steps[1].score, ViewScore) and steps[1].score is steps[3].score  # pose_hypotheses, select
    answer = predictor.predict(views(any_frame.gripper, 4)["points"], 4, torch.Generator().manual_seed(0), select=True)
    assert answer.joints.shape == (4, 3) and answer.estimated_pose
    with pytest.raises(GripperError, match="a viewpoint needs clouds in the camera's frame"):
        ViewScore(any_frame.gripper, predictor.surface())(torch.zeros(1, 8, 3), None, torch.zeros(1, 2, 3))


def test_foreign_points_weighted_out_of_a_score_change_nothing(pincer):
    """A hand mask's weights: points of weight 0 (an object beside the hand) are neither explained by a
    hypothesis nor explain it, in both scores; without the weights they change the ranking."""
    g = load_gripper(pincer, log=lambda *_: None)
    batch = views(g, n=6, num_points=64)  # with the foreign points, no more than the 128 the scores compare
    predictor = Predictor(GripperCVAE(str(pincer), pose=True, **TINY).eval())
    wrong = about_centre(batch["pose"], batch["points"], 90, 0)
    poses = torch.stack([batch["pose"], wrong], 1)
    joints = batch["joints"][:, None].expand(-1, 2, -1)
    # a 2 cm box of foreign points 20 cm beside each hand, across the camera's line of sight: on no ray of the
    # hand's, so it bounds no free space
    centre = batch["points"].mean(1, keepdim=True)
    side = torch.nn.functional.normalize(torch.linalg.cross(centre, torch.tensor([[[1.0, 0.0, 0.0]]]).expand_as(centre)),
                                         dim=-1)
    junk = centre + 0.2 * side + 0.02 * torch.rand(6, 64, 3, generator=torch.Generator().manual_seed(1))
    cluttered = torch.cat([batch["points"], junk], 1)
    weights = torch.cat([torch.ones(6, 64), torch.zeros(6, 64)], 1)
    for score in (ViewScore(g, SurfaceSamples(g, OWN_SEED)), predictor.hypothesis_score()):
        clean = score(batch["points"], poses, joints)
        masked = score(cluttered, poses, joints, weights)
        assert torch.allclose(masked, clean, rtol=1e-4, atol=1e-9)
        assert not torch.allclose(score(cluttered, poses, joints), clean, rtol=1e-2)


def test_a_hand_the_camera_should_see_costs_where_nothing_was_seen_and_not_where_something_nearer_hides_it(pincer):
    """The visible hand -> observed term: take away each view's points on one side of its centroid.
    Where the camera then saw nothing, the true hand's samples there are charged; where the same points
    are moved 3 cm toward the camera (an object in front of the hand, weighted out by a mask), the hand
    behind them is hidden and costs what the whole view did."""
    g = load_gripper(pincer, log=lambda *_: None)
    batch = views(g, n=12, num_points=256)
    points, pose, joints = batch["points"], batch["pose"][:, None], batch["joints"][:, None]
    side = torch.nn.functional.normalize(torch.linalg.cross(points.mean(1), torch.tensor([[0.0, 1.0, 0.0]]).expand(12, 3)),
                                         dim=-1)
    taken = ((points - points.mean(1, keepdim=True)) * side[:, None]).sum(-1) > 0  # (B, N): about half of each view
    score = ViewScore(g, SurfaceSamples(g, OWN_SEED))
    whole = score(points, pose, joints)[:, 0]
    # the taken points replaced by copies of kept ones (the same count, nothing seen where they were)
    first_kept = (~taken).float().argmax(1)
    gone = torch.where(taken[..., None], points[torch.arange(12), first_kept][:, None], points)
    unseen = score(gone, pose, joints)[:, 0]
    toward = points * (1 - 0.03 / points.norm(dim=-1, keepdim=True))  # 3 cm nearer the camera on each ray
    occluded = torch.where(taken[..., None], toward, points)
    hidden = score(occluded, pose, joints, (~taken).float())[:, 0]
    assert torch.all(unseen > whole + 0.002)  # 2 mm more a sample on average: half the hand unexplained
    assert (hidden - whole).abs().mean() < 0.25 * (unseen - whole).mean()
    # without the rule (no observed point hides a sample) the hand behind the object costs as if unseen
    blind = ViewScore(g, SurfaceSamples(g, OWN_SEED), occluder=0.0)(occluded, pose, joints, (~taken).float())[:, 0]
    assert (blind - whole).mean() > 0.5 * (unseen - whole).mean()


def test_points_no_hand_can_explain_cost_every_hypothesis_the_same(pincer):
    """Foreign points beside each hand, twice as many as the hand's own, that no mask weighted out: the
    observed -> visible distance stops at ``reach``, so they cost the truth and a pose moved toward them
    alike, and the truth ranks first; unbounded (the distance as it is), the moved pose wins on most."""
    g = load_gripper(pincer, log=lambda *_: None)
    batch = views(g, n=12, num_points=128)
    points, joints = batch["points"], batch["joints"][:, None].expand(-1, 2, -1)
    centre = points.mean(1, keepdim=True)
    side = torch.nn.functional.normalize(torch.linalg.cross(centre, torch.tensor([[[1.0, 0.0, 0.0]]]).expand_as(centre)),
                                         dim=-1)
    junk = torch.cat([points + 0.06 * side, points + 0.063 * side], 1)  # the hand's shape 6 cm beside it, twice
    moved = batch["pose"].clone()
    moved[:, :3, 3] += 0.03 * side[:, 0]  # the hand half way toward the junk
    poses = torch.stack([batch["pose"], moved], 1)
    cluttered = torch.cat([points, junk], 1)
    bounded = ViewScore(g, SurfaceSamples(g, OWN_SEED))(cluttered, poses, joints)
    unbounded = ViewScore(g, SurfaceSamples(g, OWN_SEED), reach=1e3)(cluttered, poses, joints)
    assert torch.all(bounded[:, 0] < bounded[:, 1])
    assert (unbounded[:, 1] < unbounded[:, 0]).float().mean() >= 0.6
