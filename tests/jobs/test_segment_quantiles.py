"""The object table's column quantiles are numpy's, value for value."""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.jobs.segment import column_quantiles


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 10, 51, 1000, 1001])
def test_column_quantiles_equal_numpy(n: int) -> None:
    rng = np.random.default_rng(n)
    for ties in (False, True):
        p = rng.normal(size=(n, 3)).astype(np.float32).astype(np.float64)
        if ties:
            p = np.round(p, 1).astype(np.float32).astype(np.float64)  # values a float32 holds
        want_lo, want_hi = np.percentile(p, [2, 98], axis=0)
        for given in (p, p.astype(np.float32)):  # float32 points: the same float64 quantiles
            lo, med, hi = column_quantiles(given, (0.02, 0.5, 0.98))
            assert lo.dtype == med.dtype == hi.dtype == np.float64
            np.testing.assert_array_equal(lo, want_lo)
            np.testing.assert_array_equal(hi, want_hi)
            np.testing.assert_array_equal(med, np.median(p, axis=0))
