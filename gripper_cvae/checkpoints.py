"""Reading checkpoint and tensor files safely: ``torch.load(..., weights_only=True)`` only.

A ``.ckpt`` or ``.pt`` file is a pickle, and unpickling an arbitrary file runs whatever
code it names. Every file the framework reads with ``torch.load`` (checkpoints handed to
``load_model``, ``fit|validate|test|predict --ckpt_path``, ``evaluate --ckpt``, ``export
--ckpt_path``, MultiDex ``.pt`` joint files) goes through :func:`read_torch_file`, which
uses PyTorch's restricted unpickler: tensors, numbers, strings, lists, tuples and dicts,
nothing callable. A file that asks for anything else is refused with a
:class:`~gripper_cvae.errors.GripperError` naming the file and what it asked for; nothing
from it runs. The checkpoints gripper-cvae writes hold only those types (tested).

The messages never suggest the unrestricted loader: a file that needs it is not one of ours.
"""

from __future__ import annotations

import io
import re
import warnings
from pathlib import Path
from typing import Any

import torch

from .errors import GripperError


def read_torch_file(path: str | Path, what: str = "checkpoint") -> Any:
    """``torch.load(path, weights_only=True)`` on the CPU, every failure a :class:`GripperError`.

    Args:
        path: the file.
        what: what the file should be, for the messages (``"checkpoint"``, ``"MultiDex .pt file"``).
    """
    path = Path(path)
    if not path.is_file():
        raise GripperError(f"{what} file not found", file=path)
    data = path.read_bytes()
    try:
        with warnings.catch_warnings():  # torch's note on a foreign pickle protocol: the error below says more
            warnings.simplefilter("ignore", UserWarning)
            return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises UnpicklingError, RuntimeError, EOFError, ... for bad files
        raise GripperError(_reason(exc, what, data[:4] == b"PK\x03\x04"), file=path) from None


def read_checkpoint(path: str | Path) -> dict:
    """A gripper-cvae (Lightning) checkpoint as a dict: :func:`read_torch_file` plus a check
    that it holds a model's ``state_dict`` and ``hyper_parameters``."""
    ckpt = read_torch_file(path)
    missing = [k for k in ("state_dict", "hyper_parameters") if not (isinstance(ckpt, dict) and k in ckpt)]
    if missing:
        raise GripperError(f"is not a gripper-cvae checkpoint: it has no {' or '.join(missing)} "
                           f"(a checkpoint written by `gripper-cvae fit` has both)", file=path)
    return ckpt


def _reason(exc: Exception, what: str, zipped: bool = False) -> str:
    """Why ``torch.load`` failed, in words; ``zipped``: the file starts as torch.save's zip does."""
    text = str(exc)
    wanted = re.search(r"GLOBAL ([\w.]+)", text)
    if wanted:  # the restricted unpickler met a global (a class or function to call): the file wants to run code
        return (f"refused: the file asks to load the Python object '{wanted.group(1)}', and a {what} written by "
                f"gripper-cvae holds only tensors and plain values; nothing from the file was run. Use a {what} "
                f"you trust")
    if isinstance(exc, (EOFError, RuntimeError)) or zipped:  # torch.save's format, cut short or damaged
        first = text.splitlines()[0].split(". This is")[0][:160] if text else type(exc).__name__
        return f"is not a readable {what}: it is truncated or corrupt ({type(exc).__name__}: {first})"
    return f"is not a readable {what}: it is not a file written by torch.save ({type(exc).__name__})"


TRAINING_STATE = ("optimizer_states", "lr_schedulers")
"""What a checkpoint keeps only to resume training: Adam's moments (twice the weights' size)."""


def for_inference(source: str | Path, target: str | Path) -> Path:
    """Write ``source``'s checkpoint without :data:`TRAINING_STATE` to ``target`` (how the shipped
    models are made: ``load_model`` and ``predict`` read it as they read the full one, a third of
    the size; ``fit --ckpt_path`` cannot resume from it). Returns ``target``."""
    ckpt = read_checkpoint(source)
    for key in TRAINING_STATE:
        ckpt.pop(key, None)
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    torch.save(ckpt, target)
    return target
