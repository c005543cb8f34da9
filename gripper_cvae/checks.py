"""``gripper-cvae grippers check``: load a gripper, print its facts, list its problems."""

from __future__ import annotations

from pathlib import Path

import torch

from .errors import GripperError
from .point_clouds import CloudKind, CloudSampler, SurfaceSamples
from .sampling import PairSampler

MIN_ACCEPTANCE = 0.01


def check_gripper(spec: str | Path, num_points: int = 512, configs: int = 10_000, out=print) -> list[str]:
    """Print the gripper's joints, links, keypoints, cloud sizes and collision acceptance.

    Returns:
        The problems found (empty when the gripper is ready to train on).
    """
    from .gripper import load_gripper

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
