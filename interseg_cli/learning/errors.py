"""Errors of the learning layer: labels, training data or weight files are missing or inconsistent."""

from __future__ import annotations

from interseg_cli.errors import InterSegError


class LearningError(InterSegError):
    """Labels / training data / weight files are missing or inconsistent."""
