"""Every figure printed in more than one document is the same in each.

A figure has one source, a table cell in the document that measured it (Table I and the
any-frame table in docs/pretrained.md, the all-grippers table in docs/grippers.md, the one-view
table in docs/inference.md, the training-time figures in docs/training.md); the other documents
quote it. The quotes are listed here, each as the sentence it sits in (a regular expression over
the document with its line breaks as spaces) and the source of each number in it. A quote must
print its source rounded to the quote's own digits: a remeasured table fails here until every
quote follows it, and a reworded sentence fails until its entry here follows it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.docs import DOCS, ROOT, leading_number, markdown_table, prose


@dataclass(frozen=True)
class Cell:
    """One source figure: the table in ``doc`` whose header starts with ``| first |`` and has
    ``column``, its row whose cells match ``row``, that row's ``column``; ``scale`` converts it to
    the quote's unit (100: a ratio quoted in %)."""

    doc: str
    first: str
    row: tuple[tuple[str, str], ...]
    column: str
    scale: float = 1.0

    def value(self, root: Path = ROOT) -> float:
        """The cell's leading number (times ``scale``) in the documents under ``root``."""
        rows = markdown_table(doc_path(self.doc, root), self.first, self.column)
        found = [r for r in rows if all(r.get(k) == v for k, v in self.row)]
        assert len(found) == 1, f"{self.doc}: {len(found)} rows of the {self.first!r} table match {dict(self.row)}"
        return leading_number(found[0][self.column]) * self.scale


def table_one(row: str, column: str) -> Cell:
    """A cell of docs/pretrained.md's tables (Table I, or the any-frame table by its column)."""
    return Cell("pretrained.md", "Metric", (("Metric", row),), column)


ANY_COMPLETE = "dense-any-frame (joints: dense), complete, random frame"
ANY_REFINED = ANY_COMPLETE + " + refinement (8 steps)"
ANY_VIEW = "dense-any-frame (joints: dense), one view"


def any_frame(row: str, column: str = ANY_COMPLETE) -> Cell:
    return table_one(row, column)


def gripper(name: str, column: str, scale: float = 1.0) -> Cell:
    return Cell("grippers.md", "gripper", (("gripper", name),), column, scale)


def one_view(viewpoint: str, k: int, refined: int, column: str = "within 10 deg") -> Cell:
    return Cell("inference.md", "case", (("case", "pinhole view, 1 mm range noise"), ("viewpoint", viewpoint),
                                         ("K", str(k)), ("refined", str(refined))), column)


JOINT, ROTATION, TRANSLATION = "Mean joint error (rad)", "Rotation error (degrees)", "Translation error of the root frame (mm)"
CONVERGED, TIME1 = "Converged: rotation error under 10 degrees (%)", "Time per cloud, batch of 1 (ms)"
CARTESIAN, CARTESIAN_PCT = "Mean Cartesian error, moving keypoints (mm)", "Mean Cartesian error (% of each keypoint's reach)"
LOW_JOINT, LOW_CART = ("Mean of lowest joint error per batch of 100, the paper's (rad)",
                       "Mean of lowest Cartesian error per batch of 100, the paper's (mm)")
REFINED = "dense + refinement (8 steps, 500 clouds)"

QUOTES: list[tuple[str, str, tuple[Cell, ...]]] = [
    # the any-frame pair on complete clouds in a random frame, alone and refined
    ("README.md", r"on complete clouds in a random frame (\S+) rad and (\S+) degrees, (\S+) rad and (\S+) degrees refined",
     (any_frame(JOINT), any_frame(ROTATION), any_frame(JOINT, ANY_REFINED), any_frame(ROTATION, ANY_REFINED))),
    ("inference.md", r"on complete clouds in a random frame (\S+) degrees, (\S+) mm and (\S+) rad alone, (\S+) degrees, "
                     r"(\S+) mm and (\S+) rad after eight refinement steps \((\S+)% of clouds within 10 degrees\), (\S+) ms "
                     r"per cloud .*?\((\S+) ms without the refinement; goal 20 ms\); on one view (\S+) degrees",
     (any_frame(ROTATION), any_frame(TRANSLATION), any_frame(JOINT), any_frame(ROTATION, ANY_REFINED),
      any_frame(TRANSLATION, ANY_REFINED), any_frame(JOINT, ANY_REFINED), any_frame(CONVERGED, ANY_REFINED),
      any_frame(TIME1, ANY_REFINED), any_frame(TIME1), any_frame(ROTATION, ANY_VIEW))),
    ("pretrained.md", r"for the model alone \((\S+) rad, (\S+) degrees, (\S+) mm; goals .*?for the refined answer "
                      r"\((\S+) rad, (\S+) degrees, (\S+) mm; goals \S+ rad, \S+ degrees, \S+ mm; (\S+)% of clouds",
     (any_frame(JOINT), any_frame(ROTATION), any_frame(TRANSLATION), any_frame(JOINT, ANY_REFINED),
      any_frame(ROTATION, ANY_REFINED), any_frame(TRANSLATION, ANY_REFINED), any_frame(CONVERGED, ANY_REFINED))),
    ("pretrained.md", r"On one view it is far from the goals \((\S+) degrees, (\S+)% within 10 degrees",
     (any_frame(ROTATION, ANY_VIEW), any_frame(CONVERGED, ANY_VIEW))),
    # one pinhole view of the hand alone
    ("README.md", r"one pinhole view of the Allegro: (\S+)% of views within 10 degrees with 64 hypotheses, against (\S+)% "
                  r"ranked by the whole hand, and (\S+)% with the 4 best refined",
     (one_view("origin", 64, 1), one_view("none", 64, 1), one_view("origin", 64, 4))),
    ("inference.md", r"the viewpoint takes the share within 10 degrees from (\S+)% to (\S+)% \(K = 16\) and from (\S+)% to "
                     r"(\S+)% \(K = 64\); refining the 4 best hypotheses adds \S+(?: to \S+)? points? \((\S+)%, (\S+) degrees\)",
     (one_view("none", 16, 1), one_view("origin", 16, 1), one_view("none", 64, 1), one_view("origin", 64, 1),
      one_view("origin", 64, 4), one_view("origin", 64, 4, "rotation (deg)"))),
    # Table I, quoted against the paper's figures
    ("README.md", r"every mean Cartesian cell, in mm and % \(dense (\S+) mm, (\S+)%; handprint (\S+) mm, (\S+)%; cluster "
                  r"(\S+) mm, (\S+)%\), the dense model's joint error \((\S+) rad\), the cluster model in every cell "
                  r"\((\S+) rad; lowest per batch (\S+) rad, (\S+) mm\), and the handprint model's lowest Cartesian "
                  r"error per batch \((\S+) mm\)",
     (table_one(CARTESIAN, "dense"), table_one(CARTESIAN_PCT, "dense"), table_one(CARTESIAN, "handprint"),
      table_one(CARTESIAN_PCT, "handprint"), table_one(CARTESIAN, "cluster"), table_one(CARTESIAN_PCT, "cluster"),
      table_one(JOINT, "dense"), table_one(JOINT, "cluster"), table_one(LOW_JOINT, "cluster"),
      table_one(LOW_CART, "cluster"), table_one(LOW_CART, "handprint"))),
    ("README.md", r"the dense model's lowest joint error per batch \((\S+) against \S+ rad\) and lowest Cartesian error "
                  r"per batch \((\S+) against \S+ mm\), and the handprint model's joint error \((\S+) against \S+ rad\) "
                  r"and lowest joint error per batch \((\S+) against",
     (table_one(LOW_JOINT, "dense"), table_one(LOW_CART, "dense"), table_one(JOINT, "handprint"),
      table_one(LOW_JOINT, "handprint"))),
    ("README.md", r"The dense model refined through FK is ahead in every cell \((\S+) rad, (\S+) mm, (\S+)%",
     (table_one(JOINT, REFINED), table_one(CARTESIAN, REFINED), table_one(CARTESIAN_PCT, REFINED))),
    # every shipped model's error, quoted from the all-grippers table
    ("grippers.md", r"\(the Barrett within (\S+) rad, the 2F-85 within (\S+) rad\), the Robotiq 3-Finger at (\S+)% "
                    r"\([^)]*\), the Allegro and the Shadow hand at (\S+)% and (\S+)%",
     (gripper("barrett", "joint error (rad)"), gripper("robotiq_2f85", "joint error (rad)"),
      gripper("robotiq_3f", "ratio", 100), gripper("allegro", "ratio", 100), gripper("shadow", "ratio", 100))),
    ("grippers.md", r"--grippers leap --per-joint` \(\S+\), (\S+) rad against (\S+),",
     (gripper("leap", "joint error (rad)"), gripper("leap", "mid-range guess (rad)"))),
    ("training.md", r"shadow/pretrained/dense.ckpt` \(docs/grippers.md's table: (\S+) rad, (\S+)% of the",
     (gripper("shadow", "joint error (rad)"), gripper("shadow", "ratio", 100))),
    ("training.md", r"leap/pretrained/dense.ckpt` \(docs/grippers.md's table: (\S+) rad, (\S+)% of the",
     (gripper("leap", "joint error (rad)"), gripper("leap", "ratio", 100))),
    ("training.md", r"robotiq_3f/pretrained/dense.ckpt` \(docs/grippers.md's table: (\S+) rad, (\S+)% of the",
     (gripper("robotiq_3f", "joint error (rad)"), gripper("robotiq_3f", "ratio", 100))),
]


def doc_path(name: str, root: Path = ROOT) -> Path:
    """Where document ``name`` lives under the checkout ``root``: the README at the top, the rest in docs/."""
    return root / name if name == "README.md" else root / "docs" / name


def printed_equal(quote: str, source: float) -> bool:
    """Whether ``quote`` (as printed, ``"0.33"``, ``"75.5"``) is ``source`` rounded to its digits."""
    decimals = len(quote.split(".")[1]) if "." in quote else 0
    return abs(float(quote) - source) <= 0.5 * 10 ** -decimals + 1e-9


def disagreements(doc: str, pattern: str, cells: tuple[Cell, ...], root: Path = ROOT) -> list[str]:
    """What the quote ``pattern`` in ``doc`` prints unlike its source cells, under the checkout ``root``."""
    match = re.search(pattern, prose(doc_path(doc, root)))
    if match is None:
        return [f"{doc}: the sentence {pattern!r} is gone; quote the figures again or update its entry"]
    assert len(match.groups()) == len(cells), f"{doc}: {len(match.groups())} figures quoted, {len(cells)} sources"
    return [f"{doc} quotes {quote} where {cell.doc} says {cell.value(root):g} ({dict(cell.row)}, {cell.column!r})"
            for quote, cell in zip((g.rstrip(".,;") for g in match.groups()), cells)
            if not printed_equal(quote, cell.value(root))]


@pytest.mark.parametrize("doc, pattern, cells", QUOTES, ids=[f"{q[0]}:{q[1][:40]}" for q in QUOTES])
def test_a_quoted_figure_prints_its_source(doc, pattern, cells):
    assert not disagreements(doc, pattern, cells)


def test_the_readmes_table_one_is_docs_pretrained_table_one_cell_for_cell():
    """The README's Table I is a column subset of docs/pretrained.md's: every cell the same text."""
    readme = markdown_table(ROOT / "README.md", "Metric")
    source = {r["Metric"]: r for r in markdown_table(DOCS / "pretrained.md", "Metric", "dense: generic")}
    assert len(readme) >= 16 and set(r["Metric"] for r in readme) <= set(source)
    differ = [(r["Metric"], column, cell, source[r["Metric"]].get(column))
              for r in readme for column, cell in r.items() if source[r["Metric"]].get(column) != cell]
    assert not differ, f"README.md's Table I differs from docs/pretrained.md's: {differ}"


def test_a_source_remeasured_without_its_quotes_fails(tmp_path):
    """The LEAP row of the all-grippers table moved by 10%: the quotes of it in docs/grippers.md and
    docs/training.md no longer agree, and the other quotes still do."""
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text((ROOT / "README.md").read_text())
    for doc in DOCS.glob("*.md"):
        (tmp_path / "docs" / doc.name).write_text(doc.read_text())
    table = tmp_path / "docs" / "grippers.md"
    row = "| leap | 16 | 80% | dense/handprint/cluster | "
    text = table.read_text()
    value = leading_number(text.split(row)[1])
    table.write_text(text.replace(row + f"{value:.3f}", row + f"{value * 1.1:.3f}"))
    failing = {(doc, pattern) for doc, pattern, cells in QUOTES if disagreements(doc, pattern, cells, tmp_path)}
    leap = {(doc, pattern) for doc, pattern, cells in QUOTES if any(c.row == (("gripper", "leap"),)
                                                                    and c.column == "joint error (rad)" for c in cells)}
    assert len(leap) == 2 and failing == leap


def test_the_learning_checks_table_is_the_tests_own():
    """docs/grippers.md's table of learning checks prints tests/test_learning.py's measurements and bars."""
    from tests import test_learning as learning

    families = {"AMD EPYC": "AuthenticAMD AVX2 32-true", "Intel Xeon": "GenuineIntel AVX512 32-true"}
    assert set(families.values()) == set(learning.MEASURED), "each measured family has its columns"
    rows = markdown_table(DOCS / "grippers.md", "check", "bar on other families")
    assert [r["check"] for r in rows] == list(learning.WIDEST)
    for r in rows:
        check = r["check"]
        printed: dict[str, float | None] = {"widest read anywhere": learning.WIDEST[check],
                                            "bar on other families": learning.bar_of(check, "")}
        for machine, family in families.items():
            measured = check in learning.MEASURED[family]
            printed[f"{machine}: measured"] = learning.MEASURED[family][check] if measured else None
            printed[f"{machine}: bar"] = learning.bar_of(check, family) if measured else None
        wrong = {k: (r[k], v) for k, v in printed.items()
                 if not (r[k] == "-" if v is None else printed_equal(r[k].rstrip("%"), v))}
        assert not wrong, f"docs/grippers.md, learning check {check!r}: printed, and the test's own: {wrong}"


def test_the_main_jobs_time_is_the_measured_one_everywhere():
    """The default run's wall time, measured in docs/training.md, as the README and the config quote it."""
    measured = re.search(r"time OMP_NUM_THREADS=1 gripper-cvae fit --config configs/default.yaml ``` took (\d+) s "
                         r"\((\S+) minutes", prose(DOCS / "training.md"))
    assert measured, "docs/training.md no longer gives the default run's measured time"
    seconds, minutes = int(measured.group(1)), measured.group(2)
    assert printed_equal(minutes, seconds / 60)
    readme = re.search(r"21,000 steps: (\d+) minutes on one thread of this project's 2-core AMD EPYC",
                       prose(ROOT / "README.md"))
    config = re.search(r"# 21,000 steps took (\d+) minutes on one thread", (ROOT / "configs/default.yaml").read_text())
    assert readme and config
    assert printed_equal(readme.group(1), seconds / 60) and printed_equal(config.group(1), seconds / 60)
