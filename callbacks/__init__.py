"""Lightning callbacks of gripper-cvae and its checkpoint plugin, importable as ``gripper_cvae.callbacks``.

This folder sits at the top of the repository; the wheel ships it inside the package
(pyproject.toml, ``force-include``) and in a source checkout ``gripper_cvae/__init__.py``
maps the same name onto this folder.
"""

from .atomic_checkpoint_io import AtomicCheckpointIO
from .beta_schedule import BetaSchedule
from .fit_limit import FitLimit
from .last_checkpoint import LastCheckpoint
from .prediction_writer import PredictionWriter
from .progress_lines import ProgressLines
from .run_summary import RunSummary
from .session_limit import SessionLimit
from .throughput import Throughput
from .validation_plots import ValidationPlots

__all__ = ["AtomicCheckpointIO", "BetaSchedule", "FitLimit", "LastCheckpoint", "PredictionWriter", "ProgressLines",
           "RunSummary", "SessionLimit", "Throughput", "ValidationPlots"]
