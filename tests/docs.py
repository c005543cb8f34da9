"""Reading the project's documents: their markdown tables and the figures printed in them.

Used by the tests that hold the shipped models to their documented figures
(``tests/model/test_pretrained.py``) and by the test that keeps every copy of a figure equal to
its source (``tests/test_docs_agree.py``).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
RELATIVE = 0.02
"""A documented figure holds within 2%: the same model on the same clouds differs by rounding alone,
so a regression of a few percent fails."""


def documented(cell: str):
    """``pytest.approx`` of a table cell (``"0.071 ± 0.027"``, ``"0.229"``): its value within
    :data:`RELATIVE`, or half a unit of its last printed digit where that is more."""
    text = cell.split("±")[0].strip().rstrip("%")
    decimals = len(text.split(".")[1]) if "." in text else 0
    value = float(text)
    return pytest.approx(value, rel=RELATIVE, abs=0.5 * 10 ** -decimals)


def markdown_table(path: Path, first_header: str, column: str | None = None, section: str | None = None
                   ) -> list[dict[str, str]]:
    """The rows of the first table in ``path`` whose header starts with ``| first_header |`` (and
    has a column ``column``; and comes after the heading line ``section``, e.g. ``"## The LEAP any-frame
    model"``), each a dict from column header to cell text."""
    lines = path.read_text().splitlines()
    after = 0 if section is None else lines.index(section)
    start = next(i for i, line in enumerate(lines) if i > after and line.startswith(f"| {first_header} |")
                 and (column is None or f"| {column} |" in line))
    header = [c.strip() for c in lines[start].strip("|").split("|")]
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append(dict(zip(header, (c.strip() for c in line.strip("|").split("|")))))
    return rows


def prose(path: Path) -> str:
    """The text of ``path`` with every run of whitespace (line breaks included) as one space, so a
    sentence is found whatever its line wrapping."""
    return re.sub(r"\s+", " ", path.read_text())


def leading_number(cell: str) -> float:
    """The first number of a cell (``"0.071 ± 0.027"`` -> 0.071, ``"98.40%"`` -> 98.4)."""
    match = re.search(r"-?\d+(?:,\d{3})*(?:\.\d+)?", cell)
    if match is None:
        raise ValueError(f"no number in the cell {cell!r}")
    return float(match.group().replace(",", ""))
