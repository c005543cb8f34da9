"""The hand mask of ``segment`` models: masked pooling, its training, its use in refinement, and
fine-tuning a checkpoint with a new head through ``init_from``."""

from __future__ import annotations

import pytest
import torch
from pytorch_kinematics.transforms import quaternion_to_matrix

from gripper_cvae import GripperError
from gripper_cvae.data.sampling import PairSampler, seeded_generator
from gripper_cvae.data.sensor import Sensor
from gripper_cvae.inference import Predictor
from gripper_cvae.model.cvae import GripperCVAE
from gripper_cvae.model.hand_mask import local_shape
from gripper_cvae.model.networks import PointNet
from gripper_cvae.model.pose import perturb, rotation_error_deg
from tests.helpers import CSV, TINY, tiny

SCENE = Sensor(camera=True, object="sphere", table=True, share=1.0)


def test_a_point_of_weight_zero_adds_nothing_to_the_pooled_features():
    net = PointNet([8, 16])
    points = torch.randn(3, 20, 3)
    weights = torch.ones(3, 20)
    weights[:, :5] = 0.0
    far = points.clone()
    far[:, :5] += 100.0  # the masked points anywhere else
    net(torch.randn(4, 50, 3))  # running statistics (in training, the batch's include every point)
    net.eval()
    for grad in (True, False):  # the training graph and the folded inference layers
        with torch.set_grad_enabled(grad):
            masked = net(points, weights)
            assert torch.allclose(masked, net(far, weights), atol=1e-5)
            assert torch.allclose(net(points, torch.ones(3, 20)), net(points), atol=1e-5)
            assert not torch.allclose(masked, net(far), atol=1e-3)
    with torch.no_grad():  # the folded inference layers give the training graph's per-point features
        assert torch.allclose(net.per_point(points), net.net(points), atol=1e-5)


def test_a_segment_model_learns_the_mask_from_the_labels_alone(pincer):
    model = GripperCVAE(str(pincer), pose=True, segment=True, segment_weight=0.0, **TINY)
    sampler = PairSampler(model.gripper, num_points=64, sensor=SCENE)
    batch = sampler.sample(16, seeded_generator(0, 1))
    assert 0.2 < batch["hand"].float().mean() < 0.8
    out = model.losses(batch)
    assert {"segment", "pose_coarse", "rmse"} <= set(out)
    out["loss"].backward()
    # the rest of the model reads the mask detached: with no weight on its own loss it gets no gradient
    assert all(p.grad is None or p.grad.abs().sum() == 0 for p in model.hand_mask.parameters())
    assert model.pose_head.coarse.head[-1].weight.grad.abs().sum() > 0
    trained = GripperCVAE(str(pincer), pose=True, segment=True, **TINY)
    opt = torch.optim.Adam(trained.hand_mask.parameters(), 3e-3)
    test = sampler.sample(64, seeded_generator(0, 1000))

    def accuracy() -> float:
        trained.eval()
        with torch.no_grad():
            right = (trained.hand(test["points"]) > 0.5) == test["hand"]
        trained.train()
        return right.float().mean().item()

    before = accuracy()
    for step in range(120):
        opt.zero_grad()
        trained.losses(sampler.sample(32, seeded_generator(0, 2 + step)))["segment"].backward()
        opt.step()
    # measured: 0.50 before (half the points are the hand's), 0.81 after 120 steps (every point an anchor at N = 64)
    assert before < 0.6 and accuracy() > 0.76
    metrics = trained.eval().val_metrics["hand"]
    metrics.update(trained.hand(test["points"]), test["hand"].long())
    scores = metrics.compute()
    assert {"val/hand_accuracy", "val/hand_kept", "val/foreign_rejected"} == set(scores)
    assert scores["val/hand_accuracy"].item() == pytest.approx(accuracy(), abs=1e-6)


def test_the_any_frame_table_scores_the_hand_mask(pincer):
    from gripper_cvae.evaluation.pose_table import posed_clouds, score_poses

    predictor = Predictor(GripperCVAE(str(pincer), pose=True, segment=True, **TINY).eval())
    clouds = posed_clouds(predictor, SCENE, 24)
    with torch.inference_mode():
        answer = predictor.predict(clouds["points"])
        numbers = score_poses(predictor.predict, predictor, clouds, batch_size=10)
    assert answer.hand.shape == clouds["hand"].shape and 0 < (~clouds["hand"]).float().mean() < 1
    said_hand = answer.hand > 0.5
    assert numbers["hand/accuracy_pct"] == pytest.approx(100 * (said_hand == clouds["hand"]).float().mean().item())
    rejected = (~said_hand[~clouds["hand"]]).float().mean().item()
    assert numbers["hand/foreign_rejected_pct"] == pytest.approx(100 * rejected)
    complete = posed_clouds(predictor, Sensor(camera=True), 8)  # no foreign points: nothing to reject
    with torch.inference_mode():
        assert "hand/foreign_rejected_pct" not in score_poses(predictor.predict, predictor, complete)


def test_refinement_ignores_points_of_weight_zero(pincer):
    model = GripperCVAE(str(pincer), pose=True, **TINY).eval()
    predictor = Predictor(model)
    hand = PairSampler(model.gripper, num_points=64, sensor=Sensor(camera=True)).sample(8, seeded_generator(0, 3))
    start = perturb(hand["pose"], 15.0, 0.01, torch.Generator().manual_seed(0))
    ball = hand["points"][:, :32].mean(1, keepdim=True) + 0.02 * torch.randn(8, 32, 3)
    cloud = torch.cat([hand["points"], ball], 1)  # 96 points, a third foreign
    weights = torch.cat([torch.ones(8, 64), torch.zeros(8, 32)], 1)
    refiner = predictor.refiner()
    alone = refiner.refine_pose(hand["points"], hand["joints"], start, iterations=6)
    weighted = refiner.refine_pose(cloud, hand["joints"], start, iterations=6, weights=weights)
    assert torch.allclose(weighted[0], alone[0], atol=1e-4) and torch.allclose(weighted[1], alone[1], atol=1e-4)
    unweighted = refiner.refine_pose(cloud, hand["joints"], start, iterations=6)
    assert rotation_error_deg(unweighted[1], alone[1]).mean() > 0.01


def test_init_from_copies_the_weights_it_has_and_starts_a_new_head_fresh(pincer, tmp_path, monkeypatch, capsys):
    from gripper_cvae.cli.main import main

    monkeypatch.chdir(tmp_path)
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "2", "--model.pose", "true",
                              "--data.sensor.camera", "true", *CSV)]) == 0
    ckpt = tmp_path / "outputs/version_0/checkpoints/last.ckpt"
    source = GripperCVAE.load_from_checkpoint(str(ckpt), weights_only=True)
    widths = {k: source.hparams[k] for k in ("point_widths", "joint_widths", "decoder_widths", "latent_dim",
                                             "num_points")}
    model = GripperCVAE(str(pincer), pose=True, segment=True, **widths)
    assert model.initialise_from(ckpt) == ["hand_mask"]
    for name, value in source.state_dict().items():
        if not name.startswith(("val_metrics", "test_metrics")):
            assert torch.equal(model.state_dict()[name], value), name
    with pytest.raises(GripperError, match="have another shape"):
        GripperCVAE(str(pincer), pose=True, **{**widths, "decoder_widths": (24,)}).initialise_from(ckpt)
    with pytest.raises(GripperError, match="not found"):
        model.initialise_from(tmp_path / "missing.ckpt")
    # through the CLI: a fresh fit starts from the checkpoint, and says so
    capsys.readouterr()
    assert main(["fit", *tiny(pincer, "--trainer.max_steps", "1", "--model.pose", "true", "--model.segment", "true",
                              "--model.init_from", str(ckpt), "--data.sensor.camera", "true",
                              "--data.sensor.object", "sphere", *CSV)]) == 0
    assert f"weights from {ckpt}; fresh: hand_mask" in capsys.readouterr().out


def test_a_root_frame_segment_model_validates_with_its_mask(pincer, tmp_path):
    import lightning as L

    from gripper_cvae.data.datamodule import GripperDataModule

    model = GripperCVAE(str(pincer), segment=True, **TINY)
    trainer = L.Trainer(max_steps=2, logger=False, enable_progress_bar=False, enable_model_summary=False,
                        default_root_dir=tmp_path, accelerator="cpu", enable_checkpointing=False)
    trainer.fit(model, GripperDataModule(str(pincer), num_points=64, batch_size=16, batches_per_epoch=2, val_size=32,
                                         sensor=Sensor(object="sphere")))
    metrics = trainer.callback_metrics
    assert {"val/hand_accuracy", "val/hand_kept", "val/foreign_rejected", "val/segment", "val/joint_rad"} <= set(metrics)


def test_local_shape_tells_a_plane_from_a_blob_whatever_the_rotation_from_anchors_alone():
    g = torch.Generator().manual_seed(0)
    plane = torch.cat([torch.rand(1, 256, 2, generator=g), torch.zeros(1, 256, 1)], -1)
    blob = torch.randn(1, 256, 3, generator=g) * 0.3 + 5.0
    points = torch.cat([plane, blob], 1)[:, torch.randperm(512, generator=g)]  # anchors from both
    is_plane = (points[0] - 5.0).norm(dim=-1) > 2.5
    q = torch.nn.functional.normalize(torch.randn(4, generator=g), dim=0)
    turned = points @ quaternion_to_matrix(q).T
    shape = local_shape(points)  # 128 anchors
    assert torch.allclose(local_shape(turned), shape, atol=1e-4)
    flatness = shape[0, :, 2]  # det C / tr(C)^3: 0 on a plane, up to 1/27 for a round blob
    assert flatness[is_plane].max() < 1e-4 and flatness[~is_plane].median() > 5e-3
    # every point its own anchor: the same features where a point is an anchor
    exact = local_shape(points, anchors=512)
    assert torch.allclose(exact[:, ::4], shape[:, ::4], atol=1e-5)


def test_a_model_trains_only_its_trainable_components(pincer, tmp_path):
    import lightning as L

    from gripper_cvae.data.datamodule import GripperDataModule

    def fit(model: GripperCVAE) -> dict[str, torch.Tensor]:
        before = {k: v.clone() for k, v in model.state_dict().items() if not k.startswith(("val_", "test_"))}
        # a validation between two epochs: Lightning's loops restore each module's mode after it
        trainer = L.Trainer(max_steps=4, logger=False, enable_progress_bar=False, enable_model_summary=False,
                            default_root_dir=tmp_path, accelerator="cpu", enable_checkpointing=False)
        trainer.fit(model, GripperDataModule(str(pincer), num_points=64, batch_size=16, batches_per_epoch=2,
                                             val_size=16, sensor=SCENE))
        return {k: not torch.equal(v, model.state_dict()[k]) for k, v in before.items()}

    torch.manual_seed(0)
    changed = fit(GripperCVAE(str(pincer), pose=True, segment=True, trainable=["hand_mask"], **TINY))
    mask = {k for k in changed if k.startswith("hand_mask.")}
    # the mask's weights and its batch norms' statistics move; nothing else does, statistics included
    assert any(changed[k] for k in mask if k.endswith("weight")) and any(changed[k] for k in mask if "running" in k)
    assert not [k for k, moved in changed.items() if moved and k not in mask]
    assert any(k.startswith("decoder.") and "running" not in k for k in changed)  # frozen, not absent
    torch.manual_seed(0)
    everything = fit(GripperCVAE(str(pincer), pose=True, segment=True, **TINY))
    assert everything["decoder.0.weight"] and everything["pose_head.coarse.head.0.weight"]
    model = GripperCVAE(str(pincer), pose=True, segment=True, trainable=["hand_mask", "pose_head"], **TINY)
    assert len(model.configure_optimizers().param_groups[0]["params"]) == \
        len(list(model.hand_mask.parameters())) + len(list(model.pose_head.parameters()))
    with pytest.raises(GripperError, match=r"model.trainable: expected some of .*'hand_mask'.*'mask' unknown"):
        GripperCVAE(str(pincer), segment=True, trainable=["mask"], **TINY)
    with pytest.raises(GripperError, match="model.trainable"):
        GripperCVAE(str(pincer), trainable=[], **TINY)
