"""``Tracker``: one hand through an ordered stream of clouds (a camera's frames), each frame from the last.

A camera gives 30 clouds a second of the same hand, and each frame's answer is almost the last
one. The first frame is answered in full (:meth:`Predictor.pipeline
<gripper_cvae.inference.Predictor.pipeline>`: pose hypotheses, the model, the refinement); every
later frame starts from the frame before's pose and joints
(:class:`~gripper_cvae.inference.steps.WarmStart`) and takes ``steps`` Gauss-Newton steps on them,
with a robust loss that starts narrower than a full answer's (the start is close). Its
:class:`~gripper_cvae.inference.steps.FitScore` then says whether the track holds: beyond
``lost_mm`` (default: 3 times the stream's recent scores, at most the model's fit limit,
:meth:`Predictor.fit_limit <gripper_cvae.inference.Predictor.fit_limit>`) the track is lost (a jump,
an occlusion), the frame is answered in full again, the one of the two answers that explains the
frame better (as the predictor ranks its hypotheses) is kept, and a warning is logged (``logging``, logger ``gripper_cvae.inference.tracking``).
:attr:`Answer.tracked <gripper_cvae.inference.answer.Answer.tracked>` tells the frames apart.

>>> from gripper_cvae.inference import Predictor
>>> from gripper_cvae.model import GripperCVAE
>>> predictor = Predictor(GripperCVAE("allegro", point_widths=(8, 16), joint_widths=(8,), decoder_widths=(16,),
...                                   latent_dim=4).eval())
>>> tracker = Tracker(predictor, steps=2)
>>> frames = predictor.own_clouds(1).repeat(3, 1, 1)   # (T, N, 3): three frames of a still hand
>>> answer = tracker(frames)
>>> answer.joints.shape, answer.tracked.tolist()
(torch.Size([3, 16]), [False, True, True])
>>> tracker.pipeline().names                           # the next frame's steps
['check_input', 'warm_start', 'refine', 'fit_score', 'fit_check']
"""

from __future__ import annotations

import logging
import statistics
from collections import deque
from dataclasses import replace
from typing import TYPE_CHECKING

import torch

from ..errors import GripperError
from .answer import Answer
from .refinement import Refiner
from .steps import FitCheck, FitScore, HandWeights, Pipeline, Refine, RefinePose, Step, Transition, WarmStart

if TYPE_CHECKING:
    from .predictor import Predictor

log = logging.getLogger(__name__)

TRACK_ROBUST_START = 0.02
"""A tracked frame's robust loss starts at 2 cm (a full answer's at 5 cm): the start is the frame before's
answer, a few millimetres off (a finger moves a few millimetres a frame), and a wider start lets foreign
points and the hidden side pull it away."""


TRACK_STEPS = 5
"""Gauss-Newton steps of a tracked frame: fingers that close in a second outrun 3 steps (the joints lag),
where 5 follow them (``tests/inference/test_tracking.py``); at a realistic pace 3 and 5 answer alike
(``python benchmarks/tracking.py --steps 3 5``, docs/inference.md, section 8)."""

LOST_RATIO = 3.0
RECENT = 30
"""A tracked frame scoring over 3 times the median of the stream's last 30 answers has lost the track: on
one camera view a followed hand's score varies by tens of percent from frame to frame (noise, what is
seen), a hand that jumped away from its track scores 4 to 8 times its median, and at twice the median
views of a steadily moving hand were answered in full again now and then, and one such answer that
explained its view better in a wrong pose took the track with it (``python benchmarks/tracking.py``,
docs/inference.md, section 8)."""


class Tracker:
    """Answers the frames of one stream in order, each from the last (the module docstring).

    Args:
        predictor: what answers a frame in full (its options: pose hypotheses, viewpoint, scene
            preparation, strictness) and whose model, surface and fit limit the tracked frames use.
        steps: Gauss-Newton steps on a tracked frame (pose and joints for a model that reads any
            frame, joints for a root-frame model).
        refine: Gauss-Newton steps of a full answer (the first frame, a lost track).
        lost_mm: a tracked frame whose fit score exceeds this (millimetres) has lost the track;
            ``None``: :data:`LOST_RATIO` times the median score of the stream's last :data:`RECENT` answers,
            or the model's fit limit where that is lower.
        units: ``m`` or ``mm``, the unit of the frames.
    """

    def __init__(self, predictor: "Predictor", steps: int = TRACK_STEPS, refine: int = 8, lost_mm: float | None = None,
                 units: str = "m"):
        if steps < 1 or refine < 0:
            raise GripperError(f"a tracker needs steps >= 1 and refine >= 0, got steps={steps}, refine={refine}")
        if lost_mm is not None and not lost_mm > 0:
            raise GripperError(f"lost_mm must be a positive distance in millimetres, got {lost_mm}")
        self.predictor, self.steps, self.refine, self.lost_mm, self.units = predictor, steps, refine, lost_mm, units
        model = predictor.model
        robust = dict(robust_scale=0.003, robust_start=TRACK_ROBUST_START, rigid_steps=0) \
            if model.reads_any_frame else {}
        self.refiner = Refiner(model.gripper, surface=predictor.surface(), compile=predictor.compile,
                               observed_points=predictor.observed_points(), **robust).to(model.device)
        self.reset()

    def reset(self) -> None:
        """Forget the stream: the next frame is answered in full, and counted as frame 0."""
        self.frame = 0
        self.lost: list[int] = []
        """The frames (counted from the stream's first) where the track was lost."""
        self._last: Answer | None = None
        self._scores: deque[float] = deque(maxlen=RECENT)

    def limit(self) -> float:
        """The fit score (mm) beyond which a tracked frame has lost the track (``lost_mm``)."""
        if self.lost_mm is not None:
            return self.lost_mm
        limit = self.predictor.fit_limit()
        return min(limit, LOST_RATIO * statistics.median(self._scores)) if self._scores else limit

    def pipeline(self) -> Pipeline:
        """A tracked frame's steps, warm-started from the last answer (:meth:`start`)."""
        pose, joints = self.start()
        model, predictor = self.predictor.model, self.predictor
        steps: list[Step] = [*predictor.input_steps(self.units), WarmStart(pose, joints)]
        if model.hparams.segment:
            steps.append(HandWeights(model))
        steps.append(RefinePose(self.refiner, self.steps, viewpoint=predictor.viewpoint) if model.reads_any_frame
                     else Refine(self.refiner, self.steps))
        # the answer's fit limit stays the model's (``poor_fit`` means what it means elsewhere); the track's
        # own bound, :meth:`limit`, is applied by the tracker
        return Pipeline([*steps, FitScore(predictor.fit_surface()), FitCheck(predictor.fit_limit)])

    def start(self) -> tuple[torch.Tensor | None, torch.Tensor]:
        """Where the next frame starts: the last answer's ``(1, 4, 4)`` pose (``None`` for a root-frame model)
        and ``(1, J)`` radians."""
        if self._last is None:
            raise GripperError("the tracker has answered no frame yet: the first frame is answered in full")
        return (self._last.pose if self._last.estimated_pose else None), self._last.joints

    @torch.no_grad()
    def __call__(self, frames) -> Answer:
        """Consecutive frames -> their :class:`Answer` (``tracked`` set), each answered after the one before.

        Args:
            frames: ``(T, P, 3)`` clouds (a tensor or an array) or a list of ``(P_i, 3)`` clouds, in
                stream order, in the tracker's ``units``; the model's frame rules as for
                :meth:`Predictor.predict <gripper_cvae.inference.Predictor.predict>`.
        """
        answers = [self._one(frames[i:i + 1]) for i in range(len(frames))]  # a slice keeps a batch of one
        return Answer.cat(answers)

    def _one(self, points) -> Answer:
        if self._last is not None:
            answer, limit = self.pipeline()(points), self.limit()
            if float(answer.score[0]) <= limit:
                return self._keep(answer, tracked=True)
            self.lost.append(self.frame)
            full = self._full(points)
            kept = full if self._explains_better(points, full, answer) else answer
            log.warning("frame %d: the track was lost (%.1f mm from the tracked hand, beyond %.1f mm); answered in "
                        "full (%.1f mm), kept the %s answer", self.frame, float(answer.score[0]), limit,
                        float(full.score[0]), "full" if kept is full else "tracked")
            return self._keep(kept, tracked=kept is answer)
        return self._keep(self._full(points), tracked=False)

    def _explains_better(self, points, a: Answer, b: Answer) -> bool:
        """Whether answer ``a`` explains the frame better than ``b`` by what ranks the predictor's hypotheses
        (both ways: the chamfer to the whole hand, or with ``viewpoint origin`` what the camera would see):
        a one-way fit score cannot tell a hand turned to its hidden side on one view."""
        t = Transition(points)
        for step in self.predictor.input_steps(self.units):
            t = step(t)
        pose = torch.stack([a.pose, b.pose], 1).to(t.points) if a.estimated_pose else None
        hand = a.hand if a.hand is not None else b.hand  # the frame's points, resampled the same way for both
        score = self.predictor.hypothesis_score()(t.points, pose, torch.stack([a.joints, b.joints], 1).to(t.points),
                                                  None if hand is None else hand.to(t.points))
        return bool(score[0, 0] < score[0, 1])

    def _full(self, points) -> Answer:
        """The predictor's own answer (its ``select_of`` latent samples, seeded by the frame), refined."""
        k = self.predictor.select_of
        generator = torch.Generator(device=self.predictor.model.device).manual_seed(self.frame) if k > 1 else None
        return self.predictor.pipeline(max(k, 1), generator, select=k > 1, refine=self.refine, units=self.units)(points)

    def _keep(self, answer: Answer, tracked: bool) -> Answer:
        answer = replace(answer, tracked=torch.tensor([tracked]))
        self._last = answer
        self._scores.append(float(answer.score[0]))
        self.frame += 1
        return answer
