"""gripper-cvae: joint configurations of multi-fingered grippers from point clouds."""

from .errors import GripperError
from .gripper import Gripper, load_gripper

__all__ = ["Gripper", "GripperError", "load_gripper"]
__version__ = "0.1.0"
