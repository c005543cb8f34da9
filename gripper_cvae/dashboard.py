"""W&B media of a model's answers: a hand as a 3D panel, the worst held-out clouds as a table.

Built from W&B's own types (``wandb.Object3D``'s point cloud, ``wandb.Table``), so the panels show in
an offline run's files and, after ``wandb sync``, in the dashboard, where a 3D panel turns and a
table sorts and filters. Coordinates are millimetres in the cloud's frame. A panel's points are the
cloud (grey), the true keypoints (green) and the predicted ones (red), each an ``[x, y, z, r, g, b]``
row; its vectors are the kinematic skeleton of both (:attr:`Gripper.skeleton
<gripper_cvae.gripper.gripper.Gripper.skeleton>`, parent keypoint to child: W&B draws every vector in
one colour, the keypoints' colours tell the two hands apart) and, for an any-frame answer, the
predicted root frame's three axes, :data:`AXIS_MM` long.
"""

from __future__ import annotations

import numpy as np
import torch

from .gripper.gripper import Gripper
from .model.metrics import MOVING, keypoint_reach
from .model.pose import rotation_error_deg
from .transforms import apply_pose

COLOURS = {"cloud": (150, 150, 150), "true": (44, 160, 44), "predicted": (214, 39, 40)}
"""RGB of a panel's points by role."""

AXIS_MM = 50.0
"""Length of the drawn root-frame axes (millimetres)."""

WORST_COLUMNS = ["cloud", "joint error (rad)", "Cartesian error (mm)", "rotation error (deg)", "worst joint",
                 "worst joint error (rad)", "hand"]
"""The worst-cloud table's columns (``rotation error (deg)`` only for answers with a pose)."""


def posed_keypoints(gripper: Gripper, joints: torch.Tensor, pose: torch.Tensor | None) -> torch.Tensor:
    """``(B, J)`` radians and ``(B, 4, 4)`` root-frame poses (``None``: the root frame) -> ``(B, C, 3)``
    keypoints in the cloud's frame, metres."""
    keypoints = gripper.keypoints_of(joints)
    return keypoints if pose is None else apply_pose(pose.to(keypoints), keypoints)


def panel_data(gripper: Gripper, points: torch.Tensor, true_kp: torch.Tensor, pred_kp: torch.Tensor,
               pose: torch.Tensor | None = None) -> dict[str, np.ndarray]:
    """One cloud's panel as W&B's point-cloud dict (``type``, ``points``, ``boxes``, ``vectors``).

    Args:
        points: ``(N, 3)`` the cloud, metres.
        true_kp, pred_kp: ``(C, 3)`` true and predicted keypoints in the cloud's frame, metres.
        pose: ``(4, 4)`` the predicted root frame in the cloud's frame, drawn as three axes; ``None``: none.
    """
    def coloured(xyz: torch.Tensor, role: str) -> np.ndarray:
        rows = xyz.detach().cpu().double().numpy() * 1e3
        return np.hstack([rows, np.broadcast_to(np.array(COLOURS[role], dtype=float), (len(rows), 3))])

    bones = gripper.skeleton
    vectors = [{"start": (kp[a] * 1e3).tolist(), "end": (kp[b] * 1e3).tolist()}
               for kp in (true_kp.detach().cpu().double(), pred_kp.detach().cpu().double()) for a, b in bones]
    if pose is not None:
        frame = pose.detach().cpu().double()
        origin = frame[:3, 3] * 1e3
        vectors += [{"start": origin.tolist(), "end": (origin + AXIS_MM * frame[:3, i]).tolist()} for i in range(3)]
    return {"type": "lidar/beta",
            "points": np.vstack([coloured(points, "cloud"), coloured(true_kp, "true"), coloured(pred_kp, "predicted")]),
            "boxes": np.array([]), "vectors": np.array(vectors)}


def hand_panels(gripper: Gripper, points: torch.Tensor, true: torch.Tensor, pred: torch.Tensor,
                true_pose: torch.Tensor | None = None, pred_pose: torch.Tensor | None = None) -> list:
    """A ``wandb.Object3D`` per cloud: ``(B, N, 3)`` metres, true and predicted joints ``(B, J)``
    radians, and for an any-frame answer the true and predicted poses ``(B, 4, 4)``."""
    import wandb

    true_kp, pred_kp = posed_keypoints(gripper, true, true_pose), posed_keypoints(gripper, pred, pred_pose)
    return [wandb.Object3D(panel_data(gripper, points[i], true_kp[i], pred_kp[i],
                                      None if pred_pose is None else pred_pose[i])) for i in range(len(points))]


def cloud_errors(gripper: Gripper, true: torch.Tensor, pred: torch.Tensor, true_pose: torch.Tensor | None = None,
                 pred_pose: torch.Tensor | None = None, reach: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """Each cloud's errors, ``(B,)`` each: ``joint`` (mean absolute, radians), ``cartesian`` (mean over
    the moving keypoints in the cloud's frame, millimetres), ``rotation`` (degrees, with poses), and
    ``worst`` the index of its worst joint with ``worst_error`` its error (radians)."""
    reach = keypoint_reach(gripper) if reach is None else reach
    moving = reach >= MOVING
    per_joint = (pred - true).abs()
    distance = (posed_keypoints(gripper, pred, pred_pose) - posed_keypoints(gripper, true, true_pose)).norm(dim=-1)
    worst_error, worst = per_joint.max(-1)
    out = {"joint": per_joint.mean(-1), "cartesian": distance[:, moving].mean(-1) * 1e3, "worst": worst,
           "worst_error": worst_error}
    if pred_pose is not None and true_pose is not None:
        out["rotation"] = rotation_error_deg(pred_pose[:, :3, :3], true_pose[:, :3, :3])
    return out


def worst_clouds_table(gripper: Gripper, points: torch.Tensor, true: torch.Tensor, pred: torch.Tensor,
                       true_pose: torch.Tensor | None = None, pred_pose: torch.Tensor | None = None,
                       rows: int = 8):
    """A ``wandb.Table`` of the ``rows`` held-out clouds with the largest mean joint error, worst
    first (:data:`WORST_COLUMNS`; arguments as :func:`hand_panels`), a 3D panel in each row."""
    import wandb

    errors = cloud_errors(gripper, true, pred, true_pose, pred_pose)
    order = errors["joint"].argsort(descending=True)[:rows]
    pick = (lambda x: None if x is None else x[order])
    panels = hand_panels(gripper, points[order], true[order], pred[order], pick(true_pose), pick(pred_pose))
    columns = [c for c in WORST_COLUMNS if c != "rotation error (deg)" or "rotation" in errors]
    data = []
    for row, i in enumerate(order.tolist()):
        values = {"cloud": i, "joint error (rad)": errors["joint"][i].item(),
                  "Cartesian error (mm)": errors["cartesian"][i].item(),
                  "worst joint": gripper.joint_names[int(errors["worst"][i])],
                  "worst joint error (rad)": errors["worst_error"][i].item(), "hand": panels[row]}
        if "rotation" in errors:
            values["rotation error (deg)"] = errors["rotation"][i].item()
        data.append([values[c] for c in columns])
    return wandb.Table(columns=columns, data=data)
