"""The CVAE and what scores it.

* :mod:`.networks`: PointNet and the MLPs; :mod:`.cvae`: :class:`GripperCVAE`, the
  LightningModule (network, loss, training and evaluation steps, checkpoint metadata) and
  :func:`load_model`.
* :mod:`.metrics`: the paper's joint and Cartesian errors (torchmetrics, with functional twins).
* :mod:`.pretrained`: the checkpoints a gripper folder ships.
"""

from .cvae import GripperCVAE, load_model
from .metrics import CartesianError, JointError, configuration_errors
from .pretrained import pretrained_checkpoint, pretrained_checkpoints

__all__ = ["CartesianError", "GripperCVAE", "JointError", "configuration_errors", "load_model",
           "pretrained_checkpoint", "pretrained_checkpoints"]
