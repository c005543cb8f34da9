"""``Predictor``: joint configurations from point clouds with a trained model.

The :class:`~gripper_cvae.model.GripperCVAE` is the network and its training loop; what is
done with it at inference lives here, as a Lightning Trainer drives a module from outside:

1. the clouds are checked (shape, finite values, units and frame against the training
   clouds: :class:`~gripper_cvae.data.input_checks.InputRange`) and converted to metres;
2. the decoder answers at the prior mean (z = 0) or at K prior samples, clamped onto the
   URDF limits (the clamped values are counted in :attr:`Predictor.last_clamped`);
3. optionally, of the K samples the one whose own cloud best matches the input is kept
   (:func:`~gripper_cvae.inference.fitting.select_by_chamfer`, no ground truth);
4. optionally, a few Gauss-Newton steps through FK refine the answer
   (:class:`~gripper_cvae.inference.refinement.Refiner`).

An any-frame model (``pose=True``) estimates the root frame's pose first. Its predictor reads
each cloud as it comes and turned by ``pose_hypotheses - 1`` fixed rotations, one pose
hypothesis each, and keeps the hypothesis whose answer best matches the cloud (chamfer, no
ground truth): a pose regressor's errors are mostly a wrong basin on some clouds, and another
turn of the same cloud lands elsewhere. With a ``joint_model`` (a root-frame model of the same
gripper and cloud kind) the joints are that model's answer to the cloud moved into the
estimated root frame: a canonicalising front end, so the any-frame model only needs to get
the pose right.

``Predictor(model)(batch, batch_idx)`` is what ``GripperCVAE.predict_step`` returns when it
is the model's :attr:`~gripper_cvae.model.GripperCVAE.predictor` (``gripper-cvae predict``
sets it from ``--predictor.select_of`` and ``--predictor.refine_steps``).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from ..data.cloud_files import model_clouds
from ..data.input_checks import UNITS, InputRange
from ..data.point_clouds import CloudSampler, SurfaceSamples
from ..errors import GripperError
from ..model.cvae import GripperCVAE
from ..model.pose import canonical, compose, pose_matrix, turns
from .fitting import HandCloud, SurfaceDistance, chamfer_scores, select_by_chamfer
from .refinement import Refiner


class PoseAnswer(NamedTuple):
    """An any-frame model's answer: ``joints`` ``(B, J)`` (or ``(B, K, J)``) radians and ``pose``
    ``(B, 4, 4)``, the root frame's pose in each cloud's frame (a root-frame point ``x`` is at
    ``R x + t``; metres)."""

    joints: torch.Tensor
    pose: torch.Tensor
    hand: torch.Tensor | None = None
    """``(B, N)`` in [0, 1] for a ``segment`` model: whether each of the (resampled) points is the hand's."""


FIT_MARGIN = 3.0
FIT_QUANTILE = 0.99
FIT_POINTS = 64
"""A cloud is flagged as poorly fitted when the distance between it and its answered hand
(:meth:`Predictor.fit_mm`) exceeds ``FIT_MARGIN`` x the ``FIT_QUANTILE`` quantile of that
distance over clouds like the training ones (:meth:`Predictor.fit_limit`); ``FIT_POINTS`` of a
cloud's points (an even stride) are measured: the mean over 64 points costs an eighth of 512's and
tells the same clouds apart (benchmarks/fit_check.py)."""

POSE_RIGID_STEPS = 3
"""An any-frame model's refinement: its first steps move the pose alone."""

POSE_BATCH = 8192
"""An any-frame model's readings (clouds times pose hypotheses) in one pass at most: 8,192 clouds of
512 points take about 2 GB per 128-wide per-point layer."""

OWN_SEED = 1
"""Seed of the predictor's own surface sample and clouds: not the training data's (0), as
with a real sensor's points."""


class Predictor:
    """Answers a trained model gives to clouds, with its input checks, selection and refinement.

    Args:
        model: a trained :class:`~gripper_cvae.model.GripperCVAE` (its mode is left as it is;
            :func:`~gripper_cvae.model.load_model` returns it in eval mode).
        select_of: for each predict batch (``gripper-cvae predict``), decode this many latent
            samples and keep the one that best matches the cloud (0 or 1: the prior mean).
        refine_steps: for each predict batch, Gauss-Newton steps after that (0: none).
        joint_model: an any-frame model's joints from this root-frame model (same gripper and cloud
            kind) reading the cloud in the estimated root frame; ``None``: the
            any-frame model's own decoder.
        pose_hypotheses: an any-frame model: poses estimated from the cloud and from ``K - 1``
            turns of it (:func:`~gripper_cvae.model.pose.turns`); the best-matching one is kept.
        strict: for each predict batch, refuse clouds whose answer fits them poorly
            (:meth:`fit_limit`) instead of flagging them.

    >>> from gripper_cvae.model import GripperCVAE
    >>> predictor = Predictor(GripperCVAE("allegro", point_widths=(8, 16), joint_widths=(8,),
    ...                                   decoder_widths=(16,), latent_dim=4).eval())
    >>> points = predictor.own_clouds(3)                      # (3, 512, 3) metres
    >>> predictor.predict(points).shape, predictor.predict(points, 5).shape
    (torch.Size([3, 16]), torch.Size([3, 5, 16]))
    >>> predictor.predict(points * 1000)
    Traceback (most recent call last):
    ...
    gripper_cvae.errors.GripperError: cloud 0 (and 2 more) is ... m across ...: this looks like millimetres: pass `--data.units mm` (Python: units="mm")
    """

    def __init__(self, model: GripperCVAE, select_of: int = 0, refine_steps: int = 0,
                 joint_model: GripperCVAE | None = None, pose_hypotheses: int = 16, strict: bool = False):
        if select_of < 0 or refine_steps < 0:
            raise GripperError(f"select_of and refine_steps must be >= 0, got {select_of} and {refine_steps}")
        if pose_hypotheses < 1:
            raise GripperError(f"pose_hypotheses must be >= 1, got {pose_hypotheses}")
        if joint_model is not None:
            _check_joint_model(model, joint_model)
        self.model, self.select_of, self.refine_steps = model, select_of, refine_steps
        self.joint_model, self.pose_hypotheses, self.strict = joint_model, pose_hypotheses, strict
        self.last_clamped: torch.Tensor | None = None  # (J,) values clamped onto the limits by the last call
        self.last_dropped: torch.Tensor | None = None  # (B,) non-finite points dropped from each cloud
        self._surface: SurfaceSamples | None = None  # read once for the three below
        self._hand: HandCloud | None = None
        self._refiner: Refiner | None = None
        self._pose_refiner: Refiner | None = None
        self._fit_surface: SurfaceDistance | None = None

    @torch.no_grad()
    def predict(self, points, num_samples: int = 1, generator: torch.Generator | None = None,
                select: bool = False, refine: int = 0, units: str = "m") -> torch.Tensor | PoseAnswer:
        """Joint configurations for ``(B, P, 3)`` clouds, in radians, within the URDF limits.

        Clouds unlike the training clouds (another unit, another frame) are refused with a
        :class:`~gripper_cvae.errors.GripperError` (:meth:`training_range`). Answers are
        clamped onto the joint limits; :attr:`last_clamped` holds how many values of each
        joint the last call clamped, ``(J,)``.

        Args:
            points: ``(B, P, 3)`` clouds in the gripper's root frame, in ``units`` (a tensor
                or anything :func:`torch.as_tensor` takes, e.g. a NumPy array), or a list of
                ``(P_i, 3)`` clouds: any point count, resampled to the model's ``N``; NaN
                points are dropped (:meth:`check_points`).
            num_samples: 1 decodes the prior mean (z = 0) and returns ``(B, J)``; ``K > 1``
                decodes K prior samples and returns ``(B, K, J)``, or ``(B, J)`` with ``select``.
            generator: random stream of the latent samples.
            select: of the K samples, keep the one whose cloud (through FK) best matches the
                input (chamfer; no ground truth needed).
            refine: Gauss-Newton steps from the answer (0: none); needs a ``(B, J)`` answer.
            units: ``m`` or ``mm``, the unit of ``points``.

        Returns:
            the joints, or for an any-frame model (``pose=True``) a :class:`PoseAnswer` of the
            joints and the root frame's pose in each cloud's frame ``(B, 4, 4)``; its refinement
            moves the pose too (:meth:`~gripper_cvae.inference.refinement.Refiner.refine_pose`).
        """
        points = self.check_points(points, units)
        model, k = self.model, self.model.kinematics
        features, pose, hand = self.estimate_pose(points) if model.hparams.pose else model.estimate(points)
        decoder = model if self.joint_model is None else self.joint_model  # only an any-frame model has one
        raw = decoder.decode_joints(features, num_samples, generator, clamp=False)
        q = raw.clamp(k.lower, k.upper)
        self.last_clamped = (q != raw).reshape(-1, k.num_joints).sum(0)
        if select and num_samples > 1:
            q = select_by_chamfer(self.hand_cloud(), points if pose is None else canonical(points, pose), q)
        if refine:
            if q.dim() != 2:
                raise GripperError(f"refine needs one answer per cloud: use num_samples=1 or select=True "
                                   f"(got num_samples={num_samples})")
            if pose is None:
                q = self.refiner()(points, q, iterations=refine, weights=hand)
            else:
                q, pose = self.pose_refiner().refine_pose(points, q, pose, iterations=refine, weights=hand)
        return q if pose is None else PoseAnswer(q, pose, hand)

    def estimate_pose(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """An any-frame model's reading of ``(B, N, 3)`` clouds (metres, any frame): the features
        the joints are decoded from (the ``joint_model``'s when there is one), the root frame's
        pose ``(B, 4, 4)`` and the hand mask ``(B, N)`` (``None`` unless a ``segment`` model).

        The cloud is read as it comes and turned by each of ``pose_hypotheses - 1`` fixed
        rotations, all in one batch; each reading's pose is turned back, and the one whose
        answer at z = 0 (the any-frame model's own) best matches the cloud in that pose's root
        frame is kept (:func:`~gripper_cvae.inference.fitting.chamfer_scores`); then the
        ``joint_model``, if any, reads the cloud in that root frame.
        """
        model = self.model
        b, n = points.shape[:2]
        if b * self.pose_hypotheses > POSE_BATCH and b > 1:  # K readings of every cloud: bound the memory
            step = max(1, POSE_BATCH // self.pose_hypotheses)
            parts = [self.estimate_pose(points[i:i + step]) for i in range(0, b, step)]
            return (torch.cat([p[0] for p in parts]), torch.cat([p[1] for p in parts]),
                    None if parts[0][2] is None else torch.cat([p[2] for p in parts]))
        turn = turns(self.pose_hypotheses).to(points)  # (K, 3, 3), the identity first
        k = turn.shape[0]
        features, pose, hand = model.estimate((points[:, None] @ turn.transpose(1, 2)).reshape(b * k, n, 3))
        back = pose_matrix(turn.transpose(1, 2), turn.new_zeros(k, 3)).repeat(b, 1, 1)  # (B K, 4, 4)
        pose = compose(back, pose)  # cloud point = S^T (turned point): the pose in the cloud's own frame
        root = canonical(points.repeat_interleave(k, 0), pose).to(points.dtype)  # (B K, N, 3)
        if k > 1:
            # the any-frame model's own joints rank its poses (better than the joint model's, measured
            # in docs/inference.md, and without K passes of the larger model)
            score = chamfer_scores(self.hand_cloud(), root.view(b, k, n, 3), model.decode_joints(features).view(b, k, -1))
            pick = score.argmin(dim=1) + torch.arange(b, device=points.device) * k
            features, pose, root = features[pick], pose[pick], root[pick]
            hand = None if hand is None else hand[pick]
        if self.joint_model is not None:
            features = self.joint_model.estimate(root).features
        return features, pose, hand

    def __call__(self, batch: dict[str, torch.Tensor], batch_idx: int) -> dict[str, torch.Tensor]:
        """One predict step: ``{"points": (B, N, 3) metres}`` -> ``{"joints": (B, J) radians,
        "clamped": (J,) counts, "fit_mm": (B,), "poor_fit": (B,) bool}``, with ``select_of`` and
        ``refine_steps`` (and ``"pose"`` for an any-frame model); with ``strict``, a poorly
        fitted cloud is refused instead of flagged."""
        k = self.select_of
        # batch i's latent samples come from seed i: the same command gives the same joints
        generator = torch.Generator(device=self.model.device).manual_seed(batch_idx) if k > 1 else None
        points = self.check_points(batch["points"])
        answer = self.predict(points, num_samples=max(k, 1), generator=generator, select=k > 1,
                              refine=self.refine_steps)
        clamped = self.last_clamped  # before fit_limit's own answers, if it measures them
        joints, pose = (answer.joints, answer.pose) if isinstance(answer, PoseAnswer) else (answer, None)
        fit = self.fit_mm(points, joints, pose)
        limit = self.fit_limit()
        poor = fit > limit
        if self.strict and poor.any():
            i = int(poor.nonzero()[0, 0])
            raise GripperError(f"cloud {i} of predict batch {batch_idx} (and {int(poor.sum()) - 1} more) lies "
                               f"{float(fit[i]):.1f} mm from its answered hand, where clouds like this model's "
                               f"training ones lie within {limit:.1f} mm: it is probably not this hand, or not "
                               f"in the frame the model reads; refused (--predictor.strict)")
        out = {"joints": joints, "clamped": clamped, "fit_mm": fit, "poor_fit": poor}
        return out if pose is None else {**out, "pose": pose}

    def fit_mm(self, points: torch.Tensor, joints: torch.Tensor, pose: torch.Tensor | None = None) -> torch.Tensor:
        """How far each cloud lies from the hand answered for it: ``(B,)`` millimetres, the mean
        distance of the ``(B, N, 3)`` cloud's points (at most :data:`FIT_POINTS` of them, an even
        stride; moved into the answered root frame when ``pose`` ``(B, 4, 4)`` is given) from the
        hand's surface at ``joints`` ``(B, J)`` radians
        (:class:`~gripper_cvae.inference.fitting.SurfaceDistance`). One way, from the cloud: a
        view that sees one side of the hand fits as well as a complete cloud."""
        if self._fit_surface is None:
            self._fit_surface = SurfaceDistance(self.model.gripper, self.surface()).to(self.model.device)
        points = points[:, ::max(1, -(-points.shape[1] // FIT_POINTS))]
        root = points if pose is None else canonical(points, pose).to(points.dtype)
        return torch.cat([self._fit_surface(root[i:i + 64], joints[i:i + 64]).mean(-1)
                          for i in range(0, len(root), 64)]) * 1e3  # in 64s: (64, N, S) distances at most

    def fit_limit(self, points: torch.Tensor | None = None) -> float:
        """The largest :meth:`fit_mm` of a cloud like the training ones: ``FIT_MARGIN`` x the
        ``FIT_QUANTILE`` quantile over ``points`` (``(B, N, 3)``; default 128 of :meth:`own_clouds`).

        Fit records it from validation clouds (drawn like the training ones) in every checkpoint
        (:attr:`GripperCVAE.fit_limit_mm`); without ``points`` a recorded value is returned, else it
        is measured once on the predictor's own clouds and kept on the model."""
        model = self.model
        if points is None and model.fit_limit_mm is not None:
            return model.fit_limit_mm
        own = points is None
        points = self.own_clouds(128) if own else points
        with torch.no_grad():
            answer = self.predict(points)
        joints, pose = (answer.joints, answer.pose) if isinstance(answer, PoseAnswer) else (answer, None)
        limit = FIT_MARGIN * float(torch.quantile(self.fit_mm(points, joints, pose), FIT_QUANTILE))
        if own:
            model.fit_limit_mm = limit
        return limit

    def check_points(self, points, units: str = "m") -> torch.Tensor:
        """Clouds in ``units`` -> ``(B, N, 3)`` metres on the model's device, refused with a
        :class:`~gripper_cvae.errors.GripperError` unless they look like the training clouds.

        ``points`` is ``(B, P, 3)`` or a sequence of ``(P_i, 3)`` clouds of any point count:
        each cloud's non-finite points are dropped (how many: :attr:`last_dropped`) and the
        rest resampled to the model's ``N`` (:func:`~gripper_cvae.data.cloud_files.model_clouds`).
        """
        if units not in UNITS:
            raise GripperError(f"units must be one of {sorted(UNITS)}, got {units!r}")
        points, self.last_dropped = model_clouds(points, self.model.hparams.num_points)
        points = points.to(self.model.device) * UNITS[units]
        self.training_range().check(points, frame=not self.model.hparams.pose)
        return points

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
        sampler = CloudSampler(g, self.surface(), model.hparams.cloud, model.hparams.num_points,
                               seed=OWN_SEED).to(model.device)
        u = torch.rand(n, g.num_joints, generator=generator, device=model.device)
        return sampler(g.cloud_frames(model.kinematics.denormalise(u)), generator)

    def hand_cloud(self) -> HandCloud:
        """The gripper's own cloud of the model's kind, for selection (built once)."""
        if self._hand is None:
            model = self.model
            sampler = CloudSampler(model.gripper, self.surface(), model.hparams.cloud, model.hparams.num_points,
                                   seed=OWN_SEED)
            # 64 points x 128 observed ones rank 16 samples about as well as 256 x 512 (within 1%)
            # at a sixteenth of the cost (measured in docs/inference.md)
            self._hand = HandCloud(model.gripper, sampler, points=64).to(model.device)
        return self._hand

    def refiner(self) -> Refiner:
        """The :class:`~gripper_cvae.inference.refinement.Refiner` of :meth:`predict` (built once)."""
        if self._refiner is None:
            self._refiner = Refiner(self.model.gripper, surface=self.surface()).to(self.model.device)
        return self._refiner

    def pose_refiner(self) -> Refiner:
        """The :class:`~gripper_cvae.inference.refinement.Refiner` of an any-frame model's answers
        (built once): pose and joints, Geman-McClure weights from 5 cm down to 3 mm (foreign points
        do not pull the hand), the first :data:`POSE_RIGID_STEPS` steps on the pose alone."""
        if self._pose_refiner is None:
            self._pose_refiner = Refiner(self.model.gripper, surface=self.surface(), robust_scale=0.003,
                                         robust_start=0.05, rigid_steps=POSE_RIGID_STEPS).to(self.model.device)
        return self._pose_refiner

    def surface(self) -> SurfaceSamples:
        """The predictor's own surface sample of the gripper (seed :data:`OWN_SEED`, read once)."""
        if self._surface is None:
            self._surface = SurfaceSamples(self.model.gripper, OWN_SEED)
        return self._surface


def _check_joint_model(model: GripperCVAE, joint_model: GripperCVAE) -> None:
    """A ``joint_model`` must read what the any-frame ``model`` hands it: a cloud of the same
    gripper and kind, in the root frame (its point count is the any-frame model's ``N``, which
    max-pooled PointNets read at any count)."""
    if not model.hparams.pose:
        raise GripperError("joint_model answers an any-frame model's joints, but the model is a root-frame model "
                           "(pose=False): use the root-frame model alone")
    if joint_model.hparams.pose:
        raise GripperError("joint_model must be a root-frame model (pose=False); got an any-frame model")
    if joint_model.gripper.joint_names != model.gripper.joint_names:
        raise GripperError(f"joint_model is for gripper '{joint_model.gripper.name}', the model for "
                           f"'{model.gripper.name}': pair models of one gripper")
    if joint_model.hparams.cloud != model.hparams.cloud:
        raise GripperError(f"joint_model reads {joint_model.hparams.cloud!r} clouds, the any-frame model "
                           f"{model.hparams.cloud!r} ones: pair models trained on the same kind of cloud")
