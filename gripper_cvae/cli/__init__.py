"""The ``gripper-cvae`` command: one parser (:mod:`.main`), one module per verb."""

from .main import main

__all__ = ["main"]
