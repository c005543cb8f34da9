"""Export of the inference path for controllers: ONNX (onnxruntime) or ``torch.export``.

The exported graph is the model's decoder at inference: a cloud ``(B, N, 3)`` in metres in
the gripper's root frame (any frame for an any-frame model), and optionally a latent ``z``
``(B, Z)`` (zeros: the prior mean), to the two fields of an
:class:`~gripper_cvae.inference.answer.Answer` a controller needs, for every model: joints
``(B, J)`` in radians, clamped onto the URDF limits, and the root frame's pose in the cloud's
frame ``(B, 4, 4)`` (the identity for a model that reads the root frame); the batch size is
dynamic, the point count is the model's.
It is :meth:`GripperCVAE.forward <gripper_cvae.model.GripperCVAE.forward>`, with BatchNorm folded into
the per-point layers as at eval; the input checks of :class:`~gripper_cvae.inference.Predictor`
are the caller's.

``gripper-cvae export --ckpt_path X --format onnx [-o model.onnx] [--latent]``; in Python
:func:`export` and, to run an ONNX file, :func:`onnx_session`.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Sequence
from pathlib import Path

import torch
from torch import nn

from ..errors import GripperError
from ..model.cvae import GripperCVAE
from ..outputs import staged

FORMATS = {"onnx": ".onnx", "torch-export": ".pt2"}
"""Export format -> file suffix."""


class InferenceGraph(nn.Module):
    """The exported computation: ``(points, [z]) -> joints``.

    Args:
        model: a trained model (it is put in eval mode).
        latent: take ``z`` as a second input instead of using the prior mean.
    """

    def __init__(self, model: GripperCVAE, latent: bool = False):
        super().__init__()
        self.model, self.latent = model.eval(), latent

    def forward(self, points: torch.Tensor, z: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """``(B, N, 3)`` metres [and ``(B, Z)``] -> ``(B, J)`` radians within the URDF limits and the
        root frame's pose in the cloud's frame ``(B, 4, 4)``."""
        features, pose, _ = self.model.estimate(points)  # the pose: the identity for a root-frame model
        return self.model.decode_joints(features, z=z), pose

    def example_inputs(self, batch: int = 2) -> tuple[torch.Tensor, ...]:
        """Inputs of the right shapes: random clouds around the hand [and zero latents]."""
        m = self.model
        noise = torch.randn(batch, m.hparams.num_points, 3, generator=torch.Generator().manual_seed(0))
        points = m.centre + 0.05 * noise
        return (points, torch.zeros(batch, m.hparams.latent_dim)) if self.latent else (points,)


def export(model: GripperCVAE, path: str | Path, format: str = "onnx", latent: bool = False,
           inputs: Sequence[str | Path] = ()) -> Path:
    """Write the inference graph of ``model`` to ``path`` (``.onnx`` or ``.pt2``); returns the path.

    Inputs are named ``points`` (and ``z``), the outputs ``joints`` and ``pose``; the batch size is dynamic.
    ``path`` is written whole or not at all, and refused when it is one of ``inputs`` (the checkpoint it
    came from): :func:`~gripper_cvae.outputs.staged`.
    """
    if format not in FORMATS:
        raise GripperError(f"export format must be one of {sorted(FORMATS)}, got {format!r}")
    path = Path(path)
    with staged([path], inputs) as (partial,):
        _write(model, partial, format, latent)
    return path


def _write(model: GripperCVAE, path: Path, format: str, latent: bool) -> None:
    graph = InferenceGraph(model.cpu(), latent)
    inputs = graph.example_inputs()
    batch = torch.export.Dim("batch", min=1, max=1 << 16)
    shapes = {"points": {0: batch}, **({"z": {0: batch}} if latent else {})}
    # the exporters' chatter (torchvision ops it skips, weight grouping) says nothing about this graph
    registry = logging.getLogger("torch.onnx._internal.exporter._registration")
    level = registry.level
    registry.setLevel(logging.ERROR)
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            graph(*inputs)  # folds BatchNorm into the per-point layers before tracing
            program = torch.export.export(graph, inputs, dynamic_shapes=shapes)
            if format == "torch-export":
                torch.export.save(program, path)
            else:
                torch.onnx.export(program, inputs, input_names=["points", *(["z"] if latent else [])],
                                  output_names=["joints", "pose"], dynamo=True,
                                  verbose=False).save(str(path))
    finally:
        registry.setLevel(level)


def onnx_session(path: str | Path, threads: int = 1):
    """An onnxruntime CPU session of an exported file (``session.run(None, {"points": x})[0]``)."""
    import onnxruntime

    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = options.inter_op_num_threads = threads
    return onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
