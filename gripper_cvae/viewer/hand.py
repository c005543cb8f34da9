"""What the viewer and the Rerun recording draw of a gripper: its link meshes posed by FK,
its keypoints, and the distance from cloud points to its surface.

Rotations go to viser's quaternions through ``viser.transforms.SO3`` (a kept Lie-group
library that ships with viser), not hand-written conversions.
"""

from __future__ import annotations

import numpy as np
import torch

from ..data.point_clouds import SurfaceSamples
from ..gripper.gripper import Gripper
from ..transforms import frames_in, transform_points

HAND_COLOUR = (90, 170, 240)
"""RGB of the predicted hand's meshes (the browser test looks for it)."""

TRUTH_COLOUR = (70, 200, 110)
"""RGB of the ground-truth hand's meshes."""


def link_poses(gripper: Gripper, q: torch.Tensor, pose: torch.Tensor | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(J,)`` radians -> each cloud link's rotation as ``(C, 4)`` quaternions ``wxyz`` and its
    origin ``(C, 3)`` metres in the frame ``pose`` ``(4, 4)`` maps the root frame into (an answer's
    :attr:`~gripper_cvae.inference.answer.Answer.pose`: the cloud's frame; default the root frame)."""
    import viser.transforms as tf

    frames = gripper.cloud_frames(torch.as_tensor(q, dtype=torch.float32)[None])
    if pose is not None:
        frames = frames_in(pose[None], frames)
    frames = frames[0].numpy().astype(np.float64)
    return tf.SO3.from_matrix(frames[:, :, :3]).wxyz, frames[:, :, 3]


class HandMeshes:
    """The gripper's link meshes in a viser scene under ``name``, posed by :meth:`pose`.

    Args:
        scene: ``server.scene`` of a ``viser.ViserServer``.
        gripper: the gripper.
        name: scene path of the hand.
        colour: RGB of every link.
        opacity: ``None`` for opaque.
    """

    def __init__(self, scene, gripper: Gripper, name: str = "/hand", colour=HAND_COLOUR,
                 opacity: float | None = None):
        self.gripper = gripper
        self.links = [scene.add_mesh_simple(f"{name}/{ln}", np.asarray(gripper.meshes[ln].vertices, np.float32),
                                            np.asarray(gripper.meshes[ln].faces, np.uint32), color=colour,
                                            opacity=opacity)
                      for ln in gripper.cloud_links]

    def pose(self, q: torch.Tensor, pose: torch.Tensor | None = None) -> None:
        """Move every link to its FK pose at ``(J,)`` radians, in the frame of ``pose`` ``(4, 4)``
        (:func:`link_poses`)."""
        wxyz, position = link_poses(self.gripper, q, pose)
        for handle, w, p in zip(self.links, wxyz, position):
            handle.wxyz, handle.position = w, p

    @property
    def visible(self) -> bool:
        return self.links[0].visible

    @visible.setter
    def visible(self, value: bool) -> None:
        for handle in self.links:
            handle.visible = value


def distance_colours(distance: torch.Tensor, full_scale: float = 0.01) -> np.ndarray:
    """``(N,)`` metres -> ``(N, 3)`` uint8 RGB: green on the surface, through yellow, to red at
    ``full_scale`` and beyond (matplotlib's ``RdYlGn`` colour map, reversed)."""
    from matplotlib import colormaps

    scaled = (torch.as_tensor(distance).clamp(0, full_scale) / full_scale).numpy()
    return (colormaps["RdYlGn_r"](scaled)[:, :3] * 255).astype(np.uint8)
