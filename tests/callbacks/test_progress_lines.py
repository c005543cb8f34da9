"""The progress lines printed where standard output is not a terminal (a log file, CI)."""

from __future__ import annotations

import io
import re

import lightning as L
import pytest

from gripper_cvae.callbacks import ProgressLines
from gripper_cvae.data.datamodule import GripperDataModule
from gripper_cvae.model import GripperCVAE
from tests.helpers import TINY


def test_a_line_every_n_steps_with_the_rate_the_eta_and_the_loss(pincer, tmp_path):
    out = io.StringIO()
    model = GripperCVAE(str(pincer), **TINY)
    data = GripperDataModule(str(pincer), num_points=64, batch_size=8, batches_per_epoch=3, val_size=16, test_size=16)
    trainer = L.Trainer(max_steps=6, callbacks=[ProgressLines(every_n_steps=2, stream=out)], logger=False,
                        enable_checkpointing=False, enable_model_summary=False, num_sanity_val_steps=0,
                        default_root_dir=tmp_path)
    trainer.fit(model, data)
    lines = out.getvalue().splitlines()
    steps = [line for line in lines if line.startswith("gripper-cvae: step ")]
    assert [re.match(r"gripper-cvae: step (\d+)/6 \((\d+\.\d)%\)", s).groups() for s in steps] == \
        [("2", "33.3"), ("4", "66.7"), ("6", "100.0")]
    assert all(re.search(r", \d+\.\d steps/s, ETA \d+:\d\d:\d\d, train/loss [-\d.e]+$", s) for s in steps)
    # one line per validation (an epoch is 3 steps: two), with its metrics
    validations = [line for line in lines if line.startswith("gripper-cvae: validation at step ")]
    assert len(validations) == 2 and all(re.search(r": val/joint_rad [\d.]+, val/cartesian_mm [\d.]+$", v)
                                         for v in validations)


def test_the_interval_must_be_a_step_or_more():
    with pytest.raises(ValueError, match="every_n_steps must be >= 1"):
        ProgressLines(every_n_steps=0)
