"""Seed derivation: every random stream of a run is a pure function of its integer seeds.

``derive_seed(a, b, ...)`` hashes the integers through :class:`numpy.random.SeedSequence`, so
nearby inputs (episode 3 vs 4, training vs evaluation stream) give unrelated 32-bit seeds.
"""

from __future__ import annotations

import numpy as np

from interseg_cli.errors import ConfigError


def derive_seed(*keys: int) -> int:
    """A 32-bit seed determined by ``keys`` (order matters)."""
    return int(np.random.SeedSequence([int(k) for k in keys]).generate_state(1)[0])


def derived_rng(*keys: int) -> np.random.Generator:
    """A generator seeded by the SeedSequence of ``keys``."""
    return np.random.default_rng(np.random.SeedSequence([int(k) for k in keys]))


def check_seed(seed: int | None, flag: str = "--seed") -> None:
    """Refuse a negative seed (numpy's SeedSequence takes non-negative integers only)."""
    if seed is not None and seed < 0:
        raise ConfigError(f"{flag} {seed}: must be >= 0")
