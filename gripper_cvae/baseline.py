"""The numerical route the CVAE replaces: joints fitted to a cloud by gradient descent through FK.

:class:`ChamferFit` starts every cloud at mid-range and runs Adam on the normalised joints,
minimising the symmetric chamfer distance between the observed cloud and the gripper's own
cloud of the same kind at the current joints (differentiable FK moving the link-frame
surface points of the same :class:`~gripper_cvae.point_clouds.CloudSampler`). After each
step the joints are projected back into their limits. All clouds of a batch are fitted at
once.
"""

from __future__ import annotations

import torch

from .point_clouds import GROUP, CloudSampler
from .gripper import Gripper
from .sampling import seeded_generator


def chamfer(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Symmetric chamfer distance: ``(B, N, 3)`` and ``(B, M, 3)`` metres -> ``(B,)`` mean squared metres."""
    # |a|^2 + |b|^2 - 2 a.b as one batched GEMM instead of an (B, N, M, 3) difference tensor
    d = (a * a).sum(-1)[:, :, None] + (b * b).sum(-1)[:, None, :] - 2 * a @ b.transpose(1, 2)
    d = d.clamp_min(0)
    return d.min(dim=2).values.mean(-1) + d.min(dim=1).values.mean(-1)


class ChamferFit:
    """Fit joints to clouds by Adam on the chamfer distance through differentiable FK.

    Args:
        gripper: the gripper.
        clouds: the sampler of the clouds' kind (its link-frame points form the model cloud).
        steps: Adam steps.
        lr: Adam learning rate on joints normalised to [0, 1].
        seed: seed of the model cloud's surface points.
    """

    def __init__(self, gripper: Gripper, clouds: CloudSampler, steps: int = 200, lr: float = 0.03, seed: int = 0):
        self.gripper, self.clouds, self.steps, self.lr = gripper, clouds, steps, lr
        self.local = clouds.sample_local(1, seeded_generator(seed, 7))  # (1, N, 3) link-frame points

    def __call__(self, points: torch.Tensor) -> torch.Tensor:
        """``(B, N, 3)`` metres -> fitted joints ``(B, J)`` radians."""
        k = self.gripper.kinematics
        u = torch.full((points.shape[0], k.num_joints), 0.5, requires_grad=True)
        optimiser = torch.optim.Adam([u], lr=self.lr)
        local = self.local.expand(-(-points.shape[0] // GROUP), -1, -1)
        for _ in range(self.steps):
            model_cloud = self.clouds.transform(local, self.gripper.cloud_frames(k.denormalise(u)))
            loss = chamfer(model_cloud, points).sum()
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            with torch.no_grad():
                u.clamp_(0.0, 1.0)
        return k.denormalise(u.detach())
