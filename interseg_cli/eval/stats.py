"""Summary statistics for the experiment: means with 95% confidence intervals and paired tests.

Episodes of different policies run on the same scenes (same seeds), so policy comparisons are
paired: the difference per scene is what is tested (t-test and Wilcoxon signed-rank).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

from interseg_cli.eval.errors import EvalError


@dataclass(frozen=True)
class MeanCI:
    """Mean of ``n`` finite values with a two-sided 95% Student-t confidence interval."""

    mean: float
    low: float
    high: float
    n: int

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def mean_ci(values: np.ndarray | list[float], confidence: float = 0.95) -> MeanCI:
    """Mean and t-interval of the finite entries of ``values`` (NaNs ignored).

    One value gives a zero-width interval; no value gives NaNs with n = 0.
    """
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return MeanCI(float("nan"), float("nan"), float("nan"), 0)
    m = float(x.mean())
    if n == 1:
        return MeanCI(m, m, m, 1)
    sem = float(x.std(ddof=1) / np.sqrt(n))
    half = float(stats.t.ppf(0.5 + confidence / 2.0, df=n - 1) * sem)
    return MeanCI(m, m - half, m + half, n)


@dataclass(frozen=True)
class PairedComparison:
    """``a - b`` over scenes both policies ran: mean difference with its CI and p-values."""

    metric: str
    a: str
    b: str
    n: int
    mean_diff: float
    ci_low: float
    ci_high: float
    p_ttest: float
    p_wilcoxon: float
    wins: int
    losses: int
    ties: int

    def as_dict(self) -> dict[str, float | int | str]:
        return asdict(self)


def paired_comparison(
    metric: str, a_name: str, a: np.ndarray, b_name: str, b: np.ndarray
) -> PairedComparison:
    """Compare two aligned arrays (one entry per scene); pairs with a NaN on either side drop."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise EvalError(f"paired arrays differ in shape: {a.shape} vs {b.shape}")
    keep = np.isfinite(a) & np.isfinite(b)
    d = a[keep] - b[keep]
    ci = mean_ci(d)
    n = int(d.size)
    if n >= 2 and np.any(d != 0):
        p_t = float(stats.ttest_rel(a[keep], b[keep]).pvalue)
        p_w = float(stats.wilcoxon(d, zero_method="zsplit").pvalue)
    else:
        p_t = p_w = float("nan") if n < 2 else 1.0
    return PairedComparison(
        metric=metric,
        a=a_name,
        b=b_name,
        n=n,
        mean_diff=ci.mean,
        ci_low=ci.low,
        ci_high=ci.high,
        p_ttest=p_t,
        p_wilcoxon=p_w,
        wins=int((d > 0).sum()),
        losses=int((d < 0).sum()),
        ties=int((d == 0).sum()),
    )
