"""The any-frame table: an any-frame model's pose and joints on clouds in a camera's frame.

For an any-frame model (``pose=True``) ``gripper-cvae evaluate`` scores, beside Table I's
root-frame columns of the other models, the three cases a user meets (:data:`CASES`): the
complete clean cloud in a random frame (the rotation uniform over SO(3)), one view of it, and
one view with 1 mm noise, a grasped object and a table. Each case has a column for the model
alone and one for its answers refined by ``refine_steps`` Gauss-Newton steps over pose and
joints (:meth:`~gripper_cvae.inference.refinement.Refiner.refine_pose`). The clouds come from
the training sampler on the evaluation stream (configurations training never draws). With a
grasp dataset's file (``evaluate --joints``) whose layout has the hand's pose, the one case is
the file's grasps instead (:data:`FILE_CASE`): complete clouds at its joints, placed at its
poses in the object's frame (:func:`file_clouds`).

Rows (:data:`POSE_ROWS`): rotation error (degrees), translation error of the root frame (mm),
the moving keypoints' error in the cloud's frame (mm), the mean joint error (rad), the share
of clouds within 10 degrees, for a ``segment`` model the share of points its hand mask tells
right (and of the foreign points it rejects), and the time per cloud at batch 1 on one
thread. A case whose
clouds the model refuses (unlike its training clouds: :class:`~gripper_cvae.data.input_checks.InputRange`)
gets ``-`` in every row and the reason under ``refused`` in ``any_frame.json``.
"""

from __future__ import annotations

from typing import Callable

import torch

from ..data.datamodule import EVALUATE
from ..data.held_out import held_out_clouds
from ..data.preparation import ScenePreparation
from ..data.sampling import PairSampler, seeded_generator
from ..data.sensor import Sensor
from ..errors import GripperError
from ..gripper.gripper import Gripper
from ..inference.answer import Answer
from ..inference.predictor import Predictor
from ..model.hand_mask import hand_metrics
from ..model.metrics import CONVERGED_DEG, JointError, PoseError
from ..timing import median_ms, threads
from ..transforms import apply_pose

CASES = {
    "complete, random frame": Sensor(camera=True),
    "one view": Sensor(camera=True, view=True),
    "one view, 1 mm noise, object, table": Sensor(camera=True, view=True, noise_mm=1.0, object="any", table=True),
}
"""Column name -> the sensor that makes its clouds (all in a camera's frame around the hand)."""

FILE_CASE = "the file's grasps, complete, in the object's frame"
"""The case of a grasp dataset's file: its joints and poses."""

POSE_ROWS = [
    ("Rotation error (degrees)", "pose", "rotation_deg"),
    ("Translation error of the root frame (mm)", "pose", "translation_mm"),
    ("Keypoint error in the cloud's frame, moving keypoints (mm)", "pose", "keypoint_mm"),
    ("Mean joint error (rad)", "joint", "rad"),
    (f"Converged: rotation error under {CONVERGED_DEG:g} degrees (%)", "pose", "converged_pct"),
    ("Hand mask: points told right (%)", "hand", "accuracy_pct"),
    ("Hand mask: foreign points rejected (%)", "hand", "foreign_rejected_pct"),
    ("Time per cloud, batch of 1 (ms)", "time", "batch1"),
]
"""(row label, metric, value) of the any-frame table, shown as :class:`~gripper_cvae.evaluation.table.Table` shows its rows."""


def posed_clouds(predictor: Predictor, sensor: Sensor, n: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """``n`` held-out clouds of the model's kind through ``sensor``: ``points`` ``(n, N, 3)`` in the
    camera's frame, ``joints`` ``(n, J)``, ``pose`` ``(n, 4, 4)`` and ``hand`` ``(n, N)`` (which points
    are the hand's), from the evaluation stream."""
    model = predictor.model
    sampler = PairSampler(model.gripper, *model.cloud_spec, surface_seed=seed,
                          sensor=sensor)
    chunks = [sampler.sample(min(4096, n - start), seeded_generator(seed, EVALUATE, 4, i))
              for i, start in enumerate(range(0, n, 4096))]
    clouds = {k: torch.cat([c[k] for c in chunks]) for k in ("points", "joints", "pose")}
    clouds["hand"] = torch.cat([c["hand"] for c in chunks]) if "hand" in chunks[0] else \
        torch.ones(clouds["points"].shape[:2], dtype=torch.bool)
    return clouds


def file_clouds(predictor: Predictor, joints: torch.Tensor, poses: torch.Tensor, seed: int = 0
                ) -> dict[str, torch.Tensor]:
    """Complete clouds of the model's kind at a file's ``joints`` ``(M, J)``, placed at its ``poses``
    ``(M, 4, 4)`` (the root link in the object's frame, metres): the keys of :func:`posed_clouds`."""
    model = predictor.model
    root = held_out_clouds(model.gripper, joints, *model.cloud_spec, seed)  # (M, N, 3) in the root frame
    pose = poses.to(torch.float32)
    points = apply_pose(pose, root)
    return {"points": points, "joints": joints, "pose": pose, "hand": torch.ones(points.shape[:2], dtype=torch.bool)}


RAYCAST_SCENE = ScenePreparation(voxel_mm=3, plane_mm=8)
"""How a ray-cast scene (:func:`raycast_clouds` with ``scene``) is prepared before a model reads it:
such a view holds tens of thousands of points, so a 3 mm voxel grid, then the table's plane at 8 mm
(2.5 times the range noise at 0.9 m, the table's far edge: at 5 mm the noisy far table left 12% of
the points a model read, and farthest-point sampling favours such strays; no hand point is lost to
either, ``benchmarks/scene_mask.py``)."""

VIEW_PREDICTOR = {"pose_hypotheses": 16, "refine_hypotheses": 4, "viewpoint": "origin"}
"""How a camera's view is answered in the one-view rows (docs/inference.md, section 7; ``benchmarks/one_view.py
--k 16 --keep 4 --viewpoints origin``): 16 pose hypotheses ranked by what the camera at the origin sees,
the best 4 refined (:class:`~gripper_cvae.inference.predictor.Predictor`'s options)."""
VIEW_REFINE_STEPS = 8
"""The refine steps of those rows (``one_view.py``'s default ``--refine-steps``)."""
PINHOLE_VIEW = Sensor(camera=True, view=True, pinhole=True, range_noise_mm=1.0)
"""The project's pinhole camera's view of the hand alone, 1 mm range noise at 0.5 m: the first case of those
rows, and the sensor's views a view reader is judged on (``benchmarks/zoo.py``)."""


def raycast_clouds(gripper: Gripper, n: int, scene: bool = False, seed: int = 0, range_noise_mm: float = 1.0
                   ) -> dict[str, torch.Tensor | list[torch.Tensor]]:
    """``n`` views of ``gripper`` ray-cast from its meshes (:class:`~gripper_cvae.data.depth_camera.DepthCamera`,
    320 x 240, 60 degrees): ``points``, a list of ``(P_i, 3)`` clouds in the camera's frame (a few
    thousand points each), ``part``, a list of ``(P_i,)`` which mesh each point is on (0 the hand, 1 the
    object, 2 the table), ``joints`` ``(n, J)`` and ``pose`` ``(n, 4, 4)`` as :func:`posed_clouds`'. The
    configurations are held out, the cameras placed as the sensor's (0.3-0.7 m from the hand, any
    direction, rolled); ``scene``: with a grasped object mesh and a 0.6 m table slab under the hand
    (:meth:`DepthCamera.scene_meshes`). The same ``seed`` gives the same hands and cameras at any
    ``range_noise_mm``."""
    from ..data.depth_camera import DepthCamera
    from ..data.held_out import held_out_joints
    from ..data.scene import camera_directions

    camera = DepthCamera(gripper, range_noise_mm=range_noise_mm)
    generator = torch.Generator().manual_seed(seed)
    joints = held_out_joints(gripper, n, seed)
    directions = camera_directions(n, generator)
    distances = 0.3 + 0.4 * torch.rand(n, generator=generator)
    views, parts, poses = [], [], []
    for q, d, r in zip(joints, directions, distances):
        pose = camera.look_at(q, d, float(r), generator)
        others = camera.scene_meshes(q, generator, direction=d) if scene else []
        view = camera.render(q, pose, others, generator)
        views.append(view["points"])
        parts.append(view["part"])
        poses.append(pose)
    return {"points": views, "part": parts, "joints": joints, "pose": torch.stack(poses)}


def score_poses(run: Callable[[torch.Tensor], Answer], predictor: Predictor, clouds: dict[str, torch.Tensor],
                batch_size: int = 500) -> dict[str, float]:
    """``{"pose/rotation_deg": ..., "joint/rad": ...}`` of ``run``'s answers to ``clouds``, and
    ``hand/accuracy_pct`` and ``hand/foreign_rejected_pct`` when the answers carry a hand mask and
    ``clouds`` which points are the hand's. ``clouds["points"]``: ``(B, N, 3)``, or a list of
    ``(P_i, 3)`` clouds of their own sizes (:func:`raycast_clouds`; ``run`` then gets lists)."""
    g = predictor.model.gripper
    pose_error = PoseError(g, predictor.model._reach)
    joint_error = JointError(g.kinematics.lower, g.kinematics.upper)
    masks, masked = hand_metrics(""), False
    points = clouds["points"]
    batches = [points[i:i + batch_size] for i in range(0, len(points), batch_size)] \
        if isinstance(points, list) else points.split(batch_size)
    hands = clouds["hand"].split(batch_size) if "hand" in clouds else [None] * len(batches)
    for p, q, truth, hand in zip(batches, clouds["joints"].split(batch_size), clouds["pose"].split(batch_size), hands):
        answer = run(p)
        pose_error.update(answer.joints, answer.pose, q, truth)
        joint_error.update(answer.joints, q)
        if answer.hand is not None and hand is not None:
            masks.update(answer.hand, hand.long())
            masked = True
    out = {**{f"pose/{k}": float(v) for k, v in pose_error.compute().items()},
           **{f"joint/{k}": float(v) for k, v in joint_error.compute().items()}}
    if masked:
        scores = masks.compute()
        out["hand/accuracy_pct"] = 100 * float(scores["hand_accuracy"])
        if not bool(clouds["hand"].all()):  # the share rejected of no foreign points means nothing
            out["hand/foreign_rejected_pct"] = 100 * float(scores["foreign_rejected"])
    return out


def pose_columns(name: str, predictor: Predictor, n: int, refine_steps: int, refine_clouds: int, seed: int = 0,
                 log=print, external: dict[str, torch.Tensor] | None = None) -> dict[str, dict[str, float]]:
    """The any-frame table's columns of one model: each of :data:`CASES` alone and refined, or with
    ``external`` (:func:`file_clouds`) the file's grasps alone and refined."""
    columns = {}
    cases = {FILE_CASE: lambda: external} if external is not None else \
        {case: (lambda sensor=sensor: posed_clouds(predictor, sensor, n, seed)) for case, sensor in CASES.items()}
    for case, make in cases.items():
        clouds = make()
        methods = {f"{name}, {case}": lambda x: predictor.predict(x, fit=False)}
        if refine_steps and refine_clouds:
            methods[f"{name}, {case} + refinement ({refine_steps} steps)"] = \
                lambda x: predictor.predict(x, refine=refine_steps, fit=False)
        for column, run in methods.items():
            subset = clouds if "refinement" not in column else {k: v[:refine_clouds] for k, v in clouds.items()}
            try:
                with torch.inference_mode():
                    numbers = score_poses(run, predictor, subset)
            except GripperError as exc:  # the model refuses clouds unlike its training clouds: say so, go on
                columns[column] = {"refused": str(exc)}
                log(f"gripper-cvae: {column}: refused by the model's input checks: {exc}")
                continue
            x = subset["points"][:1]
            with threads(1), torch.inference_mode():
                numbers["time/batch1"] = median_ms(lambda: run(x), 50)
            columns[column] = numbers
            log(f"gripper-cvae: {column}: {numbers['pose/rotation_deg']:.2f} degrees, "
                f"{numbers['pose/translation_mm']:.2f} mm, {numbers['joint/rad']:.3f} rad")
    return columns
