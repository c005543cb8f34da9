"""The networks of the CVAE: an MLP builder and PointNet, the per-point MLP with max pooling.

Shapes: clouds ``(B, N, 3)`` (already normalised by the model), features ``(B, F)``.
"""

from __future__ import annotations

import torch
from torch import nn


def mlp(sizes: list[int], last_activation: bool = False) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2 or last_activation:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def max_over_points(h: torch.Tensor, keepdim: bool = False) -> torch.Tensor:
    """``(B, N, F)`` -> ``(B, F)`` (``(B, 1, F)`` with ``keepdim``): with autograd ``max()``, which
    routes the gradient by index; ``amax()``'s backward builds and normalises a tie mask over
    every point, measured 2x slower for (500, 512, 128) activations. Without it, ``amax()``."""
    if torch.is_grad_enabled():
        return h.max(dim=1, keepdim=keepdim).values
    return h.amax(dim=1, keepdim=keepdim)


class PointNet(nn.Module):
    """Shared per-point MLP (Linear, BatchNorm, ReLU) + max pooling: ``(B, N, 3) -> (B, widths[-1])``
    (``(B, N, in_features)`` for points with more than their coordinates).

    Without autograd in eval mode (inference), each BatchNorm is folded into its Linear, an
    affine map of an affine map: that removes a pass over every point per layer, measured in
    ``benchmarks/train.py``. The folded weights are made on the first inference call and
    dropped by ``train()``/``eval()``, ``to()`` and ``load_state_dict()``; after editing
    weights in place by hand, call ``eval()`` again.
    """

    def __init__(self, widths: list[int], in_features: int = 3):
        super().__init__()
        layers: list[nn.Module] = []
        for a, b in zip([in_features, *widths[:-1]], widths):
            layers += [nn.Linear(a, b), PointBatchNorm(b), nn.ReLU()]
        self.net = nn.Sequential(*layers)
        self._folded: list[tuple[torch.Tensor, torch.Tensor]] | None = None
        self.register_load_state_dict_post_hook(lambda module, _keys: module._unfold())

    def forward(self, points: torch.Tensor, weights: torch.Tensor | None = None) -> torch.Tensor:
        """``(B, N, 3)`` -> ``(B, F)``; ``weights`` ``(B, N)`` in [0, 1] scale each point's last
        features before the max: the features are ReLU outputs, >= 0, so a point of weight 0
        cannot raise the pooled value (a soft mask of points that are not the hand's). In training,
        BatchNorm's batch statistics still count every point."""
        if weights is not None:
            return max_over_points(self.per_point(points) * weights[..., None].to(points.dtype))
        if self.training or torch.is_grad_enabled() or torch.compiler.is_compiling():
            return max_over_points(self.net(points))
        *hidden, (weight, bias) = self._inference_layers()
        h = points
        for w, b in hidden:
            h = torch.relu(torch.nn.functional.linear(h, w, b))
        # the last bias and ReLU commute with the max over points: apply them to (B, F) only
        return torch.relu((h @ weight.T).amax(dim=1) + bias)

    def per_point(self, points: torch.Tensor) -> torch.Tensor:
        """Each point's features before the max: ``(B, N, 3)`` -> ``(B, N, F)``."""
        if self.training or torch.is_grad_enabled() or torch.compiler.is_compiling():
            return self.net(points)
        h = points
        for w, b in self._inference_layers():
            h = torch.relu(torch.nn.functional.linear(h, w, b))
        return h

    def _inference_layers(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        if self._folded is None:
            self._folded = self._fold()
        return self._folded

    def _fold(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """``(weight, bias)`` of each Linear with its BatchNorm's running statistics folded in."""
        layers = []
        for linear, norm in zip(self.net[0::3], self.net[1::3]):
            scale = norm.weight * torch.rsqrt(norm.running_var + norm.eps)
            layers.append((linear.weight * scale[:, None], (linear.bias - norm.running_mean) * scale + norm.bias))
        return layers

    def _unfold(self) -> None:
        self._folded = None

    def train(self, mode: bool = True) -> PointNet:
        self._unfold()
        return super().train(mode)

    def _apply(self, fn, *args, **kwargs):
        self._unfold()
        return super()._apply(fn, *args, **kwargs)


class PointBatchNorm(nn.BatchNorm1d):
    """BatchNorm over every point of every cloud: ``(B, N, C) -> (B, N, C)``."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(x.reshape(-1, x.shape[-1])).view_as(x)
