"""One camera view, answered with pose and joints: a shipped any-frame pair (the Allegro's by default) on one view.

Usage: python benchmarks/one_view.py [--clouds 500] [--k 16 64] [--keep 1] [--viewpoints none origin]
[--refine-steps 8] [--renderer sensor|raycast] [--gripper allegro] [--cases alone scene]
[--oversample 1] [--pixel-mm 4] [--occlusion zbuffer|mesh] [--remove nothing|object|foreign] [--pick-after 3]
[--refine-points 256 512]
[--any-frame CKPT]

For each case (a pinhole camera's view of the hand alone, 1 mm range noise at 0.5 m growing with
the square of the depth; the same with a grasped object and a table 0.6 m wide holding twice the
hand's points) it draws ``--clouds`` held-out clouds from the project's sensor (the camera
0.3-0.7 m from the hand, its direction uniform on the sphere; the evaluation stream), answers
each with the shipped any-frame pair of ``--gripper`` (``dense-any-frame.ckpt``, its joints by ``dense.ckpt``,
or with ``viewpoint origin`` by the view reader ``dense-view.ckpt`` where the gripper ships one:
:func:`~gripper_cvae.model.pretrained.shipped_joint_model`)
ranking ``K`` pose hypotheses by the chamfer to the whole hand (``viewpoint none``, the default)
and by what the camera at the origin would see (``viewpoint origin``:
:class:`~gripper_cvae.inference.viewpoint.ViewScore`), refined by ``--refine-steps`` Gauss-Newton
steps (``--keep m`` > 1: the ``m`` best-ranked hypotheses each refined, the best then kept:
``Predictor(refine_hypotheses=m)``; ``--pick-after s``: all ``m`` refined for the first ``s`` steps, the
best of them alone for the rest, ``Predictor(pick_after=s)``, shown as ``m, 1 after s``; ``--refine-points n``:
the refinement fits ``n`` of each view's points, ``Predictor(refine_points=n)``, shown as ``m, n points``); the table case through scene preparation (the plane at 5 mm,
``ScenePreparation(plane_mm=5)``). It prints the mean joint error (rad), rotation (degrees),
translation (mm), the share within 10 degrees and the milliseconds per view at batch 1, one thread
(the median over the first 20 views of each one's median of three calls).

``--renderer raycast`` makes the views another way: a 320 x 240 pinhole depth camera (60 degrees
across) ray-casting the gripper's meshes (:class:`~gripper_cvae.data.depth_camera.DepthCamera`), one
point per pixel that hits, at the same held-out configurations' distribution, the same camera
placement (0.3-0.7 m, any direction, rolled) and range noise; in the scene case a grasped object
mesh and a 0.6 m table slab under the hand, prepared by
:data:`~gripper_cvae.evaluation.pose_table.RAYCAST_SCENE` (a 3 mm voxel grid, as such a view holds
tens of thousands of points, and the plane at 8 mm, as the far table's range noise is larger). Each cloud is then the model's size by the
predictor's own rule (farthest-point samples). ``--remove object`` (or ``foreign``) takes the
object's points (or all but the hand's) out of each ray-cast scene before its preparation, as a
perfect hand mask would: what the model's own mask costs. ``--any-frame CKPT`` answers with another
any-frame checkpoint of the gripper (a zoo candidate) in place of the shipped one.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics

import torch

from gripper_cvae import GripperError, Predictor, load_model
from gripper_cvae.data.preparation import ScenePreparation
from gripper_cvae.evaluation.pose_table import (PINHOLE_VIEW, RAYCAST_SCENE, VIEW_REFINE_STEPS, posed_clouds,
                                                raycast_clouds, score_poses)
from gripper_cvae.model.pretrained import pretrained_checkpoint, shipped_joint_model
from gripper_cvae.timing import median_ms

CASES = {
    "pinhole view, 1 mm range noise": (PINHOLE_VIEW, None),
    "pinhole view, 1 mm range noise, object, table 0.6 m": (
        dataclasses.replace(PINHOLE_VIEW, object="any", table=True, table_extent_m=0.3, table_share=2.0),
        ScenePreparation(plane_mm=5)),
}

TIMED = 20
"""Views timed one at a time (batch 1), three calls each; the time column is the median of their medians."""


def _model(parser: argparse.ArgumentParser, flag: str, path: str | None, gripper: str, frame: str):
    """The model ``flag`` names (``path``), else ``gripper``'s shipped dense model of ``frame``; a parser error
    naming the flag when it is another frame's or another gripper's."""
    model = load_model(path or pretrained_checkpoint(gripper, "dense", frame))
    found = "any" if model.reads_any_frame else "root"
    if found != frame or model.gripper.name != gripper:
        parser.error(f"{flag} {path}: expected a{'n' if frame == 'any' else ''} {frame}-frame model of {gripper}, "
                     f"got a{'n' if found == 'any' else ''} {found}-frame model of {model.gripper.name}")
    return model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clouds", type=int, default=500)
    parser.add_argument("--k", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--keep", type=int, nargs="+", default=[1], help="hypotheses refined (refine_hypotheses)")
    parser.add_argument("--pick-after", type=int, nargs="+", default=None,
                        help="refine steps of all kept hypotheses before the best is picked (pick_after; default: all)")
    parser.add_argument("--refine-points", type=int, nargs="+", default=[None],
                        help="observed points the refinement fits (refine_points; default: the predictor's rule)")
    parser.add_argument("--viewpoints", nargs="+", default=["none", "origin"], choices=["none", "origin"])
    parser.add_argument("--refine-steps", type=int, default=VIEW_REFINE_STEPS)
    parser.add_argument("--gripper", default="allegro", help="a gripper that ships an any-frame model")
    parser.add_argument("--cases", nargs="+", choices=["alone", "scene"], default=["alone", "scene"],
                        help="views of the hand alone, views with an object and a table")
    parser.add_argument("--oversample", type=int, default=1,
                        help="the sensor's views drawn this many times as densely, thinned by farthest points "
                             "(--data.sensor.oversample; configs/view-dense.yaml: 4)")
    parser.add_argument("--pixel-mm", type=float, default=None, help="the sensor's depth-test pixel at 0.5 m (mm)")
    parser.add_argument("--occlusion", choices=["zbuffer", "mesh"], default="zbuffer",
                        help="the sensor's view test: its point z-buffer, or the hand's points cast against its meshes "
                             "(--data.sensor.occlusion)")
    parser.add_argument("--renderer", choices=["sensor", "raycast"], default="sensor",
                        help="the views: the project's sensor (the training clouds' own), or ray-cast meshes")
    parser.add_argument("--remove", choices=["nothing", "object", "foreign"], default="nothing",
                        help="with --renderer raycast, scenes: the object's points (or the object's and the table's) "
                             "taken out before preparation, as a perfect hand mask would: what the mask costs")
    parser.add_argument("--any-frame", default=None, metavar="CKPT",
                        help="another any-frame checkpoint of --gripper in place of the shipped one")
    parser.add_argument("--joints", default=None, metavar="CKPT",
                        help="another root-frame checkpoint of --gripper reading the joints in place of the shipped "
                             "one (viewpoint origin: the view reader where the gripper ships one, else the dense model)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    any_frame = _model(parser, "--any-frame", args.any_frame, args.gripper, "any")
    joints = {v: _model(parser, "--joints", args.joints or shipped_joint_model(args.gripper, "dense", v), args.gripper,
                        "root") for v in args.viewpoints}
    print(f"{args.gripper}, {args.clouds} clouds a case ({args.renderer}), refined by {args.refine_steps} steps, "
          "one thread")
    first = "ray-cast case" if args.renderer == "raycast" else "case"
    print(f"| {first} | viewpoint | K | refined | joints (rad) | rotation (deg) | translation (mm) | within 10 deg "
          "| ms per view |")
    print("| --- " * 9 + "|")
    for case, (sensor, scene) in CASES.items():
        if ("scene" if scene is not None else "alone") not in args.cases:
            continue
        if args.renderer == "raycast":
            scene = RAYCAST_SCENE if scene is not None else None
            clouds = raycast_clouds(any_frame.gripper, args.clouds, scene is not None)
            case = case.replace("pinhole view", "ray-cast view")
            if scene is not None and args.remove != "nothing":  # part 1 the object, 2 the table
                clouds["points"] = [c[(part == 0) | ((part == 2) & (args.remove == "object"))]
                                    for c, part in zip(clouds["points"], clouds["part"])]
                case += ", the object's points removed" if args.remove == "object" else ", only the hand's points"
        else:
            sensor = dataclasses.replace(sensor, oversample=args.oversample, occlusion=args.occlusion,
                                         pixel_mm=args.pixel_mm or sensor.pixel_mm)
            clouds = posed_clouds(Predictor(any_frame), sensor, args.clouds)
            if args.oversample > 1:
                case += f", {args.oversample}x dense, {sensor.pixel_mm:g} mm pixels"
            if args.occlusion == "mesh":
                case += ", mesh occlusion"
        listed = isinstance(clouds["points"], list)
        settings = ((v, k, m, s) for v in args.viewpoints for k in args.k for m in args.keep
                    for s in (None, *(args.pick_after or [])) if m > 1 or s is None)
        settings = ((*setting, n) for setting in settings for n in args.refine_points)
        for viewpoint, k, keep, pick_after, points in settings:
            predictor = Predictor(any_frame, joint_model=joints[viewpoint], pose_hypotheses=k, viewpoint=viewpoint,
                                  scene=scene, refine_hypotheses=keep, pick_after=pick_after, refine_points=points)
            refined = keep if pick_after is None or pick_after >= args.refine_steps else f"{keep}, 1 after {pick_after}"
            refined = refined if points is None else f"{refined}, {points} points"

            def run(x, p=predictor, scene=scene):
                return p.predict(list(x) if scene is not None else x, refine=args.refine_steps, fit=False)
            try:
                with torch.inference_mode():
                    n = score_poses(run, predictor, clouds, batch_size=1 if scene is not None or listed else 100)
                    # views differ in size and in how soon they converge: each of the first TIMED its median
                    ms = statistics.median(median_ms(lambda i=i: run(clouds["points"][i:i + 1]), 3)
                                           for i in range(min(TIMED, args.clouds)))
            except GripperError as exc:
                print(f"| {case} | {viewpoint} | {k} | {refined} | refused: {exc} |")
                continue
            print(f"| {case} | {viewpoint} | {k} | {refined} | {n['joint/rad']:.3f} | {n['pose/rotation_deg']:.1f} "
                  f"| {n['pose/translation_mm']:.1f} | {n['pose/converged_pct']:.1f}% | {ms:.0f} |", flush=True)


if __name__ == "__main__":
    main()
