"""Training data made on the fly: point clouds of a gripper at sampled joint configurations.

* :mod:`.point_clouds`: the surface sample of a gripper's meshes and the three cloud kinds
  of the paper (Fully Dense, Handprint, Cluster), moved by FK.
* :mod:`.sampling`: collision-free configurations and their clouds, from seeded streams.
* :mod:`.sensor`: what a depth camera does to a cloud (one view, noise, dropout, outliers).
* :mod:`.depth_camera`: one view ray-cast from the meshes, as a real camera gives it (the sensor's
  reference, for evaluation).
* :mod:`.datamodule`: the LightningDataModule of every gripper (distinct streams per rank
  and worker); :mod:`.joint_sets`: external joint files (MultiDex ``.pt``, ``.csv``, ``.npy``).
* :mod:`.input_checks`: what the training clouds looked like, to refuse clouds unlike them.
* :mod:`.preparation`: a camera's scene made into what a model reads (crop, voxel grid, plane, outliers).
* :mod:`.held_out`: held-out configurations and their clouds (evaluation, the zoo, benchmarks).
"""

import importlib

from .input_checks import InputRange
from .joint_sets import load_joint_set
from .point_clouds import CloudKind, CloudSampler, SurfaceSamples
from .preparation import ScenePreparation
from .sampling import PairSampler, seeded_generator
from .sensor import Sensor

__all__ = ["CloudKind", "CloudSampler", "GripperDataModule", "InputRange", "PairSampler", "ScenePreparation",
           "Sensor", "SurfaceSamples", "load_joint_set", "seeded_generator"]


def __getattr__(name: str):
    # the data module imports Lightning: loaded on first use, so that the command line starts fast
    if name == "GripperDataModule":
        return getattr(importlib.import_module(".datamodule", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
