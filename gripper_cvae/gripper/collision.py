"""The paper's self-collision filter on link keypoints (its Equation 1).

    f(q) = sum_{i<j} mu_ij * max(delta_ij - ||k_i(q) - k_j(q)||, 0)

over keypoint pairs that are not neighbours on the chain; a configuration is kept only
if f = 0. Neighbours are a link and its nearest ancestor with a keypoint, and links
sharing that ancestor (finger bases on the palm, say): their distance is fixed by the
mechanism, so they cannot come closer by moving. mu_ij = 1 as in the paper.
"""

from __future__ import annotations

import torch

from ..errors import GripperError
from .gripper import Gripper


class SelfCollision(torch.nn.Module):
    """Keypoint-distance self-collision test.

    Attributes:
        pairs: ``(P, 2)`` keypoint index pairs tested.
        delta: ``(P,)`` thresholds in metres.
    """

    def __init__(self, gripper: Gripper, delta: float | None = None):
        super().__init__()
        spec = gripper.manifest.collision
        default = spec.delta if delta is None else float(delta)
        links = gripper.cloud_links
        anchor = _keypoint_parents(gripper)
        overrides = {}
        for i, pair in enumerate(spec.pairs):
            for ln in pair.links:
                if ln not in links:
                    raise GripperError(f"link '{ln}' is not a cloud link with a keypoint; those are {links}",
                                       file=gripper.manifest_file, field=f"collision.pairs[{i}].links")
            overrides[frozenset(pair.links)] = pair.delta
        pairs, deltas = [], []
        for i in range(len(links)):
            for j in range(i + 1, len(links)):
                neighbours = anchor[i] == j or anchor[j] == i or (anchor[i] == anchor[j] and anchor[i] >= 0)
                d = overrides.get(frozenset((links[i], links[j])), None if neighbours else default)
                if d:
                    pairs.append((i, j))
                    deltas.append(d)
        self.register_buffer("pairs", torch.tensor(pairs, dtype=torch.long).reshape(-1, 2))
        self.register_buffer("delta", torch.tensor(deltas, dtype=torch.float32))
        # k_i - k_j for every pair as one matmul with a +1/-1 matrix: far faster than two gathers
        diff = torch.zeros(len(links), len(pairs))
        if pairs:
            cols = torch.arange(len(pairs))
            diff[self.pairs[:, 0], cols], diff[self.pairs[:, 1], cols] = 1.0, -1.0
        self.register_buffer("_pair_diff", diff)

    def _squared_distances(self, keypoints: torch.Tensor) -> torch.Tensor:
        batch, num = keypoints.shape[:2]
        # one GEMM (P, K) @ (K, 3 B) with the batch innermost, the layout Kinematics.frames produces
        diff = torch.mm(self._pair_diff.T.to(keypoints), keypoints.permute(1, 2, 0).reshape(num, 3 * batch))
        x, y, z = diff.view(-1, 3, batch).unbind(1)
        return (x * x).addcmul_(y, y).addcmul_(z, z).T  # (B, P)

    def distances(self, keypoints: torch.Tensor) -> torch.Tensor:
        """Distance of every tested pair: ``(B, K, 3)`` metres -> ``(B, P)`` metres."""
        return self._squared_distances(keypoints).sqrt()

    def forward(self, keypoints: torch.Tensor) -> torch.Tensor:
        """Collision cost f: ``(B, K, 3)`` metres -> ``(B,)`` metres (0 = free)."""
        return torch.relu(self.delta - self.distances(keypoints)).sum(dim=-1)

    def free(self, keypoints: torch.Tensor) -> torch.Tensor:
        """``(B, K, 3)`` -> ``(B,)`` bool, True where the configuration is collision-free (f = 0)."""
        # squared distances: the same decision as f == 0, without the square root
        return (self._squared_distances(keypoints) >= self.delta * self.delta).all(dim=-1)


def _keypoint_parents(gripper: Gripper) -> list[int]:
    """For each cloud link, the index of its nearest ancestor that is a cloud link (-1 if none)."""
    parent = gripper.kinematics.parents
    names = gripper.kinematics.link_names
    pos = {ln: i for i, ln in enumerate(gripper.cloud_links)}
    out = []
    for ln in gripper.cloud_links:
        i = names.index(ln)
        while i != 0:
            i = parent[i]
            if names[i] in pos:
                break
        out.append(pos.get(names[i], -1) if names[i] != ln else -1)
    return out
