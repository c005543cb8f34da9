"""``AtomicCheckpointIO``: Lightning writes every checkpoint whole or not at all.

A run's ``last.ckpt`` is rewritten every few minutes, and a session can be stopped at any
moment; a checkpoint cut off mid-write would lose the whole run. This ``CheckpointIO`` plugin
(Lightning's own extension point for how checkpoints are saved) writes each one to a
temporary file beside it and renames it into place (``os.replace``), so a reader always finds
the previous file or the new one. ``gripper-cvae fit`` uses it by default.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from lightning.pytorch.plugins.io import TorchCheckpointIO


class AtomicCheckpointIO(TorchCheckpointIO):
    def save_checkpoint(self, checkpoint, path, storage_options=None) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, partial = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.partial-")
        os.close(fd)
        try:
            super().save_checkpoint(checkpoint, partial, storage_options)
            os.chmod(partial, 0o644)
            os.replace(partial, path)
        finally:
            Path(partial).unlink(missing_ok=True)
