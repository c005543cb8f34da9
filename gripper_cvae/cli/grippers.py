"""``gripper-cvae grippers list|check|show|new``: the gripper plugins found, checked, drawn, started.

* ``list``: name, actuated joints, asset source, cached? for every plugin found
  (built-ins and ``$GRIPPER_CVAE_PATH``).
* ``check NAME|PATH``: load a gripper, print its facts and problems (:func:`check_gripper`).
* ``show NAME|PATH``: a PNG of the hand and its three cloud kinds (:func:`show_gripper`).
* ``new PATH --urdf FILE``: a starter folder with every default derived from the URDF
  (:func:`~gripper_cvae.gripper.onboarding.new_gripper`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import GripperError
from ..gripper import assets
from ..gripper.manifest import MANIFEST_NAME, load_manifest
from ..gripper.registry import discover
from .options import positive

# torch, the data pipeline and matplotlib load inside the verbs that need them: `--help` and the
# parsing stay light


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    """Add the ``grippers`` verb and its actions to the top-level ``sub`` parsers."""
    grippers = sub.add_parser("grippers", help="list, check and show gripper plugins", parents=[common])
    gsub = grippers.add_subparsers(dest="action", required=True)
    gsub.add_parser("list", help="every gripper found (built-ins and $GRIPPER_CVAE_PATH)",
                    parents=[common]).set_defaults(fn=list_grippers)
    check = gsub.add_parser("check", help="load a gripper and report its facts and problems", parents=[common])
    check.add_argument("gripper", help="built-in name or folder path")
    check.add_argument("--num-points", type=positive, default=512, help="points per cloud (default 512)")
    check.add_argument("--configs", type=positive, default=10_000,
                       help="uniform configurations for the acceptance rate")
    check.set_defaults(fn=_check)
    show = gsub.add_parser("show", help="write a PNG of the hand and its three cloud kinds", parents=[common])
    show.add_argument("gripper", help="built-in name or folder path")
    show.add_argument("-o", "--output", help="PNG path (default: <name>.png)")
    show.add_argument("--num-points", type=positive, default=512)
    show.add_argument("--configs", type=positive, default=3, help="random configurations shown")
    show.add_argument("--seed", type=int, default=0)
    show.set_defaults(fn=_show)
    new = gsub.add_parser("new", help="write a starter gripper folder with every default derived from a URDF",
                          parents=[common])
    new.add_argument("path", help="the folder to create")
    new.add_argument("--urdf", required=True, help="the gripper's URDF (it stays where it is; meshes resolve from it)")
    new.add_argument("--force", action="store_true", help="overwrite an existing gripper.yaml")
    new.set_defaults(fn=_new)


def list_grippers(args=None) -> int:
    """Print every gripper found: name, actuated joints, asset source, cached?, folder."""
    rows = []
    for name, folder in sorted(discover().items()):
        try:
            manifest = load_manifest(folder / "gripper.yaml")
        except GripperError as exc:
            rows.append((name, "?", "invalid manifest", "-", str(exc)))
            continue
        cached = assets.is_available(manifest.model.source)
        joints = _joint_count(folder, manifest) if cached else "?"
        rows.append((name, joints, assets.describe(manifest.model.source), "yes" if cached else "no", str(folder)))
    header = ("name", "joints", "asset source", "cached", "folder")
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(5)]
    for row in [header, *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip())
    return 0


def _joint_count(folder: Path, manifest) -> str:
    """The gripper's actuated joints counted from its URDF and manifest (torch-free: not loaded); ``?``
    where the URDF is missing or the manifest names joints it lacks (``grippers check`` names the problem)."""
    from ..gripper.joints import actuated_joints, urdf_file
    from ..gripper.meshes import parse_urdf

    manifest_file = folder / MANIFEST_NAME
    try:
        path = urdf_file(folder, manifest, manifest_file, log=lambda *_: None)
        return str(len(actuated_joints(manifest, parse_urdf(path), path, manifest_file)))
    except GripperError:
        return "?"


def _check(args) -> int:
    return 1 if check_gripper(args.gripper, num_points=args.num_points, configs=args.configs) else 0


def _new(args) -> int:
    from ..gripper.onboarding import new_gripper

    new_gripper(args.path, args.urdf, force=args.force)
    return 0


def _show(args) -> int:
    out = show_gripper(args.gripper, Path(args.output) if args.output else None, num_points=args.num_points,
                       configs=args.configs, seed=args.seed)
    print(f"wrote {out}")
    return 0


MIN_ACCEPTANCE = 0.01


def check_gripper(spec: str | Path, num_points: int = 512, configs: int = 10_000, out=print) -> list[str]:
    """Print the gripper's joints, links, keypoints, cloud sizes and collision acceptance.

    Returns:
        The problems found (empty when the gripper is ready to train on).
    """
    import numpy as np
    import torch

    from ..data.point_clouds import CloudKind, CloudSampler, SurfaceSamples
    from ..data.sampling import PairSampler
    from ..grasps.joint_map import JointMap
    from ..gripper.gripper import load_gripper

    try:
        g = load_gripper(spec, log=out)
    except GripperError as exc:
        out(f"PROBLEM: {exc}")
        return [str(exc)]
    problems: list[str] = []
    k = g.kinematics
    out(f"gripper {g.name}: {g.manifest.description or '(no description)'}")
    out(f"  folder {g.folder}\n  urdf   {g.urdf_path}")
    out(f"joints ({k.num_joints} actuated):")
    for name, lo, hi in zip(k.joint_names, k.lower.tolist(), k.upper.tolist()):
        out(f"  {name:<28} [{lo:+.4f}, {hi:+.4f}]")
    others = [ln for ln in k.link_names if ln not in g.cloud_links]
    out(f"links: {len(k.link_names)} in the URDF, {len(g.cloud_links)} in clouds; palm '{g.palm_link}', "
        f"inward normal {[round(x, 3) for x in g.palm_normal.tolist()]}")
    if others:
        out(f"  not in clouds (no geometry or excluded): {', '.join(others)}")
    out("keypoints (link frame, mm) and link radius (mm):")
    for ln, kp, r in zip(g.cloud_links, g.keypoints_local.tolist(), g.radius.tolist()):
        out(f"  {ln:<28} ({kp[0] * 1e3:7.2f}, {kp[1] * 1e3:7.2f}, {kp[2] * 1e3:7.2f})  r = {r * 1e3:5.1f}")
    out("fingers: " + "; ".join(f"{f} ({len(v)} links, joints {g.finger_joints[f]})" for f, v in g.fingers.items()))
    out("finger groups: " + "; ".join(f"{grp}: {', '.join(m)}" for grp, m in g.finger_groups.items()))
    for layout in g.manifest.aliases:  # other layouts' joint names: their stated ranges against the URDF's
        try:
            joint_map = JointMap.of(g, layout)
        except GripperError as exc:
            problems.append(str(exc))
            continue
        found = joint_map.range_problems(g)
        stated = int(np.isfinite(joint_map.ranges[:, 0]).sum())
        shift = "" if np.allclose(joint_map.origin, np.eye(4)) else " and its origin"
        out(f"aliases.{layout}: {len(joint_map.names)} joints, pose of link '{joint_map.base}'{shift}; "
            f"{stated - len(found)} of {stated} stated ranges agree with the URDF's")
        problems.extend(found)

    surface = SurfaceSamples(g)
    out(f"clouds ({len(surface.points)} surface samples, seed 0):")
    for kind in CloudKind:
        try:
            cs = CloudSampler(g, surface, kind, num_points)
        except GripperError as exc:
            problems.append(f"{kind.value} cloud: {exc}")
            continue
        per_link = torch.bincount(cs.slot_link, minlength=len(g.cloud_links))
        out(f"  {kind.value:<10} {cs.num_points} points from {len(cs.pool)} candidates on "
            f"{int((per_link > 0).sum())}/{len(g.cloud_links)} links")
        if kind is CloudKind.HANDPRINT and len(cs.pool) < num_points:
            problems.append(f"handprint cloud has only {len(cs.pool)} candidate samples for {num_points} points; "
                            f"check 'palm.normal' or raise 'clouds.surface_points'")
    try:
        sampler = PairSampler(g, CloudKind.DENSE, num_points)
    except GripperError as exc:
        out(f"PROBLEM: {exc}")
        return problems + [str(exc)]
    rate = sampler.acceptance_rate(configs)
    out(f"self-collision: {len(sampler.collision.pairs)} keypoint pairs, delta {g.manifest.collision.delta} m; "
        f"{rate:.1%} of {configs} uniform configurations are collision-free")
    if rate < MIN_ACCEPTANCE:
        problems.append(f"only {rate:.2%} of uniform configurations pass the self-collision filter; lower "
                        f"'collision.delta' or disable always-close pairs under 'collision.pairs'")
    batch = sampler.sample(64, torch.Generator().manual_seed(0))
    if not torch.isfinite(batch["points"]).all():
        problems.append("non-finite points after forward kinematics; check joint origins and axes in the URDF")
    for p in problems:
        out(f"PROBLEM: {p}")
    out("OK" if not problems else f"{len(problems)} problem(s)")
    return problems


def show_gripper(spec: str | Path, output: Path | None = None, num_points: int = 512, configs: int = 3,
                 seed: int = 0) -> Path:
    """Write a grid of 3-D scatter plots: rows = collision-free configurations (the first
    is q = 0), columns = the three cloud kinds, keypoints in black. Returns the PNG path."""
    import torch

    from .. import plotting
    from ..data.point_clouds import CloudKind, CloudSampler, SurfaceSamples
    from ..data.sampling import PairSampler, seeded_generator
    from ..gripper.gripper import load_gripper

    plt = plotting.pyplot()
    g = load_gripper(spec)
    surface = SurfaceSamples(g)
    q = torch.cat([g.q_zero[None], PairSampler(g, num_points=num_points).sample(configs - 1, seeded_generator(seed))
                   ["joints"]]) if configs > 1 else g.q_zero[None]
    frames = g.cloud_frames(q)
    kp = g.keypoints(frames)
    fig = plt.figure(figsize=(4 * len(CloudKind), 4 * len(q)))
    for col, kind in enumerate(CloudKind):
        pts = CloudSampler(g, surface, kind, num_points)(frames, seeded_generator(seed, col))
        for row in range(len(q)):
            ax = fig.add_subplot(len(q), len(CloudKind), row * len(CloudKind) + col + 1, projection="3d")
            p, k = pts[row].numpy() * 1e3, kp[row].numpy() * 1e3
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=2, c=p[:, 2], cmap="viridis")
            ax.scatter(k[:, 0], k[:, 1], k[:, 2], s=12, c="black")
            ax.set_title(f"{kind.value}, {'q = 0' if row == 0 else f'config {row}'}", fontsize=9)
            ax.set_box_aspect((1, 1, 1))
            lo, hi = p.min(0), p.max(0)
            mid, half = (lo + hi) / 2, (hi - lo).max() / 2
            ax.set(xlim=(mid[0] - half, mid[0] + half), ylim=(mid[1] - half, mid[1] + half),
                   zlim=(mid[2] - half, mid[2] + half), xlabel="x mm", ylabel="y mm", zlabel="z mm")
    fig.suptitle(f"{g.name}: {g.num_joints} joints, {num_points} points per cloud")
    fig.tight_layout()
    return plotting.save(fig, Path(output or f"{g.name}.png"), dpi=80)
