"""Shared fixtures: a small two-finger gripper written on the fly, for fast tests and bad inputs."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers import write_gripper


@pytest.fixture
def pincer(tmp_path) -> Path:
    """A valid gripper folder: palm + two 2-link fingers, the right tip mimicking the left (3 actuated joints)."""
    return write_gripper(tmp_path / "pincer")
