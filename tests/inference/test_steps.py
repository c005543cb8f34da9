"""Each named step of the inference pipeline on its own (``gripper_cvae.inference.steps``), on the toy pincer."""

from __future__ import annotations

import pytest
import torch

from gripper_cvae import GripperError
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.inference import Predictor
from gripper_cvae.inference.fitting import chamfer
from gripper_cvae.inference.steps import (CheckInput, Decode, FitCheck, FitScore, HandWeights, Pipeline,
                                          PickHypothesis, PoseHypotheses, Read, Refine, RefinePose, Select,
                                          Transition, WarmStart)
from gripper_cvae.model.cvae import GripperCVAE
from gripper_cvae.model.pose import perturb, rotation_error_deg
from tests.helpers import TINY


@pytest.fixture
def root(pincer):
    return Predictor(GripperCVAE(str(pincer), **TINY).eval())


@pytest.fixture
def batch(root):
    return PairSampler(root.model.gripper, num_points=64).sample(6, seeded_generator(0, 5))


def checked(predictor, points) -> Transition:
    step = CheckInput(64, "m", predictor.training_range, frame=True)
    return step(Transition(points))


def test_check_input_resamples_drops_nan_counts_and_converts_units(root, batch):
    cloud = torch.cat([batch["points"][0], batch["points"][1][:36]]) * 1000  # 100 points, millimetres
    cloud[:7] = float("nan")
    t = CheckInput(64, "mm", root.training_range, frame=True)(Transition([cloud, batch["points"][2] * 1000]))
    assert t.points.shape == (2, 64, 3) and t.dropped.tolist() == [7, 0] and t.counts.tolist() == [93, 64]
    assert t.points.abs().max() < 0.5  # metres now
    with pytest.raises(GripperError, match="millimetres"):
        checked(root, batch["points"] * 1000)
    moved = batch["points"] + torch.tensor([0.0, 0.0, 0.5])  # the right size, half a metre off: another frame
    with pytest.raises(GripperError, match="frame"):
        checked(root, moved)
    CheckInput(64, "m", root.training_range, frame=False)(Transition(moved))  # a model that reads any frame
    with pytest.raises(GripperError, match="units must be one of"):
        CheckInput(64, "inch", root.training_range, frame=True)


def test_read_sets_the_decoder_and_reads_the_clouds_in_the_current_root_frame(root, batch):
    t = Read(root.model)(checked(root, batch["points"]))
    assert t.decoder is root.model and torch.equal(t.features, root.model.read(batch["points"]))
    # with a pose, the cloud is read moved into it: the features of the root-frame cloud come back
    pose = torch.eye(4).repeat(6, 1, 1)
    pose[:, :3, 3] = torch.tensor([0.1, -0.2, 0.4])
    moved = batch["points"] + pose[:, None, :3, 3]
    posed = Read(root.model)(Transition(moved, pose=pose))
    assert torch.allclose(posed.features, t.features, atol=1e-5)


def test_decode_clamps_onto_the_limits_and_counts_what_it_clamped(root, batch):
    t = Read(root.model)(checked(root, batch["points"]))
    k = root.model.kinematics
    with torch.no_grad():
        root.model.decoder[-1].bias.fill_(50.0)  # every normalised answer far above 1: all clamped
    out = Decode()(t)
    assert torch.equal(out.joints, k.upper.expand(6, -1)) and out.clamped.tolist() == [6, 6, 6]
    samples = Decode(4, torch.Generator().manual_seed(0))(t)
    assert samples.joints.shape == (6, 4, 3) and samples.clamped.tolist() == [24, 24, 24]


def test_select_keeps_the_sample_whose_hand_matches_the_cloud(root, batch):
    t = checked(root, batch["points"])
    wrong = batch["joints"].flip(0)
    candidates = torch.stack([wrong, batch["joints"], wrong], 1)  # (6, 3, J): the truth in the middle
    chosen = Select(root.hypothesis_score())(Transition(t.points, joints=candidates))
    assert torch.equal(chosen.joints, batch["joints"])
    one = Select(root.hypothesis_score())(Transition(t.points, joints=wrong))  # one answer each: nothing to choose
    assert one.joints is wrong


def test_refine_moves_a_perturbed_answer_toward_the_truth(root, batch):
    start = batch["joints"] + 0.1
    t = Refine(root.refiner(), 6)(Transition(checked(root, batch["points"]).points, joints=start))
    assert (t.joints - batch["joints"]).abs().mean() < 0.3 * (start - batch["joints"]).abs().mean()
    with pytest.raises(GripperError, match="refine needs one answer per cloud"):
        Refine(root.refiner(), 2)(Transition(batch["points"], joints=start[:, None].expand(-1, 3, -1)))


def test_refine_pose_corrects_a_pose_some_degrees_off(pincer):
    predictor = Predictor(GripperCVAE(str(pincer), pose=True, **TINY).eval())
    sampler = PairSampler(predictor.model.gripper, num_points=64, sensor=Sensor(camera=True))
    cam = sampler.sample(8, seeded_generator(0, 6))
    start = perturb(cam["pose"], 12.0, 0.01, torch.Generator().manual_seed(1))
    t = RefinePose(predictor.refiner(), 8)(Transition(cam["points"], pose=start, joints=cam["joints"]))
    assert rotation_error_deg(t.pose, cam["pose"]).mean() < 0.2 * rotation_error_deg(start, cam["pose"]).mean()


def test_pose_hypotheses_of_one_turn_are_the_models_own_reading(pincer):
    model = GripperCVAE(str(pincer), pose=True, **TINY).eval()
    predictor = Predictor(model)
    cam = PairSampler(model.gripper, num_points=64, sensor=Sensor(camera=True)).sample(5, seeded_generator(0, 7))
    with torch.no_grad():
        own = model.estimate(cam["points"])
        one = PoseHypotheses(model, 1, predictor.hypothesis_score())(Transition(cam["points"]))
        many = PoseHypotheses(model, 6, predictor.hypothesis_score())(Transition(cam["points"]))
    assert torch.equal(one.pose, own.pose) and torch.equal(one.features, own.features) and one.decoder is model
    # of 6 readings, each cloud keeps the one its answer fits best: never worse than the cloud as it comes
    def fit(t):
        hand = predictor.hand_cloud()(model.decode_joints(t.features))
        return chamfer(hand, t.root_points()[:, ::2])
    assert torch.all(fit(many) <= fit(one) + 1e-9)
    with pytest.raises(GripperError, match="pose_hypotheses must be >= 1"):
        PoseHypotheses(model, 0, predictor.hypothesis_score())


def test_kept_hypotheses_are_each_refined_and_the_one_that_explains_the_view_best_is_picked(pincer):
    model = GripperCVAE(str(pincer), pose=True, **TINY).eval()
    one = Predictor(model, pose_hypotheses=6, viewpoint="origin")
    three = Predictor(model, pose_hypotheses=6, viewpoint="origin", refine_hypotheses=3)
    assert three.pipeline(refine=2).names == ["check_input", "pose_hypotheses", "decode", "refine_pose",
                                              "pick_hypothesis", "fit_score", "fit_check"]
    assert "pick_hypothesis" not in one.pipeline(refine=2).names
    views = PairSampler(model.gripper, num_points=64, sensor=Sensor(camera=True, view=True)).sample(
        8, seeded_generator(0, 8))["points"]
    with torch.no_grad():
        kept = PoseHypotheses(model, 6, three.hypothesis_score(), keep=3)(Transition(views))
        first = PoseHypotheses(model, 6, three.hypothesis_score())(Transition(views))
        a, b = (p.predict(views, refine=2, fit=False) for p in (one, three))
        score = three.hypothesis_score()
        before, after = (score(views, x.pose[:, None], x.joints[:, None])[:, 0] for x in (a, b))
    # each cloud's 3 best rows, the best first: the single-hypothesis pipeline's row among them
    assert kept.candidates == 3 and kept.pose.shape == (24, 4, 4) and torch.equal(kept.points[::3], first.points)
    assert torch.equal(kept.pose[::3], first.pose) and torch.equal(kept.features[::3], first.features)
    with pytest.raises(GripperError, match="picked none"):
        kept.answer()
    # the best-ranked hypothesis is among those refined: picking after refinement is never worse
    assert b.joints.shape == (8, model.gripper.num_joints) and b.pose.shape == (8, 4, 4)
    assert torch.all(after <= before + 1e-6) and torch.any(after < before - 1e-6)
    assert PickHypothesis(score)(first) is first  # one row a cloud: nothing to pick
    with pytest.raises(GripperError, match="cannot be larger"):
        Predictor(model, pose_hypotheses=4, refine_hypotheses=5)
    with pytest.raises(GripperError, match="needs a model that reads any frame"):
        Predictor(GripperCVAE(str(pincer), **TINY).eval(), refine_hypotheses=2)


def test_hypotheses_picked_part_way_go_on_alone_in_the_same_schedule(pincer):
    model = GripperCVAE(str(pincer), pose=True, **TINY).eval()
    views = PairSampler(model.gripper, num_points=64, sensor=Sensor(camera=True, view=True)).sample(
        6, seeded_generator(0, 8))["points"]
    predictors = {s: Predictor(model, pose_hypotheses=6, viewpoint="origin", refine_hypotheses=3, pick_after=s)
                  for s in (None, 0, 2, 4, 9)}
    assert predictors[2].pipeline(refine=4).names == ["check_input", "pose_hypotheses", "decode", "refine_pose",
                                                      "pick_hypothesis", "refine_pose", "fit_score", "fit_check"]
    assert predictors[0].pipeline(refine=4).names[2:5] == ["decode", "pick_hypothesis", "refine_pose"]
    with torch.no_grad():
        answers = {s: p.predict(views, refine=4, fit=False) for s, p in predictors.items()}
        # picked after 2 steps: the rest of the schedule, from the pick, for that hypothesis alone
        t = Transition(views)
        for step in predictors[2].pipeline(refine=4, fit=False).steps[:5]:
            t = step(t)
        q, pose = predictors[2].refiner().refine_pose(t.points, t.joints, t.pose, iterations=4, span=(2, 4),
                                                      camera=torch.zeros(3))  # viewpoint origin
    assert torch.allclose(answers[2].pose, pose) and torch.allclose(answers[2].joints, q)
    # picked after every step there is (or later): the pipeline that refines all of them throughout
    assert torch.equal(answers[4].joints, answers[None].joints) and torch.equal(answers[9].pose, answers[None].pose)
    assert answers[0].joints.shape == (6, model.gripper.num_joints)
    with pytest.raises(GripperError, match="pick_after must be >= 0"):
        Predictor(model, refine_hypotheses=3, pick_after=-1)


def test_a_warm_start_holds_the_last_answer_and_counts_nothing_clamped(root, batch):
    t = checked(root, batch["points"][:2])
    pose = torch.eye(4).repeat(2, 1, 1)
    pose[:, :3, 3] = torch.tensor([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0]])
    started = WarmStart(pose, batch["joints"][:2])(t)
    assert torch.equal(started.pose, pose) and torch.equal(started.joints, batch["joints"][:2])
    assert started.clamped.tolist() == [0] * root.model.gripper.num_joints
    assert WarmStart(None, batch["joints"][:2])(t).pose is None  # a root-frame model's
    with pytest.raises(GripperError, match="warm_start holds 1 answer"):
        WarmStart(None, batch["joints"][:1])(t)


def test_pose_hypotheses_read_the_hand_mask_once_per_cloud_for_all_turns(pincer):
    model = GripperCVAE(str(pincer), pose=True, segment=True, **TINY).eval()
    predictor = Predictor(model)
    cam = PairSampler(model.gripper, num_points=64, sensor=Sensor(camera=True)).sample(5, seeded_generator(0, 7))
    rows = []
    model.hand_mask.register_forward_hook(lambda module, args, out: rows.append(len(args[0])))
    with torch.no_grad():
        t = PoseHypotheses(model, 6, predictor.hypothesis_score(), keep=2)(Transition(cam["points"]))
        mask = model.hand(cam["points"])
    assert rows[0] == 5 and len(rows) == 2  # one reading of the 5 clouds (and the line above's), not 5 x 6
    # each kept hypothesis carries its cloud's own mask, however the reading was turned
    assert t.candidates == 2 and torch.equal(t.hand, mask.repeat_interleave(2, 0))


def test_pose_hypotheses_readings_are_every_turn_and_the_step_keeps_the_lowest_scored_in_order(pincer):
    model = GripperCVAE(str(pincer), pose=True, **TINY).eval()
    predictor = Predictor(model, viewpoint="origin")
    views = PairSampler(model.gripper, num_points=64, sensor=Sensor(camera=True, view=True)).sample(
        4, seeded_generator(0, 9))["points"]
    step = PoseHypotheses(model, 6, predictor.hypothesis_score(), keep=3)
    with torch.no_grad():
        features, pose, hand, score = step.readings(views)
        kept = step(Transition(views))
        own = model.estimate(views)
        again = predictor.hypothesis_score()(views, pose.view(4, 6, 4, 4),
                                             model.decode_joints(features).view(4, 6, -1))
    assert features.shape[0] == pose.shape[0] == 24 and score.shape == (4, 6) and hand is None
    # each cloud's first reading is the cloud as it comes; the others read it turned, so they differ
    assert torch.allclose(pose[::6], own.pose, atol=1e-5) and not torch.allclose(pose[1::6], own.pose, atol=1e-3)
    assert torch.allclose(score, again)  # the scores are the step's score of those very hypotheses
    order = score.argsort(1)[:, :3] + torch.arange(4)[:, None] * 6
    assert torch.equal(kept.pose, pose[order.flatten()]) and torch.equal(kept.features, features[order.flatten()])
    assert PoseHypotheses(model, 1, predictor.hypothesis_score()).readings(views)[3] is None  # one: nothing ranked


def test_hand_weights_are_the_segment_models_own_mask_of_the_cloud(pincer, batch):
    model = GripperCVAE(str(pincer), segment=True, **TINY).eval()
    t = Transition(batch["points"][:3])
    with torch.no_grad():
        hand = HandWeights(model)(t).hand
        assert hand.shape == (3, 64) and torch.equal(hand, model.hand_mask.probabilities(batch["points"][:3]))
    assert ((hand >= 0) & (hand <= 1)).all()


def test_fit_score_is_small_at_the_truth_and_the_check_flags_or_refuses_beyond_the_limit(root, batch):
    t = checked(root, batch["points"])
    score = FitScore(root.fit_surface())
    truth = score(Transition(t.points, joints=batch["joints"])).score
    wrong = score(Transition(t.points, joints=batch["joints"].flip(0))).score
    assert truth.shape == (6,) and truth.max() < 2.0 and torch.all(wrong > truth)  # mm: the cloud lies on its hand
    assert score(Transition(t.points, joints=batch["joints"][:, None])).score is None  # K answers: no score
    limit = float(truth.max()) + 0.01
    flagged = FitCheck(lambda: limit)(Transition(t.points, joints=batch["joints"], score=wrong))
    assert flagged.fit_limit == limit and flagged.answer().poor_fit.tolist() == (wrong > limit).tolist()
    with pytest.raises(GripperError, match=r"cloud \d+ \(and \d+ more\) lies .* mm from its answered hand"):
        FitCheck(lambda: limit, strict=True)(Transition(t.points, joints=batch["joints"], score=wrong))


def test_a_pipeline_runs_its_steps_in_order_into_one_answer(root, batch):
    class Shift:
        name = "shift"

        def __call__(self, t):
            return Transition(t.points, joints=t.joints + 1, dropped=t.dropped, counts=t.counts, clamped=t.clamped)
    steps = [CheckInput(64, "m", root.training_range, frame=True), Read(root.model), Decode(), Shift()]
    pipeline = Pipeline(steps)
    answer = pipeline(batch["points"])
    plain = Pipeline(steps[:3])(batch["points"])
    assert pipeline.names == ["check_input", "read", "decode", "shift"]
    assert torch.equal(answer.joints, plain.joints + 1) and not answer.estimated_pose
    assert torch.equal(answer.pose, torch.eye(4).expand(6, 4, 4))  # read in the root frame: the identity
