"""Argument types shared by the argparse verbs: a bad number is named by argparse (exit 2), not a traceback."""

from __future__ import annotations

import argparse


def positive(text: str) -> int:
    """An integer of at least 1 (``--configs``, ``--num-points``, ``--num-samples``)."""
    return _at_least(text, 1)


def count(text: str) -> int:
    """An integer of at least 0 (``--refine-steps 0`` skips a column)."""
    return _at_least(text, 0)


def _at_least(text: str, least: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least {least}, got {value}")
    return value
