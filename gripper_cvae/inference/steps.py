"""Inference as a list of named steps, after lerobot's processor pipelines.

A :class:`Pipeline` runs its steps in order on a :class:`Transition`, the working state of a
batch of clouds, and ends in an :class:`~gripper_cvae.inference.answer.Answer`. Each step has
one job and its own test (``tests/inference/test_steps.py``):

=================== ==============================================================================
step                 what it does
=================== ==============================================================================
:class:`PrepareScene` (optional) each camera cloud's scene preparation: crop, voxel grid, the table's
                     plane, outliers (:class:`~gripper_cvae.data.preparation.ScenePreparation`)
:class:`CheckInput`  raw clouds -> ``(B, N, 3)`` metres: NaN points dropped, resampled to the model's
                     ``N``, unit and frame checked against the training clouds
:class:`PoseHypotheses` an any-frame model's pose: the cloud read as it comes and turned by ``K - 1``
                     fixed rotations, the hypothesis whose answer matches the cloud best kept (or the
                     ``keep`` best, each a row of its own until :class:`PickHypothesis`)
:class:`Read`        a model's reading of the clouds in the current root frame (the answered pose,
                     or the clouds as given): the features its decoder answers from, its hand mask
:class:`Decode`      joints at the prior mean or at K prior samples, clamped onto the URDF limits
:class:`WarmStart`   a tracked frame's pose and joints: the answer to the frame before
:class:`HandWeights` a ``segment`` model's hand mask of the clouds, without a reading
:class:`Select`      of K samples, the one whose hand cloud best matches the cloud (no ground truth)
:class:`Refine`      Gauss-Newton steps on the joints through FK
:class:`RefinePose`  Gauss-Newton steps on the pose and the joints, with a robust loss
:class:`PickHypothesis` of each cloud's kept hypotheses, decoded and refined, the one that explains
                     the cloud best: coarse (K readings ranked) to fine (the best few refined)
:class:`FitScore`    how far each cloud lies from its answered hand (millimetres)
:class:`FitCheck`    the limit of that distance for clouds like the training ones; refuses (strict)
=================== ==============================================================================

:meth:`~gripper_cvae.inference.Predictor.pipeline` assembles the list from what the model can
do (an any-frame model has a pose step) and the options; a new step (scene preparation, a
viewpoint score, a warm start from the previous frame) is a new class here and one line there.

>>> from gripper_cvae.inference import Predictor
>>> from gripper_cvae.model import GripperCVAE
>>> predictor = Predictor(GripperCVAE("allegro", point_widths=(8, 16), joint_widths=(8,), decoder_widths=(16,),
...                                   latent_dim=4).eval())
>>> predictor.pipeline(num_samples=8, select=True, refine=2).names
['check_input', 'read', 'decode', 'select', 'refine', 'fit_score', 'fit_check']
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import torch

from ..data.cloud_files import model_clouds
from ..data.input_checks import UNITS, InputRange
from ..data.preparation import STEPS, ScenePreparation
from ..errors import GripperError
from ..model.cvae import GripperCVAE
from ..model.pose import canonical, compose, pose_matrix, turns
from .answer import Answer, identity_poses
from .fitting import SurfaceDistance
from .refinement import Refiner

HypothesisScore = Callable[[torch.Tensor, "torch.Tensor | None", torch.Tensor, "torch.Tensor | None"], torch.Tensor]
"""``(points (B, N, 3) cloud frame, pose (B, K, 4, 4) or None, joints (B, K, J), hand mask (B, N) or None)
-> (B, K)``, lower better (:mod:`gripper_cvae.inference.viewpoint`)."""


@dataclass
class Transition:
    """The working state of ``B`` clouds between steps; fields are ``None`` until a step sets them.

    Attributes:
        points: what the caller gave, until :class:`CheckInput` makes it ``(B, N, 3)`` metres in the
            cloud's own frame.
        dropped, counts: ``(B,)`` non-finite points dropped, finite points before resampling.
        pose: ``(B, 4, 4)`` the root frame in the cloud's frame; ``None``: the clouds are read as
            given (in the root frame).
        hand: ``(B, N)`` in [0, 1]: the hand mask of a model that has one.
        features: ``(B, F)`` what ``decoder`` answers from.
        decoder: the model whose decoder reads ``features``.
        joints: ``(B, J)`` or ``(B, K, J)`` radians; ``clamped`` ``(J,)`` counts.
        score: ``(B,)`` mm; ``fit_limit``: mm.
        removed: scene-preparation step -> ``(B,)`` points it removed from each cloud.
        candidates: rows per cloud: :class:`PoseHypotheses` with ``keep = m`` makes each cloud's
            ``m`` best hypotheses rows of their own (``points``, ``pose``, ``hand``, ``features`` and
            ``joints`` then have ``B m`` rows, cloud by cloud; ``dropped``, ``counts`` and ``removed``
            keep ``B``) until :class:`PickHypothesis` keeps one.
    """

    points: Any
    dropped: torch.Tensor | None = None
    counts: torch.Tensor | None = None
    pose: torch.Tensor | None = None
    hand: torch.Tensor | None = None
    features: torch.Tensor | None = None
    decoder: GripperCVAE | None = None
    joints: torch.Tensor | None = None
    clamped: torch.Tensor | None = None
    score: torch.Tensor | None = None
    fit_limit: float | None = None
    removed: dict[str, torch.Tensor] = field(default_factory=dict)
    candidates: int = 1

    def root_points(self) -> torch.Tensor:
        """``(B, N, 3)``: the clouds in the current root frame (the pose's, or as given)."""
        return self.points if self.pose is None else canonical(self.points, self.pose).to(self.points.dtype)

    def single_joints(self, step: str) -> torch.Tensor:
        """``(B, J)``: the one answer per cloud that ``step`` needs, or a clear error."""
        if self.joints.dim() != 2:
            raise GripperError(f"{step} needs one answer per cloud: use num_samples=1 or select=True "
                               f"(got {self.joints.shape[1]} samples per cloud)")
        return self.joints

    def answer(self) -> Answer:
        """The :class:`Answer` this state holds: the pose the identity where none was estimated."""
        if self.candidates != 1:
            raise GripperError(f"the pipeline kept {self.candidates} hypotheses per cloud and picked none: "
                               f"end it with a PickHypothesis step")
        pose = identity_poses(len(self.points), self.points.device) if self.pose is None else self.pose
        return Answer(joints=self.joints, pose=pose, hand=self.hand, score=self.score, fit_limit=self.fit_limit,
                      clamped=self.clamped, dropped=self.dropped, counts=self.counts,
                      estimated_pose=self.pose is not None, removed=self.removed)


class Step:
    """One job of the pipeline: ``Transition -> Transition``. ``name``: how :attr:`Pipeline.names` lists it."""

    name = "step"

    def __call__(self, t: Transition) -> Transition:
        raise NotImplementedError


class Pipeline:
    """Steps run in order: ``pipeline(points) -> Answer``.

    >>> Pipeline([]).names
    []
    """

    def __init__(self, steps: Sequence[Step]):
        self.steps = list(steps)

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.steps]

    def __call__(self, points) -> Answer:
        t = Transition(points)
        for step in self.steps:
            t = step(t)
        return t.answer()


class PrepareScene(Step):
    """Each cloud (in ``units``, any point count) through a :class:`~gripper_cvae.data.preparation.ScenePreparation`
    after its non-finite points are dropped: metres out, what each step removed in ``removed``."""

    name = "prepare_scene"

    def __init__(self, scene: ScenePreparation, units: str):
        if units not in UNITS:
            raise GripperError(f"units must be one of {sorted(UNITS)}, got {units!r}")
        self.scene, self.scale = scene, UNITS[units]

    def __call__(self, t: Transition) -> Transition:
        clouds = [torch.as_tensor(c, dtype=torch.float32).cpu() for c in t.points]
        for i, c in enumerate(clouds):
            if c.dim() != 2 or c.shape[-1] != 3:
                raise GripperError(f"cloud {i} has shape {tuple(c.shape)}; expected (P, 3)")
        finite = [c[torch.isfinite(c).all(-1)] * self.scale for c in clouds]
        prepared = [self.scene(c, f"cloud {i}") for i, c in enumerate(finite)]
        removed = {step: torch.tensor([p.removed.get(step, 0) for p in prepared]) for step in STEPS
                   if any(step in p.removed for p in prepared)}
        dropped = torch.tensor([len(c) - len(f) for c, f in zip(clouds, finite)])
        return replace(t, points=[p.points for p in prepared], dropped=dropped, removed=removed)


class CheckInput(Step):
    """Clouds in ``units`` -> ``(B, N, 3)`` metres on ``device``, refused with a
    :class:`~gripper_cvae.errors.GripperError` unless they look like the training clouds.

    Args:
        num_points: the model's ``N``: each cloud's finite points resampled to it
            (:func:`~gripper_cvae.data.cloud_files.model_clouds`).
        units: ``m`` or ``mm``.
        training_range: the training clouds' extent and centre (:class:`InputRange`).
        frame: check the centre too (clouds in the root frame); ``False`` for a model that reads any frame.
        device: where the clouds go.
    """

    name = "check_input"

    def __init__(self, num_points: int, units: str, training_range: Callable[[], InputRange], frame: bool,
                 device: torch.device | str = "cpu"):
        if units not in UNITS:
            raise GripperError(f"units must be one of {sorted(UNITS)}, got {units!r}")
        self.num_points, self.units, self.training_range, self.frame = num_points, units, training_range, frame
        self.device = device

    def __call__(self, t: Transition) -> Transition:
        raw = t.points
        points, dropped = model_clouds(raw, self.num_points)
        shape = getattr(raw, "shape", None)  # an array's point count, else each cloud's own
        sizes = torch.full_like(dropped, shape[1]) if shape is not None and len(shape) == 3 else \
            torch.tensor([len(c) for c in raw])
        counts = sizes - dropped  # the finite points each cloud had
        if t.dropped is not None:  # dropped before, by scene preparation (it needs finite points)
            dropped = dropped + t.dropped
        points = points.to(self.device) * UNITS[self.units]
        self.training_range().check(points, frame=self.frame)
        return replace(t, points=points, dropped=dropped, counts=counts)


class Read(Step):
    """``model``'s reading of the clouds in the current root frame: the features its decoder answers
    from (``model`` becomes the decoder), and its hand mask if it has one: the one read before if
    there is one (the same points in another frame), else its own."""

    name = "read"

    def __init__(self, model: GripperCVAE):
        self.model = model

    def __call__(self, t: Transition) -> Transition:
        estimate = self.model.estimate(t.root_points(), t.hand)
        return replace(t, features=estimate.features, decoder=self.model,
                       hand=estimate.hand if estimate.hand is not None else t.hand)


POSE_BATCH = 8192
"""Readings (clouds times pose hypotheses) in one pass at most: 8,192 clouds of 512 points take about
2 GB per 128-wide per-point layer."""


class PoseHypotheses(Step):
    """An any-frame model's pose of each cloud (metres, any frame), with its features and hand mask.

    The cloud is read as it comes and turned by each of ``k - 1`` fixed rotations
    (:func:`~gripper_cvae.model.pose.turns`), all in one batch; each reading's pose is turned back,
    and the one whose answer at z = 0 (the model's own) best matches the cloud in that pose's root
    frame is kept (``score``, no ground truth): a pose regressor's errors are mostly a wrong basin
    on some clouds, and another turn of the same cloud lands elsewhere.

    ``keep > 1``: the ``keep`` best-ranked hypotheses of each cloud are kept, each a row of its own
    (:attr:`Transition.candidates`), for the later steps to decode and refine them all in one batch
    and :class:`PickHypothesis` to choose: the ranking at z = 0 before refinement misses a
    hypothesis that would have converged (docs/inference.md, section 7).
    """

    name = "pose_hypotheses"

    def __init__(self, model: GripperCVAE, k: int, score: HypothesisScore, keep: int = 1):
        if k < 1:
            raise GripperError(f"pose_hypotheses must be >= 1, got {k}")
        if keep < 1:
            raise GripperError(f"the pose hypotheses kept (refine_hypotheses) must be >= 1, got {keep}")
        self.model, self.k, self.score, self.keep = model, k, score, keep

    def __call__(self, t: Transition) -> Transition:
        points = t.points
        step = max(1, POSE_BATCH // self.k)  # K readings of every cloud: bound the memory
        parts = [self._read(points[i:i + step]) for i in range(0, len(points), step)]
        features, pose, hand = (None if parts[0][n] is None else torch.cat([p[n] for p in parts]) for n in range(3))
        m = len(features) // len(points)
        return replace(t, points=points.repeat_interleave(m, 0) if m > 1 else points, features=features, pose=pose,
                       hand=hand, decoder=self.model, candidates=m)

    def readings(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None,
                                                      torch.Tensor | None]:
        """All ``K`` readings of ``(B, N, 3)`` clouds, before any is kept: ``features`` ``(B K, F)``,
        ``pose`` ``(B K, 4, 4)`` in the cloud's own frame, ``hand`` ``(B K, N)`` or ``None``, cloud by
        cloud (the identity's reading first), and their ``score`` ``(B, K)``, lower better (``None`` when
        ``K`` is 1: nothing to rank). ``benchmarks/hypothesis_oracle.py`` measures them against the truth."""
        model, (b, n) = self.model, points.shape[:2]
        turn = turns(self.k).to(points)  # (K, 3, 3), the identity first
        k = turn.shape[0]
        # a point is the hand's or not however the cloud is turned: one mask serves all K readings
        hand = model.hand(points)
        hand = None if hand is None else hand.repeat_interleave(k, 0)
        features, pose, hand = model.estimate((points[:, None] @ turn.transpose(1, 2)).reshape(b * k, n, 3), hand)
        back = pose_matrix(turn.transpose(1, 2), turn.new_zeros(k, 3)).repeat(b, 1, 1)  # (B K, 4, 4)
        pose = compose(back, pose)  # cloud point = S^T (turned point): the pose in the cloud's own frame
        if k == 1:
            return features, pose, hand, None
        # the any-frame model's own joints rank its poses (better than a joint model's, measured in
        # docs/inference.md, and without K passes of the larger model)
        score = self.score(points, pose.view(b, k, 4, 4), model.decode_joints(features).view(b, k, -1),
                           None if hand is None else hand[::k])
        return features, pose, hand, score

    def _read(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """The ``keep`` best of :meth:`readings`, the best first: ``(B m, F)``, ``(B m, 4, 4)``, ``(B m, N)``."""
        features, pose, hand, score = self.readings(points)
        if score is None:
            return features, pose, hand
        b, k = score.shape
        best = score.topk(min(self.keep, k), dim=1, largest=False).indices  # (B, m), the best first
        pick = (best + torch.arange(b, device=points.device)[:, None] * k).flatten()
        return features[pick], pose[pick], None if hand is None else hand[pick]


class WarmStart(Step):
    """A tracked frame's start: the pose and joints of the frame before (``(B, 4, 4)``, ``None`` for a
    root-frame model, and ``(B, J)`` radians), in place of :class:`PoseHypotheses`, :class:`Read` and
    :class:`Decode`; the refinement then moves them onto this frame's cloud
    (:class:`~gripper_cvae.inference.tracking.Tracker`)."""

    name = "warm_start"

    def __init__(self, pose: torch.Tensor | None, joints: torch.Tensor):
        self.pose, self.joints = pose, joints

    def __call__(self, t: Transition) -> Transition:
        if len(self.joints) != len(t.points):
            raise GripperError(f"warm_start holds {len(self.joints)} answer(s) for {len(t.points)} cloud(s)")
        pose = None if self.pose is None else self.pose.to(t.points)
        return replace(t, pose=pose, joints=self.joints.to(t.points),
                       clamped=torch.zeros(self.joints.shape[-1], dtype=torch.long, device=t.points.device))


class HandWeights(Step):
    """A ``segment`` model's hand mask of the clouds as they are (``(B, N)`` in [0, 1]), without a reading:
    what a tracked frame's refinement weights the points by."""

    name = "hand_mask"

    def __init__(self, model: GripperCVAE):
        self.model = model

    def __call__(self, t: Transition) -> Transition:
        return replace(t, hand=self.model.hand(t.points))


class Decode(Step):
    """Joints from the features: at the prior mean (``num_samples`` 1: ``(B, J)``) or at K prior samples
    (``(B, K, J)``, drawn from ``generator``), clamped onto the URDF limits and the clamped values counted."""

    name = "decode"

    def __init__(self, num_samples: int = 1, generator: torch.Generator | None = None):
        self.num_samples, self.generator = num_samples, generator

    def __call__(self, t: Transition) -> Transition:
        k = t.decoder.kinematics
        raw = t.decoder.decode_joints(t.features, self.num_samples, self.generator, clamp=False)
        q = raw.clamp(k.lower, k.upper)
        return replace(t, joints=q, clamped=(q != raw).reshape(-1, k.num_joints).sum(0))


class Select(Step):
    """Of K samples per cloud, the one that best explains the cloud at the answered pose (``score``: a
    :class:`~gripper_cvae.inference.viewpoint.ChamferScore` or, for a camera's view,
    :class:`~gripper_cvae.inference.viewpoint.ViewScore`)."""

    name = "select"

    def __init__(self, score: HypothesisScore):
        self.score = score

    def __call__(self, t: Transition) -> Transition:
        if t.joints.dim() != 3:
            return t
        b, k = t.joints.shape[:2]
        pose = None if t.pose is None else t.pose[:, None].expand(b, k, 4, 4)
        pick = self.score(t.points, pose, t.joints, t.hand).argmin(dim=1)
        return replace(t, joints=t.joints[torch.arange(b, device=t.joints.device), pick])


class Refine(Step):
    """``steps`` Gauss-Newton steps on the joints against the clouds in the root frame
    (:class:`~gripper_cvae.inference.refinement.Refiner`), the hand mask weighting the points;
    ``span`` ``(first, stop)``: only those steps of the ``steps``-step schedule (a refinement split
    around a :class:`PickHypothesis`)."""

    name = "refine"

    def __init__(self, refiner: Refiner, steps: int, span: tuple[int, int] | None = None):
        self.refiner, self.steps, self.span = refiner, steps, span

    def __call__(self, t: Transition) -> Transition:
        q = self.refiner(t.root_points(), t.single_joints("refine"), iterations=self.steps, weights=t.hand,
                         span=self.span)
        return replace(t, joints=q)


class RefinePose(Refine):
    """``steps`` Gauss-Newton steps on the pose and the joints together
    (:meth:`~gripper_cvae.inference.refinement.Refiner.refine_pose`); ``viewpoint`` ``origin``: each
    cloud is one view from a camera at its frame's origin, and the hand the camera would see is drawn
    to it too."""

    name = "refine_pose"

    def __init__(self, refiner: Refiner, steps: int, span: tuple[int, int] | None = None,
                 viewpoint: Literal["none", "origin"] = "none"):
        super().__init__(refiner, steps, span)
        self.viewpoint = viewpoint

    def __call__(self, t: Transition) -> Transition:
        camera = t.points.new_zeros(3) if self.viewpoint == "origin" else None
        q, pose = self.refiner.refine_pose(t.points, t.single_joints("refine"), t.pose, iterations=self.steps,
                                           weights=t.hand, span=self.span, camera=camera)
        return replace(t, joints=q, pose=pose)


class PickHypothesis(Step):
    """Of each cloud's :attr:`~Transition.candidates` hypotheses (pose and joints, decoded and refined),
    the one that best explains the cloud (``score``: what ranked them in :class:`PoseHypotheses`)."""

    name = "pick_hypothesis"

    def __init__(self, score: HypothesisScore):
        self.score = score

    def __call__(self, t: Transition) -> Transition:
        m = t.candidates
        if m == 1:
            return t
        joints = t.single_joints(self.name)
        b = len(joints) // m
        points = t.points[::m]  # each cloud once: its rows are copies
        pick = self.score(points, t.pose.view(b, m, 4, 4), joints.view(b, m, -1),
                          None if t.hand is None else t.hand[::m]).argmin(dim=1)
        rows = pick + torch.arange(b, device=pick.device) * m
        return replace(t, points=points, pose=t.pose[rows], joints=joints[rows], features=t.features[rows],
                       hand=None if t.hand is None else t.hand[rows], candidates=1)


FIT_POINTS = 64
"""Points of a cloud (an even stride) :class:`FitScore` measures: the mean over 64 costs an eighth of
512's and tells the same clouds apart (benchmarks/fit_check.py)."""


class FitScore(Step):
    """How far each cloud lies from its answered hand: ``(B,)`` millimetres, the mean distance of at
    most :data:`FIT_POINTS` of its points (an even stride, in the answered root frame) from the hand's
    surface (:class:`~gripper_cvae.inference.fitting.SurfaceDistance`). One way, from the cloud: a view
    that sees one side of the hand fits as well as a complete cloud. K answers per cloud get none."""

    name = "fit_score"

    def __init__(self, surface: SurfaceDistance):
        self.surface = surface

    def __call__(self, t: Transition) -> Transition:
        if t.joints.dim() != 2:
            return t
        return replace(t, score=fit_mm(self.surface, t.root_points(), t.joints))


def fit_mm(surface: SurfaceDistance, root: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
    """:class:`FitScore`'s distance for ``(B, N, 3)`` root-frame clouds and ``(B, J)`` radians -> ``(B,)`` mm."""
    root = root[:, ::max(1, -(-root.shape[1] // FIT_POINTS))]
    return torch.cat([surface(root[i:i + 64], joints[i:i + 64]).mean(-1)
                      for i in range(0, len(root), 64)]) * 1e3  # in 64s: (64, N, S) distances at most


class FitCheck(Step):
    """The fit limit (``limit()``, millimetres: :meth:`~gripper_cvae.inference.Predictor.fit_limit`) on
    the answer, so that :attr:`Answer.poor_fit` flags the clouds beyond it; ``strict``: such clouds are
    refused instead."""

    name = "fit_check"

    def __init__(self, limit: Callable[[], float], strict: bool = False):
        self.limit, self.strict = limit, strict

    def __call__(self, t: Transition) -> Transition:
        if t.score is None:
            return t
        limit = self.limit()
        poor = t.score > limit
        if self.strict and poor.any():
            i = int(poor.nonzero()[0, 0])
            raise GripperError(f"cloud {i} (and {int(poor.sum()) - 1} more) lies {float(t.score[i]):.1f} mm from "
                               f"its answered hand, where clouds like this model's training ones lie within "
                               f"{limit:.1f} mm: it is probably not this hand, or not in the frame the model "
                               f"reads; refused (--predictor.strict)")
        return replace(t, fit_limit=limit)
