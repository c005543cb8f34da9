"""The blocked reductions against torch's own over the shapes a view's refinement and score reduce.

Usage: python benchmarks/reductions.py [--rounds 40]

On one CPU thread, the medians of ``--rounds`` calls of ``min(-1)`` against
:func:`~gripper_cvae.inference.reductions.blocked_min` and of ``max(-1)`` against
:func:`~gripper_cvae.inference.reductions.blocked_max` (values and indices both) on random
``(batch, rows, columns)`` tensors of the shapes the refinement and the viewpoint's score reduce:
the coarse match over 1,024 surface samples, the view term's nearest of 512 observed points and
nearest ray for a few hundred facing samples, and the score's rays for 16 hypotheses.
"""

from __future__ import annotations

import argparse

import torch

from gripper_cvae.inference.reductions import blocked_max, blocked_min
from gripper_cvae.timing import median_ms

CASES = [  # (where, the reduction, its shape)
    ("the coarse match, 1 view", "min", (1, 512, 1024)),
    ("the view term's nearest observed points, 4 hypotheses", "min", (4, 512, 512)),
    ("the view term's rays, 4 hypotheses", "max", (4, 512, 512)),
    ("the view score's rays, 16 hypotheses", "max", (16, 256, 512)),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=40)
    args = parser.parse_args()
    torch.set_num_threads(1)
    gen = torch.Generator().manual_seed(0)
    print(f"one thread; ms, medians of {args.rounds}")
    print("| reduction | shape | torch | blocked | torch / blocked |\n| --- | --- | --- | --- | --- |")
    for name, op, shape in CASES:
        d = torch.randn(*shape, generator=gen)
        ours = blocked_min if op == "min" else blocked_max
        theirs, mine = (median_ms(run, args.rounds, warmup=3) for run in (lambda: getattr(d, op)(-1), lambda: ours(d)))
        print(f"| {op}: {name} | {tuple(shape)} | {theirs:.2f} | {mine:.2f} | {theirs / mine:.2f} |")


if __name__ == "__main__":
    main()
