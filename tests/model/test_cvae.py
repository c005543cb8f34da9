"""GripperCVAE: shapes, loss, prediction API, bad clouds, checkpoints."""

from __future__ import annotations

import math

import lightning as L
import pytest
import torch
from lightning.pytorch.callbacks import Timer

from gripper_cvae import GripperError
from gripper_cvae.data.datamodule import GripperDataModule
from gripper_cvae.inference import Predictor
from gripper_cvae.model.cvae import GripperCVAE, PointNet, load_model
from gripper_cvae.model.schedules import budget_fraction
from tests.helpers import TINY



@pytest.fixture
def model(pincer):
    return GripperCVAE(str(pincer), **TINY)


def clouds(model, n=5):
    dm = GripperDataModule(model.hparams.gripper, num_points=64, batch_size=n)
    return dm.pair_sampler.sample(n, torch.Generator().manual_seed(0))


def test_shapes_of_the_answer_the_encoder_and_the_latent(model):
    batch = clouds(model)
    q = Predictor(model).predict(batch["points"]).joints
    assert q.shape == (5, 3)
    k = Predictor(model).predict(batch["points"], num_samples=7).joints
    assert k.shape == (5, 7, 3)
    out = model.losses(batch)
    assert set(out) == {"loss", "rmse", "kl"} and out["loss"].item() > 0
    enc, dec = model.features(batch["points"])
    assert enc.shape == dec.shape == (5, model.hparams.point_widths[-1])
    mu, logvar = model.encode(enc, model.kinematics.normalise(batch["joints"]))
    assert mu.shape == logvar.shape == (5, 4)


def test_loss_is_rmse_plus_beta_kl(model):
    batch = clouds(model)
    torch.manual_seed(0)
    a = model.losses(batch)
    model.beta = 0.5
    torch.manual_seed(0)
    b = model.losses(batch)
    assert b["loss"].item() == pytest.approx(b["rmse"].item() + 0.5 * b["kl"].item(), rel=1e-5)
    assert a["rmse"].item() == pytest.approx(b["rmse"].item(), rel=1e-5)


def test_free_nats_leave_the_kl_below_them_unpenalised(pincer):
    batch = clouds(GripperCVAE(str(pincer), **TINY))
    free = GripperCVAE(str(pincer), beta=1.0, free_nats=1e6, **TINY)
    torch.manual_seed(0)
    out = free.losses(batch)
    assert out["kl"].item() > 0
    out["loss"].backward()
    # the loss is the RMSE plus a constant: only the reconstruction moves the encoder's latent head
    grad = free.encoder_latent[0].weight.grad.clone()
    free.zero_grad()
    torch.manual_seed(0)
    free.losses(batch)["rmse"].backward()
    assert torch.allclose(grad, free.encoder_latent[0].weight.grad)


def test_prior_and_winner_takes_all_terms_join_the_loss(pincer):
    batch = clouds(GripperCVAE(str(pincer), **TINY))
    model = GripperCVAE(str(pincer), beta=0.0, prior_weight=0.5, wta_samples=6, **TINY)
    torch.manual_seed(0)
    out = model.losses(batch)
    assert out["loss"].item() == pytest.approx(out["rmse"].item() + 0.5 * out["rmse_prior"].item()
                                               + out["rmse_wta"].item(), rel=1e-5)
    # the z = 0 term scores the prior mean's answer
    target = model.kinematics.normalise(batch["joints"])
    at_zero = model.decode(model.features(batch["points"])[1], torch.zeros(len(target), 4))
    assert out["rmse_prior"].item() == pytest.approx(((at_zero - target) ** 2).mean(-1).sqrt().mean().item(),
                                                     rel=1e-4)


def test_an_exact_prediction_keeps_the_gradient_finite(model):
    batch = clouds(model)
    with torch.no_grad():
        exact = model.kinematics.normalise(batch["joints"])
    model.decode = lambda features, z: exact + 0 * features.sum(-1, keepdim=True)  # every answer right
    out = model.losses(batch)
    out["loss"].backward()
    grads = [p.grad for p in model.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    assert out["rmse"].item() == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize("bad, message", [
    (torch.zeros(2, 64, 2), "shape"),
    (torch.zeros(0, 64, 3), "no clouds given"),
    ([torch.zeros(5, 3), torch.zeros(4, 2)], r"cloud 1 has shape \(4, 2\); expected \(P, 3\)"),
    (torch.full((2, 64, 3), float("nan")), "NaN"),
])
def test_bad_clouds_fail_clearly(model, bad, message):
    with pytest.raises(GripperError, match=message):
        Predictor(model).predict(bad)


def test_checkpoint_round_trip_and_metadata(model, tmp_path):
    dm = GripperDataModule(model.hparams.gripper, num_points=64, batch_size=16, batches_per_epoch=2, val_size=16,
                           test_size=16)
    trainer = L.Trainer(max_steps=2, logger=False, enable_progress_bar=False, enable_model_summary=False,
                        default_root_dir=tmp_path, accelerator="cpu")
    trainer.fit(model, dm)
    path = tmp_path / "m.ckpt"
    trainer.save_checkpoint(path)
    ckpt = torch.load(path, weights_only=True)
    assert ckpt["gripper_cvae"]["joint_names"] == ["left_base", "left_tip", "right_base"]
    assert ckpt["gripper_cvae"]["cloud"] == "dense" and ckpt["gripper_cvae"]["num_points"] == 64
    loaded = load_model(path)
    points = clouds(model)["points"]
    model.eval()
    assert torch.allclose(loaded(points), model(points), atol=1e-6)


def test_trainer_predict_answers_through_the_predictor_it_is_given(model):
    batch = clouds(model, 6)
    loader = torch.utils.data.DataLoader([{"points": p} for p in batch["points"]], batch_size=3)
    trainer = L.Trainer(logger=False, enable_progress_bar=False, enable_model_summary=False, accelerator="cpu")
    with pytest.raises(GripperError, match=r"set model.predictor = Predictor\(model\)"):
        trainer.predict(model, loader)
    model.predictor = Predictor(model, select_of=3)
    out = trainer.predict(model, loader)
    # batch i draws its 3 latent samples from seed i and keeps the one its cloud matches best
    expected = [Predictor(model).predict(batch["points"][3 * i:3 * i + 3], 3, torch.Generator().manual_seed(i),
                                         select=True).joints for i in range(2)]
    assert all(torch.equal(o.joints, e) for o, e in zip(out, expected))


def test_checkpoint_of_another_gripper_is_a_clear_error(model, tmp_path):
    trainer = L.Trainer(max_steps=1, logger=False, enable_progress_bar=False, enable_model_summary=False,
                        default_root_dir=tmp_path, accelerator="cpu", limit_val_batches=0)
    trainer.fit(model, GripperDataModule(model.hparams.gripper, num_points=64, batch_size=8, batches_per_epoch=1,
                                         val_size=8, test_size=8))
    trainer.save_checkpoint(tmp_path / "pincer.ckpt")
    other = GripperCVAE("barrett", **TINY)
    with pytest.raises(GripperError, match="trained on gripper 'pincer'.*--gripper pincer"):
        other.on_load_checkpoint(torch.load(tmp_path / "pincer.ckpt", weights_only=True))
    with pytest.raises(GripperError, match="checkpoint file not found"):
        load_model(tmp_path / "missing.ckpt")


def test_shared_pointnet_has_fewer_parameters_and_runs_once_per_step(pincer):
    two, one = GripperCVAE(str(pincer), **TINY), GripperCVAE(str(pincer), shared_pointnet=True, **TINY)
    assert one.encoder_points is one.decoder_points
    n_two, n_one = (sum(p.numel() for p in m.parameters()) for m in (two, one))
    assert n_one == n_two - sum(p.numel() for p in two.decoder_points.parameters())
    calls = []
    for m in (one, two):
        for net in {m.encoder_points, m.decoder_points}:
            net.register_forward_hook(lambda *_: calls.append(1))
    one.losses(clouds(one))
    assert len(calls) == 1
    two.losses(clouds(two))
    assert len(calls) == 3


@pytest.mark.slow
def test_compiled_model_trains_and_matches_eager(pincer):
    torch.manual_seed(0)
    eager = GripperCVAE(str(pincer), **TINY)
    compiled = GripperCVAE(str(pincer), compile=True, **TINY)
    compiled.load_state_dict(eager.state_dict())
    eager.eval(), compiled.eval()
    batch = clouds(eager, 8)
    with torch.no_grad():
        assert torch.allclose(compiled(batch["points"]), eager(batch["points"]), atol=1e-5)
    compiled.train()
    loss = compiled.losses(batch)["loss"]
    loss.backward()
    assert all(p.grad is not None for p in compiled.decoder.parameters())


def test_inference_folds_batchnorm_and_refreshes_after_updates():
    torch.manual_seed(0)
    net = PointNet([8, 16])
    points = torch.randn(4, 32, 3)
    net.train()
    opt = torch.optim.SGD(net.parameters(), lr=0.1)
    for _ in range(2):  # fills the running statistics and moves the weights away from their init
        net(points).sum().backward()
        opt.step()
    net.eval()
    reference = net(points).detach()  # autograd on: the plain Linear-BatchNorm-ReLU path
    with torch.inference_mode():
        assert torch.allclose(net(points), reference, atol=1e-5)
    net.train()
    net(points).sum().backward()
    opt.step()
    net.eval()  # a training step happens in train mode, so eval() refolds
    moved = net(points).detach()
    assert not torch.allclose(moved, reference, atol=1e-3)
    with torch.no_grad():
        assert torch.allclose(net(points), moved, atol=1e-5)  # the cache followed the update
    net.load_state_dict({k: v.clone() for k, v in PointNet([8, 16]).state_dict().items()})
    fresh = net(points).detach()
    with torch.no_grad():
        assert torch.allclose(net(points), fresh, atol=1e-5)


def test_plateau_schedule_halves_the_learning_rate_on_a_validation_plateau(pincer):
    assert isinstance(GripperCVAE(str(pincer), **TINY).configure_optimizers(), torch.optim.Adam)
    config = GripperCVAE(str(pincer), lr=1e-3, lr_schedule="plateau", lr_patience=1, **TINY).configure_optimizers()
    assert config["lr_scheduler"]["monitor"] == "val/joint_rad"
    plateau, optimizer = config["lr_scheduler"]["scheduler"], config["optimizer"]
    for error in (0.3, 0.3, 0.3):  # no improvement for more than one validation
        plateau.step(error)
    assert optimizer.param_groups[0]["lr"] == pytest.approx(5e-4)


class RecordLR(L.Callback):
    def __init__(self):
        self.lrs = []

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
        self.lrs.append(trainer.optimizers[0].param_groups[0]["lr"])


def test_cosine_schedule_follows_the_step_budget(pincer, tmp_path):
    model = GripperCVAE(str(pincer), lr=1e-3, lr_schedule="cosine", **TINY)
    record = RecordLR()
    trainer = L.Trainer(max_steps=8, logger=False, enable_progress_bar=False, enable_model_summary=False,
                        default_root_dir=tmp_path, accelerator="cpu", limit_val_batches=0, callbacks=[record],
                        enable_checkpointing=False)
    trainer.fit(model, GripperDataModule(model.hparams.gripper, num_points=64, batch_size=8, batches_per_epoch=4,
                                         val_size=8, test_size=8))
    expected = [1e-3 * 0.5 * (1 + math.cos(math.pi * step / 8)) for step in range(8)]
    assert record.lrs == pytest.approx(expected)


class RecordSteps(L.Callback):
    """The largest change of any weight in each optimiser step."""

    def __init__(self):
        self.steps = []

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        self.before = [p.detach().clone() for p in pl_module.parameters()]

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
        self.steps.append(max((p.detach() - b).abs().max().item() for p, b in zip(pl_module.parameters(), self.before)))


@pytest.mark.parametrize("schedule", ["constant", "plateau", "cosine"])
def test_a_warm_up_scales_the_first_steps_of_every_schedule(pincer, tmp_path, schedule):
    """Adam moves a weight by about ``lr`` on its first steps (its update is ``lr m / sqrt(v)``, whose
    largest entry is 1 early on): with a 4-step warm-up the steps move weights by lr / 4, 2 lr / 4, ...
    and the schedule's own rate is left as it was."""
    torch.manual_seed(0)
    model = GripperCVAE(str(pincer), lr=1e-3, lr_schedule=schedule, lr_warmup_steps=4, **TINY)
    record, rates = RecordSteps(), RecordLR()
    trainer = L.Trainer(max_steps=6, logger=False, enable_progress_bar=False, enable_model_summary=False,
                        default_root_dir=tmp_path, accelerator="cpu", limit_val_batches=0, callbacks=[record, rates],
                        enable_checkpointing=False)
    trainer.fit(model, GripperDataModule(model.hparams.gripper, num_points=64, batch_size=8, batches_per_epoch=8,
                                         val_size=8, test_size=8))
    scheduled = [1e-3 * (0.5 * (1 + math.cos(math.pi * step / 6)) if schedule == "cosine" else 1.0) for step in range(6)]
    assert rates.lrs == pytest.approx(scheduled)
    expected = [lr * min(1.0, (step + 1) / 4) for step, lr in enumerate(scheduled)]
    assert record.steps[:4] == pytest.approx(expected[:4], rel=0.02)
    with pytest.raises(GripperError, match="lr_warmup_steps"):
        GripperCVAE(str(pincer), lr_warmup_steps=-1, **TINY)


def test_budget_fraction_uses_the_time_budget_and_needs_one(pincer, tmp_path):
    timed = L.Trainer(max_time="00:00:10:00", logger=False, accelerator="cpu", default_root_dir=tmp_path)
    timer = next(c for c in timed.callbacks if isinstance(c, Timer))
    timer.load_state_dict({"time_elapsed": {"train": 150.0}})  # resumed 2.5 minutes into training
    assert budget_fraction(timed) == pytest.approx(0.25, abs=0.01)
    endless = L.Trainer(max_epochs=-1, logger=False, accelerator="cpu", default_root_dir=tmp_path)
    with pytest.raises(GripperError, match="needs a training budget"):
        budget_fraction(endless)
    with pytest.raises(GripperError, match="lr_schedule must be constant, plateau or cosine"):
        GripperCVAE(str(pincer), lr_schedule="linear", **TINY)


def test_a_validation_step_reads_a_shared_pointnet_once_and_logs_the_losses_unchanged(pincer):
    model = GripperCVAE(str(pincer), shared_pointnet=True, **TINY).eval()
    batch = clouds(model)
    calls, logged = [], {}
    model.decoder_points.register_forward_hook(lambda *_: calls.append(1))
    model.log_dict = lambda values, **_: logged.update(values)  # Lightning's logging needs a trainer
    with torch.no_grad():
        torch.manual_seed(3)
        model._evaluate(batch, model.val_metrics, "val")
        assert len(calls) == 1  # the features of the estimate serve the losses too
        torch.manual_seed(3)
        expected = model.losses(batch)
    assert set(logged) == {f"val/{k}" for k in expected}
    for key, value in expected.items():
        assert logged[f"val/{key}"].item() == value.item()
