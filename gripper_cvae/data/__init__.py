"""Training data made on the fly: point clouds of a gripper at sampled joint configurations.

* :mod:`.point_clouds`: the surface sample of a gripper's meshes and the three cloud kinds
  of the paper (Fully Dense, Handprint, Cluster), moved by FK.
* :mod:`.sampling`: collision-free configurations and their clouds, from seeded streams.
* :mod:`.sensor`: what a depth camera does to a cloud (one view, noise, dropout, outliers).
* :mod:`.datamodule`: the LightningDataModule of every gripper (distinct streams per rank
  and worker); :mod:`.joint_sets`: external joint files (MultiDex ``.pt``, ``.csv``, ``.npy``).
* :mod:`.input_checks`: what the training clouds looked like, to refuse clouds unlike them.
"""

from .datamodule import GripperDataModule, load_clouds
from .input_checks import InputRange
from .joint_sets import load_joint_set
from .point_clouds import CloudKind, CloudSampler, SurfaceSamples
from .sampling import PairSampler, seeded_generator
from .sensor import Sensor

__all__ = ["CloudKind", "CloudSampler", "GripperDataModule", "InputRange", "PairSampler", "Sensor",
           "SurfaceSamples", "load_clouds", "load_joint_set", "seeded_generator"]
