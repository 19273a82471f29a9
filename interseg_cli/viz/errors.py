"""Errors of the visualisation layer (Rerun logs, PNG plots)."""

from __future__ import annotations

from interseg_cli.errors import InterSegError


class VizError(InterSegError):
    """A Rerun log or a plot could not be written, verified or read back (the message names the
    file or the argument and what is wrong)."""
