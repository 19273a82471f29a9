"""Errors of the evaluation layer: metrics or study results cannot be computed from their inputs."""

from __future__ import annotations

from interseg_cli.errors import InterSegError


class EvalError(InterSegError):
    """A metric or a study table cannot be computed from its inputs (the message says why)."""
