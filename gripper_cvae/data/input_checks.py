"""What a model may be asked: clouds like the ones it was trained on, in metres, in the root frame.

A CVAE answers any tensor with joints, so a cloud in millimetres or in a camera's frame
would get a confident, wrong answer. :class:`InputRange` records, from the training clouds
themselves, how large they are and where they sit, and :meth:`InputRange.check` refuses a
cloud outside that with an error that says what is wrong and what to do. The thresholds
(documented in the README and docs/inference.md) are set from the training statistics:

* extent (the diagonal of a cloud's bounding box, metres): refused above
  ``EXTENT_ABOVE`` x the largest training extent or below ``EXTENT_BELOW`` x the
  smallest; between ``MM_RATIO`` of the median extent the message says the cloud looks
  like millimetres;
* centre (the mean of a cloud's points): refused when it lies farther from the mean
  training centre than the farthest training centre plus ``CENTRE_MARGIN`` x the median
  extent.

The margins leave room for what a sensor does to a cloud (one view, 5% outliers: measured
in docs/inference.md) while a millimetre cloud (1000x) or one moved by half a metre is caught.

>>> import torch
>>> _ = torch.manual_seed(0)
>>> clouds = torch.rand(64, 128, 3) * 0.2           # 0.2 m boxes around (0.1, 0.1, 0.1)
>>> limits = InputRange.of(clouds)
>>> limits.check(clouds)                              # its own clouds pass
>>> limits.check(clouds + torch.tensor([0.5, 0.0, 0.0]))  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
gripper_cvae.errors.GripperError: cloud 0 (and 63 more) is centred 0.5... m from where this model's training clouds were centred (they stayed within 0.0... m of it): it is not in the gripper's root frame, or much of it is not the hand (an object, a table). Move it into the root frame ... before predicting, or use a model trained on such clouds ...
>>> limits.check(clouds * 1000)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
gripper_cvae.errors.GripperError: cloud 0 (and 63 more) is ... m across where this model's training clouds were 0.3... to 0.3... m across: this looks like millimetres: pass `--data.units mm` (Python: units="mm")
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

from ..errors import GripperError

UNITS = {"m": 1.0, "mm": 1e-3}
"""Accepted cloud units and their factor to metres."""

EXTENT_ABOVE = 2.0
EXTENT_BELOW = 0.5
MM_RATIO = (100.0, 10_000.0)
CENTRE_MARGIN = 0.25


@dataclass
class InputRange:
    """Extent and centre statistics of a model's training clouds (metres).

    Attributes:
        extent_min, extent_median, extent_max: bounding-box diagonals of the training clouds.
        centre: ``[x, y, z]``, the mean of the training clouds' centres.
        centre_radius: the largest distance of a training cloud's centre from ``centre``.
    """

    extent_min: float
    extent_median: float
    extent_max: float
    centre: list[float]
    centre_radius: float

    @classmethod
    def of(cls, points: torch.Tensor) -> InputRange:
        """Statistics of ``(B, N, 3)`` clouds (metres)."""
        extent, centres = _extents(points), points.mean(1)
        mean = centres.mean(0)
        return cls(float(extent.min()), float(extent.median()), float(extent.max()), mean.tolist(),
                   float((centres - mean).norm(dim=-1).max()))

    @classmethod
    def from_dict(cls, data: dict) -> InputRange:
        return cls(**data)

    def to_dict(self) -> dict:
        """Plain values, for a checkpoint that loads with ``weights_only=True``."""
        return asdict(self)

    @property
    def centre_limit(self) -> float:
        """The largest distance (m) of a cloud's centre from ``centre`` that :meth:`check` accepts."""
        return self.centre_radius + CENTRE_MARGIN * self.extent_median

    def describe(self) -> str:
        """The training statistics and the limits :meth:`check` applies, in one line."""
        return (f"training clouds {self.extent_min:.3f}-{self.extent_max:.3f} m across (median "
                f"{self.extent_median:.3f}), centres within {self.centre_radius:.3f} m of their mean; refused: "
                f"above {EXTENT_ABOVE * self.extent_max:.3f} m or below {EXTENT_BELOW * self.extent_min:.3f} m "
                f"across, or centred beyond {self.centre_limit:.3f} m")

    def _limits(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor,
                                                       torch.Tensor]:
        """``(B, N, 3)`` clouds -> their extents and centres' distances (m) and the masks of the clouds
        too large, too small and centred too far, each ``(B,)``."""
        extent = _extents(points)
        distance = (points.mean(1) - points.new_tensor(self.centre)).norm(dim=-1)
        return (extent, distance, extent > EXTENT_ABOVE * self.extent_max, extent < EXTENT_BELOW * self.extent_min,
                distance > self.centre_limit)

    def accepts(self, points: torch.Tensor, frame: bool = True) -> torch.Tensor:
        """``(B,)`` bool: which of the ``(B, N, 3)`` clouds :meth:`check` lets through (``frame`` as there)."""
        _, _, large, small, far = self._limits(points)
        return ~(large | small | (far if frame else torch.zeros_like(far)))

    def check(self, points: torch.Tensor, frame: bool = True) -> None:
        """Raise :class:`GripperError` for the ``(B, N, 3)`` clouds this model was not trained on;
        ``frame=False`` checks the extent only (an any-frame model reads clouds wherever they are)."""
        extent, distance, large, small, far = self._limits(points)
        trained = f"this model's training clouds were {self.extent_min:.3f} to {self.extent_max:.3f} m across"
        if large.any():
            i = _first(large)
            ratio = float(extent[i]) / self.extent_median
            if MM_RATIO[0] <= ratio <= MM_RATIO[1]:
                hint = "this looks like millimetres: pass `--data.units mm` (Python: units=\"mm\")"
            else:
                hint = ("is it in metres, and does it hold the hand's points only? Crop the scene to the hand "
                        "and convert it to metres")
            raise GripperError(f"{_which(large)} is {float(extent[i]):.3f} m across where {trained}: {hint}")
        if small.any():
            i = _first(small)
            raise GripperError(f"{_which(small)} is only {float(extent[i]):.4f} m across where {trained}: is it in "
                               f"metres (not kilometres or a unit cube)?")
        if frame and far.any():
            i = _first(far)
            raise GripperError(
                f"{_which(far)} is centred {float(distance[i]):.2f} m from where this model's training clouds were "
                f"centred (they stayed within {self.centre_radius:.3f} m of it): it is not in the gripper's root "
                f"frame, or much of it is not the hand (an object, a table). Move it into the root frame (the frame "
                f"of the URDF's root link) and crop it to the hand before predicting, or use a model trained on "
                f"such clouds (--data.sensor.object, --data.sensor.table, --data.sensor.camera)")


def _extents(points: torch.Tensor) -> torch.Tensor:
    """``(B, N, 3)`` -> ``(B,)`` bounding-box diagonals."""
    return (points.amax(1) - points.amin(1)).norm(dim=-1)


def _first(mask: torch.Tensor) -> int:
    return int(mask.nonzero()[0, 0])


def _which(mask: torch.Tensor) -> str:
    count = int(mask.sum())
    return f"cloud {_first(mask)}" + (f" (and {count - 1} more)" if count > 1 else "")
