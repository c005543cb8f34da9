"""The model zoo, trained across sessions: each shipped model's recipe, its progress, its training.

Usage:
    python benchmarks/zoo.py                  # each recipe: steps done / budget, best validation, shipped figure
    python benchmarks/zoo.py --minutes 140    # train the unfinished recipes in turn for 140 minutes, detached
    python benchmarks/zoo.py --minutes 140 --foreground   # the same in this process (its log on stdout)
    python benchmarks/zoo.py --judge shadow-dense         # judge a finished recipe; ship it if it is better
    (--steps S: at most S steps a recipe this session; --only RECIPE ...: with --minutes, these recipes
    alone; --root DIR: recipes and states under DIR)

A recipe is ``configs/zoo/<gripper>-<kind>[-any-frame].yaml`` (:func:`load_recipe`): the configs
it trains with, gripper, cloud kind, seed, step budget, further fit options, ``frame: any`` for an
any-frame model (``view`` for a view reader) and a ``priority`` (recipes train in its order). While it is unfinished, its
full resumable state (weights, optimiser, loop and data-stream position: Lightning's
``last.ckpt``) lives in ``training/<recipe>/``, committed between sessions, with the best
weights so far (``best-*.ckpt``) and ``sessions.json``, one entry per session (commit, steps,
minutes, CPU, precision). Each session resumes it with ``fit --ckpt_path``; the session stops by
``--session.minutes`` (:class:`~gripper_cvae.callbacks.SessionLimit`), which leaves the budget and
the cosine schedule alone, and a resumed run draws what an uninterrupted one would (tested).
Training runs on one thread (``OMP_NUM_THREADS=1``) at the precision this CPU is fastest at:
bf16 autocast with AVX512-BF16 or AMX, else float32.

When a recipe reaches its budget, :func:`judge` scores its best weights and the shipped model
on held-out clouds of the training sampler and of area-uniform points
(:func:`gripper_cvae.data.held_out.held_out_clouds`, as ``benchmarks/cloud_spread.py`` does); if
both errors are lower it replaces ``grippers/<gripper>/pretrained/<kind>.ckpt`` (weights only,
with its sessions under ``gripper_cvae.zoo``, and the zoo records of the models that file held before
under ``earlier``, so that their recipes stay done) and deletes its ``training/`` folder; else its
record (steps, sessions, both models' figures) goes to ``training/<recipe>/judged.json``, so that it
stays done, and its checkpoints are deleted, but for one another recipe starts from. An any-frame
recipe is judged by the pose's mean rotation error: the network's own answer (16 hypotheses) on
held-out clouds of its own sensor and on complete clouds in a random camera's frame, and the answer a
user gets from a camera's view (ranked by what the camera sees, refined:
:data:`~gripper_cvae.evaluation.pose_table.VIEW_PREDICTOR`, the shipped root-frame model reading the
joints) on a quarter as many views ray-cast from the meshes
(:func:`~gripper_cvae.evaluation.pose_table.raycast_clouds`, as another renderer makes them), and for
a model with a hand mask on as many ray-cast scenes (a grasped object, a table) after scene
preparation (:data:`~gripper_cvae.evaluation.pose_table.RAYCAST_SCENE`): all lower, it ships. The
views are refined because the mask and the view term act through the refinement: a mask that keeps
fewer hand points can lower the network's own error and raise the refined one. Both models answer
the same clouds, those both accept (a model trained without tables refuses scenes that are mostly
table; how many each refused is printed). A view reader (``frame: view``, shipped as ``<kind>-view.ckpt``:
the root-frame model that reads the joints of a camera's view) is judged by the joints' error of views
answered as a user's are, the shipped any-frame model's pose refined, each model reading the joints: on
a quarter as many ray-cast views and as many views of the project's pinhole sensor, beside the shipped
view reader or, before there is one, the root-frame model that reads views today (:func:`baseline`).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ROOT / "configs" / "zoo"
TRAINING = ROOT / "training"
LOG = ROOT / "outputs" / "zoo.log"


def use_root(root: Path) -> None:
    """Read recipes from ``root/configs/zoo`` and keep states in ``root/training`` (``--root``)."""
    global ROOT, RECIPES, TRAINING, LOG
    ROOT = root.resolve()
    RECIPES, TRAINING, LOG = ROOT / "configs" / "zoo", ROOT / "training", ROOT / "outputs" / "zoo.log"


@dataclass
class Recipe:
    """One shipped model's training: ``configs/zoo/<name>.yaml``."""

    name: str
    configs: list[str]
    gripper: str
    cloud: str
    seed: int
    max_steps: int
    options: dict[str, object] = field(default_factory=dict)
    """Further ``fit`` options, ``{"model.lr": 0.001}`` -> ``--model.lr 0.001``."""
    frame: str = "root"
    """``any`` for an any-frame model (shipped as ``<kind>-any-frame.ckpt``), ``view`` for a view reader (a
    root-frame model that reads a camera's views, shipped as ``<kind>-view.ckpt``)."""
    priority: int = 100
    """Recipes train in this order (then by name): the hands grasp datasets use most first."""

    @property
    def folder(self) -> Path:
        return TRAINING / self.name

    @property
    def last(self) -> Path:
        return self.folder / "last.ckpt"

    @property
    def judged(self) -> Path:
        """The record of a finished recipe that did not ship (:func:`_retire`)."""
        return self.folder / "judged.json"

    @property
    def shipped(self) -> Path:
        from gripper_cvae.gripper.registry import find
        from gripper_cvae.model.pretrained import ANY_FRAME, VIEW_READER

        suffix = {"root": "", "any": ANY_FRAME, "view": VIEW_READER}[self.frame]
        return find(self.gripper) / "pretrained" / f"{self.cloud}{suffix}.ckpt"


def load_recipe(path: Path) -> Recipe:
    """Read and check a recipe; a ``SystemExit`` naming the file and field for a bad one."""
    data = yaml.safe_load(path.read_text())
    expected = {"configs": list, "gripper": str, "cloud": str, "seed": int, "max_steps": int, "options": dict,
                 "frame": str, "priority": int}
    optional = {"options", "frame", "priority"}
    if not isinstance(data, dict) or set(data) - set(expected) or set(expected) - optional - set(data):
        sys.exit(f"{path}: a recipe has the fields {sorted(expected)} ({', '.join(sorted(optional))} optional), got "
                 f"{sorted(data) if isinstance(data, dict) else data!r}")
    if data.get("frame", "root") not in ("root", "any", "view"):
        sys.exit(f"{path}, field 'frame': expected root, any or view, got {data['frame']!r}")
    for key, kind in expected.items():
        if key in data and not isinstance(data[key], kind):
            sys.exit(f"{path}, field '{key}': expected {kind.__name__}, got {data[key]!r}")
    for config in data["configs"]:
        if not (ROOT / config).is_file():
            sys.exit(f"{path}, field 'configs': no file {config} in the repository")
    if not path.stem.startswith(f"{data['gripper']}-{data['cloud']}"):
        sys.exit(f"{path}: a recipe is named <gripper>-<kind>[-...].yaml after its gripper and cloud kind")
    return Recipe(name=path.stem, **data)


def recipes() -> list[Recipe]:
    """Every recipe, in the order ``--minutes`` trains them in: by priority, then name."""
    return sorted((load_recipe(p) for p in RECIPES.glob("*.yaml")), key=lambda r: (r.priority, r.name))


def precision() -> str:
    """The precision this CPU trains fastest at (:func:`gripper_cvae.precision.fastest_precision`)."""
    from gripper_cvae.precision import fastest_precision

    return fastest_precision("cpu")[0]


def progress(recipe: Recipe) -> tuple[int, float | None]:
    """Steps done and the best validation ``val/joint_rad`` so far (``None`` before one); a recipe whose
    training state is gone because it shipped (:func:`shipped_steps`) counts its budget as done."""
    from gripper_cvae.checkpoints import read_checkpoint

    if not recipe.last.is_file():
        if recipe.judged.is_file():  # judged, not shipped: done
            record = json.loads(recipe.judged.read_text())
            return int(record["steps"]), record.get("best")
        return shipped_steps(recipe), None
    ckpt = read_checkpoint(recipe.last)
    return int(ckpt["global_step"]), best_score(ckpt)


def shipped_steps(recipe: Recipe) -> int:
    """The steps the shipped model records having trained under this recipe (``gripper_cvae.zoo``), else 0:
    the recipe that shipped it, or one that shipped there before it and was replaced (``earlier``), such
    as the run a continuation recipe started from."""
    from gripper_cvae.checkpoints import read_checkpoint

    if not recipe.shipped.is_file():
        return 0
    record = read_checkpoint(recipe.shipped).get("gripper_cvae", {}).get("zoo", {})
    for entry in [record, *record.get("earlier", [])]:
        if entry.get("recipe") == recipe.name:
            return int(entry.get("steps", 0))
    return 0


def best_score(ckpt: dict) -> float | None:
    """The monitored checkpoint's best ``val/joint_rad`` recorded in a checkpoint's callback states."""
    for key, state in ckpt.get("callbacks", {}).items():
        if key.startswith("ModelCheckpoint") and state.get("best_model_score") is not None:
            return float(state["best_model_score"])
    return None


def best_path(recipe: Recipe) -> Path:
    """The recipe's best weights: the monitored checkpoint its ``last.ckpt`` names, if it is there."""
    from gripper_cvae.checkpoints import read_checkpoint

    for key, state in read_checkpoint(recipe.last).get("callbacks", {}).items():
        recorded = state.get("best_model_path") if key.startswith("ModelCheckpoint") else None
        if recorded and (recipe.folder / Path(recorded).name).is_file():  # by name: the checkout may have moved
            return recipe.folder / Path(recorded).name
    sys.exit(f"zoo: {recipe.name}: its last.ckpt names no best checkpoint in {recipe.folder}")


def fit_command(recipe: Recipe, minutes: float, steps: int = 0) -> list[str]:
    """``gripper-cvae fit`` of ``recipe`` for at most ``minutes`` (and ``steps``, 0: any), resuming its
    ``last.ckpt``."""
    args = [sys.executable, "-m", "gripper_cvae", "fit"]
    for config in recipe.configs:
        args += ["--config", str(ROOT / config)]
    args += ["--gripper", recipe.gripper, "--data.cloud", recipe.cloud, "--seed_everything", str(recipe.seed),
             "--trainer.max_steps", str(recipe.max_steps), "--trainer.max_time", "null",
             "--trainer.precision", precision(),  # its log gets a progress line every 500 steps
             "--session.minutes", f"{minutes:.2f}", "--session.steps", str(steps), "--save_every_minutes", "3",
             # relative, as every session has written them (Lightning compares the recorded folder as text)
             "--last.dirpath", str(recipe.folder.relative_to(ROOT)),
             "--checkpoint.dirpath", str(recipe.folder.relative_to(ROOT)),
             "--checkpoint.save_weights_only", "true"]
    for key, value in recipe.options.items():
        args += [f"--{key}", json.dumps(value) if not isinstance(value, str) else value]
    if recipe.last.is_file():
        args += ["--ckpt_path", str(recipe.last.relative_to(ROOT))]
    return args


def train(recipe: Recipe, minutes: float, steps: int = 0) -> None:
    """One session of ``recipe``: at most ``minutes`` (and ``steps``), on one thread; its entry in ``sessions.json``."""
    from gripper_cvae.outputs import staged
    from gripper_cvae.provenance import code_version

    before, _ = progress(recipe)
    code, started = code_version(), time.strftime("%Y-%m-%d %H:%M")  # the code that trains, not the code at the end
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "WANDB_MODE": "offline"}
    command = fit_command(recipe, minutes, steps)
    print(f"zoo: {recipe.name}: from step {before} of {recipe.max_steps}, {minutes:.0f} minutes: "
          f"{' '.join(command[2:])}", flush=True)
    start = time.monotonic()
    subprocess.run(command, env=env, cwd=ROOT, check=False)
    after, best = progress(recipe)
    sessions = recipe.folder / "sessions.json"
    history = json.loads(sessions.read_text()) if sessions.is_file() else []
    history.append({"date": started, "commit": code["commit"], "modified": code["modified"],
                    "steps": [before, after], "minutes": round((time.monotonic() - start) / 60, 1),
                    "cpu": _cpu(), "precision": precision(), "threads": 1})
    with staged([sessions], log=lambda *_: None) as (partial,):
        partial.write_text(json.dumps(history, indent=1))
    print(f"zoo: {recipe.name}: step {after} of {recipe.max_steps}, best val/joint_rad {best}", flush=True)


def _cpu() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines() if Path("/proc/cpuinfo").is_file() else []:
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def judge(recipe: Recipe, held_out: int = 2000) -> bool:
    """Score a finished recipe's best weights beside the model it would replace; ship them if every
    error is lower (module docstring). Returns whether it shipped."""
    from gripper_cvae.model.cvae import load_model

    best, before = best_path(recipe), baseline(recipe)
    paths = {"trained": best, **({"shipped": before} if before is not None else {})}
    models = {name: load_model(path) for name, path in paths.items()}
    score = {"root": _root_frame_scores, "any": _any_frame_scores, "view": _view_reader_scores}[recipe.frame]
    names, rows = score(recipe, models, held_out, best)
    rows.setdefault("shipped", tuple(float("inf") for _ in names))  # nothing shipped: any figure is better
    for name, path in paths.items():
        print(f"zoo: {recipe.name} {name} ({path}): " + ", ".join(f"{n} {v:.4f}" for n, v in zip(names, rows[name])),
              flush=True)
    figures = dict(zip(names, rows["trained"]))
    if all(t < s for t, s in zip(rows["trained"], rows["shipped"])):
        return _ship(recipe, best, figures)
    _retire(recipe, figures, dict(zip(names, rows["shipped"])))
    return False


def baseline(recipe: Recipe) -> Path | None:
    """The model a finished recipe must beat: its shipped file; for a view reader that ships none yet, the
    root-frame model that reads a camera's views today (:func:`~gripper_cvae.model.pretrained.shipped_joint_model`)."""
    from gripper_cvae.model.pretrained import shipped_joint_model

    if recipe.shipped.is_file():
        return recipe.shipped
    return shipped_joint_model(recipe.gripper, recipe.cloud, "origin") if recipe.frame == "view" else None


def _root_frame_scores(recipe: Recipe, models: dict, held_out: int, best: Path) -> tuple[tuple[str, ...], dict]:
    """The joints' error on the training sampler's clouds and on area-uniform points."""
    from gripper_cvae.data.held_out import held_out_clouds, held_out_joints
    from gripper_cvae.evaluation.table import score
    from gripper_cvae.inference.predictor import Predictor

    names, spreads = ("evenly_spread_rad", "area_uniform_rad"), (0.0, 1.0)
    rows = {}
    for name, model in models.items():
        joints = held_out_joints(model.gripper, held_out)
        rows[name] = tuple(score(Predictor(model), held_out_clouds(model.gripper, joints, *model.cloud_spec, 0, u),
                                 joints, best_of=1)[""]["joint/rad"] for u in spreads)
    return names, rows


def _any_frame_scores(recipe: Recipe, models: dict, held_out: int, best: Path) -> tuple[tuple[str, ...], dict]:
    """The pose's rotation error: the network's own answer on its sensor's and on complete clouds, and
    refined ray-cast views (and scenes, for a model with a hand mask) answered as a user's are."""
    import torch

    from gripper_cvae.checkpoints import read_checkpoint
    from gripper_cvae.data.cloud_files import model_clouds
    from gripper_cvae.data.sensor import Sensor
    from gripper_cvae.evaluation.pose_table import (RAYCAST_SCENE, VIEW_PREDICTOR, VIEW_REFINE_STEPS, posed_clouds,
                                                    raycast_clouds, score_poses)
    from gripper_cvae.inference.predictor import Predictor
    from gripper_cvae.model.cvae import load_model
    from gripper_cvae.model.pretrained import shipped_joint_model

    sensor = Sensor(**read_checkpoint(best)["datamodule_hyper_parameters"]["sensor"])  # the sensor it trained on
    names = ("sensor_rotation_deg", "complete_rotation_deg", "raycast_refined_rotation_deg")
    shipped_joints = shipped_joint_model(recipe.gripper, recipe.cloud, VIEW_PREDICTOR["viewpoint"])
    joint_model = load_model(shipped_joints) if shipped_joints else None  # reads the refined views' joints
    # the same clouds for both, made once; both models answer the clouds that both accept (a model
    # trained without tables refuses a scene that holds much table), and the count each refused is
    # printed; where no cloud is accepted by both, a model that accepts them all is scored on them all,
    # and one that refused any scores infinity there
    sampling = Predictor(models["trained"])
    clouds = [posed_clouds(sampling, case, held_out) for case in (sensor, Sensor(camera=True))]
    # views ray-cast from the meshes, as another renderer makes them, resampled to the model's size
    # as the predictor would: a quarter as many (each costs a render)
    gripper = models["trained"].gripper
    views = [raycast_clouds(gripper, max(1, held_out // 4))]
    if getattr(models["trained"].hparams, "segment", False):  # a hand mask: ray-cast scenes too, prepared
        names += ("raycast_scene_refined_rotation_deg",)
        scenes = raycast_clouds(gripper, max(1, held_out // 4), scene=True)
        views.append({**scenes, "points": [RAYCAST_SCENE(c).points for c in scenes["points"]]})
    for view in views:
        points = model_clouds(view["points"], models["trained"].hparams.num_points)[0]
        clouds.append({"points": points, "joints": view["joints"], "pose": view["pose"],
                       "hand": torch.ones(points.shape[:2], dtype=torch.bool)})
    accepted = [{who: Predictor(m).training_range().accepts(c["points"], frame=False) for who, m in models.items()}
                for c in clouds]
    both_accept = [torch.stack(list(a.values())).all(0) for a in accepted]
    for name, a, both in zip(names, accepted, both_accept):
        refused = ", ".join(f"{who} {int((~ok).sum())}" for who, ok in a.items())
        print(f"zoo: {recipe.name}: {name}: {int(both.sum())} of {len(both)} clouds scored (refused: {refused})",
              flush=True)
    rows = {}
    for name, model in models.items():
        # the network's own answer on the sensor's and the complete clouds; the views answered as a
        # camera's cloud is (docs/inference.md, section 7): ranked by what the camera sees, refined
        answers = [(Predictor(model, pose_hypotheses=16), 0)] * 2 \
            + [(Predictor(model, joint_model=joint_model, **VIEW_PREDICTOR), VIEW_REFINE_STEPS)] * len(views)
        scores = []
        for c, a, both, (predictor, steps) in zip(clouds, accepted, both_accept, answers):
            kept = both if both.any() else a[name] if a[name].all() else None
            scores.append(float("inf") if kept is None else score_poses(
                lambda x, p=predictor, n=steps: p.predict(x, refine=n, fit=False),
                predictor, {k: v[kept] for k, v in c.items()}, batch_size=100)["pose/rotation_deg"])
        rows[name] = tuple(scores)
    return names, rows


def _view_reader_scores(recipe: Recipe, models: dict, held_out: int, best: Path) -> tuple[tuple[str, ...], dict]:
    """The joints' error of camera views answered as a user's are (the shipped any-frame model's pose, ranked
    by what the camera sees, refined), each model reading the joints: a quarter of ``held_out`` views
    ray-cast from the meshes and as many of the project's pinhole sensor."""
    from gripper_cvae.data.cloud_files import model_clouds
    from gripper_cvae.evaluation.pose_table import (PINHOLE_VIEW, VIEW_PREDICTOR, VIEW_REFINE_STEPS, posed_clouds,
                                                    raycast_clouds, score_poses)
    from gripper_cvae.inference.predictor import Predictor
    from gripper_cvae.model.cvae import load_model
    from gripper_cvae.model.pretrained import pretrained_checkpoint

    any_frame = load_model(pretrained_checkpoint(recipe.gripper, recipe.cloud, "any"))
    n = max(1, held_out // 4)
    rays = raycast_clouds(any_frame.gripper, n)
    clouds = [{**rays, "points": model_clouds(rays["points"], any_frame.hparams.num_points)[0]},
              posed_clouds(Predictor(any_frame), PINHOLE_VIEW, n)]
    names, rows = ("raycast_refined_joint_rad", "sensor_refined_joint_rad"), {}
    for name, model in models.items():
        predictor = Predictor(any_frame, joint_model=model, **VIEW_PREDICTOR)
        rows[name] = tuple(score_poses(lambda x: predictor.predict(x, refine=VIEW_REFINE_STEPS, fit=False), predictor,
                                       {k: c[k] for k in ("points", "joints", "pose")}, batch_size=100)["joint/rad"]
                           for c in clouds)
    return names, rows


def _ship(recipe: Recipe, best: Path, figures: dict) -> bool:
    """Replace the shipped model by ``best`` (weights only, its sessions and ``figures`` recorded) and
    delete the recipe's folder."""
    import torch

    from gripper_cvae.checkpoints import for_inference, read_checkpoint
    from gripper_cvae.outputs import staged

    sessions = json.loads((recipe.folder / "sessions.json").read_text())
    # the zoo models this file held before, newest last: their recipes stay done once replaced
    before = read_checkpoint(recipe.shipped).get("gripper_cvae", {}).get("zoo", {}) if recipe.shipped.is_file() else {}
    earlier = [*before.get("earlier", []), *([{k: v for k, v in before.items() if k != "earlier"}] if before else [])]
    with staged([recipe.shipped]) as (partial,):
        for_inference(best, partial)
        ckpt = read_checkpoint(partial)
        ckpt["gripper_cvae"]["zoo"] = {"recipe": recipe.name, "steps": recipe.max_steps, "sessions": sessions,
                                       "cpu_hours": round(sum(s["minutes"] for s in sessions) / 60, 2),
                                       "figures": figures, "earlier": earlier}
        torch.save(ckpt, partial)
    _own(recipe)
    shutil.rmtree(recipe.folder)
    print(f"zoo: shipped {recipe.shipped}; deleted {recipe.folder}")
    return True


def _retire(recipe: Recipe, figures: dict, shipped: dict) -> None:
    """A finished recipe that is not better than the shipped model: its record (steps, sessions, both
    models' figures) in ``judged.json``, so that it stays done, and its checkpoints deleted, but for
    one that a recipe starts from (``options``)."""
    from gripper_cvae.outputs import staged

    _own(recipe)
    sessions = recipe.folder / "sessions.json"
    steps, best = progress(recipe)  # from last.ckpt, read once
    record = {"judged": time.strftime("%Y-%m-%d %H:%M"), "steps": steps, "best": best, "figures": figures,
              "shipped_figures": shipped, "sessions": json.loads(sessions.read_text()) if sessions.is_file() else []}
    with staged([recipe.judged], log=lambda *_: None) as (partial,):
        partial.write_text(json.dumps(record, indent=1))
    needed = {(ROOT / str(v)).resolve() for r in recipes() for v in r.options.values()}
    for ckpt in recipe.folder.glob("*.ckpt"):
        if ckpt.resolve() not in needed:
            ckpt.unlink()
    sessions.unlink(missing_ok=True)
    print(f"zoo: {recipe.name}: not better than the shipped model; its record is {recipe.judged}, its checkpoints "
          "deleted")


def _own(recipe: Recipe) -> None:
    """Refuse to delete in a folder the zoo does not own."""
    if recipe.folder.resolve().parent != TRAINING.resolve():
        sys.exit(f"zoo: refusing to delete in {recipe.folder}: not a folder of {TRAINING}")


def report() -> None:
    print("| recipe | steps | best val/joint_rad | shipped val/joint_rad | state |")
    print("| --- | --- | --- | --- | --- |")
    from gripper_cvae.checkpoints import read_checkpoint

    for recipe in recipes():
        steps, best = progress(recipe)
        shipped = best_score(read_checkpoint(recipe.shipped)) if recipe.shipped.is_file() else None
        state = recipe.last.relative_to(ROOT) if recipe.last.is_file() else \
            f"judged, not shipped: {recipe.judged.relative_to(ROOT)}" if recipe.judged.is_file() else \
            f"shipped: {recipe.shipped.relative_to(ROOT)}" if steps >= recipe.max_steps else "not started"
        print(f"| {recipe.name} | {steps} / {recipe.max_steps} | {_fmt(best)} | {_fmt(shipped)} | {state} |")


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.4f}"


def chosen(only: list[str] | None) -> list[Recipe]:
    """The recipes ``--minutes`` trains, in their order: all, or those named in ``only``; a ``SystemExit``
    naming any name that is no recipe."""
    every = recipes()
    unknown = sorted(set(only or ()) - {r.name for r in every})
    if unknown:
        sys.exit(f"--only: no recipe {', '.join(unknown)} in {RECIPES} (recipes: {', '.join(r.name for r in every)})")
    return [r for r in every if only is None or r.name in only]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, help="train the unfinished recipes in turn for this long")
    parser.add_argument("--foreground", action="store_true", help="with --minutes: train in this process")
    parser.add_argument("--judge", metavar="RECIPE", help="judge a finished recipe and ship it if it is better")
    parser.add_argument("--steps", type=int, default=0, help="with --minutes: at most this many steps a recipe")
    parser.add_argument("--only", nargs="+", metavar="RECIPE", default=None,
                        help="with --minutes: train (and judge) these recipes alone, in their order")
    parser.add_argument("--held-out", type=int, default=2000, help="clouds a finished recipe is judged on")
    parser.add_argument("--root", type=Path, default=ROOT,
                        help="the folder holding configs/zoo/ and training/ (default: this repository)")
    args = parser.parse_args()
    use_root(args.root)
    if args.judge:
        judge(next((r for r in recipes() if r.name == args.judge), None) or sys.exit(f"no recipe {args.judge}"),
              args.held_out)
        return
    if args.minutes is None:
        report()
        return
    turn = chosen(args.only)  # before detaching: a wrong name is the caller's to see
    if not args.foreground:  # detached: it outlives this shell; its log in outputs/zoo.log
        LOG.parent.mkdir(parents=True, exist_ok=True)
        with LOG.open("a") as log:
            child = subprocess.Popen([sys.executable, __file__, "--minutes", str(args.minutes), "--foreground",
                                      "--steps", str(args.steps), "--root", str(ROOT), "--held-out",
                                      str(args.held_out), *(["--only", *args.only] if args.only else [])],
                                     stdout=log, stderr=subprocess.STDOUT, start_new_session=True, cwd=ROOT)
        print(f"zoo: training in the background (pid {child.pid}, {args.minutes:g} minutes); log: {LOG}")
        return
    deadline = time.monotonic() + 60 * args.minutes
    # stopped (kill -- -PGID: the fit has the signal too and ends after its step; its last.ckpt is then
    # its newest periodic save, --save_every_minutes): wait for it, record its session in sessions.json
    # (from that checkpoint's step), and start nothing more
    stopped = []
    signal.signal(signal.SIGTERM, lambda *_: stopped.append(True))
    for recipe in turn:
        steps, _ = progress(recipe)
        left = (deadline - time.monotonic()) / 60
        if steps >= recipe.max_steps or left <= 0:
            continue
        train(recipe, left, args.steps)  # then the stop's validation and save: seconds
        if stopped:
            print("zoo: stopped; the session is recorded", flush=True)
            return
        if progress(recipe)[0] >= recipe.max_steps:
            judge(recipe, args.held_out)


if __name__ == "__main__":
    main()
