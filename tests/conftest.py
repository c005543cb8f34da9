"""Shared fixtures: a small two-finger gripper written on the fly, for fast tests and bad inputs."""

from __future__ import annotations

from pathlib import Path

import pytest

FINGER = """
  <link name="{f}_prox"><visual><origin xyz="0 0 0.02"/><geometry><box size="0.015 0.015 0.04"/></geometry></visual></link>
  <link name="{f}_dist"><visual><origin xyz="0 0 0.015"/><geometry><cylinder radius="0.007" length="0.03"/></geometry></visual></link>
  <joint name="{f}_base" type="revolute">
    <parent link="palm"/><child link="{f}_prox"/><origin xyz="{x} 0 0.04"/><axis xyz="-1 0 0"/>
    <limit lower="-0.3" upper="1.2" effort="1" velocity="1"/>
  </joint>
  <joint name="{f}_tip" type="revolute">
    <parent link="{f}_prox"/><child link="{f}_dist"/><origin xyz="0 0 0.04"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="1.5" effort="1" velocity="1"/>{mimic}
  </joint>"""

MIMIC = '\n    <mimic joint="left_tip" multiplier="0.5" offset="0.1"/>'


def pincer_urdf(palm_geometry: str = '<box size="0.08 0.02 0.08"/>') -> str:
    fingers = FINGER.format(f="left", x=-0.025, mimic="") + FINGER.format(f="right", x=0.025, mimic=MIMIC)
    return (f'<?xml version="1.0"?>\n<robot name="pincer">\n  <link name="palm"><visual><geometry>{palm_geometry}'
            f'</geometry></visual></link>{fingers}\n</robot>\n')


MANIFEST = """\
description: two-finger test gripper
model:
  urdf: pincer.urdf
palm:
  normal: [0, 1, 0]
collision:
  delta: 0.02
clouds:
  surface_points: 3000
  min_points_per_link: 200
"""


def write_gripper(folder: Path, manifest: str = MANIFEST, urdf: str | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "gripper.yaml").write_text(manifest)
    (folder / "pincer.urdf").write_text(pincer_urdf() if urdf is None else urdf)
    return folder


@pytest.fixture
def pincer(tmp_path) -> Path:
    """A valid gripper folder: palm + two 2-link fingers, the right tip mimicking the left (3 actuated joints)."""
    return write_gripper(tmp_path / "pincer")
