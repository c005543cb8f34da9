"""Sensor-like corruption of clouds: views, dropout, noise, outliers, and their use in the data."""

from __future__ import annotations

import pytest
import torch

from gripper_cvae import GripperError
from gripper_cvae.data.datamodule import GripperDataModule
from gripper_cvae.data.sensor import Sensor, refill, visible_from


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
