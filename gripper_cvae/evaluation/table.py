"""``gripper-cvae evaluate``: the paper's Table I for trained models, beside the fitting baseline.

For each checkpoint (one per cloud kind) the same joint configurations are scored: held-out
collision-free uniform ones (a random stream training never draws) or an external joint
file (:mod:`gripper_cvae.data.joint_sets`, colliding configurations included), each turned into
a cloud of the checkpoint's kind by the training sampler. Columns: every checkpoint, each
of its finger groups, each sensor-like corruption of its clouds (:mod:`gripper_cvae.data.sensor`),
the dense checkpoint's (else the first one's) answers refined through FK
(:mod:`gripper_cvae.inference.refinement`), and :class:`~gripper_cvae.inference.fitting.ChamferFit` from
mid-range on its first clouds. Rows: the paper's (its mean of the lowest error per batch of
100 included), the per-cloud oracle (the lowest error of K latent samples, chosen with the
ground truth) beside the best of K chosen by chamfer to the cloud (without it), and the
inference time at batch 100 and batch 1 (one thread, as a controller would call it).

Output: ``table.md``, ``table.csv``, ``table.json`` (the raw numbers, the dataset statistics
and the settings), the figures as PNG, and the same in an offline W&B run.
"""

from __future__ import annotations

import csv
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import torch

from .. import plotting
from ..checkpoints import read_checkpoint
from ..dashboard import worst_clouds_table
from ..data.datamodule import EVALUATE
from ..data.held_out import held_out_clouds, held_out_joints, held_out_sampler
from ..data.joint_sets import load_joint_set
from ..data.sampling import seeded_generator
from ..data.sensor import Sensor
from ..errors import GripperError
from ..gripper.gripper import Gripper
from ..inference.fitting import ChamferFit, HandCloud, select_by_chamfer
from ..inference.predictor import Predictor
from ..model.cvae import GripperCVAE, load_model
from ..model.metrics import PAPER_BATCH
from ..outputs import output_folder, staged
from ..timing import median_ms, threads
from .pose_table import CASES, FILE_CASE, POSE_ROWS, file_clouds, pose_columns

ROWS = [
    ("Mean joint error (rad)", "joint", "rad"),
    ("Mean joint error (% of range)", "joint", "pct"),
    (f"Mean of lowest joint error per batch of {PAPER_BATCH}, the paper's (rad)", "joint", "batchmin_rad"),
    (f"Mean of lowest joint error per batch of {PAPER_BATCH}, the paper's (%)", "joint", "batchmin_pct"),
    ("Per-cloud oracle: lowest joint error of K samples (rad)", "joint_best", "rad"),
    ("Per-cloud oracle: lowest joint error of K samples (%)", "joint_best", "pct"),
    ("Mean joint error, best of K samples chosen without ground truth (rad)", "joint_select", "rad"),
    ("Mean Cartesian error, moving keypoints (mm)", "cartesian", "mm"),
    ("Mean Cartesian error (% of each keypoint's reach)", "cartesian", "pct"),
    (f"Mean of lowest Cartesian error per batch of {PAPER_BATCH}, the paper's (mm)", "cartesian", "batchmin_mm"),
    (f"Mean of lowest Cartesian error per batch of {PAPER_BATCH}, the paper's (%)", "cartesian", "batchmin_pct"),
    ("Per-cloud oracle: lowest Cartesian error of K samples (mm)", "cartesian_best", "mm"),
    ("Per-cloud oracle: lowest Cartesian error of K samples (%)", "cartesian_best", "pct"),
    ("Mean Cartesian error, best of K samples chosen without ground truth (mm)", "cartesian_select", "mm"),
    ("Time, batch of B (ms)", "time", "batch"),
    ("Time, batch of 1 (ms)", "time", "batch1"),
]
"""(row label, metric, value): the table's rows; ``rad`` and ``mm`` rows show ``mean ± std``
(for the per-batch rows, the spread over batches). The metrics are defined in
:mod:`gripper_cvae.model.metrics`; docs/evaluation.md derives them from the paper."""

TIME_BATCH = 100
"""The batch size of the batched time row (the paper's 100), or every cloud when there are fewer."""


@dataclass
class Table:
    """Table I: ``columns`` maps a column name to its numbers (``"joint/rad"``, ``"time/batch1"``, ...)."""

    columns: dict[str, dict[str, float]] = field(default_factory=dict)
    best_of: int = 8
    time_batch: int = TIME_BATCH
    """The batch size the ``time/batch`` row timed (100, or every cloud when there are fewer)."""
    layout: list[tuple[str, str, str]] = field(default_factory=lambda: list(ROWS))
    """Its rows: :data:`ROWS`, or the any-frame table's :data:`~gripper_cvae.evaluation.pose_table.POSE_ROWS`."""

    def cell(self, column: str, metric: str, value: str) -> str:
        numbers = self.columns[column]
        key = f"{metric}/{value}"
        if key not in numbers:
            return "-"
        if value.endswith(("rad", "mm", "deg")):
            return f"{numbers[key]:.3f} ± {numbers[key + '_std']:.3f}"
        if value.endswith("pct"):
            return f"{numbers[key]:.2f}%"
        return f"{numbers[key]:.3f}"

    def rows(self) -> list[list[str]]:
        def label(text: str) -> str:
            return text.replace("K samples", f"K = {self.best_of} samples").replace("batch of B",
                                                                                 f"batch of {self.time_batch}")
        return [[label(text), *(self.cell(c, m, v) for c in self.columns)] for text, m, v in self.layout]

    def markdown(self) -> str:
        head = ["Metric", *self.columns]
        lines = ["| " + " | ".join(head) + " |", "| " + " | ".join(["---"] * len(head)) + " |"]
        lines += ["| " + " | ".join(row) + " |" for row in self.rows()]
        return "\n".join(lines) + "\n"

    def write(self, folder: Path, extra: dict, stem: str = "table") -> list[Path]:
        """``<stem>.md``, ``.csv`` and ``.json`` in ``folder``, the three written together or not at all."""
        files = [folder / f"{stem}{suffix}" for suffix in (".md", ".csv", ".json")]
        with staged(files) as (md, csv_path, js):
            md.write_text(self.markdown())
            with csv_path.open("w", newline="") as f:
                writer = csv.writer(f)
                writer.writerow(["metric", *self.columns])
                writer.writerows(self.rows())
            js.write_text(json.dumps({"columns": self.columns, "best_of": self.best_of,
                                      "time_batch": self.time_batch, **extra}, indent=2))
        return files


def score(predictor: Predictor, points: torch.Tensor, joints: torch.Tensor, best_of: int,
          predictions: torch.Tensor | None = None, batch_size: int = 500, seed: int = 0) -> dict[str, dict[str, float]]:
    """Metrics of ``predictions`` ``(M, J)`` radians (default: the model's answers at z = 0) and,
    for the model, of ``best_of`` latent samples: the lowest error (``*_best``, with the ground
    truth) and the sample chosen by chamfer to the cloud (``*_select``, without); per finger
    group: ``{"": {"joint/rad": ...}, "thumb": {...}}``."""
    sampled = best_of > 1 and predictions is None
    metrics = predictor.model.metrics(answers=("mean", "best", "select") if sampled else ("mean",))
    with torch.inference_mode():
        for i, (p, q) in enumerate(zip(points.split(batch_size), joints.split(batch_size))):
            pred = predictor.predict(p, fit=False).joints if predictions is None \
                else predictions[i * batch_size:i * batch_size + len(q)]
            metrics["mean"].update(pred, q)
            if sampled:
                generator = seeded_generator(seed, EVALUATE, 2, i)
                samples = predictor.predict(p, best_of, generator=generator, fit=False).joints
                metrics["best"].update(samples, q)
                metrics["select"].update(select_by_chamfer(predictor.hand_cloud(), p, samples), q)
    groups: dict[str, dict[str, float]] = {"": {}, **{g: {} for g in predictor.model.gripper.finger_groups}}
    for collection in metrics.values():
        for key, value in collection.compute().items():
            name = next(n for n in collection.keys() if key.startswith(n + "_"))  # joint, cartesian_best, ...
            rest = key[len(name) + 1:]
            group = next((g for g in groups if g and rest.startswith(g + "_")), "")
            groups[group][f"{name}/{rest[len(group) + 1:] if group else rest}"] = float(value)
    return groups


def inference_ms(run: Callable[[torch.Tensor], torch.Tensor], points: torch.Tensor, batch: int, repeats: int,
                 autograd: bool = False) -> float:
    """Median wall time of ``run(points[:batch])`` on one thread, in milliseconds (in inference
    mode unless ``autograd``, for methods that differentiate)."""
    x = points[:batch]
    with threads(1), torch.inference_mode(not autograd):
        return median_ms(lambda: run(x), repeats)


def evaluate(checkpoints: list[str | Path], joints_file: str | Path | None = None, num_samples: int = 5000,
             best_of: int = 16, baseline_clouds: int = 100, baseline_steps: int = 100, refine_steps: int = 8,
             refine_clouds: int = 500, sensors: Sequence[Sensor] = (), seed: int = 0,
             output: str | Path = "outputs/evaluate", robot_name: str | None = None,
             joint_names: list[str] | None = None, pose_hypotheses: int = 16, gripper: str | Path | None = None,
             joints_checkpoint: str | Path | None = None, log=print) -> Table:
    """Write Table I for ``checkpoints`` (see the module docstring) under ``output``; returns it.

    ``refine_steps`` > 0 adds a column for the dense model's (else the first model's) answers
    refined by that many Gauss-Newton steps, on its first ``refine_clouds`` clouds; each of
    ``sensors`` adds a column per model, scored on the same clouds corrupted by that sensor.
    ``joint_names``: the columns of an unnamed ``joints_file`` (MultiDex, plain ``.npy``) in order.

    Any-frame models (``pose=True``) are scored in the any-frame table instead
    (:mod:`gripper_cvae.evaluation.pose_table`, ``any_frame.md``/``.csv``/``.json``, ``num_samples``
    clouds per case; ``pose_hypotheses`` poses per cloud, the best-matching kept: :class:`Predictor`);
    with no root-frame model among the checkpoints that table is returned. ``gripper``: the
    gripper's name or folder (default: the known gripper the checkpoints name). ``joints_checkpoint``: the
    root-frame model that answers the any-frame models' joints (``"none"``: their own decoders;
    default: a root-frame model of their cloud kind among ``checkpoints``, if any).

    Every input is read and every option checked before the first file is written, so that a
    mistake costs nothing that was there before; each file is written whole or not at all.
    """
    for name, value, least in (("num_samples", num_samples, 1), ("best_of", best_of, 1),
                               ("baseline_clouds", baseline_clouds, 0), ("baseline_steps", baseline_steps, 0),
                               ("refine_steps", refine_steps, 0), ("refine_clouds", refine_clouds, 0),
                               ("pose_hypotheses", pose_hypotheses, 1)):
        if value < least:
            raise GripperError(f"{name} must be at least {least}, got {value}")
    reads = [*checkpoints, *([joints_file] if joints_file else []),
             *([joints_checkpoint] if joints_checkpoint not in (None, "none") else [])]
    folder = output_folder(output, inputs=reads)
    models = _load_models(checkpoints, pose_hypotheses, gripper, joints_checkpoint)
    external = external_poses = None
    if joints_file is not None:  # read now: a missing or bad file is named before anything is computed
        *external, external_poses = _external_joints(joints_file, next(iter(models.values())).model.gripper,
                                                     joint_names, robot_name, log)
    paths = {name: str(path) for name, path in zip(models, checkpoints)}  # before any-frame models leave ``models``
    posed = {name: p for name, p in models.items() if p.reads_any_frame}
    if posed:
        pose_table = Table(best_of=1, time_batch=1, layout=list(POSE_ROWS))
        if external is not None and external_poses is None:
            log(f"gripper-cvae: {joints_file} gives no hand poses: the any-frame models are scored on held-out "
                f"clouds in random frames")
        for name, predictor in posed.items():
            placed = None if external_poses is None else file_clouds(predictor, external[0], external_poses, seed)
            pose_table.columns.update(pose_columns(name, predictor, num_samples, refine_steps, refine_clouds, seed,
                                                   log, external=placed))
        for f in pose_table.write(folder, {"checkpoints": {n: paths[n] for n in posed}, "num_samples": num_samples,
                                                 "pose_hypotheses": pose_hypotheses,
                                                 "cases": {FILE_CASE: str(joints_file)} if external_poses is not None
                                                 else {c: s.to_dict() for c, s in CASES.items()}},
                                  stem="any_frame"):
            log(f"gripper-cvae: wrote {f}")
        models = {name: p for name, p in models.items() if name not in posed}
        if not models:
            return pose_table
        log(pose_table.markdown())
    gripper = next(iter(models.values())).model.gripper
    training = held_out_joints(gripper, num_samples, seed)
    extra: dict = {"gripper": gripper.name, "checkpoints": {n: paths[n] for n in models}}
    if external is None:
        joints, extra["dataset"] = training, {"name": "held-out uniform", "configurations": num_samples}
    else:
        joints, extra["dataset"] = external
    extra["training_statistics"] = {"normalised_std": float(gripper.kinematics.normalise(training).std())}
    table = Table(best_of=best_of, time_batch=min(TIME_BATCH, len(joints)))
    clouds = {name: _model_columns(table, name, model, joints, sensors, seed, log) for name, model in models.items()}
    extra["sensors"] = [sensor.to_dict() for sensor in sensors]
    # the baseline on dense clouds where there are some: its chamfer assumes the whole hand is seen
    base = "dense" if "dense" in models else next(iter(models))
    if refine_steps and refine_clouds:
        extra["refinement"] = _refinement_column(table, base, models[base], clouds[base][:refine_clouds], joints,
                                                 refine_steps, log)
    if baseline_clouds:
        extra["baseline"] = _baseline_column(table, models[base], clouds[base][:baseline_clouds], joints,
                                             baseline_steps, seed)
    files = table.write(folder, extra)
    figures = _figures(models[base], clouds[base], extra["checkpoints"], training,
                       joints if joints_file else None, folder)
    worst = {}
    for name, predictor in models.items():  # the clouds each model answers worst, for the dashboard
        with torch.inference_mode():
            pred = predictor.predict(clouds[name], fit=False).joints
        worst[f"worst_clouds/{name}"] = (gripper, clouds[name], joints, pred)
    _log_wandb(table, extra, figures, folder, worst)
    for f in files + figures:
        log(f"gripper-cvae: wrote {f}")
    return table


def _load_models(checkpoints: list[str | Path], pose_hypotheses: int = 16, gripper: str | Path | None = None,
                 joints_checkpoint: str | Path | None = None) -> dict[str, Predictor]:
    """Column name (the cloud kind, else the file's stem) -> the model's predictor; all of one gripper.

    An any-frame model answers its joints through ``joints_checkpoint`` or, without one, a root-frame
    model of its cloud kind evaluated beside it, as ``predict --frame any`` does (column
    ``<stem> (joints: <kind>)``)."""
    if not checkpoints:
        raise GripperError("evaluate needs at least one checkpoint (--ckpt_path PATH, one per cloud kind)")
    loaded = [(Path(path), load_model(path, gripper=gripper)) for path in checkpoints]
    joint_model = load_model(joints_checkpoint, gripper=gripper) if joints_checkpoint not in (None, "none") else None
    first = loaded[0][1].gripper
    for path, model in [*loaded, *([(Path(joints_checkpoint), joint_model)] if joint_model is not None else [])]:
        if model.gripper.joint_names != first.joint_names:
            raise GripperError(f"checkpoints are for different grippers: '{model.gripper.name}' and "
                               f"'{first.name}'; evaluate one gripper at a time", file=path)
    root = {} if joints_checkpoint == "none" else \
        {joint_model.hparams.cloud: joint_model} if joint_model is not None else \
        {m.hparams.cloud: m for _, m in reversed(loaded) if not m.reads_any_frame}  # the first of each kind
    models: dict[str, Predictor] = {}
    for path, model in loaded:
        if not model.reads_any_frame:
            name = model.hparams.cloud if model.hparams.cloud not in models else path.stem
            models[name] = Predictor(model)
            continue
        joint_model = root.get(model.hparams.cloud)
        name = path.stem if joint_model is None else f"{path.stem} (joints: {joint_model.hparams.cloud})"
        models[name] = Predictor(model, joint_model=joint_model, pose_hypotheses=pose_hypotheses)
    return models


def _external_joints(path: str | Path, gripper: Gripper, joint_names: list[str] | None, robot_name: str | None,
                     log) -> tuple[torch.Tensor, dict, torch.Tensor | None]:
    """A joint file's ``(M, J)`` radians, clamped, its statistics for ``table.json`` and its hand poses
    ``(M, 4, 4)`` where its layout has them."""
    external = load_joint_set(path, gripper, joint_names=joint_names, robot_name=robot_name)
    if external.out_of_limits:
        per_joint = "; ".join(f"{name}: {count} (up to {excess:.4f} rad)"
                              for name, (count, excess) in external.out_of_limits.items())
        log(f"gripper-cvae: {sum(c for c, _ in external.out_of_limits.values())} joint values outside the URDF "
            f"limits, clamped onto them: {per_joint}; also in table.json")
    layout = {} if external.layout is None else {"layout": external.layout, "poses": external.poses is not None}
    return external.joints, {"name": str(path), **layout, **external.statistics(gripper),
                             "outside_limits": {k: {"count": c, "largest_excess_rad": e}
                                                for k, (c, e) in external.out_of_limits.items()},
                             "limit_rule": "values outside the URDF limits are clamped onto the nearest limit"}, \
        external.poses


def _model_columns(table: Table, name: str, predictor: Predictor, joints: torch.Tensor, sensors: Sequence[Sensor],
                   seed: int, log) -> torch.Tensor:
    """Add the model's columns (all fingers, each finger group, each sensor); returns its clouds."""
    start = time.perf_counter()
    model = predictor.model
    points = held_out_clouds(model.gripper, joints, *model.cloud_spec, seed)
    times = {"time/batch": inference_ms(model, points, table.time_batch, 50),
             "time/batch1": inference_ms(model, points, 1, 200)}
    for group, numbers in score(predictor, points, joints, table.best_of, seed=seed).items():
        table.columns[f"{name}: {group}" if group else name] = {**numbers, **times}
    g = model.gripper
    for i, sensor in enumerate(sensors):
        seen = torch.cat([sensor(p, seeded_generator(seed, EVALUATE, 3, i, j),
                                 g.grasp_region(g.cloud_frames(q)) if sensor.object != "none" else None, g.palm_normal)
                          for j, (p, q) in enumerate(zip(points.split(4096), joints.split(4096)))])
        table.columns[f"{name}, {sensor.label}"] = {**score(predictor, seen, joints, table.best_of, seed=seed)[""],
                                                   **times}
    log(f"gripper-cvae: evaluated {name} on {len(joints)} configurations in {time.perf_counter() - start:.1f} s")
    return points


def _refinement_column(table: Table, name: str, predictor: Predictor, subset: torch.Tensor, joints: torch.Tensor,
                       steps: int, log) -> dict:
    """Add the column of the model's answers on ``subset`` refined by ``steps`` Gauss-Newton steps."""
    start = time.perf_counter()
    refined = torch.cat([predictor.predict(p, refine=steps, fit=False).joints for p in subset.split(500)])
    log(f"gripper-cvae: refined {len(subset)} {name} answers in {time.perf_counter() - start:.1f} s")

    def run(x: torch.Tensor) -> torch.Tensor:
        return predictor.predict(x, refine=steps, fit=False).joints
    table.columns[f"{name} + refinement ({steps} steps, {len(subset)} clouds)"] = {
        **score(predictor, subset, joints[:len(subset)], 1, predictions=refined)[""],
        "time/batch": inference_ms(run, subset, table.time_batch, 3), "time/batch1": inference_ms(run, subset, 1, 20)}
    return {"steps": steps, "clouds": len(subset)}


def _baseline_column(table: Table, predictor: Predictor, subset: torch.Tensor, joints: torch.Tensor, steps: int,
                     seed: int) -> dict:
    """Add the column of :class:`ChamferFit` from mid-range on ``subset``, fitted and timed on one
    thread like every other column (its fit is too slow to repeat for a median: one timed call)."""
    model = predictor.model
    sampler = held_out_sampler(model.gripper, *model.cloud_spec, seed)
    fit = ChamferFit(HandCloud(model.gripper, sampler), steps=steps)
    with threads(1):
        start = time.perf_counter()
        fitted = fit(subset)
        batch_ms = 1e3 * (time.perf_counter() - start) * table.time_batch / len(subset)  # per `time_batch` clouds
        start = time.perf_counter()
        fit(subset[:1])
        single_ms = 1e3 * (time.perf_counter() - start)
    results = score(predictor, subset, joints[:len(subset)], 1, predictions=fitted)
    table.columns[f"chamfer fit ({model.hparams.cloud}, {len(subset)} clouds)"] = {
        **results[""], "time/batch": batch_ms, "time/batch1": single_ms}
    return {"steps": steps, "clouds": len(subset), "lr": fit.lr}


def _figures(predictor: Predictor, points: torch.Tensor, paths: dict[str, str], training: torch.Tensor,
             external: torch.Tensor | None, folder: Path) -> list[Path]:
    """The paper's Figures 3-5 (beta for every checkpoint in ``paths``) and three of ``points``
    with their true and predicted keypoints, as PNG."""
    gripper = predictor.model.gripper
    sets = {"training distribution": training}
    if external is not None:
        sets["evaluated set"] = external
    joints = external if external is not None else training
    with torch.inference_mode():
        pred = predictor.predict(points[:3], fit=False).joints
    figures = {"joint_distribution": plotting.joint_distribution_figure(gripper, sets),
               "workspace": plotting.workspace_figure(gripper, sets),
               "keypoints": plotting.keypoint_figure(gripper, points[:3], gripper.keypoints_of(joints[:3]),
                                                     gripper.keypoints_of(pred), clouds=3)}
    for name, path in paths.items():
        schedule = beta_over_training(path)
        if schedule:
            figures[f"beta_{name}"] = plotting.beta_figure(*schedule)
    return [plotting.save(fig, folder / f"{name}.png") for name, fig in figures.items()]


def beta_over_training(checkpoint: str | Path) -> tuple[list[float], str] | None:
    """beta at every epoch (or step) a checkpoint was trained for, from the BetaSchedule
    state in it, and the unit; ``None`` for checkpoints without one."""
    from ..callbacks import BetaSchedule

    ckpt = read_checkpoint(checkpoint)
    state = next((v for k, v in ckpt.get("callbacks", {}).items() if "BetaSchedule" in k and "settings" in v), None)
    if state is None:
        return None
    schedule = BetaSchedule(**state["settings"])
    length = ckpt["global_step"] if schedule.unit == "step" else ckpt["epoch"]
    return [schedule.value(x) for x in range(length + 1)], schedule.unit


def _log_wandb(table: Table, extra: dict, figures: list[Path], folder: Path, worst: dict) -> None:
    """The table, its numbers and the figures in a W&B run under ``folder`` (offline unless WANDB_MODE
    says), with each model's worst clouds (``worst``: key -> :func:`~gripper_cvae.dashboard.worst_clouds_table`'s
    gripper, clouds, true and predicted joints) as tables of 3D panels."""
    import wandb

    run = wandb.init(project="gripper-cvae", job_type="evaluate", dir=str(folder), config=extra,
                     mode=os.environ.get("WANDB_MODE", "offline"))
    run.log({"table_1": wandb.Table(columns=["metric", *table.columns], data=table.rows()),
             **{key: worst_clouds_table(*answers) for key, answers in worst.items()},
             **{f"{column}/{key}": value for column, numbers in table.columns.items()
                for key, value in numbers.items()},
             **{f"figures/{path.stem}": wandb.Image(str(path)) for path in figures}})
    run.finish()
