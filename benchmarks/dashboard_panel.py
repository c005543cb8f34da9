"""Render a fit's 3D dashboard panel to a PNG: what W&B's turning ``val/hands`` panel shows.

Usage: python benchmarks/dashboard_panel.py [RUN_FOLDER] [-o docs/dashboard_panel.png]

RUN_FOLDER is an offline W&B run of ``gripper-cvae fit`` (default: the newest under
``outputs/wandb``); the newest ``val/hands`` panel in its ``files/media/object3D`` is drawn from its
own JSON (the cloud grey, the true keypoints green, the predicted red, the skeletons and an
any-frame model's root axes as lines) with matplotlib, from two sides. W&B's own 3D view needs its
server; this draws the same data offline.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gripper_cvae.plotting import panel_figure, save


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", nargs="?", type=Path, help="an offline W&B run folder (default: the newest)")
    parser.add_argument("-o", "--output", type=Path, default=Path("docs/dashboard_panel.png"))
    args = parser.parse_args()
    run = args.run or max(Path("outputs/wandb").glob("offline-run-*"), key=lambda p: p.stat().st_mtime, default=None)
    panels = sorted((run / "files/media/object3D/val").glob("hands_*.pts.json"),
                    key=lambda p: int(p.name.split("_")[1])) if run else []
    if not panels:
        raise SystemExit(f"no val/hands panel under {run or 'outputs/wandb'}: run gripper-cvae fit first")
    title = f"val/hands, the last drawn ({run.name})"
    print(f"wrote {save(panel_figure(json.loads(panels[-1].read_text()), title), args.output)}")


if __name__ == "__main__":
    main()
