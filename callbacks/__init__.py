"""Lightning callbacks of gripper-cvae, importable as ``gripper_cvae.callbacks``.

This folder sits at the top of the repository and is linked into the package
(``gripper_cvae/callbacks`` is a symlink to it), so the wheel ships it and an editable
checkout imports it under the same name.
"""

from .beta_schedule import BetaSchedule
from .last_checkpoint import LastCheckpoint
from .prediction_writer import PredictionWriter
from .throughput import Throughput
from .validation_plots import ValidationPlots

__all__ = ["BetaSchedule", "LastCheckpoint", "PredictionWriter", "Throughput", "ValidationPlots"]
