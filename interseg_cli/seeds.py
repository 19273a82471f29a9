"""Seed derivation: every random stream of a run is a pure function of its integer seeds.

``derive_seed(a, b, ...)`` hashes the integers through :class:`numpy.random.SeedSequence`, so
nearby inputs (episode 3 vs 4, training vs evaluation stream) give unrelated 32-bit seeds.
"""

from __future__ import annotations

import numpy as np


def derive_seed(*keys: int) -> int:
    """A 32-bit seed determined by ``keys`` (order matters)."""
    return int(np.random.SeedSequence([int(k) for k in keys]).generate_state(1)[0])


def derived_rng(*keys: int) -> np.random.Generator:
    """A generator seeded by the SeedSequence of ``keys``."""
    return np.random.default_rng(np.random.SeedSequence([int(k) for k in keys]))
