"""Link geometry: each link's visual meshes and primitives as one trimesh in the link frame.

Mesh paths in URDFs come in three styles, all resolved here:

* plain relative paths (``meshes/palm.obj``), from the URDF's folder;
* ROS ``package://my_hand/meshes/palm.stl``: the package name first, found by walking
  up from the URDF's folder to the folder that contains ``my_hand/``;
* pybullet-style ``package://meshes/palm.stl``: relative to the URDF's own folder.
"""

from __future__ import annotations

import functools
import io
import re
from pathlib import Path

import numpy as np
import trimesh
import yourdfpy
from lxml import etree

from ..errors import GripperError


def resolve_mesh_path(filename: str, urdf_path: Path) -> Path | None:
    """The file a URDF ``<mesh filename=...>`` refers to, or None if none exists."""
    base = urdf_path.parent
    if filename.startswith("file://"):
        candidates = [Path(filename[len("file://"):])]
    elif filename.startswith("package://"):
        rest = Path(filename[len("package://"):])
        tail = Path(*rest.parts[1:]) if len(rest.parts) > 1 else rest
        candidates = [base / rest]
        for folder in [base, *base.parents]:
            if folder.name == rest.parts[0]:
                candidates.append(folder / tail)
            candidates.append(folder / rest)
        candidates.append(base / tail)
    else:
        candidates = [Path(filename) if Path(filename).is_absolute() else base / filename]
    return next((c for c in candidates if c.is_file()), None)


def parse_urdf(urdf_path: Path) -> yourdfpy.URDF:
    """Parse the URDF's kinematics (meshes are loaded separately by :func:`link_meshes`)."""
    if not urdf_path.is_file():
        raise GripperError("URDF file not found; check 'model.urdf' in gripper.yaml", file=urdf_path)
    text = _declare_prefixes(urdf_path.read_bytes())
    try:  # yourdfpy silently "recovers" from broken XML, so check well-formedness first
        etree.parse(io.BytesIO(text))
    except etree.XMLSyntaxError as exc:
        raise GripperError(f"is not a valid URDF: the XML does not parse ({exc})", file=urdf_path) from None
    try:
        return yourdfpy.URDF.load(io.BytesIO(text), build_scene_graph=False, load_meshes=False,
                                  load_collision_meshes=False)
    except Exception as exc:  # yourdfpy raises lxml/ValueError/KeyError/...: all mean the same to a user
        raise GripperError(f"is not a valid URDF ({type(exc).__name__}: {exc}); fix the XML or point "
                           f"'model.urdf' at another file", file=urdf_path) from None


def _declare_prefixes(xml: bytes) -> bytes:
    """Declare namespace prefixes that a URDF uses without declaring them.

    Simulator extensions such as Drake's ``<drake:collision_filter_group>`` appear in
    published URDFs without their ``xmlns:drake``, which strict XML rejects; URDF readers
    ignore those elements anyway, so a placeholder namespace makes the file parse.
    """
    used = set(re.findall(rb"</?([A-Za-z_][\w.-]*):[A-Za-z_]", xml))
    used |= set(re.findall(rb"\s([A-Za-z_][\w.-]*):[\w.-]+=", xml))
    declared = set(re.findall(rb"xmlns:([A-Za-z_][\w.-]*)=", xml)) | {b"xml", b"xmlns"}
    missing = sorted(used - declared)
    if not missing:
        return xml
    names = b" ".join(b'xmlns:%s="urn:gripper-cvae:undeclared:%s"' % (p, p) for p in missing)
    return re.sub(rb"<robot\b", b"<robot " + names, xml, count=1)


def link_meshes(urdf: yourdfpy.URDF, urdf_path: Path, links: list[str]) -> dict[str, trimesh.Trimesh]:
    """Visual geometry of ``links`` as one mesh per link, in the link frame (metres).

    Links without visual geometry are left out of the result.
    """
    out = {}
    for name in links:
        parts = []
        for visual in urdf.link_map[name].visuals:
            mesh = _geometry(visual.geometry, urdf_path, name)
            if mesh is None:
                continue
            if visual.origin is not None:
                mesh.apply_transform(visual.origin)
            parts.append(mesh)
        if parts:
            mesh = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
            if len(mesh.faces) and mesh.area > 0:
                out[name] = mesh
    return out


@functools.lru_cache(maxsize=256)
def _read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a mesh file, read once per process: CAD exports name the same
    part file for many links (a LEAP-type hand's 103 visuals use 25 files)."""
    mesh = trimesh.load(str(path), force="mesh", process=False)
    if not len(mesh.faces):  # trimesh reads a truncated or corrupt STL as an empty mesh
        raise ValueError("the file holds no triangles")
    vertices, faces = np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces)
    vertices.setflags(write=False)
    faces.setflags(write=False)
    return vertices, faces


def _geometry(geom: yourdfpy.Geometry, urdf_path: Path, link: str) -> trimesh.Trimesh | None:
    if geom.box is not None:
        return trimesh.creation.box(extents=geom.box.size)
    if geom.cylinder is not None:
        return trimesh.creation.cylinder(radius=geom.cylinder.radius, height=geom.cylinder.length, sections=32)
    if geom.sphere is not None:
        return trimesh.creation.icosphere(subdivisions=3, radius=geom.sphere.radius)
    if geom.mesh is None:
        return None
    path = resolve_mesh_path(geom.mesh.filename, urdf_path)
    if path is None:
        raise GripperError(f"link '{link}' uses mesh '{geom.mesh.filename}', which does not exist "
                           f"(looked relative to {urdf_path.parent} and, for package://, its parents); "
                           f"copy the mesh there or fix the filename", file=urdf_path)
    try:
        vertices, faces = _read_mesh(path)
    except Exception as exc:
        raise GripperError(f"could not read mesh of link '{link}' ({exc})", file=path) from None
    mesh = trimesh.Trimesh(vertices=vertices.copy(), faces=faces.copy(), process=False)
    if geom.mesh.scale is not None:
        mesh.apply_scale(geom.mesh.scale)
    return mesh
