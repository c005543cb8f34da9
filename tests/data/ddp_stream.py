"""Run by test_datamodule.py: 3 steps of real 2-process CPU DDP; each rank writes the batches it saw."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import lightning as L

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository root: tests.helpers
from tests.helpers import Recorder, make_dm  # noqa: E402

if __name__ == "__main__":
    pincer, out = Path(sys.argv[1]), Path(sys.argv[2])
    model, dm = Recorder(), make_dm(pincer)
    trainer = L.Trainer(strategy="ddp", devices=2, accelerator="cpu", max_steps=3, logger=False,
                        enable_progress_bar=False, enable_model_summary=False, enable_checkpointing=False,
                        limit_val_batches=0, default_root_dir=out)
    trainer.fit(model, dm)
    (out / f"rank{trainer.global_rank}.json").write_text(json.dumps(model.seen))
