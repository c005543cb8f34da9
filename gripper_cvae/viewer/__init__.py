"""Seeing what the model does: a 3D viewer in the browser (viser) and Rerun recordings.

* :mod:`.app`: :class:`Viewer`, the page of ``gripper-cvae view`` (clouds with the predicted
  hand, or a gripper explorer).
* :mod:`.hand`: the hand's meshes posed by FK, and point-to-surface distances.
* :mod:`.recording`: clouds over time and their predicted hands as a ``.rrd`` file.

viser and rerun-sdk are the optional extra ``view`` (``pip install -e '.[view]'``).
"""

from .app import Clouds, Viewer, read_clouds
from .recording import read_recording, write_recording

__all__ = ["Clouds", "Viewer", "read_clouds", "read_recording", "write_recording"]
