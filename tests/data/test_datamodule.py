"""GripperDataModule: reproducible, distinct per rank and worker, resumable, fixed-size mode."""

from __future__ import annotations

import lightning as L
import torch

from gripper_cvae.data.datamodule import StreamSampler
from tests.helpers import Recorder, fingerprint, make_dm


def first_batches(dm, n):
    dm.setup("fit")
    it = iter(dm.train_dataloader())
    return [fingerprint(next(it)) for _ in range(n)]


def test_batches_have_the_documented_shapes(pincer):
    dm = make_dm(pincer)
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))
    assert batch["points"].shape == (16, 64, 3) and batch["joints"].shape == (16, 3)
    g = dm.gripper
    assert torch.all(batch["joints"] >= g.kinematics.lower) and torch.all(batch["joints"] <= g.kinematics.upper)
    assert sum(len(b["joints"]) for b in dm.val_dataloader()) == 40
    assert sum(len(b["joints"]) for b in dm.test_dataloader()) == 24


def test_same_seed_same_stream_other_seed_other_stream(pincer):
    assert first_batches(make_dm(pincer), 3) == first_batches(make_dm(pincer), 3)
    assert first_batches(make_dm(pincer), 3) != first_batches(make_dm(pincer, seed=4), 3)
    a, b = make_dm(pincer), make_dm(pincer)
    a.setup(), b.setup()
    assert torch.equal(a._val["points"], b._val["points"])
    assert not torch.equal(a._val["joints"][:24], a._test["joints"])  # validation and test are distinct sets


def test_workers_draw_the_same_stream_as_the_main_process(pincer):
    assert first_batches(make_dm(pincer, num_workers=2), 4) == first_batches(make_dm(pincer), 4)


def test_ranks_draw_distinct_batches(pincer):
    ranks = [list(StreamSampler(lambda: 0, 8, rank=r, world_size=2)) for r in range(2)]
    assert ranks == [[0, 2, 4, 6], [1, 3, 5, 7]]
    dm = make_dm(pincer)
    dm.setup()
    dataset = dm.train_dataloader().dataset
    prints = [fingerprint(dataset[i]) for i in range(8)]
    assert len(set(prints)) == 8


def test_sampler_continues_from_the_consumed_position():
    pos = {"n": 6}
    sampler = StreamSampler(lambda: pos["n"], 4)
    assert list(sampler) == [6, 7]  # the rest of epoch 1
    pos["n"] = 8
    assert list(sampler) == [8, 9, 10, 11]


def fit(pincer, tmp_path, max_steps, ckpt_path=None, callbacks=()):
    model, dm = Recorder(), make_dm(pincer)
    trainer = L.Trainer(max_steps=max_steps, accelerator="cpu", logger=False, enable_progress_bar=False,
                        enable_model_summary=False, limit_val_batches=0, default_root_dir=tmp_path,
                        callbacks=list(callbacks), enable_checkpointing=bool(callbacks))
    trainer.fit(model, dm, ckpt_path=ckpt_path)
    return model.seen


def test_resume_mid_epoch_continues_the_stream(pincer, tmp_path):
    full = fit(pincer, tmp_path / "full", 7)
    ckpt = L.pytorch.callbacks.ModelCheckpoint(dirpath=tmp_path / "ckpt", every_n_train_steps=3, save_top_k=-1)
    first = fit(pincer, tmp_path / "a", 3, callbacks=[ckpt])
    resumed = fit(pincer, tmp_path / "b", 7, ckpt_path=str(tmp_path / "ckpt" / "epoch=0-step=3.ckpt"))
    assert first == full[:3]
    assert resumed == full[3:]  # neither replayed nor skipped
    assert len(set(full)) == 7


def test_fixed_size_mode_splits_80_20_and_reshuffles(pincer):
    dm = make_dm(pincer, num_samples=100, batch_size=10)
    dm.setup("fit")
    assert len(dm._train["joints"]) == 80 and len(dm._val["joints"]) == 20
    assert dm._test is dm._val
    loader = dm.train_dataloader()
    epoch0 = [b["joints"] for b in loader]
    assert len(epoch0) == 8
    assert torch.equal(torch.cat(epoch0).sort(0).values, dm._train["joints"].sort(0).values)  # each pair once
    dm.consumed = 8
    epoch1 = [b["joints"] for b in loader]
    assert not torch.equal(epoch0[0], epoch1[0])  # reshuffled


def test_ddp_ranks_train_on_distinct_interleaved_batches(pincer, tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).with_name("ddp_stream.py")
    subprocess.run([sys.executable, str(script), str(pincer), str(tmp_path)], check=True, capture_output=True,
                   timeout=300)
    seen = [json.loads((tmp_path / f"rank{r}.json").read_text()) for r in range(2)]
    dm = make_dm(pincer)
    dm.setup()
    dataset = dm.train_dataloader().dataset
    for rank in range(2):
        assert seen[rank] == [fingerprint(dataset[i * 2 + rank]) for i in range(3)]
    assert not set(seen[0]) & set(seen[1])


def test_uniform_share_changes_the_training_clouds_only(pincer):
    plain, mixed = make_dm(pincer), make_dm(pincer, uniform_share=1.0)
    plain.setup(), mixed.setup()
    assert torch.equal(plain._val["points"], mixed._val["points"])  # validation stays evenly spread
    a, b = next(iter(plain.train_dataloader())), next(iter(mixed.train_dataloader()))
    assert torch.equal(a["joints"], b["joints"]) and not torch.equal(a["points"], b["points"])


def test_uniform_share_out_of_range_or_with_fixed_data_is_refused(pincer):
    import pytest

    from gripper_cvae import GripperError

    with pytest.raises(GripperError, match=r"data.uniform_share must be in \[0, 1\], got 1.5"):
        make_dm(pincer, uniform_share=1.5)
    with pytest.raises(GripperError, match="applies to on-the-fly training data"):
        make_dm(pincer, uniform_share=0.5, num_samples=200)


def test_batches_drawn_together_are_the_batches_drawn_one_by_one(pincer):
    # the chunked draw only batches the deterministic work: each batch keeps its own random stream
    from gripper_cvae.data.sampling import PairSampler, seeded_generator
    from gripper_cvae.data.sensor import Sensor
    from gripper_cvae.gripper.gripper import load_gripper

    for sensor, layouts in ((None, 1), (Sensor(view=True, noise_mm=1.0, object="sphere", camera=True), 1), (None, 3)):
        sampler = PairSampler(load_gripper(pincer), "dense", 64, sensor=sensor, layouts=layouts)
        for n in (16, 300):  # one group of clouds per batch, and more than one (padded) group
            together = sampler.sample_batches(n, [seeded_generator(1, i) for i in range(5)])
            alone = [sampler.sample(n, seeded_generator(1, i)) for i in range(5)]
            assert all(a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
                       for a, b in zip(together, alone))
            assert len({fingerprint(b) for b in together}) == 5


def test_on_the_fly_items_do_not_depend_on_the_order_they_are_asked_for(pincer):
    dm = make_dm(pincer, batch_size=8)  # 64 batches a chunk
    dm.setup()
    dataset = dm.train_dataloader().dataset
    assert dataset.chunk == 64
    in_order = [fingerprint(dataset[i]) for i in range(6)]
    dataset._ready.clear()
    jumping = {i: fingerprint(dataset[i]) for i in (5, 2, 3, 0, 4, 1)}  # misses and hits of the prefetch
    assert [jumping[i] for i in range(6)] == in_order
    fresh = make_dm(pincer, batch_size=8)
    fresh.setup()
    strided = fresh.train_dataloader().dataset
    strided.stride = 2  # how a rank of two reads: 1, 3, 5, ...
    assert [fingerprint(strided[i]) for i in (1, 3, 5)] == [in_order[i] for i in (1, 3, 5)]
    assert sorted(strided._ready)[:2] == [7, 9]  # the prefetch follows the stride


def test_evaluation_batches_have_their_own_size_and_the_same_pairs(pincer):
    import pytest

    from gripper_cvae.errors import GripperError

    small, large = make_dm(pincer, eval_batch_size=16), make_dm(pincer, eval_batch_size=500)
    small.setup(), large.setup()
    assert [len(b["joints"]) for b in small.val_dataloader()] == [16, 16, 8]
    assert [len(b["joints"]) for b in large.val_dataloader()] == [40]
    assert torch.equal(torch.cat([b["points"] for b in small.val_dataloader()]),
                       next(iter(large.val_dataloader()))["points"])
    with pytest.raises(GripperError, match="eval_batch_size"):
        make_dm(pincer, eval_batch_size=0)


def test_each_batch_comes_from_one_cell_layout_and_the_batches_from_several(pincer):
    from gripper_cvae.data.sampling import PairSampler, seeded_generator
    from gripper_cvae.gripper.gripper import load_gripper

    g = load_gripper(pincer)
    sampler = PairSampler(g, "dense", 64, layouts=3)
    layouts = [sampler.clouds, *sampler.other_layouts]
    used = []
    for i in range(12):
        batch = sampler.sample(2, seeded_generator(2, i))
        frames = g.cloud_frames(batch["joints"][:1])[0]  # (C, 3, 4)
        matches = []
        for layout in layouts:  # every surface point of the layout, moved by every link's frame
            candidates = torch.einsum("cij,pj->cpi", frames[:, :, :3], layout.pool) + frames[:, None, :, 3]
            nearest = torch.cdist(batch["points"][0], candidates.reshape(-1, 3),
                                  compute_mode="donot_use_mm_for_euclid_dist").min(1).values
            matches.append(bool(nearest.max() < 1e-6))
        assert sum(matches) == 1, matches
        used.append(matches.index(True))
    assert set(used) == {0, 1, 2}


def test_layouts_and_eval_batch_size_are_checked(pincer):
    import pytest

    from gripper_cvae.errors import GripperError

    with pytest.raises(GripperError, match="data.layouts must be at least 1"):
        make_dm(pincer, layouts=0)
    with pytest.raises(GripperError, match="data.layouts applies to on-the-fly"):
        make_dm(pincer, layouts=2, num_samples=100)
    dm = make_dm(pincer, layouts=2)
    dm.setup()
    assert len(dm.train_pair_sampler.other_layouts) == 1 and not len(dm.pair_sampler.other_layouts)
