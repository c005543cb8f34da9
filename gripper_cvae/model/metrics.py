"""The paper's evaluation metrics as torchmetrics ``Metric`` classes with functional twins.

* :class:`JointError`: mean absolute joint error (rad), ± its spread over samples, and as a
  percentage of each joint's range.
* :class:`CartesianError`: mean distance between predicted and true keypoints through FK
  (mm) over the keypoints that move, and as a percentage of each keypoint's reach over the
  full range of motion (:func:`keypoint_reach`).
* :class:`PoseError`: for any-frame models, the rotation (degrees) and translation (mm) errors
  of the root frame's pose and the keypoint error in the cloud's frame (mm).
* :func:`hand_metrics`: for ``segment`` models, how well the hand mask tells the hand's points
  from foreign ones (torchmetrics' binary accuracy, recall and specificity).

Both accept predictions of shape ``(B, J)``, or ``(B, K, J)`` for K latent samples, in which
case each cloud's best candidate (lowest error, chosen with the ground truth) is scored: the
per-cloud oracle. With ``batch``, they also report the paper's "mean of lowest error per
batch": the mean over consecutive batches of 100 clouds of the lowest error in each batch.
Both break the result down by finger group.

>>> import torch
>>> joint_error(torch.tensor([[0.1, 0.3]]), torch.tensor([[0.0, 0.0]]))
tensor([0.2000])
>>> metric = JointError(lower=torch.zeros(2), upper=torch.ones(2), groups={"a": [0], "b": [1]})
>>> metric.update(torch.tensor([[0.1, 0.3], [0.0, 0.1]]), torch.zeros(2, 2))
>>> {k: round(v.item(), 4) for k, v in metric.compute().items() if k in ("rad", "pct", "a_rad", "b_rad")}
{'rad': 0.125, 'pct': 12.5, 'a_rad': 0.05, 'b_rad': 0.2}
>>> lowest = JointError(torch.zeros(1), torch.ones(1), batch=2)   # batches of 2: errors [0.4, 0.2], [0.3]
>>> lowest.update(torch.tensor([[0.4], [0.2], [0.3]]), torch.zeros(3, 1))
>>> round(lowest.compute()["batchmin_rad"].item(), 4)              # (0.2 + 0.3) / 2
0.25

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

from .pose import apply, rotation_error_deg, translation_error_mm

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
    # row-major first: FK's keypoints come batch-innermost, on which norm(dim=-1) takes a far slower path
    return (pred_kp - (target_kp[:, None] if pred_kp.dim() == 4 else target_kp)).contiguous().norm(dim=-1)


def cartesian_error(pred_kp: torch.Tensor, target_kp: torch.Tensor, keypoints: list[int] | None = None
                    ) -> torch.Tensor:
    """Mean keypoint distance per sample: ``(B, [K,] P, 3)`` vs ``(B, P, 3)`` metres -> ``(B,)`` or ``(B, K)`` metres."""
    dist = keypoint_errors(pred_kp, target_kp)
    return (dist if keypoints is None else dist[..., keypoints]).mean(-1)


def lowest_error_index(errors: torch.Tensor) -> torch.Tensor:
    """Index of the lowest error per sample: ``(B, K) -> (B,)``."""
    return errors.argmin(dim=-1)


PAPER_BATCH = 100
"""The batch size of the paper's "mean of lowest error per batch" (its inference batch of 100)."""

MOVING = 1e-4
"""Metres: a keypoint whose reach (:func:`keypoint_reach`) is below this never moves and is left
out of the Cartesian error (the palm and links fixed to it would only add zeros)."""


class _GroupedError(Metric):
    """Per-sample errors averaged over all items and over each group, with spread and relative
    value; optionally the paper's mean over consecutive batches of ``batch`` samples of each
    batch's lowest error (``batchmin_*``: the lowest error and, separately, the lowest relative
    error; a last, shorter batch counts as one); with ``names`` (one per item), each item's own
    mean too (``<unit>/<name>``: a logged curve per joint, at most a gripper's joint count)."""

    full_state_update = False

    def __init__(self, groups: dict[str, list[int]], scale: torch.Tensor, unit: str, factor: float,
                 batch: int | None = None, names: list[str] | None = None):
        super().__init__()
        self.groups = {"": None, **groups}
        self.unit, self.factor, self.batch, self.names = unit, factor, batch, names
        if names is not None:
            self.add_state("item_total", torch.zeros(len(names)), dist_reduce_fx="sum")
        # divides each item's error for the relative value; derived from the gripper, so not checkpointed
        self.register_buffer("_scale", scale, persistent=False)
        n = len(self.groups)
        self.add_state("total", torch.zeros(n), dist_reduce_fx="sum")
        self.add_state("total_sq", torch.zeros(n), dist_reduce_fx="sum")
        self.add_state("relative", torch.zeros(n), dist_reduce_fx="sum")
        self.add_state("count", torch.zeros(()), dist_reduce_fx="sum")
        if batch:
            # per group, rows [error; relative error]: sums over closed batches of their minima,
            # and the minimum of the batch still open (across ranks the open ones merge)
            self.add_state("low_total", torch.zeros(2, n), dist_reduce_fx="sum")
            self.add_state("low_sq", torch.zeros(2, n), dist_reduce_fx="sum")
            self.add_state("low_batches", torch.zeros(()), dist_reduce_fx="sum")
            self.add_state("open_min", torch.full((2, n), float("inf")), dist_reduce_fx="min")
            self.add_state("open_count", torch.zeros(()), dist_reduce_fx="sum")

    def _accumulate(self, per_item: torch.Tensor) -> None:
        """``per_item``: ``(B, I)`` error of each item (joint or keypoint) of each sample, in stream order."""
        means, rels = [], []
        for idx in self.groups.values():
            sel = per_item if idx is None else per_item[:, idx]
            scale = self._scale if idx is None else self._scale[idx]
            means.append(sel.mean(-1))
            rels.append((sel / scale).mean(-1))
        mean, rel = torch.stack(means), torch.stack(rels)  # (n, B)
        self.total += mean.sum(1)
        self.total_sq += (mean ** 2).sum(1)
        self.relative += rel.sum(1)
        self.count += per_item.shape[0]
        if self.names is not None:
            self.item_total += per_item.sum(0)
        if self.batch:
            self._batch_minima(torch.stack([mean, rel]))

    def _batch_minima(self, values: torch.Tensor) -> None:
        """``values``: ``(2, n, B)`` per-sample errors; sample ``i`` falls in batch ``(open + i) // batch``."""
        opened, b = int(self.open_count), values.shape[-1]
        if b == 0:
            return
        chunk = (opened + torch.arange(b, device=values.device)) // self.batch  # 0 is the open batch
        minima = values.new_full((*values.shape[:2], int(chunk[-1]) + 1), float("inf"))
        minima.scatter_reduce_(2, chunk.expand_as(values), values, reduce="amin")
        minima[..., 0] = torch.minimum(minima[..., 0], self.open_min)
        closed = (opened + b) // self.batch
        self.low_total += minima[..., :closed].sum(-1)
        self.low_sq += (minima[..., :closed] ** 2).sum(-1)
        self.low_batches += closed
        left = (opened + b) % self.batch
        self.open_min = minima[..., closed] if left else torch.full_like(self.open_min, float("inf"))
        self.open_count = torch.tensor(float(left), device=self.open_count.device)

    def compute(self) -> dict[str, torch.Tensor]:
        out = {}
        if self.batch:
            last = self.open_count > 0  # the shorter last batch counts as one
            low = torch.where(last, self.low_total + self.open_min, self.low_total)
            low_sq = torch.where(last, self.low_sq + self.open_min ** 2, self.low_sq)
            batches = self.low_batches + last.float()
        for i, name in enumerate(self.groups):
            prefix = f"{name}_" if name else ""
            mean = self.total[i] / self.count
            var = (self.total_sq[i] / self.count - mean ** 2).clamp_min(0)
            out[f"{prefix}{self.unit}"] = mean * self.factor
            out[f"{prefix}{self.unit}_std"] = var.sqrt() * self.factor
            out[f"{prefix}pct"] = 100 * self.relative[i] / self.count
            if self.batch:
                lowest = low[:, i] / batches
                spread = (low_sq[0, i] / batches - lowest[0] ** 2).clamp_min(0).sqrt()
                out[f"{prefix}batchmin_{self.unit}"] = lowest[0] * self.factor
                out[f"{prefix}batchmin_{self.unit}_std"] = spread * self.factor
                out[f"{prefix}batchmin_pct"] = 100 * lowest[1]
        for name, total in zip(self.names or (), self.item_total if self.names is not None else ()):
            out[f"{self.unit}/{name}"] = total / self.count * self.factor
        return out


class JointError(_GroupedError):
    """Mean absolute joint error in radians (``rad``, ``rad_std``) and in % of the joint range (``pct``).

    Args:
        lower, upper: ``(J,)`` joint limits (rad).
        groups: group name -> joint indices, reported as ``<group>_rad`` etc.
        batch: also report the paper's mean of the lowest error per batch of ``batch`` samples
            (``batchmin_rad``, ``batchmin_rad_std``, ``batchmin_pct``); ``None``: not.
        names: the joints' names: also report each joint's mean error (``rad/<name>``); ``None``: not.
    """

    def __init__(self, lower: torch.Tensor, upper: torch.Tensor, groups: dict[str, list[int]] | None = None,
                 batch: int | None = None, names: list[str] | None = None):
        super().__init__(groups or {}, (upper - lower).float(), unit="rad", factor=1.0, batch=batch, names=names)

    def update(self, pred: torch.Tensor, target: torch.Tensor) -> None:
        """``pred``: ``(B, J)`` or ``(B, K, J)`` radians; ``target``: ``(B, J)`` radians."""
        if pred.dim() == 3:
            pick = lowest_error_index(joint_error(pred, target))
            pred = pred[torch.arange(len(pred), device=pred.device), pick]
        self._accumulate(joint_errors(pred, target))


class CartesianError(_GroupedError):
    """Mean keypoint error through FK in millimetres (``mm``, ``mm_std``) and in % (``pct``) of each
    keypoint's reach over the full range of motion, over the keypoints that move (the paper's
    definition, derived in docs/evaluation.md).

    Args:
        gripper: the loaded gripper (its kinematics and keypoints).
        groups: group name -> keypoint indices (fixed keypoints among them are left out).
        reach: ``(P,)`` each keypoint's reach in metres (default: :func:`keypoint_reach`).
        batch: also report the paper's mean of the lowest error per batch (see :class:`JointError`).
    """

    def __init__(self, gripper, groups: dict[str, list[int]] | None = None, reach: torch.Tensor | None = None,
                 batch: int | None = None):
        self._gripper = gripper
        reach = keypoint_reach(gripper) if reach is None else reach
        moving = torch.nonzero(reach >= MOVING).squeeze(1)
        position = {int(p): i for i, p in enumerate(moving)}  # keypoint index -> column among the moving ones
        groups = {g: [position[p] for p in idx if p in position] for g, idx in (groups or {}).items()}
        super().__init__(groups, reach[moving].float(), unit="mm", factor=1000.0, batch=batch)
        self.register_buffer("_moving", moving, persistent=False)

    def update(self, pred: torch.Tensor, target: torch.Tensor) -> None:
        """``pred``: ``(B, J)`` or ``(B, K, J)`` radians; ``target``: ``(B, J)`` radians."""
        g = self._gripper
        target_kp = g.keypoints_of(target)[:, self._moving]
        if pred.dim() == 3:
            b, k, j = pred.shape
            cand = g.keypoints_of(pred.reshape(b * k, j)).reshape(b, k, -1, 3)[:, :, self._moving]
            pick = lowest_error_index(cartesian_error(cand, target_kp))
            pred_kp = cand[torch.arange(b, device=pred.device), pick]
        else:
            pred_kp = g.keypoints_of(pred)[:, self._moving]
        self._accumulate(keypoint_errors(pred_kp, target_kp))


CONVERGED_DEG = 10.0
"""A pose estimate within this many degrees of the truth counts as converged (:class:`PoseError`)."""


class PoseError(Metric):
    """Errors of an any-frame model's answer: the root frame's pose and the hand in the cloud's frame.

    ``rotation_deg`` (the angle between the rotations), ``translation_mm`` (between the root
    origins), ``keypoint_mm`` (the moving keypoints through FK and the pose, in the cloud's
    frame: what the joints and the pose together put where), each with its spread over the
    clouds (``*_std``), and ``converged_pct``: the share of clouds within
    :data:`CONVERGED_DEG` degrees.

    Args:
        gripper: the loaded gripper.
        reach: ``(P,)`` each keypoint's reach (only which keypoints move is used; default:
            :func:`keypoint_reach`).
    """

    full_state_update = False
    QUANTITIES = ("rotation_deg", "translation_mm", "keypoint_mm")

    def __init__(self, gripper, reach: torch.Tensor | None = None):
        super().__init__()
        self._gripper = gripper
        reach = keypoint_reach(gripper) if reach is None else reach
        self.register_buffer("_moving", torch.nonzero(reach >= MOVING).squeeze(1), persistent=False)
        self.add_state("total", torch.zeros(3, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("total_sq", torch.zeros(3, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("converged", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("count", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, joints: torch.Tensor, pose: torch.Tensor, target_joints: torch.Tensor,
               target_pose: torch.Tensor) -> None:
        """``(B, J)`` radians and ``(B, 4, 4)`` poses, answered and true."""
        g, moving = self._gripper, self._moving
        kp = apply(pose.float(), g.keypoints_of(joints.float())[:, moving])
        true_kp = apply(target_pose.float(), g.keypoints_of(target_joints.float())[:, moving])
        rotation = rotation_error_deg(pose.float(), target_pose.float())
        values = torch.stack([rotation, translation_error_mm(pose.float(), target_pose.float()),
                              keypoint_errors(kp, true_kp).mean(-1) * 1000]).double()  # (3, B)
        self.total += values.sum(1)
        self.total_sq += values.square().sum(1)
        self.converged += (rotation < CONVERGED_DEG).sum()
        self.count += values.shape[1]

    def compute(self) -> dict[str, torch.Tensor]:
        mean = self.total / self.count
        std = (self.total_sq / self.count - mean ** 2).clamp_min(0).sqrt()
        out = {}
        for i, name in enumerate(self.QUANTITIES):
            out[name], out[f"{name}_std"] = mean[i].float(), std[i].float()
        out["converged_pct"] = (100 * self.converged / self.count).float()
        return out


def configuration_errors(gripper, reach: torch.Tensor | None = None, answer: str = "mean") -> MetricCollection:
    """:class:`JointError` and :class:`CartesianError` of one kind of answer, by finger group:
    one ``update(pred, target)`` feeds both; names ``joint{suffix}_rad``, ``cartesian{suffix}_mm``, ...
    (``suffix`` from :data:`ANSWERS`); the ``mean`` answer also has the paper's lowest error per
    batch of :data:`PAPER_BATCH` (``joint_batchmin_rad``, ...) and each joint's own error
    (``joint_rad/<joint name>``).

    Args:
        gripper: the loaded gripper (limits, keypoints, finger groups).
        reach: ``(P,)`` each keypoint's reach in metres (default: :func:`keypoint_reach`).
        answer: a key of :data:`ANSWERS`.
    """
    if answer not in ANSWERS:
        raise ValueError(f"answer must be one of {sorted(ANSWERS)}, got {answer!r}")
    k, suffix = gripper.kinematics, ANSWERS[answer]
    joints = {g: sorted({j for f in fs for j in gripper.finger_joints[f]}) for g, fs in gripper.finger_groups.items()}
    keypoints = {g: [gripper.cloud_links.index(ln) for f in fs for ln in gripper.fingers[f]]
                 for g, fs in gripper.finger_groups.items()}
    reach = keypoint_reach(gripper) if reach is None else reach
    batch = PAPER_BATCH if answer == "mean" else None
    names = list(gripper.joint_names) if answer == "mean" else None  # a curve per joint, of the main answer
    # both return a "pct" key, so the collection always names each value after its metric;
    # compute groups off: the two metrics' states have the same names and shapes, not the same values
    return MetricCollection({"joint" + suffix: JointError(k.lower, k.upper, joints, batch, names),
                             "cartesian" + suffix: CartesianError(gripper, keypoints, reach, batch)},
                            compute_groups=False)


def keypoint_reach(gripper, samples: int = 1024, seed: int = 0) -> torch.Tensor:
    """Each keypoint's reach: the largest distance between two of its positions over the full range
    of motion, ``(P,)`` metres (the paper's "Euclidean distance between the extreme positions of each
    keypoint"). Estimated over ``samples`` uniform configurations, as many random corners of the
    joint box (every joint at a limit, where a chain's keypoints are farthest apart) and the two
    all-lower / all-upper corners."""
    gen = torch.Generator().manual_seed(seed)
    k = gripper.kinematics
    uniform = torch.rand(samples, k.num_joints, generator=gen)
    corners = (torch.rand(samples, k.num_joints, generator=gen) < 0.5).float()
    q = k.denormalise(torch.cat([uniform, corners, torch.zeros(1, k.num_joints), torch.ones(1, k.num_joints)]))
    kp = gripper.keypoints_of(q)  # (S, P, 3)
    return torch.stack([torch.pdist(kp[:, p]).max() for p in range(kp.shape[1])])
