"""Keep freed tensor memory in the process on glibc, for CPU training and inference speed.

glibc's ``malloc`` hands each allocation above a size threshold to its own ``mmap`` and
returns it to the system on ``free``; a PointNet step allocates and frees activations of
tens of megabytes many times, so every step pays fresh page faults. Measured on this
project's CPU (``benchmarks/train.py --allocator system`` vs the default): the default model's
training step runs about 1.8x faster with the heap kept. The price is that the process keeps
its peak memory until it exits, as jemalloc and tcmalloc (which PyTorch's CPU tuning guide
recommends) also do.
"""

from __future__ import annotations

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4  # from glibc's malloc.h


def keep_freed_memory() -> bool:
    """Tell glibc malloc to serve large blocks from the heap and not to trim it.

    Returns ``False`` (and changes nothing) where the C library is not glibc.
    """
    name = ctypes.util.find_library("c")
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError, TypeError):
        return False
    return bool(mallopt(_M_MMAP_MAX, 0)) and bool(mallopt(_M_TRIM_THRESHOLD, 2 ** 31 - 1))
