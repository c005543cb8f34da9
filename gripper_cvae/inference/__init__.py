"""What is done with a trained model: answers, selection, refinement, export.

* :mod:`.predictor`: :class:`Predictor`, the answers to clouds, used by ``predict``, ``evaluate``,
  the viewer and the Python API; :mod:`.steps`: the named steps its :class:`Pipeline` runs
  (input checks, pose hypotheses, reading, decoding, selection, refinement, the fit check);
  :mod:`.answer`: :class:`Answer`, the one result type every consumer reads.
* :mod:`.fitting`: the chamfer distance through differentiable FK, selection by it, and the
  numerical fitting baseline; :mod:`.refinement`: Gauss-Newton refinement of an answer.
* :mod:`.tracking`: :class:`Tracker`, one hand through a stream of frames, each from the last.
* :mod:`.export`: the decoder's graph as ONNX or ``torch.export``.
"""

from .answer import Answer
from .predictor import Predictor
from .refinement import Refiner
from .steps import Pipeline, Step, Transition
from .tracking import Tracker

__all__ = ["Answer", "Pipeline", "Predictor", "Refiner", "Step", "Tracker", "Transition"]
