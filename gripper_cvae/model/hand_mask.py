"""Which points of a cloud are the hand's: a per-point head for clouds with foreign points.

A camera's cloud of a grasp holds the grasped object's points and the table's beside the
hand's. ``GripperCVAE(segment=True)`` adds :class:`HandMask`, a PointNet segmentation network
(each point's own features beside the cloud's pooled features, then a per-point MLP), trained
from the sensor's labels (``batch["hand"]``, binary cross-entropy). Besides its coordinates each
point gets the shape of its neighbourhood (:func:`local_shape`), which no rotation changes: a
table is flat where a finger is not. Its probabilities then weight everything downstream:

* the PointNets' max pooling (:meth:`~gripper_cvae.model.networks.PointNet.forward`'s
  ``weights``): a point judged foreign adds nothing to the cloud's features;
* the coarse pose's centroid (:class:`~gripper_cvae.model.pose.PoseNet`): a weighted mean, so
  a table beside the hand does not drag the root frame's estimate;
* the refinement's matches (:meth:`~gripper_cvae.inference.refinement.Refiner.refine_pose`'s
  ``weights``), on top of its robust loss.

The downstream parts read the probabilities detached: the mask learns from the labels alone.

>>> import torch
>>> mask = HandMask([8, 16], [16], scale=10.0)
>>> mask(torch.randn(2, 100, 3) * 0.05).shape                   # (B, N) logits
torch.Size([2, 100])
"""

from __future__ import annotations

import torch
from torch import nn
from torchmetrics import MetricCollection
from torchmetrics.classification import BinaryAccuracy, BinaryRecall, BinarySpecificity

from .networks import PointBatchNorm, PointNet, max_over_points, mlp

NEIGHBOURS = 16
"""Points in each point's neighbourhood for :func:`local_shape`."""

ANCHORS = 128
"""About how many anchors :func:`local_shape` measures neighbourhoods at (all points of smaller clouds)."""

LOCAL_FEATURES = 4
"""Numbers :func:`local_shape` gives each point."""


class AllHand(nn.Module):
    """The mask component of a model without a hand mask: every point is the hand's. :class:`HandMask`'s
    interface, empty."""

    def probabilities(self, points: torch.Tensor) -> torch.Tensor | None:
        """No weights: every point counts fully."""
        return None

    def training_hand(self, points: torch.Tensor, batch: dict, losses: dict) -> torch.Tensor | None:
        return None

    def weighted_loss(self, losses: dict) -> torch.Tensor | None:
        return None

    def metrics(self, prefix: str) -> dict[str, MetricCollection]:
        return {}

    def update(self, metrics: nn.ModuleDict, hand: torch.Tensor | None, batch: dict) -> None:
        """Nothing to score."""


class HandMask(AllHand):
    """Per-point logits of being the hand's: ``(B, N, 3)`` metres in any frame -> ``(B, N)``, as the mask
    component of ``GripperCVAE(segment=True)``: its loss is the binary cross-entropy against
    ``batch["hand"]`` (``segment``, weighted by ``weight``), its metrics :func:`hand_metrics`.

    Args:
        point_widths: its PointNet's per-point widths.
        widths: hidden widths of the per-point MLP on each point's features and the pooled ones.
        scale: ``1 / hand size`` (per metre): clouds are centred on their centroid and scaled by it.
        neighbours, anchors: :func:`local_shape`'s.
        weight: weight of its loss.
    """

    def __init__(self, point_widths: list[int], widths: list[int], scale: float, neighbours: int = NEIGHBOURS,
                 weight: float = 1.0, anchors: int = ANCHORS):
        super().__init__()
        self.weight = float(weight)
        # the inputs standardised first: the shape invariants are a few hundredths where the
        # coordinates are units, and a first layer's mixture would drown them
        self.inputs = PointBatchNorm(3 + LOCAL_FEATURES, affine=False)
        self.points = PointNet(point_widths, in_features=3 + LOCAL_FEATURES)
        self.head = mlp([2 * point_widths[-1], *widths, 1])
        self.scale, self.neighbours, self.anchors = float(scale), int(neighbours), int(anchors)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        centred = (points - points.mean(1, keepdim=True)) * self.scale  # hand sizes
        inputs = torch.cat([centred, local_shape(centred, self.neighbours, self.anchors).to(centred.dtype)], -1)
        h = self.points.per_point(self.inputs(inputs))  # (B, N, F)
        pooled = max_over_points(h, keepdim=True).expand_as(h)
        return self.head(torch.cat([h, pooled], -1)).squeeze(-1).float()

    def probabilities(self, points: torch.Tensor) -> torch.Tensor:
        """``(B, N)`` in [0, 1], detached: what the rest of the model reads (the mask learns from labels alone)."""
        return torch.sigmoid(self(points)).detach()

    def training_hand(self, points, batch, losses):
        """The probabilities the rest reads, and the mask's own loss (``segment``) into ``losses``."""
        logits = self(points)
        labels = batch.get("hand")
        labels = torch.ones_like(logits) if labels is None else labels.to(logits.dtype)
        losses["segment"] = nn.functional.binary_cross_entropy_with_logits(logits, labels)
        return torch.sigmoid(logits).detach()

    def weighted_loss(self, losses):
        return self.weight * losses["segment"]

    def metrics(self, prefix):
        return {"hand": hand_metrics(prefix)}

    def update(self, metrics, hand, batch):
        labels = batch.get("hand")
        metrics["hand"].update(hand, torch.ones_like(hand, dtype=torch.long) if labels is None else labels.long())


def hand_metrics(prefix: str) -> MetricCollection:
    """How well a ``segment`` model tells the hand's points (label 1) from foreign ones:
    ``hand_accuracy`` (all points), ``hand_kept`` (share of the hand's points judged the hand's)
    and ``foreign_rejected`` (share of the foreign points judged foreign), at probability 0.5."""
    return MetricCollection({"hand_accuracy": BinaryAccuracy(), "hand_kept": BinaryRecall(),
                             "foreign_rejected": BinarySpecificity()}, prefix=prefix)


def local_shape(points: torch.Tensor, neighbours: int = NEIGHBOURS, anchors: int = ANCHORS) -> torch.Tensor:
    """What each point's neighbourhood looks like, whatever the frame: ``(B, N, 3)`` -> ``(B, N, 4)``.

    From the covariance ``C`` of the ``neighbours`` nearest points around an anchor, its three
    rotation invariants (the coefficients of its characteristic polynomial, so the same
    information as its eigenvalues, from products and sums that every exporter takes): the
    spread ``sqrt(tr C)``, and the shape ``I2 / tr(C)^2`` and ``det C / tr(C)^3`` (a line: both
    near 0; a plane: the last near 0); then the point's distance from the cloud's centroid.
    Spread and distance are in the units of ``points``. In float32, outside autocast.

    The anchors are every ``N // anchors``-th point (all of them where ``N < 2 anchors``), and
    each point takes its nearest anchor's shape: the nearest-neighbour search, most of this
    function's cost, then runs over about ``anchors`` rows instead of ``N`` (at N = 512, 128
    anchors train the mask to the same accuracy in a fraction of the time: ``benchmarks/hand_mask.py``,
    docs/inference.md section 7).
    """
    with torch.autocast(device_type=points.device.type, enabled=False):
        p = points.float()
        anchors = p[:, :: max(1, p.shape[1] // anchors)]  # (B, A, 3)
        k = min(neighbours, p.shape[1])
        index = torch.cdist(anchors, p).topk(k, dim=-1, largest=False).indices  # (B, A, k)
        near = p.gather(1, index.flatten(1)[..., None].expand(-1, -1, 3)).view(*index.shape, 3)
        near = near - near.mean(2, keepdim=True)
        c = near.transpose(-1, -2) @ near / k  # (B, A, 3, 3)
        trace = c.diagonal(dim1=-2, dim2=-1).sum(-1)
        second = 0.5 * (trace.square() - (c * c).sum((-1, -2)))  # the sum of the principal 2 x 2 minors
        det = (c[..., 0, 0] * (c[..., 1, 1] * c[..., 2, 2] - c[..., 1, 2] * c[..., 2, 1])
               - c[..., 0, 1] * (c[..., 1, 0] * c[..., 2, 2] - c[..., 1, 2] * c[..., 2, 0])
               + c[..., 0, 2] * (c[..., 1, 0] * c[..., 2, 1] - c[..., 1, 1] * c[..., 2, 0]))
        t = trace.clamp_min(1e-12)
        shape = torch.stack([t.sqrt(), second / t.square(), det / t.pow(3)], -1)  # (B, A, 3)
        owner = torch.cdist(p, anchors).argmin(-1)  # (B, N): each point's nearest anchor
        shape = shape.gather(1, owner[..., None].expand(-1, -1, 3))
        distance = (p - p.mean(1, keepdim=True)).norm(dim=-1)
        return torch.cat([shape, distance[..., None]], -1)


def weighted_centroid(points: torch.Tensor, weights: torch.Tensor | None) -> torch.Tensor:
    """``(B, N, 3)`` and ``(B, N)`` weights (or ``None``: the plain mean) -> ``(B, 3)``."""
    if weights is None:
        return points.mean(1)
    w = weights.to(points.dtype)[..., None]
    return (points * w).sum(1) / w.sum(1).clamp_min(1e-6)
