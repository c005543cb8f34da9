"""A gripper from its plugin folder: manifest, URDF kinematics, meshes, keypoints, self-collision.

* :mod:`.manifest` reads and checks ``gripper.yaml``; :mod:`.registry` finds plugin folders
  (built-ins and ``$GRIPPER_CVAE_PATH``); :mod:`.assets` fetches and caches the URDF and
  meshes (PyPI wheels); :mod:`.meshes` loads them (trimesh).
* :mod:`.kinematics` is the batched forward kinematics; :mod:`.gripper` builds the
  :class:`Gripper` (links, keypoints, fingers and groups) from all of the above.
* :mod:`.collision` is the keypoint self-collision filter; :mod:`.onboarding` writes a new
  plugin folder from a URDF (``gripper-cvae grippers new``).
"""

from .registry import discover, find

__all__ = ["Gripper", "discover", "find", "load_gripper"]


def __getattr__(name: str):
    # the Gripper imports torch: loaded on first use, so that the registry, the manifest and the
    # asset cache serve the command line's parsing without it
    if name in ("Gripper", "load_gripper"):
        from . import gripper

        return getattr(gripper, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
