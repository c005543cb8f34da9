"""``LastCheckpoint``: one ``last.ckpt`` per run, after every epoch and within epochs.

Lightning's monitored checkpoint refreshes ``last.ckpt`` only when it also saves a new best,
and its ``every_n_epochs``, ``every_n_train_steps`` and ``train_time_interval`` triggers are
mutually exclusive; two checkpoint callbacks that both keep a "last" file write
``last.ckpt`` and ``last-v1.ckpt``. This one writes the single ``last.ckpt`` at the end of
every training epoch (after its validation) and, within an epoch, every
``every_n_train_steps`` steps or every ``train_time_interval``, so a killed run loses at most
that interval.
"""

from __future__ import annotations

import os
from datetime import timedelta

from lightning.pytorch.callbacks import ModelCheckpoint


class LastCheckpoint(ModelCheckpoint):
    """Args: every_n_train_steps: save every this many steps within an epoch (0: off);
    train_time_interval: or every this much training time (ignored with steps);
    dirpath: the folder of ``last.ckpt`` (default: the run's ``checkpoints/``, as Lightning's)."""

    def __init__(self, every_n_train_steps: int = 0, train_time_interval: timedelta | None = None,
                 dirpath: str | None = None):
        interval = ({"every_n_train_steps": every_n_train_steps} if every_n_train_steps > 0
                    else {"train_time_interval": train_time_interval} if train_time_interval else {})
        # every_n_epochs=0: the epoch-end save is ours (below), not a second trigger of the base class
        super().__init__(dirpath=dirpath, save_top_k=0, save_last=True, every_n_epochs=0, **interval)

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        super().on_train_epoch_end(trainer, pl_module)
        if trainer.sanity_checking or trainer.fast_dev_run:
            return
        path = os.path.join(self.dirpath, self.CHECKPOINT_NAME_LAST + self.FILE_EXTENSION)
        # on every rank: saving is collective under DDP; the state the base class saves (save_weights_only
        # is False: optimizer and loops too, to resume from)
        trainer.save_checkpoint(path, self.save_weights_only)
        self.last_model_path = path  # the within-epoch saves overwrite this file, not a versioned copy
