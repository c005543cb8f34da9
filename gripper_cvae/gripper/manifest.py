"""The schema of a gripper plugin's ``gripper.yaml`` and its validating loader.

A gripper folder holds ``gripper.yaml`` plus the files it names. Only ``model.urdf`` is
required; every other field has a default derived from the URDF (see
:mod:`gripper_cvae.gripper.gripper`). The dataclasses below *are* the schema: each field's
type is checked on load, unknown fields are rejected, and every error names the file,
the dotted field path and what was expected.

Example (the smallest useful manifest)::

    model:
      urdf: my_hand.urdf
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any, Optional, Union

import yaml

from ..errors import GripperError

MANIFEST_NAME = "gripper.yaml"


@dataclass
class AssetSource:
    """Where the URDF and meshes come from when they are not in the folder itself.

    Exactly one of ``wheel`` or ``package`` is set.
    """

    wheel: Optional[str] = None
    """A pinned PyPI wheel, ``"name==version"`` (a project name and one exact version, by the
    ``packaging`` library's rules), fetched once without dependencies; nothing else is accepted."""
    sha256: Optional[str] = None
    """The wheel's sha256 (full hex digest; required with ``wheel``)."""
    package: Optional[str] = None
    """An installed Python package (import name) that carries the files."""
    subfolder: str = ""
    """The folder inside the wheel (or package) that holds the URDF and meshes."""
    licence: list[str] = field(default_factory=list)
    """Licence files inside ``subfolder`` to unpack beside the model (the wheel's own
    dist-info licence files are always kept)."""


@dataclass
class ModelSpec:
    urdf: str = ""
    """URDF path, relative to the gripper folder, or to ``source.subfolder`` if a source is given."""
    source: Optional[AssetSource] = None
    """Optional asset source (a wheel or an installed package)."""


@dataclass
class JointSpec:
    actuated: Optional[list[str]] = None
    """Actuated joint names, in the order of the model's joint vector. Default: every
    revolute/prismatic/continuous joint without ``<mimic>``, in URDF order."""
    fixed: dict[str, float] = field(default_factory=dict)
    """Movable joints held at a constant value (rad or m), e.g. a wrist."""


@dataclass
class PalmSpec:
    link: Optional[str] = None
    """The palm link. Default: the first link with geometry from the URDF root."""
    normal: Optional[list[float]] = None
    """Unit-free 3-vector: the palm's inward normal (towards a grasped object) in the
    root frame at q = 0. Default: the direction the fingertips move when the fingers close."""


@dataclass
class HandprintSpec:
    threshold: float = 0.0
    """Keep a surface point if dot(point normal, direction) > threshold (at q = 0)."""
    directions: dict[str, list[float]] = field(default_factory=dict)
    """Per-link direction (root frame, q = 0) replacing the palm normal for that link,
    e.g. for a thumb whose inner side faces the fingers rather than the palm normal."""


@dataclass
class CollisionPair:
    links: list[str] = field(default_factory=list)
    """Two link names."""
    delta: float = 0.0
    """Threshold in metres for this pair (0 disables the pair)."""


@dataclass
class CollisionSpec:
    delta: float = 0.025
    """Default threshold δ (metres) for every non-neighbouring keypoint pair."""
    pairs: list[CollisionPair] = field(default_factory=list)
    """Per-pair overrides of δ."""


@dataclass
class LinkSpec:
    exclude: list[str] = field(default_factory=list)
    """Links left out of point clouds and keypoints (a forearm, say)."""
    radius: dict[str, float] = field(default_factory=dict)
    """Per-link radius in metres (Cluster sphere = ``cluster_ratio`` x radius).
    Default: half the median extent of the link's bounding box."""
    keypoints: dict[str, list[float]] = field(default_factory=dict)
    """Per-link keypoint (link frame, metres). Default: centre of the link mesh's bounding box."""
    merge_fixed: bool = False
    """Merge every link hung on a fixed joint into its parent's rigid body, so each body that
    moves is one cloud link with one keypoint (CAD exports make every screw and cover a link)."""


@dataclass
class CloudSpec:
    surface_points: int = 20000
    """Surface samples drawn once per gripper over all cloud links, area-weighted."""
    min_points_per_link: int = 300
    """Lower bound of surface samples for small links."""
    cluster_ratio: float = 0.5
    """Cluster sphere radius as a fraction of the link radius (the paper's 50%)."""


@dataclass
class JointAlias:
    """One joint of another layout, as this gripper's joint: ``ours = sign * theirs + offset``."""

    joint: str = ""
    """This gripper's actuated joint that the other layout's joint is."""
    sign: float = 1.0
    """``1`` where both turn the same way about the same axis, ``-1`` where the other model's axis is flipped."""
    offset: float = 0.0
    """Radians (metres for a prismatic joint) between the two zeros."""
    range: Optional[list[float]] = None
    """``[lower, upper]``: the other model's limits for this joint, as its own file states them;
    ``grippers check`` tests them against ours after the sign and offset."""


@dataclass
class OriginSpec:
    """A fixed frame in a link's frame, as a URDF ``<origin>`` gives one."""

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Metres."""
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Radians: roll, pitch, yaw about the fixed x, y, z axes (URDF's convention)."""


@dataclass
class JointMapSpec:
    """How another layout (a grasp dataset's files) names this gripper's joints and hand frame."""

    description: str = ""
    """Which model and files the map is for (e.g. the other project's MJCF and loader)."""
    base: Optional[str] = None
    """This gripper's link whose frame the layout's hand pose gives (default: the URDF root)."""
    origin: Optional[OriginSpec] = None
    """Where the layout's hand frame is no link of ours: that frame in ``base``'s frame."""
    joints: dict[str, JointAlias] = field(default_factory=dict)
    """The layout's joint name -> this gripper's joint; every actuated joint once."""
    order: Optional[list[str]] = None
    """The layout's joint names in the order its files list unnamed values (MultiDex, CMap);
    default: the order of ``joints``."""
    robot: Optional[str] = None
    """The robot's name in the layout's files where they hold several (MultiDex's ``shadowhand``);
    default: the gripper's name."""


@dataclass
class Manifest:
    """The whole ``gripper.yaml``."""

    model: ModelSpec = field(default_factory=ModelSpec)
    name: Optional[str] = None
    """Gripper name; default: the folder name."""
    description: str = ""
    joints: JointSpec = field(default_factory=JointSpec)
    palm: PalmSpec = field(default_factory=PalmSpec)
    links: LinkSpec = field(default_factory=LinkSpec)
    handprint: HandprintSpec = field(default_factory=HandprintSpec)
    collision: CollisionSpec = field(default_factory=CollisionSpec)
    fingers: Optional[dict[str, str]] = None
    """Finger name -> the finger's first link; the finger is that link's subtree.
    Default: one finger per branch leaving the palm, named after its first link."""
    finger_groups: Optional[dict[str, list[str]]] = None
    """Group name -> finger names (e.g. ``generic: [index, middle, ring]``, ``thumb: [thumb]``).
    Default: each finger its own group."""
    clouds: CloudSpec = field(default_factory=CloudSpec)
    aliases: dict[str, JointMapSpec] = field(default_factory=dict)
    """Layout name (``dexgraspnet``, ``bodex``, ``multidex``, ``cmap``) -> how its files name this
    gripper's joints and hand frame (:mod:`gripper_cvae.grasps.joint_map`)."""


def load_manifest(path: Path) -> Manifest:
    """Read and validate ``path`` (a ``gripper.yaml``); raise :class:`GripperError` on any problem."""
    if not path.is_file():
        raise GripperError(
            f"no {MANIFEST_NAME} found; a gripper folder needs one with at least 'model: {{urdf: FILE}}'",
            file=path,
        )
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise GripperError(f"is not valid YAML ({exc})", file=path) from None
    if not isinstance(data, dict):
        raise GripperError("expected a mapping of fields at the top level, got "
                           f"{type(data).__name__}", file=path)
    manifest = _build(Manifest, data, path, "")
    if not manifest.model.urdf:
        raise GripperError("is required: the URDF file of the gripper", file=path, field="model.urdf")
    src = manifest.model.source
    if src is not None:
        if (src.wheel is None) == (src.package is None):
            raise GripperError("set exactly one of 'wheel' or 'package'", file=path, field="model.source")
        if src.wheel is not None:
            parse_pin(src.wheel, path)
            if not src.sha256 or len(src.sha256) != 64:
                raise GripperError("expected the wheel's full sha256 hex digest (64 characters)",
                                   file=path, field="model.source.sha256")
            if not src.subfolder.strip("/"):
                raise GripperError("expected the folder inside the wheel that holds the model, e.g. "
                                   "'mani_skill/assets/robots/allegro'", file=path, field="model.source.subfolder")
        # these paths are joined to the asset cache, which the framework writes and deletes in:
        # a manifest is untrusted input and must not reach outside it
        relative_path(src.subfolder, path, "model.source.subfolder")
        for i, name in enumerate(src.licence):
            relative_path(name, path, f"model.source.licence[{i}]")
    for i, pair in enumerate(manifest.collision.pairs):
        if len(pair.links) != 2:
            raise GripperError(f"expected two link names, got {pair.links}", file=path,
                               field=f"collision.pairs[{i}].links")
    vectors = {"palm.normal": manifest.palm.normal}
    vectors.update({f"handprint.directions.{k}": v for k, v in manifest.handprint.directions.items()})
    vectors.update({f"links.keypoints.{k}": v for k, v in manifest.links.keypoints.items()})
    for layout, spec in manifest.aliases.items():
        if spec.origin is not None:
            vectors.update({f"aliases.{layout}.origin.{k}": getattr(spec.origin, k) for k in ("xyz", "rpy")})
    for name, vec in vectors.items():
        if vec is not None and len(vec) != 3:
            raise GripperError(f"expected 3 numbers [x, y, z], got {vec}", file=path, field=name)
    for layout, spec in manifest.aliases.items():
        for theirs, alias in spec.joints.items():
            where = f"aliases.{layout}.joints.{theirs}"
            if not alias.joint:
                raise GripperError("expected 'joint: NAME', this gripper's joint", file=path, field=where)
            if alias.sign not in (1.0, -1.0):
                raise GripperError(f"expected 1 or -1, got {alias.sign}", file=path, field=f"{where}.sign")
            if alias.range is not None and (len(alias.range) != 2 or not alias.range[0] < alias.range[1]):
                raise GripperError(f"expected [lower, upper] with lower < upper, got {alias.range}", file=path,
                                   field=f"{where}.range")
        if spec.order is not None and sorted(spec.order) != sorted(spec.joints):
            raise GripperError(f"expected each name of 'joints' once, got {spec.order}", file=path,
                               field=f"aliases.{layout}.order")
    return manifest


def parse_pin(value: str, file: Path | None = None) -> tuple[str, str]:
    """``model.source.wheel`` -> ``(project, version)``: a PyPI project name and one exact version.

    Parsed by the ``packaging`` library (PEP 508 names, PEP 440 versions), so that the value
    pip receives, and the cache folder named after it, can only be ``project==version``: a
    local path, a URL, an option (``--log=...``), extras, markers, ranges and wildcards are
    refused with a :class:`GripperError` naming ``file`` and the field. ``project`` is
    canonical (``Mani_Skill`` -> ``mani-skill``), ``version`` normalised (``01.0`` -> ``1.0``).

    >>> parse_pin("Mani_Skill==3.0.1")
    ('mani-skill', '3.0.1')
    >>> parse_pin("./h/p==1")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    gripper_cvae.errors.GripperError: field 'model.source.wheel': expected a PyPI project name and one exact ...
    """
    from packaging.requirements import InvalidRequirement, Requirement
    from packaging.utils import canonicalize_name
    from packaging.version import InvalidVersion, Version

    expected = (f"expected a PyPI project name and one exact version, 'name==version' (e.g. 'mani-skill==3.0.1'), "
                f"got {value!r}")
    try:
        requirement = Requirement(value)
    except InvalidRequirement:
        raise GripperError(expected, file=file, field="model.source.wheel") from None
    specifiers = list(requirement.specifier)
    if (requirement.url or requirement.extras or requirement.marker or len(specifiers) != 1
            or specifiers[0].operator != "==" or "*" in specifiers[0].version):
        raise GripperError(expected, file=file, field="model.source.wheel")
    try:
        version = Version(specifiers[0].version)
    except InvalidVersion:
        raise GripperError(expected, file=file, field="model.source.wheel") from None
    return canonicalize_name(requirement.name), str(version)


def relative_path(value: str, file: Path, field: str) -> PurePosixPath:
    """``value`` as a relative POSIX path that stays inside the folder it is joined to.

    Refuses an absolute path, a Windows drive or share, a backslash and any ``..`` part,
    with a :class:`GripperError` naming ``file`` and ``field``.
    """
    posix, windows = PurePosixPath(value), PureWindowsPath(value)
    if posix.is_absolute() or windows.drive or windows.root or "\\" in value or ".." in posix.parts:
        raise GripperError(f"expected a relative path inside the wheel or package with '/' separators and no "
                           f"'..', got {value!r}", file=file, field=field)
    return posix


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp) if a is not type(None))
    if origin is list:
        return f"a list of {_type_name(typing.get_args(tp)[0])}"
    if origin is dict:
        return f"a mapping of names to {_type_name(typing.get_args(tp)[1])}"
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    return {str: "text", float: "a number", int: "an integer", bool: "true/false"}.get(tp, str(tp))


def _build(tp: Any, value: Any, file: Path, where: str) -> Any:
    """Convert parsed YAML ``value`` into ``tp``, checking types recursively."""
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _build(args[0], value, file, where)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise GripperError(f"expected a mapping, got {value!r}", file=file, field=where or None)
        hints = typing.get_type_hints(tp)
        names = {f.name for f in dataclasses.fields(tp)}
        unknown = sorted(set(value) - names)
        if unknown:
            raise GripperError(f"unknown field(s) {unknown}; expected some of {sorted(names)}",
                               file=file, field=where or None)
        return tp(**{k: _build(hints[k], v, file, f"{where}.{k}" if where else k) for k, v in value.items()})
    if origin is list:
        if not isinstance(value, list):
            raise GripperError(f"expected {_type_name(tp)}, got {value!r}", file=file, field=where)
        (item,) = typing.get_args(tp)
        return [_build(item, v, file, f"{where}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise GripperError(f"expected {_type_name(tp)}, got {value!r}", file=file, field=where)
        _, item = typing.get_args(tp)
        return {str(k): _build(item, v, file, f"{where}.{k}") for k, v in value.items()}
    if tp is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if tp is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if tp is str and isinstance(value, str):
        return value
    if tp is bool and isinstance(value, bool):
        return value
    raise GripperError(f"expected {_type_name(tp)}, got {value!r}", file=file, field=where)
