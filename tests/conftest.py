"""Shared fixtures: a small two-finger gripper written on the fly, for fast tests and bad inputs."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers import write_gripper


@pytest.fixture
def pincer(tmp_path, monkeypatch) -> Path:
    """A valid gripper folder: palm + two 2-link fingers, the right tip mimicking the left (3 actuated joints).

    Its parent is on ``GRIPPER_CVAE_PATH``, as a user puts a folder they trust: the checkpoints
    trained on it then name a known gripper (a folder path inside a checkpoint is never loaded)."""
    monkeypatch.setenv("GRIPPER_CVAE_PATH", str(tmp_path))
    return write_gripper(tmp_path / "pincer")
