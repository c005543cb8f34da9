"""What is done with a trained model: answers, selection, refinement, export.

* :mod:`.predictor`: :class:`Predictor`, the answers to clouds (input checks, latent samples,
  selection, refinement), used by ``predict``, ``evaluate`` and the Python API.
* :mod:`.fitting`: the chamfer distance through differentiable FK, selection by it, and the
  numerical fitting baseline; :mod:`.refinement`: Gauss-Newton refinement of an answer.
* :mod:`.export`: the decoder's graph as ONNX or ``torch.export``.
"""

from .predictor import PoseAnswer, Predictor
from .refinement import Refiner

__all__ = ["PoseAnswer", "Predictor", "Refiner"]
