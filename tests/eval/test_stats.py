"""Known answers for the experiment statistics."""

import numpy as np
import pytest
from scipy import stats

from interseg_cli.eval.errors import EvalError
from interseg_cli.eval.stats import mean_ci, paired_comparison


def test_mean_ci_matches_t_interval() -> None:
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    ci = mean_ci(x)
    half = stats.t.ppf(0.975, 4) * x.std(ddof=1) / np.sqrt(5)
    assert ci.mean == pytest.approx(3.0)
    assert ci.low == pytest.approx(3.0 - half)
    assert ci.high == pytest.approx(3.0 + half)
    assert ci.n == 5


def test_mean_ci_ignores_nan_and_handles_tiny_inputs() -> None:
    assert mean_ci([np.nan, 2.0]).n == 1
    assert mean_ci([2.0]).low == 2.0
    assert np.isnan(mean_ci([]).mean)


def test_paired_comparison_counts_and_sign() -> None:
    a = np.array([3.0, 4.0, 5.0, 6.0, np.nan])
    b = np.array([1.0, 4.0, 2.0, 2.0, 1.0])
    c = paired_comparison("actions", "a", a, "b", b)
    assert c.n == 4
    assert (c.wins, c.losses, c.ties) == (3, 0, 1)
    assert c.mean_diff == pytest.approx(np.mean([2.0, 0.0, 3.0, 4.0]))
    assert 0.0 < c.p_ttest < 1.0


def test_paired_comparison_rejects_misaligned() -> None:
    with pytest.raises(EvalError, match="differ in shape"):
        paired_comparison("m", "a", np.zeros(2), "b", np.zeros(3))
