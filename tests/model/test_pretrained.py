"""The shipped models still score what their model cards say, cell by cell, on the same held-out sets.

The figures are read from the documents themselves, so a retrained model, a changed metric or
a changed sampler fails here until the documents are remeasured with their commands. Each cell
is held within ``tests.docs.RELATIVE`` of its value (other CPUs round otherwise), or half a unit of its
last printed digit where that is more (a 0.008 printed is anything from 0.0075 to 0.0085).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from gripper_cvae.data.held_out import held_out_clouds, held_out_joints
from gripper_cvae.evaluation.table import score
from gripper_cvae.gripper.registry import discover
from gripper_cvae.inference.predictor import Predictor
from gripper_cvae.model.cvae import load_model
from gripper_cvae.evaluation.pose_table import CASES, posed_clouds, score_poses
from gripper_cvae.model.pretrained import (pretrained_checkpoint, pretrained_checkpoints, shipped_joint_model,
                                          shipped_role)

from tests.docs import DOCS, documented, markdown_table


def z0_scores(path: Path, n: int) -> dict[str, float]:
    """The z = 0 answers' metrics on ``n`` held-out configurations (``joint/rad``, ``cartesian/mm``,
    ``joint/batchmin_rad``, ...), as ``evaluate`` and ``benchmarks/all_grippers.py`` compute them."""
    model = load_model(path)
    joints = held_out_joints(model.gripper, n)
    points = held_out_clouds(model.gripper, joints, *model.cloud_spec)
    return score(Predictor(model), points, joints, best_of=1)[""]


def test_every_built_in_gripper_ships_a_dense_model_under_3_mb():
    for name in discover():
        path = pretrained_checkpoint(name, "dense")
        assert path.stat().st_size < 3e6, (name, path.stat().st_size)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(discover()))
def test_shipped_dense_models_score_their_figure_in_the_all_grippers_table(name):
    """docs/grippers.md: `python benchmarks/all_grippers.py` (1,000 held-out configurations)."""
    row = next(r for r in markdown_table(DOCS / "grippers.md", "gripper") if r["gripper"] == name)
    numbers = z0_scores(pretrained_checkpoint(name, "dense"), 1000)
    assert numbers["joint/rad"] == documented(row["joint error (rad)"])
    assert numbers["cartesian/mm"] == documented(row["Cartesian error (mm)"])
    assert numbers["cartesian/pct"] == documented(row["Cartesian (% of reach)"])


ROOT_FRAME = [k for k in pretrained_checkpoints("allegro") if shipped_role(k) == "root"]
ANY = [k for k in pretrained_checkpoints("allegro") if shipped_role(k) == "any"]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ROOT_FRAME)
def test_shipped_allegro_models_score_their_table_one_figure(kind):
    """docs/pretrained.md: `gripper-cvae evaluate` (5,000 held-out configurations)."""
    rows = {r["Metric"]: r[kind] for r in markdown_table(DOCS / "pretrained.md", "Metric")}
    numbers = z0_scores(pretrained_checkpoint("allegro", kind), 5000)
    for key, metric in (("joint/rad", "Mean joint error (rad)"),
                        ("joint/batchmin_rad", "Mean of lowest joint error per batch of 100, the paper's (rad)"),
                        ("cartesian/mm", "Mean Cartesian error, moving keypoints (mm)"),
                        ("cartesian/batchmin_mm", "Mean of lowest Cartesian error per batch of 100, the paper's (mm)")):
        assert numbers[key] == documented(rows[metric]), metric


def any_frame_predictor(name: str, **options) -> Predictor:
    """The shipped any-frame model ``name``, its joints from the shipped root-frame model of its cloud kind
    (for ``viewpoint="origin"`` its view reader), as ``predict --frame any`` and ``evaluate`` pair them."""
    model = load_model(pretrained_checkpoints("allegro")[name])
    joints = shipped_joint_model("allegro", model.hparams.cloud, options.get("viewpoint", "none"))
    return Predictor(model, joint_model=load_model(joints), **options)


@pytest.mark.slow
@pytest.mark.parametrize("name", ANY)
def test_shipped_any_frame_models_score_their_figures(name):
    """docs/pretrained.md: the any-frame table of `gripper-cvae evaluate` (5,000 clouds per case, the
    refinement on the first 500)."""
    predictor = any_frame_predictor(name)
    column = f"{name} (joints: {predictor.model.hparams.cloud}), complete, random frame"
    rows = {r["Metric"]: r[column] for r in markdown_table(DOCS / "pretrained.md", "Metric", column)}
    refined = {r["Metric"]: r[f"{column} + refinement (8 steps)"]
               for r in markdown_table(DOCS / "pretrained.md", "Metric", column)}
    clouds = posed_clouds(predictor, CASES["complete, random frame"], 5000)
    first = {k: v[:500] for k, v in clouds.items()}  # evaluate refines the first 500
    for cells, run, case in ((rows, predictor.predict, clouds),
                             (refined, lambda x: predictor.predict(x, refine=8), first)):
        numbers = score_poses(run, predictor, case)
        assert numbers["joint/rad"] == documented(cells["Mean joint error (rad)"])
        assert numbers["pose/rotation_deg"] == documented(cells["Rotation error (degrees)"])


@pytest.mark.parametrize("name", ANY)
def test_pose_hypotheses_and_a_root_frame_model_mend_the_any_frame_answers(name):
    """Measured on these 500 clouds (the model shipped since 2026-12-22): the any-frame model alone,
    one pose: 91.4% within 10 degrees, 6.59 degrees, 0.172 rad; with 16 pose hypotheses and the dense
    model's joints: 98.8%, 2.02 degrees, 0.095 rad (docs/inference.md, section 5, has the same on
    `evaluate`'s clouds for the model shipped before)."""
    predictor = any_frame_predictor(name)
    clouds = posed_clouds(predictor, CASES["complete, random frame"], 500)
    alone = Predictor(predictor.model, pose_hypotheses=1)
    before = score_poses(alone.predict, alone, clouds)
    after = score_poses(predictor.predict, predictor, clouds)
    assert after["pose/converged_pct"] >= before["pose/converged_pct"] + 3
    assert after["pose/rotation_deg"] <= 0.6 * before["pose/rotation_deg"]
    assert after["joint/rad"] <= 0.7 * before["joint/rad"]


@pytest.mark.slow
def test_the_shipped_any_frame_pair_scores_its_ray_cast_one_view_figures():
    """docs/inference.md, section 7: `python benchmarks/one_view.py --renderer raycast`'s row for views of
    the hand alone, 16 hypotheses ranked by the viewpoint, the 4 best refined by 8 steps (200 views)."""
    from gripper_cvae.evaluation.pose_table import raycast_clouds

    row = next(r for r in markdown_table(DOCS / "inference.md", "ray-cast case")
               if r["ray-cast case"] == "ray-cast view, 1 mm range noise" and r["viewpoint"] == "origin"
               and r["K"] == "16" and r["refined"] == "4")
    predictor = any_frame_predictor("dense-any-frame", pose_hypotheses=16, viewpoint="origin", refine_hypotheses=4)
    clouds = raycast_clouds(predictor.model.gripper, 200)
    numbers = score_poses(lambda x: predictor.predict(x, refine=8, fit=False), predictor, clouds, batch_size=1)
    assert numbers["joint/rad"] == documented(row["joints (rad)"])
    assert numbers["pose/rotation_deg"] == documented(row["rotation (deg)"])
    assert numbers["pose/translation_mm"] == documented(row["translation (mm)"])
    assert numbers["pose/converged_pct"] == documented(row["within 10 deg"])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["shadow", "leap"])
def test_the_shadow_and_leap_any_frame_pairs_score_their_one_view_figures(name):
    """docs/pretrained.md, each hand's any-frame section: `python benchmarks/one_view.py --gripper NAME
    --clouds 200 --k 16 --keep 4 --viewpoints origin --cases alone`'s row for the sensor's pinhole views
    (16 hypotheses ranked by the viewpoint, the 4 best refined by 8 steps)."""
    from benchmarks.one_view import CASES as VIEW_CASES

    heading = {"shadow": "## The Shadow any-frame model", "leap": "## The LEAP any-frame model"}[name]
    row = next(r for r in markdown_table(DOCS / "pretrained.md", "case", section=heading)
               if r["case"] == "pinhole view, 1 mm range noise")
    assert (row["viewpoint"], row["K"], row["refined"]) == ("origin", "16", "4")
    any_frame = load_model(pretrained_checkpoint(name, "dense", "any"))
    predictor = Predictor(any_frame, joint_model=load_model(shipped_joint_model(name, "dense", "origin")),
                          pose_hypotheses=16, viewpoint="origin", refine_hypotheses=4)
    clouds = posed_clouds(Predictor(any_frame), VIEW_CASES["pinhole view, 1 mm range noise"][0], 200)
    numbers = score_poses(lambda x: predictor.predict(x, refine=8, fit=False), predictor, clouds, batch_size=100)
    assert numbers["joint/rad"] == documented(row["joints (rad)"])
    assert numbers["pose/rotation_deg"] == documented(row["rotation (deg)"])
    assert numbers["pose/translation_mm"] == documented(row["translation (mm)"])
    assert numbers["pose/converged_pct"] == documented(row["within 10 deg"])
