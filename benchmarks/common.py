"""What the benchmark scripts share: a model with held-out clouds of its own kind, a training step.

Run the scripts from the repository root (``python benchmarks/NAME.py``); their timer is
:func:`gripper_cvae.timing.median_ms`, the one ``gripper-cvae evaluate`` uses.
"""

from __future__ import annotations

import argparse
import contextlib

import torch

from gripper_cvae.allocator import keep_freed_memory
from gripper_cvae.data.held_out import held_out_clouds, held_out_joints
from gripper_cvae.model.cvae import GripperCVAE, load_model
from gripper_cvae.model.pretrained import pretrained_checkpoint


def add_model_arguments(parser: argparse.ArgumentParser, clouds: int) -> None:
    """``--ckpt`` (default: the shipped Allegro dense model), ``--clouds`` and ``--seed``."""
    parser.add_argument("--ckpt", help="checkpoint (default: the shipped Allegro dense model)")
    parser.add_argument("--clouds", type=int, default=clouds, help=f"held-out clouds (default {clouds})")
    parser.add_argument("--seed", type=int, default=0)


def model_and_clouds(args: argparse.Namespace) -> tuple[GripperCVAE, torch.Tensor, torch.Tensor]:
    """The model of ``args.ckpt`` and ``args.clouds`` held-out configurations ``(M, J)`` radians
    with their clouds of the model's kind ``(M, N, 3)`` metres, as ``gripper-cvae evaluate`` draws them."""
    keep_freed_memory()
    model = load_model(args.ckpt or pretrained_checkpoint("allegro", "dense"))
    joints = held_out_joints(model.gripper, args.clouds, args.seed)
    return model, joints, held_out_clouds(model.gripper, joints, *model.cloud_spec, args.seed)


def optimiser_of(model: GripperCVAE) -> torch.optim.Optimizer:
    """The optimiser the model trains with in a fit (its ``configure_optimizers``), without the scheduler."""
    configured = model.configure_optimizers()
    return configured["optimizer"] if isinstance(configured, dict) else configured


def train_step(model: GripperCVAE, optimiser: torch.optim.Optimizer, batch: dict, bf16: bool) -> None:
    """One full training step of the model alone: loss (bf16 autocast if asked), backward, optimiser."""
    with torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else contextlib.nullcontext():
        loss = model.losses(batch)["loss"]
    optimiser.zero_grad(set_to_none=True)
    loss.backward()
    optimiser.step()
