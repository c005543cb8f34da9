"""``Predictor``: answers a trained model gives to point clouds.

The :class:`~gripper_cvae.model.GripperCVAE` is the network and its training loop; what is
done with it at inference lives here, as a Lightning Trainer drives a module from outside.
:meth:`Predictor.pipeline` assembles the named steps of :mod:`gripper_cvae.inference.steps`
from what the model can do and the options, and every call returns one
:class:`~gripper_cvae.inference.answer.Answer`:

1. ``check_input``: the clouds are checked (shape, finite values, units and frame against the
   training clouds: :class:`~gripper_cvae.data.input_checks.InputRange`) and made the model's
   ``(B, N, 3)`` metres;
2. ``pose_hypotheses`` (a model that reads any frame): the root frame's pose, the best of
   ``pose_hypotheses`` readings of turned copies of the cloud;
3. ``read``: the features the decoder answers from (with a ``joint_model``, a root-frame model
   of the same gripper and cloud kind, that model's reading of the cloud moved into the
   estimated root frame: a canonicalising front end);
4. ``decode``: the prior mean (z = 0) or K prior samples, clamped onto the URDF limits;
5. ``select`` (optional): of K samples, the one whose own cloud best matches the input;
6. ``refine`` / ``refine_pose`` (optional): Gauss-Newton steps through FK;
   ``pick_hypothesis`` (``refine_hypotheses`` > 1): of each cloud's best few pose hypotheses,
   each decoded and refined, the one that explains the cloud best;
7. ``fit_score`` and ``fit_check``: how far each cloud lies from its answered hand, against the
   limit for clouds like the training ones (``strict``: refused beyond it).

``Predictor(model)(batch, batch_idx)`` is what ``GripperCVAE.predict_step`` returns when it
is the model's :attr:`~gripper_cvae.model.GripperCVAE.predictor` (``gripper-cvae predict``
sets it from ``--predictor.select_of`` and ``--predictor.refine_steps``).
"""

from __future__ import annotations

from typing import Literal

import torch

from ..data.input_checks import InputRange
from ..data.preparation import ScenePreparation
from ..data.point_clouds import OWN_SEED, CloudSampler, SurfaceSamples
from ..errors import GripperError
from ..model.cvae import GripperCVAE
from .answer import Answer
from .fitting import HandCloud, SurfaceDistance
from .refinement import Refiner
from .tracking import TRACK_STEPS, Tracker
from .viewpoint import ChamferScore, ViewScore
from .steps import (CheckInput, Decode, FitCheck, FitScore, Pipeline, PickHypothesis, PoseHypotheses, PrepareScene,
                    Read, Refine, RefinePose, Select, Step)


FIT_MARGIN = 3.0
FIT_QUANTILE = 0.99
"""A cloud is flagged as poorly fitted when the distance between it and its answered hand
(:class:`~gripper_cvae.inference.steps.FitScore`) exceeds ``FIT_MARGIN`` x the ``FIT_QUANTILE``
quantile of that distance over clouds like the training ones (:meth:`Predictor.fit_limit`)."""

POSE_RIGID_STEPS = 3
"""An any-frame model's refinement: its first steps move the pose alone."""

COMPLETE_REFINE_POINTS = 256
"""Observed points of a complete cloud that the refinement fits (``Predictor(refine_points=None)``)."""

OWN_CLOUDS = 128
"""Clouds of its own that a predictor measures the fit limit on when the checkpoint records none."""


class Predictor:
    """Answers a trained model gives to clouds: :meth:`predict` -> :class:`Answer`.

    Args:
        model: a trained :class:`~gripper_cvae.model.GripperCVAE` (its mode is left as it is;
            :func:`~gripper_cvae.model.load_model` returns it in eval mode).
        select_of: for each predict batch (``gripper-cvae predict``), decode this many latent
            samples and keep the one that best matches the cloud (0 or 1: the prior mean).
        refine_steps: for each predict batch, Gauss-Newton steps after that (0: none).
        joint_model: a model that reads any frame answers its joints through this root-frame model
            (same gripper and cloud kind) reading the cloud in the estimated root frame; ``None``:
            its own decoder.
        pose_hypotheses: a model that reads any frame: poses estimated from the cloud and from
            ``K - 1`` turns of it (:func:`~gripper_cvae.model.pose.turns`); the best-matching one is kept.
        refine_hypotheses: a model that reads any frame: the ``m`` best-ranked of those poses are each
            decoded and refined (``refine``), and the one that then explains the cloud best is kept
            (coarse to fine: for one camera view, where the best-ranked hypothesis before refinement
            is often not the one that converges; docs/inference.md, section 7). 1: the best-ranked alone.
        pick_after: with ``refine_hypotheses`` > 1: the kept hypotheses are refined together for this many
            of the ``refine_steps``, then the best of them (``pick_hypothesis``) alone for the rest of the
            same schedule; the first steps tell the converging hypothesis apart, the last ones only polish
            it (docs/inference.md, section 7). ``None``: all of them refined for every step.
        strict: for each predict batch, refuse clouds whose answer fits them poorly
            (:meth:`fit_limit`) instead of flagging them.
        viewpoint: ``none``: the clouds are complete (a grasp generator's, a fused scan), and hypotheses
            are ranked by the chamfer to the whole hand; ``origin``: each cloud is a camera's view with the
            camera at the origin of its frame, and they are ranked by what that camera would see
            (:class:`~gripper_cvae.inference.viewpoint.ViewScore`; a model that reads any frame).
        scene: each cloud's scene preparation before the model reads it (a camera's cloud: crop, voxel
            grid, the table's plane, outliers; :class:`~gripper_cvae.data.preparation.ScenePreparation`);
            ``None``: none. ``gripper-cvae predict`` prepares its clouds as it reads them (``--data.scene.*``).
        track: for each predict batch, the clouds are frames of one stream in order (a bag's topic, a
            folder, a ``(T, P, 3)`` array): the first is answered in full (``refine_steps`` refined), each
            later one from the answer before (:class:`~gripper_cvae.inference.tracking.Tracker`), again in
            full where the track was lost; :attr:`Answer.tracked` says which.
        track_steps: with ``track``: the Gauss-Newton steps of a tracked frame.
        refine_points: the observed points of each cloud that the refinement fits (an even stride through
            its ``N``). ``None``: all ``N`` of a camera's view (``viewpoint="origin"``: one side of the hand,
            whose every point holds a joint; refined from the true joints and pose of ray-cast views, 256 of
            512 points drift to 0.053 rad and all of them to 0.021: docs/inference.md, section 7), and
            :data:`COMPLETE_REFINE_POINTS` of a complete cloud, whose points repeat each other's.
        compile: the refinement's steps (a full answer's and a tracked frame's) through ``torch.compile``
            (:class:`~gripper_cvae.inference.refinement.Refiner`'s ``compile``): steps two to three times
            faster at batch 1 after a build of up to two minutes; for long streams.

    >>> from gripper_cvae.model import GripperCVAE
    >>> predictor = Predictor(GripperCVAE("allegro", point_widths=(8, 16), joint_widths=(8,),
    ...                                   decoder_widths=(16,), latent_dim=4).eval())
    >>> points = predictor.own_clouds(3)                      # (3, 512, 3) metres
    >>> predictor.predict(points).joints.shape, predictor.predict(points, 5).joints.shape
    (torch.Size([3, 16]), torch.Size([3, 5, 16]))
    >>> predictor.predict(points).pose.shape                  # the identity: clouds in the root frame
    torch.Size([3, 4, 4])
    >>> predictor.predict(points * 1000)
    Traceback (most recent call last):
    ...
    gripper_cvae.errors.GripperError: cloud 0 (and 2 more) is ... m across ...: this looks like millimetres: pass `--data.units mm` (Python: units="mm")
    """

    def __init__(self, model: GripperCVAE, select_of: int = 0, refine_steps: int = 0,
                 joint_model: GripperCVAE | None = None, pose_hypotheses: int = 16, strict: bool = False,
                 viewpoint: Literal["none", "origin"] = "none", scene: ScenePreparation | None = None,
                 refine_hypotheses: int = 1, track: bool = False, track_steps: int = TRACK_STEPS,
                 compile: bool = False, pick_after: int | None = None, refine_points: int | None = None):
        if pick_after is not None and pick_after < 0:
            raise GripperError(f"pick_after must be >= 0 (refine steps before the best hypothesis is picked), "
                               f"got {pick_after}")
        if select_of < 0 or refine_steps < 0:
            raise GripperError(f"select_of and refine_steps must be >= 0, got {select_of} and {refine_steps}")
        if refine_points is not None and refine_points < 1:
            raise GripperError(f"refine_points must be >= 1 (observed points the refinement fits) or None, got "
                               f"{refine_points}")
        for name, value in (("pose_hypotheses", pose_hypotheses), ("refine_hypotheses", refine_hypotheses)):
            if value < 1:
                raise GripperError(f"{name} must be >= 1, got {value}")
        if refine_hypotheses > pose_hypotheses:
            raise GripperError(f"refine_hypotheses ({refine_hypotheses}) keeps the best of the pose_hypotheses "
                               f"({pose_hypotheses}): it cannot be larger")
        if refine_hypotheses > 1 and not model.reads_any_frame:
            raise GripperError("refine_hypotheses refines several pose hypotheses: it needs a model that reads any "
                               "frame; a root-frame model has one pose")
        if joint_model is not None:
            _check_joint_model(model, joint_model)
        if viewpoint not in ("none", "origin"):
            raise GripperError(f"viewpoint must be none or origin, got {viewpoint!r}")
        if viewpoint == "origin" and not model.reads_any_frame:
            raise GripperError("viewpoint origin ranks hypotheses as a camera at the cloud frame's origin sees them: "
                               "it needs a model that reads any frame (clouds in the camera's frame); this model "
                               "reads the root frame: use viewpoint none")
        self.model, self.select_of, self.refine_steps = model, select_of, refine_steps
        self.joint_model, self.pose_hypotheses, self.strict = joint_model, pose_hypotheses, strict
        self.scene = scene if scene is not None and scene.active else None
        self.viewpoint, self.refine_hypotheses, self.compile = viewpoint, refine_hypotheses, compile
        self.pick_after, self.refine_points = pick_after, refine_points
        self._score: ChamferScore | ViewScore | None = None
        self._surface: SurfaceSamples | None = None  # read once for the tables below
        self._hand: HandCloud | None = None
        self._refiner: Refiner | None = None
        self._fit_surface: SurfaceDistance | None = None
        self.tracker = Tracker(self, steps=track_steps, refine=refine_steps) if track else None
        """With ``track``: the :class:`~gripper_cvae.inference.tracking.Tracker` each predict batch goes through."""

    @property
    def reads_any_frame(self) -> bool:
        """Whether the model reads clouds in any frame (answering the pose too) or in its root frame."""
        return self.model.reads_any_frame

    def pipeline(self, num_samples: int = 1, generator: torch.Generator | None = None, select: bool = False,
                 refine: int = 0, units: str = "m", fit: bool = True) -> Pipeline:
        """The steps of one :meth:`predict` call (:mod:`gripper_cvae.inference.steps`), from what the model
        can do and these options (:meth:`predict`'s)."""
        if num_samples < 1 or refine < 0:
            raise GripperError(f"num_samples must be >= 1 and refine >= 0, got {num_samples} and {refine}")
        if refine and num_samples > 1 and not select:
            raise GripperError(f"refine needs one answer per cloud: use num_samples=1 or select=True "
                               f"(got num_samples={num_samples})")
        model = self.model
        steps = self.input_steps(units)
        if self.reads_any_frame:
            steps.append(PoseHypotheses(model, self.pose_hypotheses, self.hypothesis_score(), self.refine_hypotheses))
        if not self.reads_any_frame or self.joint_model is not None:
            steps.append(Read(self.joint_model or model))
        steps.append(Decode(num_samples, generator))
        if select and num_samples > 1:
            steps.append(Select(self.hypothesis_score()))
        several = self.reads_any_frame and self.refine_hypotheses > 1
        split = min(refine, self.pick_after) if several and self.pick_after is not None else refine
        if split:
            steps.append(self.refine_step(refine, None if split == refine else (0, split)))
        if several:
            steps.append(PickHypothesis(self.hypothesis_score()))
        if split < refine:  # the best hypothesis alone for the rest of the schedule
            steps.append(self.refine_step(refine, (split, refine) if split else None))
        if fit:
            steps += [FitScore(self.fit_surface()), FitCheck(self.fit_limit, self.strict)]
        return Pipeline(steps)

    def refine_step(self, steps: int, span: tuple[int, int] | None = None) -> Refine:
        """The refinement step of ``steps`` Gauss-Newton steps (``span``: a part of them): the joints
        (:class:`~gripper_cvae.inference.steps.Refine`) or, for a model that reads any frame, the pose
        too (:class:`~gripper_cvae.inference.steps.RefinePose`, with this predictor's viewpoint)."""
        if self.reads_any_frame:
            return RefinePose(self.refiner(), steps, span, self.viewpoint)
        return Refine(self.refiner(), steps, span)

    def input_steps(self, units: str = "m") -> list[Step]:
        """The steps that make raw clouds in ``units`` the model's ``(B, N, 3)`` metres: the scene
        preparation (where set), then the input checks."""
        model = self.model
        steps: list[Step] = [PrepareScene(self.scene, units)] if self.scene is not None else []
        steps.append(CheckInput(model.hparams.num_points, "m" if self.scene is not None else units,
                                self.training_range, frame=not self.reads_any_frame, device=model.device))
        return steps

    @torch.no_grad()
    def predict(self, points, num_samples: int = 1, generator: torch.Generator | None = None,
                select: bool = False, refine: int = 0, units: str = "m", fit: bool = True) -> Answer:
        """The answer to ``(B, P, 3)`` clouds: joints in radians within the URDF limits, the pose, the fit.

        Clouds unlike the training clouds (another unit, another frame) are refused with a
        :class:`~gripper_cvae.errors.GripperError` (:meth:`training_range`).

        Args:
            points: ``(B, P, 3)`` clouds, in the gripper's root frame unless the model reads any frame,
                in ``units`` (a tensor or anything :func:`torch.as_tensor` takes, e.g. a NumPy array),
                or a list of ``(P_i, 3)`` clouds: any point count, resampled to the model's ``N``; NaN
                points are dropped.
            num_samples: 1 decodes the prior mean (z = 0), ``joints`` ``(B, J)``; ``K > 1`` decodes K
                prior samples, ``(B, K, J)``, or ``(B, J)`` with ``select``.
            generator: random stream of the latent samples.
            select: of the K samples, keep the one whose cloud (through FK) best matches the
                input (chamfer; no ground truth needed).
            refine: Gauss-Newton steps from the answer (0: none); needs one answer per cloud. A model
                that reads any frame refines the pose too.
            units: ``m`` or ``mm``, the unit of ``points``.
            fit: measure each answer's fit to its cloud (``score``) and its limit (``fit_limit``).
        """
        return self.pipeline(num_samples, generator, select, refine, units, fit)(points)

    def track(self, frames, steps: int = TRACK_STEPS, refine: int = 8, lost_mm: float | None = None,
              units: str = "m") -> Answer:
        """The frames of one stream (``(T, P, 3)`` or a list of ``(P_i, 3)`` clouds, in order) answered by a
        fresh :class:`~gripper_cvae.inference.tracking.Tracker` (its arguments): ``Answer.tracked`` set."""
        return Tracker(self, steps, refine, lost_mm, units)(frames)

    def __call__(self, batch: dict[str, torch.Tensor], batch_idx: int) -> Answer:
        """One predict step: ``{"points": (B, N, 3) metres}`` -> the :class:`Answer` with ``select_of``
        and ``refine_steps``; with ``strict``, a poorly fitted cloud is refused instead of flagged; with
        ``track``, the batch's clouds are the stream's next frames."""
        k = self.select_of
        # batch i's latent samples come from seed i: the same command gives the same joints
        generator = torch.Generator(device=self.model.device).manual_seed(batch_idx) if k > 1 else None
        try:
            if self.tracker is not None:
                return self.tracker(batch["points"])
            return self.predict(batch["points"], num_samples=max(k, 1), generator=generator, select=k > 1,
                                refine=self.refine_steps)
        except GripperError as exc:
            raise GripperError(f"predict batch {batch_idx}: {exc}") from None

    def fit_limit(self, points: torch.Tensor | None = None) -> float:
        """The largest fit score of a cloud like the training ones, in millimetres: ``FIT_MARGIN`` x the
        ``FIT_QUANTILE`` quantile over ``points`` (``(B, N, 3)``; default :data:`OWN_CLOUDS` of
        :meth:`own_clouds`).

        Fit records it from validation clouds (drawn like the training ones) in every checkpoint
        (:attr:`GripperCVAE.fit_limit_mm`); without ``points`` a recorded value is returned, else it
        is measured once on the predictor's own clouds and kept on the model."""
        model = self.model
        if points is None and model.fit_limit_mm is not None:
            return model.fit_limit_mm
        own = points is None
        points = self.own_clouds(OWN_CLOUDS) if own else points
        with torch.no_grad():
            # the answer's score, without the check that asks for this limit
            score = Pipeline([*self.pipeline(fit=False).steps, FitScore(self.fit_surface())])(points).score
        limit = FIT_MARGIN * float(torch.quantile(score, FIT_QUANTILE))
        if own:
            model.fit_limit_mm = limit
        return limit

    def training_range(self) -> InputRange:
        """Extent and centre statistics of the training clouds (:class:`InputRange`).

        Fit records them from the validation set (drawn like the training data, sensor
        included) and checkpoints keep them (:attr:`GripperCVAE.input_range`); for a model
        without them (built in code, or a checkpoint written before they were recorded) they
        come from 512 clouds of its own kind at uniform configurations, once.
        """
        model = self.model
        if model.input_range is None:
            model.input_range = InputRange.of(self.own_clouds(512))
        return model.input_range

    def own_clouds(self, n: int) -> torch.Tensor:
        """``(n, N, 3)`` metres: clouds of the model's kind at uniform configurations, from the
        predictor's own surface sample and random stream (seed :data:`OWN_SEED`)."""
        model, g = self.model, self.model.gripper
        generator = torch.Generator(device=model.device).manual_seed(OWN_SEED)
        sampler = CloudSampler(g, self.surface(), *model.cloud_spec,
                               seed=OWN_SEED).to(model.device)
        u = torch.rand(n, g.num_joints, generator=generator, device=model.device)
        return sampler(g.cloud_frames(model.kinematics.denormalise(u)), generator)

    def hand_cloud(self) -> HandCloud:
        """The gripper's own cloud of the model's kind, for selection (built once)."""
        if self._hand is None:
            model = self.model
            sampler = CloudSampler(model.gripper, self.surface(), *model.cloud_spec,
                                   seed=OWN_SEED)
            # 64 points x 128 observed ones rank 16 samples about as well as 256 x 512 (within 1%)
            # at a sixteenth of the cost (measured in docs/inference.md)
            self._hand = HandCloud(model.gripper, sampler, points=64).to(model.device)
        return self._hand

    def hypothesis_score(self) -> ChamferScore | ViewScore:
        """What ranks pose hypotheses and latent samples (built once): :class:`ViewScore` with
        ``viewpoint="origin"``, else :class:`ChamferScore` on :meth:`hand_cloud`."""
        if self._score is None:
            self._score = ViewScore(self.model.gripper, self.surface()).to(self.model.device) \
                if self.viewpoint == "origin" else ChamferScore(self.hand_cloud())
        return self._score

    def refiner(self) -> Refiner:
        """The :class:`~gripper_cvae.inference.refinement.Refiner` of :meth:`predict` (built once). For a
        model that reads any frame it refines pose and joints: Geman-McClure weights from 5 cm down to
        3 mm (foreign points do not pull the hand), the first :data:`POSE_RIGID_STEPS` steps on the pose
        alone (its robust loss keeps matches to the hidden side in check; matching only surface that faces the
        camera answered one view worse in a trial). It fits ``refine_points`` of each cloud's points."""
        if self._refiner is None:
            robust = dict(robust_scale=0.003, robust_start=0.05, rigid_steps=POSE_RIGID_STEPS) \
                if self.reads_any_frame else {}
            self._refiner = Refiner(self.model.gripper, surface=self.surface(), compile=self.compile,
                                    observed_points=self.observed_points(), **robust).to(self.model.device)
        return self._refiner

    def observed_points(self) -> int:
        """How many of each cloud's points the refinement fits: ``refine_points``, else all ``N`` of a
        camera's view and :data:`COMPLETE_REFINE_POINTS` of a complete cloud."""
        if self.refine_points is not None:
            return self.refine_points
        return self.model.hparams.num_points if self.viewpoint == "origin" else COMPLETE_REFINE_POINTS

    def fit_surface(self) -> SurfaceDistance:
        """The hand's surface :class:`~gripper_cvae.inference.steps.FitScore` measures against (built once)."""
        if self._fit_surface is None:
            self._fit_surface = SurfaceDistance(self.model.gripper, self.surface()).to(self.model.device)
        return self._fit_surface

    def surface(self) -> SurfaceSamples:
        """The predictor's own surface sample of the gripper (seed :data:`OWN_SEED`, read once)."""
        if self._surface is None:
            self._surface = SurfaceSamples(self.model.gripper, OWN_SEED)
        return self._surface


def _check_joint_model(model: GripperCVAE, joint_model: GripperCVAE) -> None:
    """A ``joint_model`` must read what the any-frame ``model`` hands it: a cloud of the same
    gripper and kind, in the root frame (its point count is the any-frame model's ``N``, which
    max-pooled PointNets read at any count)."""
    if not model.reads_any_frame:
        raise GripperError("joint_model answers an any-frame model's joints, but the model is a root-frame model "
                           "(pose=False): use the root-frame model alone")
    if joint_model.reads_any_frame:
        raise GripperError("joint_model must be a root-frame model (pose=False); got an any-frame model")
    if joint_model.gripper.joint_names != model.gripper.joint_names:
        raise GripperError(f"joint_model is for gripper '{joint_model.gripper.name}', the model for "
                           f"'{model.gripper.name}': pair models of one gripper")
    if joint_model.hparams.cloud != model.hparams.cloud:
        raise GripperError(f"joint_model reads {joint_model.hparams.cloud!r} clouds, the any-frame model "
                           f"{model.hparams.cloud!r} ones: pair models trained on the same kind of cloud")
