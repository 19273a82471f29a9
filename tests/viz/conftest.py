"""Fixtures of the viz tests: one synthetic observation and its perceived scene (viz_synth)."""

from __future__ import annotations

import pytest

from interseg_cli.io.types import Observation
from interseg_cli.perception.types import PerceivedScene

from viz_synth import make_observation, make_scene  # type: ignore[import-not-found]


@pytest.fixture()
def observation() -> Observation:
    """An Observation with every optional stream (Bumblebee, ground truth, contacts)."""
    return make_observation()


@pytest.fixture()
def scene() -> PerceivedScene:
    """The PerceivedScene of the observation fixture (graph 0 edge (1, 2) is dynamic)."""
    return make_scene()
