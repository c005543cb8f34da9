"""``gripper-cvae grippers new PATH --urdf FILE``: a starter gripper folder from a URDF alone.

Every default the loader would derive is written out explicitly in ``gripper.yaml``, so
the user sees and edits them instead of guessing: the actuated joints, the palm link and
its inward normal, a keypoint and a radius per link, the fingers (one per branch leaving
the palm) and their groups (a thumb guessed as the finger whose base lies farthest from
the others), and the self-collision threshold delta chosen from a sample of uniform
configurations. A report says what was guessed and how.

The URDF stays where it is (``model.urdf`` points at it, relative to the new folder when
possible), so its mesh paths keep working: plain relative paths, ROS-style
``package://pkg/...`` and pybullet-style ``package://meshes/...`` (docs/grippers.md).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import torch
import yaml

from ..errors import GripperError
from ..outputs import check_outputs, staged
from .collision import SelfCollision
from .manifest import MANIFEST_NAME

TARGET_ACCEPTANCE = 0.75
"""delta is set so that about this share of uniform configurations pass the collision filter
(the built-in Allegro's 0.025 m passes 77%)."""


def new_gripper(folder: str | Path, urdf: str | Path, force: bool = False, configs: int = 4096,
                log=print) -> Path:
    """Write ``folder/gripper.yaml`` for ``urdf`` with every derived default spelled out.

    Returns:
        The manifest path. Raises :class:`GripperError` when the folder already holds a
        manifest (unless ``force``) or the URDF cannot be used.
    """
    folder, urdf = Path(folder).resolve(), Path(urdf).resolve()
    manifest = folder / MANIFEST_NAME
    if not urdf.is_file():
        raise GripperError("URDF file not found", file=urdf)
    if folder.exists() and not folder.is_dir():
        raise GripperError("is a file; expected the folder to create (or an existing gripper folder)", file=folder)
    check_outputs([manifest], inputs=[urdf])
    if manifest.exists() and not force:
        raise GripperError("the folder already has a gripper.yaml; pass --force to overwrite it", file=manifest)
    urdf_ref = os.path.relpath(urdf, folder) if urdf.anchor == folder.anchor else str(urdf)
    guesses: list[str] = []
    body: dict = {"description": f"{urdf.stem} (starter folder from gripper-cvae grippers new)",
                  "model": {"urdf": urdf_ref}}
    # everything is derived in a scratch folder (the URDF by its absolute path); the user's
    # folder is written once, at the end, so a failure leaves it as it was
    with tempfile.TemporaryDirectory(prefix="gripper-cvae-new-") as scratch:
        probe = {**body, "name": folder.name, "model": {"urdf": str(urdf)}}
        try:
            g = _load(Path(scratch), probe, log)
        except GripperError as exc:
            if "palm's inward normal" not in str(exc):
                raise
            body["palm"] = probe["palm"] = {"normal": [0.0, 0.0, 1.0]}
            g = _load(Path(scratch), probe, log)
            guesses.append("palm.normal: could not be derived (the fingertips do not close towards one side); "
                           "wrote [0, 0, 1]: CHECK IT")
        k = g.kinematics
        fingers = {f: links[0] for f, links in g.fingers.items() if links}  # the finger's first link with geometry
        groups = _finger_groups(g, fingers)
        delta, acceptance = _delta(g, configs)
    body.update({
        "joints": {"actuated": list(k.joint_names)},
        "palm": {"link": g.palm_link, "normal": _rounded(g.palm_normal.tolist(), 4)},
        "links": {"radius": {ln: round(float(r), 4) for ln, r in zip(g.cloud_links, g.radius)},
                  "keypoints": {ln: _rounded(kp, 4) for ln, kp in zip(g.cloud_links, g.keypoints_local.tolist())}},
        "collision": {"delta": delta},
        "fingers": fingers,
        "finger_groups": groups,
    })
    header = _header(urdf, guesses, delta, acceptance, groups)
    with staged([manifest], inputs=[urdf], log=log) as (partial,):  # the old manifest or the new one, never a stub
        partial.write_text(header + yaml.safe_dump(body, sort_keys=False, width=100, default_flow_style=None))
    guesses = [
        f"joints.actuated: {k.num_joints} movable joints without <mimic> ({', '.join(k.joint_names)})",
        f"palm.link: {g.palm_link} (the first link with geometry from the root)",
        *guesses,
        f"palm.normal: {_rounded(g.palm_normal.tolist(), 3)} (the fingertips' mean closing motion)"
        if not any(s.startswith("palm.normal") for s in guesses) else "",
        f"links.keypoints / links.radius: bounding-box centre and half its median extent, {len(g.cloud_links)} links",
        f"fingers: {', '.join(f'{f} -> {root}' for f, root in fingers.items())} (one per branch leaving the palm)",
        "finger_groups: " + "; ".join(f"{name}: {', '.join(members)}" for name, members in groups.items()),
        f"collision.delta: {delta} m, which {acceptance:.0%} of {configs} uniform configurations pass "
        f"(target {TARGET_ACCEPTANCE:.0%})",
    ]
    log(f"gripper-cvae: wrote {manifest}; what it guessed:")
    for line in filter(None, guesses):
        log(f"  {line}")
    log(f"gripper-cvae: next: gripper-cvae grippers check {folder}")
    return manifest


def _load(scratch: Path, body: dict, log):
    """Load the gripper that ``body`` (a manifest) describes, from a scratch folder."""
    from .gripper import load_gripper

    (scratch / MANIFEST_NAME).write_text(yaml.safe_dump(body, sort_keys=False))
    return load_gripper(scratch, log=log)


def _finger_groups(g, fingers: dict[str, str]) -> dict[str, list[str]]:
    """``thumb``: with three fingers or more, the one whose base keypoint is farthest from the
    others' mean; the rest ``generic``. Fewer fingers: one group with all of them."""
    names = list(fingers)
    if len(names) < 3:
        return {"generic": names}
    kp = g.keypoints_of(g.q_zero[None])[0]
    base = torch.stack([kp[g.cloud_links.index(g.fingers[f][0])] for f in names])
    distance = [(base[i] - torch.cat([base[:i], base[i + 1:]]).mean(0)).norm().item() for i in range(len(names))]
    thumb = names[max(range(len(names)), key=distance.__getitem__)]
    return {"generic": [f for f in names if f != thumb], "thumb": [thumb]}


def _delta(g, configs: int) -> tuple[float, float]:
    """delta (metres, rounded to a millimetre) passing about :data:`TARGET_ACCEPTANCE` of uniform
    configurations, and the share it passes."""
    collision = SelfCollision(g, delta=1.0)  # every non-neighbour pair, whatever the manifest says
    if not len(collision.pairs):
        return 0.0, 1.0
    k = g.kinematics
    q = k.denormalise(torch.rand(configs, k.num_joints, generator=torch.Generator().manual_seed(0)))
    closest = collision.distances(g.keypoints_of(q)).min(dim=1).values  # (configs,)
    delta = max(round(float(torch.quantile(closest, 1 - TARGET_ACCEPTANCE)), 3), 0.001)
    return delta, float((closest >= delta).float().mean())


def _rounded(values, digits: int) -> list[float]:
    return [round(float(v), digits) for v in values]


def _header(urdf: Path, guesses: list[str], delta: float, acceptance: float, groups: dict) -> str:
    rule = "a thumb guessed by its distance from the other finger bases" if "thumb" in groups else "one group"
    lines = [f"# Starter folder for {urdf.name}, written by gripper-cvae grippers new.",
             "# Every field below is a default derived from the URDF; edit what is wrong, delete what is",
             "# right (the loader derives it again). docs/grippers.md describes every field.",
             f"# collision.delta: {delta} m passes {acceptance:.0%} of uniform configurations.",
             f"# finger_groups: {rule}."]
    lines += [f"# GUESS: {line}" for line in guesses]
    return "\n".join(lines) + "\n"
