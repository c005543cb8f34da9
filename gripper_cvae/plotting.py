"""Figures (matplotlib, headless) shared by the validation callback, ``evaluate`` and
``grippers show``: a model's answers, datasets (the paper's Figures 3 to 5), beta over training."""

from __future__ import annotations

from pathlib import Path

import torch

from .gripper.gripper import Gripper
from .outputs import staged


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def keypoint_figure(gripper: Gripper, points: torch.Tensor, true_kp: torch.Tensor, pred_kp: torch.Tensor,
                    clouds: int = 2):
    """Clouds ``(B, N, 3)`` with their true and predicted keypoints ``(B, C, 3)`` (metres, the
    clouds' frame), each hand's skeleton drawn as lines parent keypoint to child."""
    plt = pyplot()
    kp_true, kp_pred = true_kp.detach().cpu() * 1e3, pred_kp.detach().cpu() * 1e3
    clouds = min(clouds, len(points))
    fig = plt.figure(figsize=(5 * clouds, 5))
    for i in range(clouds):
        ax = fig.add_subplot(1, clouds, i + 1, projection="3d")
        p = points[i].detach().cpu() * 1e3
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=1, c="lightgray")
        for kp, colour, marker, label in ((kp_true[i], "tab:green", "o", "true"), (kp_pred[i], "tab:red", "x", "predicted")):
            ax.scatter(*kp.T, s=14, c=colour, marker=marker, label=f"{label} keypoints")
            for a, b in gripper.skeleton:
                ax.plot(*torch.stack([kp[a], kp[b]]).T, c=colour, lw=1)
        ax.set(xlabel="x mm", ylabel="y mm", zlabel="z mm")
    fig.axes[0].legend(loc="upper left", fontsize=8)
    return fig


def panel_figure(panel: dict, title: str = ""):
    """A W&B 3D panel as logged (a point-cloud dict: ``points`` rows ``[x, y, z, r, g, b]``,
    ``vectors`` with ``start`` and ``end``; :func:`gripper_cvae.dashboard.panel_data`), drawn with
    matplotlib from two sides: what the dashboard's turning panel shows."""
    plt = pyplot()
    import numpy as np

    points = np.asarray(panel["points"], dtype=float)
    colours = points[:, 3:6] / 255 if points.shape[1] >= 6 else "tab:gray"
    sizes = np.where((points[:, 3:6] == (150, 150, 150)).all(1), 1, 14) if points.shape[1] >= 6 else 1
    fig = plt.figure(figsize=(10, 5))
    for i, (elevation, azimuth) in enumerate(((20, -60), (20, 120))):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        ax.scatter(points[:, 0], points[:, 1], points[:, 2], s=sizes, c=colours)
        for vector in panel.get("vectors", []):
            ax.plot(*np.stack([vector["start"], vector["end"]]).T, c="black", lw=0.8)
        ax.view_init(elevation, azimuth)
        ax.set(xlabel="x mm", ylabel="y mm", zlabel="z mm")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def joint_error_figure(gripper: Gripper, errors: torch.Tensor):
    """Bars of the mean absolute error ``(J,)`` radians of each joint."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(max(6, 0.4 * len(errors)), 3))
    ax.bar(range(len(errors)), errors.cpu().numpy())
    ax.set_xticks(range(len(errors)), gripper.joint_names, rotation=90, fontsize=7)
    ax.set_ylabel("mean abs error (rad)")
    fig.tight_layout()
    return fig


def joint_distribution_figure(gripper: Gripper, sets: dict[str, torch.Tensor]):
    """The paper's Figure 4: histogram of each normalised joint, one colour per set of ``(M, J)`` radians."""
    plt = pyplot()
    j = gripper.num_joints
    cols = min(j, 4)
    rows = -(-j // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3 * cols, 2.2 * rows), squeeze=False)
    for name, q in sets.items():
        u = gripper.kinematics.normalise(q).cpu().numpy()
        for i in range(j):
            axes.flat[i].hist(u[:, i], bins=20, range=(0, 1), density=True, histtype="step", label=name)
    for i, ax in enumerate(axes.flat):
        if i < j:
            ax.set_title(gripper.joint_names[i], fontsize=8)
        else:
            ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"{gripper.name}: normalised joint values (0 = lower limit, 1 = upper)")
    fig.tight_layout()
    return fig


def workspace_figure(gripper: Gripper, sets: dict[str, torch.Tensor], max_points: int = 5000):
    """The paper's Figure 5: fingertip keypoints of the first finger of each finger group, per set."""
    plt = pyplot()
    tips = {group: gripper.fingers[fingers[0]][-1] for group, fingers in gripper.finger_groups.items()}
    fig = plt.figure(figsize=(5 * len(tips), 5))
    for col, (group, link) in enumerate(tips.items()):
        ax = fig.add_subplot(1, len(tips), col + 1, projection="3d")
        index = gripper.cloud_links.index(link)
        for name, q in sets.items():
            kp = gripper.keypoints_of(q[:max_points])[:, index].cpu().numpy() * 1e3
            ax.scatter(kp[:, 0], kp[:, 1], kp[:, 2], s=1, alpha=0.4, label=name)
        ax.set_title(f"{group}: {link}", fontsize=9)
        ax.set(xlabel="x mm", ylabel="y mm", zlabel="z mm")
    fig.axes[0].legend(fontsize=8, markerscale=8)
    fig.suptitle(f"{gripper.name}: fingertip workspace")
    fig.tight_layout()
    return fig


def beta_figure(values: list[float], unit: str):
    """The paper's Figure 3: beta over training, one value per epoch or step."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(range(len(values)), values)
    ax.set(xlabel=unit, ylabel="beta", yscale="log" if min(values) > 0 else "linear", title="beta schedule")
    fig.tight_layout()
    return fig


def save(fig, path: Path, dpi: int = 90) -> Path:
    """Write ``fig`` as PNG (whole or not at all: :func:`~gripper_cvae.outputs.staged`) and close it."""
    try:
        with staged([path]) as (partial,):
            fig.savefig(partial, dpi=dpi, format="png")
    finally:
        pyplot().close(fig)
    return path
