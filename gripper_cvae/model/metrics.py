"""The paper's evaluation metrics as torchmetrics ``Metric`` classes with functional twins.

* :class:`JointError`: mean absolute joint error (rad), ± its spread over samples, and as a
  percentage of each joint's range.
* :class:`CartesianError`: mean distance between predicted and true keypoints through FK
  (mm), and as a percentage of the largest keypoint displacement over the range of motion.

Both accept predictions of shape ``(B, J)``, or ``(B, K, J)`` for K latent samples, in which
case each sample's best candidate (lowest error, chosen with the ground truth) is scored:
the paper's "mean of lowest error per batch". Both break the result down by finger group.

>>> import torch
>>> joint_error(torch.tensor([[0.1, 0.3]]), torch.tensor([[0.0, 0.0]]))
tensor([0.2000])
>>> metric = JointError(lower=torch.zeros(2), upper=torch.ones(2), groups={"a": [0], "b": [1]})
>>> metric.update(torch.tensor([[0.1, 0.3], [0.0, 0.1]]), torch.zeros(2, 2))
>>> {k: round(v.item(), 4) for k, v in metric.compute().items() if k in ("rad", "pct", "a_rad", "b_rad")}
{'rad': 0.125, 'pct': 12.5, 'a_rad': 0.05, 'b_rad': 0.2}

:func:`configuration_errors` puts both in a ``MetricCollection`` (one update for both) for
one kind of answer (:data:`ANSWERS`); the model and ``evaluate`` clone it per stage:

>>> from gripper_cvae import load_gripper
>>> errors = configuration_errors(load_gripper("allegro"), answer="best").clone(prefix="val/")
>>> q = torch.zeros(4, 16)
>>> errors.update(q[:, None].expand(4, 3, 16), q)        # (B, K, J) samples vs (B, J) truth
>>> sorted(name for name in errors.compute() if name.count("_") == 2)   # all fingers; groups and stds too
['val/cartesian_best_mm', 'val/cartesian_best_pct', 'val/joint_best_pct', 'val/joint_best_rad']
"""

from __future__ import annotations

import torch
from torchmetrics import Metric, MetricCollection

ANSWERS = {"mean": "", "best": "_best", "select": "_select"}
"""Kind of answer -> suffix of its metrics' names: ``mean`` the prior mean (z = 0); ``best`` the
lowest error of K latent samples, chosen with the ground truth (the paper's best-of-K);
``select`` the sample chosen by chamfer to the cloud, without it."""


def joint_errors(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Absolute error of each joint: ``(B, J)`` or ``(B, K, J)`` vs ``(B, J)`` -> the shape of ``pred``, rad."""
    return (pred - (target if pred.dim() == 2 else target[:, None])).abs()


def joint_error(pred: torch.Tensor, target: torch.Tensor, joints: list[int] | None = None) -> torch.Tensor:
    """Mean absolute joint error per sample: ``(B, J)`` or ``(B, K, J)`` vs ``(B, J)`` -> ``(B,)`` or ``(B, K)`` rad."""
    err = joint_errors(pred, target)
    return (err if joints is None else err[..., joints]).mean(-1)


def keypoint_errors(pred_kp: torch.Tensor, target_kp: torch.Tensor) -> torch.Tensor:
    """Distance of each keypoint: ``(B, [K,] P, 3)`` vs ``(B, P, 3)`` metres -> ``(B, [K,] P)`` metres."""
    return (pred_kp - (target_kp[:, None] if pred_kp.dim() == 4 else target_kp)).norm(dim=-1)


def cartesian_error(pred_kp: torch.Tensor, target_kp: torch.Tensor, keypoints: list[int] | None = None
                    ) -> torch.Tensor:
    """Mean keypoint distance per sample: ``(B, [K,] P, 3)`` vs ``(B, P, 3)`` metres -> ``(B,)`` or ``(B, K)`` metres."""
    dist = keypoint_errors(pred_kp, target_kp)
    return (dist if keypoints is None else dist[..., keypoints]).mean(-1)


def lowest_error_index(errors: torch.Tensor) -> torch.Tensor:
    """Index of the lowest error per sample: ``(B, K) -> (B,)``."""
    return errors.argmin(dim=-1)


class _GroupedError(Metric):
    """Per-sample errors averaged over all items and over each group, with spread and relative value."""

    full_state_update = False

    def __init__(self, groups: dict[str, list[int]], scale: torch.Tensor, unit: str, factor: float):
        super().__init__()
        self.groups = {"": None, **groups}
        self.unit, self.factor = unit, factor
        # divides each item's error for the relative value; derived from the gripper, so not checkpointed
        self.register_buffer("_scale", scale, persistent=False)
        n = len(self.groups)
        self.add_state("total", torch.zeros(n), dist_reduce_fx="sum")
        self.add_state("total_sq", torch.zeros(n), dist_reduce_fx="sum")
        self.add_state("relative", torch.zeros(n), dist_reduce_fx="sum")
        self.add_state("count", torch.zeros(()), dist_reduce_fx="sum")

    def _accumulate(self, per_item: torch.Tensor) -> None:
        """``per_item``: ``(B, I)`` error of each item (joint or keypoint) of each sample."""
        for i, idx in enumerate(self.groups.values()):
            sel = per_item if idx is None else per_item[:, idx]
            scale = self._scale if idx is None else self._scale[idx]
            mean = sel.mean(-1)
            self.total[i] += mean.sum()
            self.total_sq[i] += (mean ** 2).sum()
            self.relative[i] += (sel / scale).mean(-1).sum()
        self.count += per_item.shape[0]

    def compute(self) -> dict[str, torch.Tensor]:
        out = {}
        for i, name in enumerate(self.groups):
            prefix = f"{name}_" if name else ""
            mean = self.total[i] / self.count
            var = (self.total_sq[i] / self.count - mean ** 2).clamp_min(0)
            out[f"{prefix}{self.unit}"] = mean * self.factor
            out[f"{prefix}{self.unit}_std"] = var.sqrt() * self.factor
            out[f"{prefix}pct"] = 100 * self.relative[i] / self.count
        return out


class JointError(_GroupedError):
    """Mean absolute joint error in radians (``rad``, ``rad_std``) and in % of the joint range (``pct``).

    Args:
        lower, upper: ``(J,)`` joint limits (rad).
        groups: group name -> joint indices, reported as ``<group>_rad`` etc.
    """

    def __init__(self, lower: torch.Tensor, upper: torch.Tensor, groups: dict[str, list[int]] | None = None):
        super().__init__(groups or {}, (upper - lower).float(), unit="rad", factor=1.0)

    def update(self, pred: torch.Tensor, target: torch.Tensor) -> None:
        """``pred``: ``(B, J)`` or ``(B, K, J)`` radians; ``target``: ``(B, J)`` radians."""
        if pred.dim() == 3:
            pick = lowest_error_index(joint_error(pred, target))
            pred = pred[torch.arange(len(pred), device=pred.device), pick]
        self._accumulate(joint_errors(pred, target))


class CartesianError(_GroupedError):
    """Mean keypoint error through FK in millimetres (``mm``, ``mm_std``) and in % (``pct``) of the
    largest keypoint displacement over the range of motion (the paper's definition).

    Args:
        gripper: the loaded gripper (its kinematics and keypoints).
        groups: group name -> keypoint indices.
        extent: the largest keypoint displacement in metres (default: :func:`largest_displacement`).
    """

    def __init__(self, gripper, groups: dict[str, list[int]] | None = None, extent: float | None = None):
        self._gripper = gripper
        extent = largest_displacement(gripper) if extent is None else extent
        super().__init__(groups or {}, torch.full((len(gripper.cloud_links),), extent), unit="mm", factor=1000.0)

    def update(self, pred: torch.Tensor, target: torch.Tensor) -> None:
        """``pred``: ``(B, J)`` or ``(B, K, J)`` radians; ``target``: ``(B, J)`` radians."""
        g = self._gripper
        target_kp = g.keypoints_of(target)
        if pred.dim() == 3:
            b, k, j = pred.shape
            cand = g.keypoints_of(pred.reshape(b * k, j)).reshape(b, k, -1, 3)
            pick = lowest_error_index(cartesian_error(cand, target_kp))
            pred_kp = cand[torch.arange(b, device=pred.device), pick]
        else:
            pred_kp = g.keypoints_of(pred)
        self._accumulate(keypoint_errors(pred_kp, target_kp))


def configuration_errors(gripper, extent: float | None = None, answer: str = "mean") -> MetricCollection:
    """:class:`JointError` and :class:`CartesianError` of one kind of answer, by finger group:
    one ``update(pred, target)`` feeds both; names ``joint{suffix}_rad``, ``cartesian{suffix}_mm``, ...
    (``suffix`` from :data:`ANSWERS`).

    Args:
        gripper: the loaded gripper (limits, keypoints, finger groups).
        extent: the largest keypoint displacement in metres (default: :func:`largest_displacement`).
        answer: a key of :data:`ANSWERS`.
    """
    if answer not in ANSWERS:
        raise ValueError(f"answer must be one of {sorted(ANSWERS)}, got {answer!r}")
    k, suffix = gripper.kinematics, ANSWERS[answer]
    joints = {g: sorted({j for f in fs for j in gripper.finger_joints[f]}) for g, fs in gripper.finger_groups.items()}
    keypoints = {g: [gripper.cloud_links.index(ln) for f in fs for ln in gripper.fingers[f]]
                 for g, fs in gripper.finger_groups.items()}
    extent = largest_displacement(gripper) if extent is None else extent
    # both return a "pct" key, so the collection always names each value after its metric;
    # compute groups off: the two metrics' states have the same names and shapes, not the same values
    return MetricCollection({"joint" + suffix: JointError(k.lower, k.upper, joints),
                             "cartesian" + suffix: CartesianError(gripper, keypoints, extent)},
                            compute_groups=False)


def largest_displacement(gripper, samples: int = 1024, seed: int = 0) -> float:
    """Largest distance between two positions of one keypoint over uniform configurations (metres)."""
    gen = torch.Generator().manual_seed(seed)
    k = gripper.kinematics
    q = k.denormalise(torch.rand(samples, k.num_joints, generator=gen))
    q = torch.cat([q, k.lower[None], k.upper[None]])
    kp = gripper.keypoints_of(q).permute(1, 0, 2).contiguous()  # (P, S, 3)
    return float(torch.cdist(kp, kp).amax())
