"""Reductions over a long last dimension that are faster than torch's own on a CPU.

``min(-1)`` and ``max(-1)`` (values and indices) over the last dimension have no vectorised kernel
on a CPU (one thread walks each row element by element), while ``amin`` and ``amax`` do.
:func:`blocked_min` and :func:`blocked_max` find the same values and indices through them over
blocks: 1.5 to 2.4 times as fast over the shapes a refinement step and a view's score reduce
(``benchmarks/reductions.py``, docs/inference.md, section 2).
"""

from __future__ import annotations

import torch

BLOCK = 32
"""Block length of the blocked reductions; the coarse surface samples are padded to a multiple of it."""


def blocked_min(d: torch.Tensor, block: int = BLOCK) -> tuple[torch.Tensor, torch.Tensor]:
    """``d.min(-1)`` for ``(..., M)``: the least values ``(...)`` and their indices ``(...)``, the first
    of equal minima, as ``argmin`` gives it (``M`` not a multiple of ``block``: ``min`` itself). The
    blocks' minima (``amin``), the first block holding the least, then the first least within it.

    >>> d = torch.tensor([[3.0, 1.0, 2.0, 1.0, 5.0, 0.5, 0.5, 9.0]])
    >>> blocked_min(d, block=2)
    (tensor([0.5000]), tensor([5]))
    """
    return _blocked(d, block, largest=False)


def blocked_max(d: torch.Tensor, block: int = BLOCK) -> tuple[torch.Tensor, torch.Tensor]:
    """``d.max(-1)`` for ``(..., M)``, as :func:`blocked_min` finds ``d.min(-1)``: the greatest values
    ``(...)`` and the first index of each ``(...)``."""
    return _blocked(d, block, largest=True)


def _blocked(d: torch.Tensor, block: int, largest: bool) -> tuple[torch.Tensor, torch.Tensor]:
    m = d.shape[-1]
    if m % block:
        return d.max(-1) if largest else d.min(-1)
    blocks = d.unflatten(-1, (m // block, block))
    extreme = blocks.amax(-1) if largest else blocks.amin(-1)  # (..., M / block)
    value, first = extreme.max(-1, keepdim=True) if largest else extreme.min(-1, keepdim=True)
    inner = blocks.gather(-2, first[..., None].expand(*first.shape, block)).squeeze(-2)  # (..., block)
    inner = inner.argmax(-1) if largest else inner.argmin(-1)
    return value.squeeze(-1), first.squeeze(-1) * block + inner
