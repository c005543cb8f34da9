"""``gripper-cvae grippers show``: a PNG of the hand at a few configurations, per cloud kind."""

from __future__ import annotations

from pathlib import Path

import torch

from .gripper import load_gripper
from .point_clouds import CloudKind, CloudSampler, SurfaceSamples
from .sampling import PairSampler, seeded_generator


def show_gripper(spec: str | Path, output: Path | None = None, num_points: int = 512, configs: int = 3,
                 seed: int = 0) -> Path:
    """Write a grid of 3-D scatter plots: rows = collision-free configurations (the first
    is q = 0), columns = the three cloud kinds, keypoints in black. Returns the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = load_gripper(spec)
    surface = SurfaceSamples(g)
    q = torch.cat([g.q_zero[None], PairSampler(g, num_points=num_points).sample(configs - 1, seeded_generator(seed))
                   ["joints"]]) if configs > 1 else g.q_zero[None]
    frames = g.cloud_frames(q)
    kp = g.keypoints(frames)
    fig = plt.figure(figsize=(4 * len(CloudKind), 4 * len(q)))
    for col, kind in enumerate(CloudKind):
        pts = CloudSampler(g, surface, kind, num_points)(frames, seeded_generator(seed, col))
        for row in range(len(q)):
            ax = fig.add_subplot(len(q), len(CloudKind), row * len(CloudKind) + col + 1, projection="3d")
            p, k = pts[row].numpy() * 1e3, kp[row].numpy() * 1e3
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=2, c=p[:, 2], cmap="viridis")
            ax.scatter(k[:, 0], k[:, 1], k[:, 2], s=12, c="black")
            ax.set_title(f"{kind.value}, {'q = 0' if row == 0 else f'config {row}'}", fontsize=9)
            ax.set_box_aspect((1, 1, 1))
            lo, hi = p.min(0), p.max(0)
            mid, half = (lo + hi) / 2, (hi - lo).max() / 2
            ax.set(xlim=(mid[0] - half, mid[0] + half), ylim=(mid[1] - half, mid[1] + half),
                   zlim=(mid[2] - half, mid[2] + half), xlabel="x mm", ylabel="y mm", zlabel="z mm")
    fig.suptitle(f"{g.name}: {g.num_joints} joints, {num_points} points per cloud")
    fig.tight_layout()
    output = output or Path(f"{g.name}.png")
    fig.savefig(output, dpi=80)
    plt.close(fig)
    return output
