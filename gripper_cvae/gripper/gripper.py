"""A loaded gripper plugin: manifest + URDF + link meshes, with every default derived.

:func:`load_gripper` is the one entry point. It validates the manifest, resolves the
asset source, parses the URDF, builds :class:`~gripper_cvae.gripper.kinematics.Kinematics`,
loads the link meshes and fills in whatever the manifest leaves out:

==================  ==============================================================
actuated joints     every movable joint without ``<mimic>``, in URDF order
palm link           the first link with geometry, from the root
palm normal         direction the fingertips move from lower to upper joint limits,
                    with the component along the hand (root -> fingertips) removed
keypoints           centre of each cloud link's mesh bounding box (link frame)
link radius         half the median extent of the link's bounding box
fingers             one per branch leaving the palm, named after its first link
finger groups       one group per finger
==================  ==============================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import trimesh

from ..errors import GripperError
from ..transforms import transform_points
from .joints import MOVABLE, actuated_joints, urdf_file
from .kinematics import Kinematics
from .manifest import MANIFEST_NAME, Manifest, load_manifest
from .meshes import link_meshes, parse_urdf
from .registry import find, gripper_name


@dataclass
class Gripper:
    """Everything the data pipeline needs to know about one gripper.

    Attributes:
        cloud_links: links that carry geometry and appear in clouds (``C`` of them);
            each has one keypoint, so ``K == C``.
        keypoints_local: ``(C, 3)`` keypoint of each cloud link in its own frame (metres).
        radius: ``(C,)`` link radius (metres).
        palm_normal: ``(3,)`` unit inward palm normal in the root frame at :attr:`q_zero`.
        handprint_dirs: ``(C, 3)`` unit direction per cloud link for the Handprint rule.
        fingers: finger name -> its cloud links.
        finger_joints: finger name -> indices of the actuated joints that move it.
        finger_groups: group name -> finger names.
    """

    name: str
    folder: Path
    manifest: Manifest
    urdf_path: Path
    kinematics: Kinematics
    meshes: dict[str, trimesh.Trimesh]
    cloud_links: list[str]
    keypoints_local: torch.Tensor
    radius: torch.Tensor
    palm_link: str
    palm_normal: torch.Tensor
    handprint_dirs: torch.Tensor
    fingers: dict[str, list[str]]
    finger_joints: dict[str, list[int]]
    finger_groups: dict[str, list[str]]

    @property
    def manifest_file(self) -> Path:
        return self.folder / MANIFEST_NAME

    @property
    def joint_names(self) -> list[str]:
        return self.kinematics.joint_names

    @property
    def num_joints(self) -> int:
        return self.kinematics.num_joints

    @property
    def cloud_link_index(self) -> torch.Tensor:
        """``(C,)`` indices of the cloud links in the kinematics' link order."""
        return self.kinematics.link_index(self.cloud_links)

    @property
    def q_zero(self) -> torch.Tensor:
        """``(J,)`` the nominal configuration: zero, clamped into the joint limits (rad)."""
        k = self.kinematics
        return torch.zeros(k.num_joints).clamp(k.lower, k.upper)

    def cloud_frames(self, q: torch.Tensor) -> torch.Tensor:
        """``(B, J)`` radians -> ``(B, C, 3, 4)`` frames ``[R | t]`` of the cloud links (metres)."""
        return self.kinematics.frames(q, self.cloud_link_index)

    def keypoints(self, cloud_frames: torch.Tensor) -> torch.Tensor:
        """Keypoints in the root frame: ``(B, C, 3, 4)`` cloud-link frames -> ``(B, C, 3)`` metres."""
        return transform_points(cloud_frames, self.keypoints_local.to(cloud_frames))

    def keypoints_of(self, q: torch.Tensor) -> torch.Tensor:
        """``(B, J)`` radians -> ``(B, C, 3)`` keypoints in metres."""
        return self.keypoints(self.cloud_frames(q))

    @property
    def skeleton(self) -> list[tuple[int, int]]:
        """The kinematic tree on the keypoints: ``(parent, child)`` keypoint indices, each cloud link
        joined to its nearest ancestor that is a cloud link (links without geometry skipped), for
        drawing a hand as bones; ``C - 1`` pairs when the root-most cloud link is an ancestor of all."""
        k = self.kinematics
        parents, position = k.parents, {name: i for i, name in enumerate(self.cloud_links)}
        bones = []
        for child, name in enumerate(self.cloud_links):
            link = k.link_names.index(name)
            while link != 0:
                link = parents[link]
                if k.link_names[link] in position:
                    bones.append((position[k.link_names[link]], child))
                    break
        return bones

    def grasp_region(self, cloud_frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Where a grasped object sits: ``(B, C, 3, 4)`` cloud-link frames -> ``(B, 3)`` the centre
        of the fingertip keypoints (the last cloud link of each finger) and ``(B,)`` their mean
        distance from it, metres (all keypoints for a gripper with fewer than two fingers)."""
        keypoints = self.keypoints(cloud_frames)
        tips = [self.cloud_links.index(links[-1]) for links in self.fingers.values() if links]
        tips = keypoints[:, tips] if len(tips) >= 2 else keypoints
        centre = tips.mean(1)
        return centre, (tips - centre[:, None]).norm(dim=-1).mean(1)


def load_gripper(spec: str | Path, log=print) -> Gripper:
    """Load a gripper by built-in name or folder path; raise :class:`GripperError` on any problem."""
    folder = find(spec)
    manifest_file = folder / MANIFEST_NAME
    manifest = load_manifest(manifest_file)
    name = manifest.name or gripper_name(folder)
    urdf_path = urdf_file(folder, manifest, manifest_file, log=log)
    urdf = parse_urdf(urdf_path)
    return _build(name, folder, manifest, urdf_path, urdf)


def _check_links(names, urdf, file, field_name):
    for name in names:
        if name not in urdf.link_map:
            raise GripperError(f"link '{name}' is not in the URDF; its links are {sorted(urdf.link_map)}",
                               file=file, field=field_name)


def _build(name, folder, manifest: Manifest, urdf_path: Path, urdf) -> Gripper:
    mfile = folder / MANIFEST_NAME
    kin = Kinematics(urdf, actuated_joints(manifest, urdf, urdf_path, mfile), manifest.joints.fixed, urdf_path)
    meshes, children, cloud_links = _bodies(manifest, urdf, urdf_path, kin, mfile)
    keypoints, radius = _keypoints_and_radii(manifest, meshes, cloud_links)
    palm = manifest.palm.link or cloud_links[0]
    _check_links([palm], urdf, mfile, "palm.link")
    if palm not in cloud_links:
        raise GripperError(f"the palm link '{palm}' has no geometry or is excluded", file=mfile, field="palm.link")
    fingers, finger_joints, groups = _fingers(manifest, urdf, kin, children, palm, cloud_links, mfile)
    g = Gripper(name=name, folder=folder, manifest=manifest, urdf_path=urdf_path, kinematics=kin,
                meshes=meshes, cloud_links=cloud_links, keypoints_local=torch.tensor(keypoints, dtype=torch.float32),
                radius=torch.tensor(radius, dtype=torch.float32), palm_link=palm,
                palm_normal=torch.zeros(3), handprint_dirs=torch.zeros(len(cloud_links), 3),
                fingers=fingers, finger_joints=finger_joints, finger_groups=groups)
    g.palm_normal = _unit(torch.tensor(manifest.palm.normal, dtype=torch.float32), mfile, "palm.normal") \
        if manifest.palm.normal is not None else _derived_palm_normal(g)
    dirs = [manifest.handprint.directions.get(ln) for ln in cloud_links]
    g.handprint_dirs = torch.stack([
        g.palm_normal if d is None else _unit(torch.tensor(d, dtype=torch.float32), mfile, f"handprint.directions.{ln}")
        for d, ln in zip(dirs, cloud_links)])
    return g


def _bodies(manifest: Manifest, urdf, urdf_path: Path, kin: Kinematics, mfile: Path
            ) -> tuple[dict[str, trimesh.Trimesh], dict[str, list[str]], list[str]]:
    """The meshes of the included links (merged into rigid bodies under ``links.merge_fixed``),
    the link tree ``{link: [children]}`` and the cloud links: included links with geometry."""
    links = manifest.links
    for fname, names in (("links.exclude", links.exclude), ("links.radius", links.radius),
                         ("links.keypoints", links.keypoints), ("handprint.directions", manifest.handprint.directions)):
        _check_links(names, urdf, mfile, fname)
    included = [ln for ln in kin.link_names if ln not in links.exclude]
    meshes = link_meshes(urdf, urdf_path, included)
    if links.merge_fixed:
        meshes, children = _merge_fixed(urdf, kin, meshes)
    else:
        children = {}
        for j in urdf.robot.joints:
            children.setdefault(j.parent, []).append(j.child)
    cloud_links = [ln for ln in included if ln in meshes]
    if not cloud_links:
        raise GripperError("no link has visual geometry, so there is nothing to sample clouds from; "
                           "add <visual> geometry to the URDF or remove links from 'links.exclude'", file=urdf_path)
    return meshes, children, cloud_links


def _keypoints_and_radii(manifest: Manifest, meshes: dict[str, trimesh.Trimesh], cloud_links: list[str]
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Per cloud link: the keypoint ``(C, 3)`` (link frame, default the bounding-box centre) and
    the radius ``(C,)`` (default half the median box extent), metres."""
    links = manifest.links
    bounds = np.stack([meshes[ln].bounds for ln in cloud_links])  # (C, 2, 3)
    centre = bounds.mean(axis=1)
    extent = bounds[:, 1] - bounds[:, 0]
    keypoints = np.array([links.keypoints.get(ln, centre[i]) for i, ln in enumerate(cloud_links)], dtype=float)
    radius = np.array([links.radius.get(ln, np.median(extent[i]) / 2) for i, ln in enumerate(cloud_links)])
    return keypoints, radius


def _fingers(manifest: Manifest, urdf, kin: Kinematics, children: dict[str, list[str]], palm: str,
             cloud_links: list[str], mfile: Path
             ) -> tuple[dict[str, list[str]], dict[str, list[int]], dict[str, list[str]]]:
    """Finger -> its cloud links, finger -> the actuated joints that move it, group -> fingers."""
    def subtree(link):
        out, todo = [], [link]
        while todo:
            cur = todo.pop(0)
            out.append(cur)
            todo.extend(children.get(cur, []))
        return out

    if manifest.fingers is None:
        finger_roots = {c: c for c in children.get(palm, []) if any(x in cloud_links for x in subtree(c))}
    else:
        _check_links(manifest.fingers.values(), urdf, mfile, "fingers")
        finger_roots = dict(manifest.fingers)
    fingers = {f: [ln for ln in subtree(root) if ln in cloud_links] for f, root in finger_roots.items()}
    link_idx = {ln: i for i, ln in enumerate(kin.link_names)}
    # which actuated joints move each link's own joint: the expansion's (L, J) Jacobian
    expand = kin.link_joint_values(torch.eye(kin.num_joints)) - kin.link_joint_values(torch.zeros(1, kin.num_joints))
    expand = expand.T
    finger_joints = {}
    for f in fingers:
        moving = expand[[link_idx[ln] for ln in subtree(finger_roots[f])]].abs().sum(0) > 0
        finger_joints[f] = torch.nonzero(moving).flatten().tolist()
    groups = manifest.finger_groups if manifest.finger_groups is not None else {f: [f] for f in fingers}
    for g, members in groups.items():
        for f in members:
            if f not in fingers:
                raise GripperError(f"group '{g}' names finger '{f}'; the fingers are {sorted(fingers)}",
                                   file=mfile, field="finger_groups")
    return fingers, finger_joints, groups


def _merge_fixed(urdf, kin: Kinematics, meshes: dict[str, trimesh.Trimesh]
                 ) -> tuple[dict[str, trimesh.Trimesh], dict[str, list[str]]]:
    """``links.merge_fixed``: each link's mesh moved into the frame of its rigid body (the
    nearest ancestor reached through a movable joint, or the root) and joined there; and the
    tree of those bodies, ``{body: [child bodies]}``."""
    joint_of = {j.child: j for j in urdf.robot.joints}

    def body(link: str) -> str:
        while link in joint_of and joint_of[link].type not in MOVABLE:
            link = joint_of[link].parent
        return link

    index = {name: i for i, name in enumerate(kin.link_names)}
    poses = kin(torch.zeros(1, kin.num_joints))[0].double().numpy()  # fixed offsets do not depend on q
    parts: dict[str, list[trimesh.Trimesh]] = {}
    for link, mesh in meshes.items():
        b = body(link)
        offset = np.linalg.inv(poses[index[b]]) @ poses[index[link]]
        parts.setdefault(b, []).append(mesh if b == link else mesh.copy().apply_transform(offset))
    merged = {b: trimesh.util.concatenate(p) if len(p) > 1 else p[0] for b, p in parts.items()}
    children: dict[str, list[str]] = {}
    for j in urdf.robot.joints:
        if j.type in MOVABLE:
            children.setdefault(body(j.parent), []).append(j.child)
    return merged, children


def _unit(v: torch.Tensor, file, field_name) -> torch.Tensor:
    n = v.norm()
    if not n > 0:
        raise GripperError("expected a non-zero vector", file=file, field=field_name)
    return v / n


def _derived_palm_normal(g: Gripper) -> torch.Tensor:
    """The inward palm normal as the fingertips' mean closing motion, orthogonal to the hand axis."""
    k = g.kinematics
    tips = [f_links[-1] for f_links in g.fingers.values() if f_links]
    idx = [g.cloud_links.index(t) for t in tips]
    q = torch.stack([k.lower, k.upper, g.q_zero])
    kp = g.keypoints_of(q)[:, idx]  # (3, F, 3)
    motion = (kp[1] - kp[0]).mean(0)
    palm = kp[2, :, :].mean(0) - g.keypoints_of(g.q_zero[None])[0, g.cloud_links.index(g.palm_link)]
    axis = palm / palm.norm().clamp_min(1e-9)
    normal = motion - (motion @ axis) * axis
    if normal.norm() < 1e-6:
        raise GripperError("cannot derive the palm's inward normal (the fingertips do not close towards a side); "
                           "set 'palm.normal: [x, y, z]' (root frame, q = 0)", file=g.manifest_file, field="palm.normal")
    return normal / normal.norm()
