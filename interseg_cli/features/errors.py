"""Errors of the features layer: a feature artifact (layout, codebook, table) is missing or inconsistent."""

from __future__ import annotations

from interseg_cli.errors import InterSegError


class FeatureError(InterSegError):
    """A feature artifact (layout, codebook, table) is missing or inconsistent."""
