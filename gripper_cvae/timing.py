"""The one timer: the median wall time of repeated calls, optionally on one CPU thread.

Used by ``gripper-cvae evaluate``'s time rows and by every script in ``benchmarks/``, so
that their figures are the same statistic (a median after a warm-up call).

>>> ms = median_ms(lambda: sum(range(1000)), repeats=5)
>>> ms > 0
True
"""

from __future__ import annotations

import statistics
import time
from contextlib import contextmanager
from typing import Callable, Iterator

import torch


def median_ms(run: Callable[[], object], repeats: int, warmup: int = 1) -> float:
    """Median wall time of ``run()`` over ``repeats`` calls after ``warmup`` untimed ones, in ms."""
    for _ in range(warmup):
        run()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


@contextmanager
def threads(count: int) -> Iterator[None]:
    """Run the block with ``count`` torch intra-op threads (a controller calls the model on one)."""
    before = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before)
