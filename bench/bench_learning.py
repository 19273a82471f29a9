"""Learning benchmark: our L-BFGS-B L1 logistic fit vs scikit-learn's liblinear on the same
standardised data (time ratio, objective gap, support agreement), train() costs, and the cost of
scoring a state's candidates with the committed candidate ranker against the linear weights, and
one online update of the outcome critic late in a session against the natural estimator's."""

from __future__ import annotations

import time
import warnings

import numpy as np


def _best_of(fn, repeats: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def run(quick: bool = False) -> dict:
    from sklearn.linear_model import LogisticRegression
    from threadpoolctl import threadpool_limits

    from interseg_cli.learning.labels import label_from_ground_truth
    from interseg_cli.learning.maxent import fit_l1_logistic, objective
    from interseg_cli.learning.synthetic import make_features_table, sparse_weights
    from interseg_cli.learning.train import train

    repeats = 2 if quick else 5
    rng = np.random.default_rng(0)
    n, D = (300, 112) if quick else (1000, 112)
    X = rng.normal(size=(n, D))
    X = (X - X.mean(0)) / X.std(0)
    w_true = np.zeros(D)
    w_true[rng.choice(D, 6, replace=False)] = rng.choice([-1, 1], 6) * 1.5
    y = (rng.random(n) < 1 / (1 + np.exp(-(X @ w_true)))).astype(float)
    rows = []
    for lam in (5.0, 20.0):
        t_ours, (w, b, _) = _best_of(lambda: fit_l1_logistic(X, y, lam), repeats)

        def lib():
            with warnings.catch_warnings(), threadpool_limits(1, user_api="blas"):
                warnings.simplefilter("ignore")
                m = LogisticRegression(
                    solver="liblinear",
                    l1_ratio=1.0,
                    C=1 / lam,
                    intercept_scaling=1000.0,
                    tol=1e-6,
                    max_iter=100000,
                )
                return m.fit(X, y)

        t_lib, m = _best_of(lib, repeats)
        ours, theirs = objective(X, y, w, b, lam), objective(X, y, m.coef_[0], m.intercept_[0], lam)
        same = bool(np.array_equal(np.flatnonzero(w), np.flatnonzero(m.coef_[0])))
        rows.append(
            {
                "metric": f"L1 logistic fit, n={n} D={D} lambda={lam:g}",
                "value": t_ours * 1e3,
                "unit": "ms",
                "baseline": t_lib * 1e3,
                "ratio": t_ours / t_lib,
                "note": "baseline: sklearn liblinear (l1_ratio=1, C=1/lambda, "
                "intercept_scaling=1000, tol=1e-6)",
            }
        )
        rows.append(
            {
                "metric": f"objective gap vs liblinear, lambda={lam:g}",
                "value": (ours - theirs) / theirs,
                "unit": "relative",
                "baseline": None,
                "ratio": None,
                "note": f"same non-zero pattern: {same}; nnz {np.count_nonzero(w)}",
            }
        )
    r2 = np.random.default_rng(1)
    W, bb = sparse_weights(r2, 112)
    table = label_from_ground_truth(make_features_table(300 if quick else 800, r2, W=W, b=bb))
    t_fixed, wf = _best_of(lambda: train(table, lam=5.0, seed=0), 1 if quick else 2)
    t_cv, wc = _best_of(lambda: train(table, cv=5, seed=0), 1)
    t_svm, ws = _best_of(lambda: train(table, learner="svm", lam=10.0, seed=0), 1)
    rows.append(
        {
            "metric": f"train() fixed lambda, {table.num_rows} rows, 5 primitives + 5-fold held-out",
            "value": t_fixed,
            "unit": "s",
            "baseline": None,
            "ratio": None,
            "note": "",
        }
    )
    rows.append(
        {
            "metric": "train() --cv 5 (12 lambdas, warm-started path)",
            "value": t_cv,
            "unit": "s",
            "baseline": t_fixed,
            "ratio": t_cv / t_fixed,
            "note": "baseline: train() at a fixed lambda",
        }
    )
    rows.append(
        {
            "metric": "train() --learner svm",
            "value": t_svm,
            "unit": "s",
            "baseline": t_fixed,
            "ratio": t_svm / t_fixed,
            "note": "baseline: max-ent train()",
        }
    )
    for name, wt in (("maxent fixed", wf), ("maxent cv", wc), ("svm", ws)):
        rows.append(
            {
                "metric": f"held-out policy AUC ({name}, synthetic)",
                "value": wt.heldout["policy"]["auc"],
                "unit": "AUC",
                "baseline": 0.5,
                "ratio": wt.heldout["policy"]["auc"] / 0.5,
                "note": "pi(executed action given s) vs its label, out-of-fold; baseline = chance",
            }
        )
    rows += _ranker_rows(repeats)
    rows += _update_rows(repeats)
    return {"title": "learning: max-ent by L-BFGS-B vs liblinear", "rows": rows}


def _ranker_rows(repeats: int) -> list[dict]:
    """Scoring 30 candidates with the committed ranker (docs/results/ranker_candidates.json)
    against the committed candidate weights on the same features (the baseline)."""
    from pathlib import Path

    from interseg_cli.io.types import PRIMITIVES
    from interseg_cli.learning.ranker import load_ranker
    from interseg_cli.learning.weights import load_weights

    results = Path(__file__).resolve().parent.parent / "docs" / "results"
    rk_path, w_path = results / "ranker_candidates.json", results / "weights_candidates.json"
    if not (rk_path.exists() and w_path.exists()):
        return []
    import lightgbm  # noqa: F401  (imported once per process; not part of loading a file)

    t0 = time.perf_counter()
    ranker = load_ranker(rk_path)
    ranker.boosters()
    t_load = time.perf_counter() - t0
    weights = load_weights(w_path)
    rng = np.random.default_rng(2)
    C = 30
    X = weights.mean + weights.std * rng.normal(size=(C, weights.dim))
    acts = np.arange(C) % len(PRIMITIVES)

    def linear() -> np.ndarray:
        z = weights.standardize(X)
        return np.einsum("cd,cd->c", z, weights.W[acts]) + weights.b[acts]

    n = 20
    t_rank, _ = _best_of(lambda: [ranker.scores(X, acts) for _ in range(n)], repeats)
    t_lin, _ = _best_of(lambda: [linear() for _ in range(n)], repeats)
    return [
        {
            "metric": f"candidate ranker: score {C} candidates",
            "value": t_rank / n * 1e3,
            "unit": "ms",
            "baseline": t_lin / n * 1e3,
            "ratio": t_rank / t_lin,
            "note": f"{len(ranker.models)} LightGBM models x {ranker.params.get('trees')} trees; "
            f"baseline: the linear candidate weights on the same features; {t_rank / n / C * 1e3:.3f} ms per "
            f"candidate; loading the file {t_load * 1e3:.0f} ms",
        }
    ]


def _update_rows(repeats: int) -> list[dict]:
    """One online update of the committed ranker's residual on 30 candidates: the outcome critic
    with a session's 400 steps already in its buffer (every step re-solves the executed
    primitive's ridge regression) against the natural estimator with its 16-row buffer (the
    baseline)."""
    from pathlib import Path

    from interseg_cli.io.types import PRIMITIVES
    from interseg_cli.learning.ranker import load_ranker
    from interseg_cli.online.config import Estimator, OnlineConfig
    from interseg_cli.online.estimator import StepData
    from interseg_cli.online.loop import make_estimator

    path = Path(__file__).resolve().parent.parent / "docs" / "results" / "ranker_candidates.json"
    if not path.exists():
        return []
    residual = load_ranker(path).residual_weights(str(path))
    A, D, C, history = len(PRIMITIVES), residual.dim, 30, 400
    rng = np.random.default_rng(3)

    def step() -> StepData:
        z = np.hstack([rng.normal(size=(C, D)), np.full((C, 1), 5.0)])
        rows = np.arange(C) % A
        k = int(rng.integers(C))
        return StepData(z, np.full(C, 1.0 / C), k, int(rows[k]), float(rng.random()), rows=rows)

    seconds = {}
    for kind, before in ((Estimator.OUTCOME, history), (Estimator.NATURAL, 16)):
        est = make_estimator(OnlineConfig(estimator=kind), A, D)
        for _ in range(before):
            est.update(residual, step())
        data = [step() for _ in range(20)]
        seconds[kind], _ = _best_of(lambda: [est.update(residual, d) for d in data], repeats)
    t_out, t_nat = seconds[Estimator.OUTCOME] / 20, seconds[Estimator.NATURAL] / 20
    return [
        {
            "metric": f"online update: outcome critic after {history} steps, {C} candidates",
            "value": t_out * 1e3,
            "unit": "ms",
            "baseline": t_nat * 1e3,
            "ratio": t_out / t_nat,
            "note": "baseline: the natural estimator's update (16-row buffer) on steps of the same shape",
        }
    ]
