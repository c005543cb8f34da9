"""The paper's Table I for trained checkpoints, beside a fitting baseline (:mod:`.table`)."""

from .table import Table, evaluate

__all__ = ["Table", "evaluate"]
