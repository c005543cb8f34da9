"""The precision a run trains at when its config leaves ``trainer.precision`` unset: the hardware's fastest.

bf16 autocast pays only where the hardware computes in bf16. On a CPU without AVX512-BF16 or AMX
units every bf16 operation is emulated through float32 conversions: there the default loop ran
4.3x slower in bf16 autocast than in float32 (docs/training.md, "Speed"), where CPUs with those
units and GPUs train faster in bf16. So:

* a CUDA GPU (``accelerator`` ``gpu``, ``cuda`` or ``auto`` with one present): ``bf16-mixed`` where
  it supports bf16, else ``32-true``;
* a CPU: ``bf16-mixed`` where ``/proc/cpuinfo`` lists ``avx512_bf16`` or ``amx_bf16``, else ``32-true``.

An explicit ``--trainer.precision`` always wins. ``gripper-cvae fit`` prints the choice and why.

>>> fastest_precision("cpu", cpuinfo="flags : fpu avx2 avx512f")
('32-true', 'this CPU has no bf16 units (avx512_bf16, amx_bf16): float32 trains faster than bf16 autocast')
>>> fastest_precision("cpu", cpuinfo="flags : fpu avx512f avx512_bf16")[0]
'bf16-mixed'
"""

from __future__ import annotations

from pathlib import Path

import torch

BF16_FLAGS = ("avx512_bf16", "amx_bf16")
"""``/proc/cpuinfo`` flags of CPUs that compute in bf16."""


def cpu_bf16_flags(cpuinfo: str | None = None) -> list[str]:
    """Which of :data:`BF16_FLAGS` the CPU has (``cpuinfo``: the text of ``/proc/cpuinfo``, read if ``None``;
    none where the file does not exist, as on macOS and Windows)."""
    if cpuinfo is None:
        path = Path("/proc/cpuinfo")
        cpuinfo = path.read_text() if path.is_file() else ""
    flags = {word for line in cpuinfo.splitlines() if line.startswith("flags") for word in line.split()}
    return [f for f in BF16_FLAGS if f in flags]


def fastest_precision(accelerator: str = "auto", cpuinfo: str | None = None) -> tuple[str, str]:
    """``(precision, why)``: the Lightning precision the hardware trains fastest at (module docstring)
    for ``accelerator`` (``trainer.accelerator``: ``auto``, ``cpu``, ``gpu``, ``cuda``, ...), and a
    sentence saying why."""
    accelerator = str(accelerator or "auto").lower()
    if accelerator in ("gpu", "cuda") or (accelerator == "auto" and torch.cuda.is_available()):
        if torch.cuda.is_available() and torch.cuda.is_bf16_supported():
            return "bf16-mixed", f"{torch.cuda.get_device_name()} computes in bf16"
        return "32-true", "this GPU has no bf16 arithmetic"
    if accelerator not in ("auto", "cpu"):
        return "32-true", f"accelerator {accelerator}: float32, the precision every device supports"
    found = cpu_bf16_flags(cpuinfo)
    if found:
        return "bf16-mixed", f"this CPU has bf16 units ({', '.join(found)})"
    return "32-true", (f"this CPU has no bf16 units ({', '.join(BF16_FLAGS)}): float32 trains faster than bf16 "
                       f"autocast")
