"""Training: labelled rows -> one linear scorer per primitive -> :class:`Weights`.

Standardisation statistics are computed on all labelled rows and saved; each primitive is fitted
on its own rows (max-ent: L1 logistic regression by L-BFGS-B; svm: LinearSVC). A primitive with
no examples or one class only gets neutral (zero) weights and is reported as such. lambda is given
or chosen by k-fold cross-validation on pooled held-out log-loss.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from typing import Any

import numpy as np
import pyarrow as pa
from threadpoolctl import threadpool_limits

from interseg_cli.config import canonical_hash
from interseg_cli.io.types import PRIMITIVES
from interseg_cli.learning import crossval as cvm
from interseg_cli.learning.config import LearningConfig
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.gibbs import softmax
from interseg_cli.learning.maxent import fit_l1_logistic, lambda_max, predict_proba
from interseg_cli.learning.standardize import fit_standardizer, standardize
from interseg_cli.learning.svm import fit_linear_svm
from interseg_cli.learning.table import LabeledArrays
from interseg_cli.learning.weights import LEARNERS, Weights

FitFn = Callable[[np.ndarray, np.ndarray, float], tuple[np.ndarray, float, dict[str, Any]]]


def _fitter(learner: str, cfg: LearningConfig) -> FitFn:
    """fit(X, y, lam) -> (w, b, info) for ``learner`` (svm reads C = 1 / lam)."""
    if learner == "maxent":
        return lambda X, y, lam: fit_l1_logistic(X, y, lam, max_iter=cfg.max_iter, tol=cfg.tol)
    if learner == "svm":
        return lambda X, y, lam: fit_linear_svm(X, y, 1.0 / max(lam, 1e-12), seed=cfg.seed)
    raise LearningError(f"learner {learner!r} is not one of {', '.join(LEARNERS)}")


def _prob_fitter(fit: FitFn, lam: float) -> cvm.Fitter:
    def make(X: np.ndarray, y: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        w, b, _ = fit(X, y, lam)
        return lambda Xt: predict_proba(Xt, w, b)

    return make


def _status(y: np.ndarray) -> str:
    if y.size == 0:
        return "no examples"
    if y.min() == y.max():
        return f"single class (all {'good' if y[0] == 1 else 'bad'})"
    return "ok"


def _as_arrays(data: pa.Table | LabeledArrays | tuple[Any, ...]) -> LabeledArrays:
    if isinstance(data, LabeledArrays):
        return data
    if isinstance(data, pa.Table):
        return LabeledArrays.from_table(data)
    if isinstance(data, tuple) and len(data) == 4:
        X, prim, lab, layout = data
        return LabeledArrays(
            np.asarray(X, dtype=np.float64),
            np.asarray(prim, dtype=object),
            np.asarray(lab, dtype=np.int64),
            list(layout),
        )
    raise LearningError(
        "training data must be a labelled table, LabeledArrays or (X, primitive, label, layout)"
    )


def _source_meta(data: Any) -> dict[str, Any]:
    """Provenance of a table: its features config hash, texton codebook and label history."""
    if not isinstance(data, pa.Table):
        return {}
    meta = data.schema.metadata or {}
    out: dict[str, Any] = {}
    for key in ("interseg.config_hash", "interseg.textons", "interseg.label_history"):
        if key.encode() in meta:
            try:
                out[key.split(".", 1)[1]] = json.loads(meta[key.encode()])
            except ValueError:
                out[key.split(".", 1)[1]] = meta[key.encode()].decode(errors="replace")
    return out


def _path_out_of_fold(
    X: np.ndarray, y: np.ndarray, folds: np.ndarray, lams: np.ndarray, learner: str, cfg: LearningConfig
) -> np.ndarray:
    """Out-of-fold P(good) (L, N) for every lambda of the descending grid ``lams``; max-ent fits
    are warm-started along the path (each from the previous, larger lambda)."""
    P = np.empty((lams.size, y.size))
    fit = _fitter(learner, cfg)
    for f in np.unique(folds):
        test, tr = folds == f, folds != f
        if y[tr].min() == y[tr].max():
            P[:, test] = float(y[tr].mean())
            continue
        w0: np.ndarray | None = None
        b0: float | None = None
        for li, lam in enumerate(lams):
            if learner == "maxent":
                w0, b0, _ = fit_l1_logistic(
                    X[tr], y[tr], lam, max_iter=cfg.max_iter, tol=cfg.tol, w0=w0, b0=b0
                )
                w, b = w0, b0
            else:
                w, b, _ = fit(X[tr], y[tr], lam)
            P[li, test] = predict_proba(X[test], w, b)
    return P


def select_lambda(
    Z: np.ndarray,
    y: np.ndarray,
    prim: np.ndarray,
    k: int,
    learner: str,
    cfg: LearningConfig,
    rng: np.random.Generator,
    episodes: np.ndarray | None = None,
) -> tuple[float, list[dict[str, float]]]:
    """lambda minimising the summed out-of-fold log-loss over trainable primitives; with
    ``episodes`` (N,) the folds keep every episode's rows together (rows of one episode share
    states, so row-level folds would leak)."""
    groups = []
    for a in PRIMITIVES:
        m = prim == a
        kk = cvm.usable_folds(y[m], k)
        if episodes is not None and kk:
            kk = min(kk, len(np.unique(episodes[m])))
        if kk >= 2:
            folds = (
                cvm.group_folds(episodes[m], kk, rng)
                if episodes is not None
                else cvm.stratified_folds(y[m], kk, rng)
            )
            groups.append((Z[m], y[m], folds))
    if not groups:
        raise LearningError("--cv: no primitive has >= 2 good and >= 2 bad examples")
    lam_hi = max(lambda_max(Xa, ya) for Xa, ya, _ in groups)
    lams = cvm.lambda_grid(lam_hi, cfg.lambda_grid, cfg.lambda_min_ratio)
    loss = np.zeros(lams.size)
    for Xa, ya, fo in groups:
        P = _path_out_of_fold(Xa, ya, fo, lams, learner, cfg)
        loss += np.array([cvm.log_loss(ya, p) * ya.size for p in P])
    loss /= sum(g[1].size for g in groups)
    path = [{"lambda": float(lam), "heldout_log_loss": float(v)} for lam, v in zip(lams, loss)]
    return float(lams[int(np.argmin(loss))]), path


def policy_heldout(
    Z: np.ndarray, y: np.ndarray, prim: np.ndarray, lam: float, fit: FitFn, k: int, rng: np.random.Generator
) -> dict[str, Any]:
    """Held-out ranking by the Gibbs policy: AUC of pi(a_i | s_i) (executed action) vs label_i.

    Folds are stratified by (primitive, label); every primitive is refitted per fold, so each
    held-out row is scored by weights that never saw it. AUC > 0.5: good actions rank higher."""
    A = len(PRIMITIVES)
    strata = np.array([PRIMITIVES.index(p) * 2 + int(t) for p, t in zip(prim, y)])
    kk = min(k, max(2, min(np.bincount(strata)[np.bincount(strata) > 0])))
    folds = cvm.stratified_folds(strata, kk, rng)
    pi = np.empty(y.size)
    for f in range(kk):
        test, train = folds == f, folds != f
        W, b = np.zeros((A, Z.shape[1])), np.zeros(A)
        for ai, a in enumerate(PRIMITIVES):
            m = train & (prim == a)
            if m.any() and y[m].min() != y[m].max():
                W[ai], b[ai], _ = fit(Z[m], y[m], lam)
        probs = softmax(Z[test] @ W.T + b)
        idx = np.array([PRIMITIVES.index(p) for p in prim[test]], dtype=np.int64)
        pi[test] = probs[np.arange(idx.size), idx]
    return {
        "auc": cvm.auc(y, pi),
        "rows": int(y.size),
        "folds": int(kk),
        "mean_pi_good": float(pi[y == 1].mean()) if (y == 1).any() else None,
        "mean_pi_bad": float(pi[y == 0].mean()) if (y == 0).any() else None,
    }


def train(
    data: pa.Table | LabeledArrays | tuple[Any, ...],
    lam: float | None = None,
    cv: int | None = None,
    learner: str = "maxent",
    seed: int | None = None,
    config: LearningConfig | None = None,
    provenance: dict[str, Any] | None = None,
    groups: str | None = None,
) -> Weights:
    """Fit one weight vector per primitive (PRIMITIVES order) from labelled rows.

    ``lam``: fixed L1 weight (svm: C = 1/lam); ``cv``: choose it by ``cv``-fold CV instead;
    neither: the config default. Held-out metrics are pooled out-of-fold predictions of a
    stratified k-fold (k = ``cv`` or ``config.heldout_folds``), seeded by ``seed``. ``groups``:
    a column of the table (e.g. ``episode``) whose rows the CV folds keep together. A CV choice
    that zeroes every weight is refused: the config lambda is used instead and the fallback is
    recorded in ``training["cv"]["fallback"]`` (and warned about).

    The weights' ``config`` records the ``[learning]`` table, its hash, the features table's
    ``feature_config_hash`` (the perception/features config its vectors were computed under)
    and ``provenance`` (the run's pipeline hash, for instance)."""
    episodes = None
    if groups is not None and isinstance(data, pa.Table) and groups in data.column_names:
        rec = (
            data.column("recording").to_pylist() if "recording" in data.column_names else [""] * data.num_rows
        )
        episodes = np.array([f"{r}/{e}" for r, e in zip(rec, data.column(groups).to_pylist())])
    with threadpool_limits(1, user_api="blas"):  # tiny matrices: BLAS threads only contend
        w = _train(data, lam, cv, learner, seed, config, episodes)
    w.config["feature_config_hash"] = w.training["source"].get("config_hash")
    if provenance:
        w.config.update(provenance)
    return w


def _all_zero(Z: np.ndarray, y: np.ndarray, prim: np.ndarray, lam: float, fit: FitFn) -> bool:
    """True when every trainable primitive's weights are all zero at ``lam``."""
    for a in PRIMITIVES:
        m = prim == a
        if _status(y[m]) == "ok" and np.count_nonzero(fit(Z[m], y[m], lam)[0]):
            return False
    return True


def _train(
    data: pa.Table | LabeledArrays | tuple[Any, ...],
    lam: float | None,
    cv: int | None,
    learner: str,
    seed: int | None,
    config: LearningConfig | None,
    episodes: np.ndarray | None = None,
) -> Weights:
    cfg = config or LearningConfig()
    if lam is not None and cv is not None:
        raise LearningError("give either a lambda or --cv K, not both")
    if lam is not None and not (np.isfinite(lam) and lam >= 0):
        raise LearningError(f"--lambda {lam}: must be a finite number >= 0")
    if cv is not None and cv < 2:
        raise LearningError(f"--cv {cv} must be >= 2")
    fit = _fitter(learner, cfg)
    seed = cfg.seed if seed is None else seed
    rng = np.random.default_rng(seed)
    d = _as_arrays(data)
    unknown = sorted({str(p) for p in d.primitive} - set(PRIMITIVES))
    if unknown:
        raise LearningError(f"unknown primitive(s) {', '.join(unknown)}; known: {', '.join(PRIMITIVES)}")
    keep = (d.label == 0) | (d.label == 1)
    if not keep.any():
        raise LearningError("no labelled rows (label 0 or 1); run `interseg label` first")
    X, y, prim = d.X[keep], d.label[keep].astype(np.float64), d.primitive[keep]
    if episodes is not None:
        episodes = episodes[keep]
    mean, std = fit_standardizer(X)
    Z = standardize(X, mean, std)

    cv_info: dict[str, Any] | None = None
    if cv is not None and not any(cvm.usable_folds(y[prim == a], cv) for a in PRIMITIVES):
        # automated pipelines call --cv on whatever demonstrations they have: fall back, say so
        cv_info = {
            "folds": cv,
            "skipped": "no primitive has >= 2 good and >= 2 bad examples; used the config lambda",
        }
        cv = None
    if cv is not None:
        lam, path = select_lambda(Z, y, prim, cv, learner, cfg, rng, episodes)
        cv_info = {
            "folds": cv,
            "path": path,
            "chosen_lambda": lam,
            "grouped_by": "episode" if episodes is not None else None,
        }
        if _all_zero(Z, y, prim, lam, fit):
            import warnings

            fallback = cfg.lam if learner == "maxent" else 1.0 / cfg.svm_c
            msg = (
                f"--cv chose lambda={lam:.4g}, which zeroes every weight (a bias-only policy); "
                f"using the config lambda {fallback:.4g} instead"
            )
            warnings.warn(msg, stacklevel=2)
            cv_info["fallback"] = msg
            lam = fallback
    elif lam is None:
        lam = cfg.lam if learner == "maxent" else 1.0 / cfg.svm_c
    k = cv if cv is not None else cfg.heldout_folds

    A, D = len(PRIMITIVES), X.shape[1]
    W, b = np.zeros((A, D)), np.zeros(A)
    per_train: dict[str, Any] = {}
    per_held: dict[str, Any] = {}
    for ai, a in enumerate(PRIMITIVES):
        m = prim == a
        ya = y[m]
        status = _status(ya)
        entry: dict[str, Any] = {
            "examples": int(ya.size),
            "positives": int(ya.sum()),
            "status": status,
            "nnz": 0,
        }
        if status == "ok":
            W[ai], b[ai], info = fit(Z[m], ya, lam)
            entry.update(
                nnz=int(np.count_nonzero(W[ai])),
                converged=info["converged"],
                n_iter=info["n_iter"],
                objective=info.get("objective"),
            )
        per_train[a] = entry
        kk = cvm.usable_folds(ya, k) if status == "ok" else 0
        if kk:
            p = cvm.out_of_fold(Z[m], ya, _prob_fitter(fit, lam), cvm.stratified_folds(ya, kk, rng))
            per_held[a] = {**cvm.metrics(ya, p), "folds": kk}
        else:
            per_held[a] = {
                "accuracy": None,
                "auc": None,
                "log_loss": None,
                "folds": 0,
                "note": "needs >= 2 good and >= 2 bad examples",
            }

    heldout: dict[str, Any] = {
        "method": f"stratified {k}-fold out-of-fold predictions per primitive (seed {seed})"
        + ("; lambda chosen by CV on the same rows (not nested)" if cv is not None else ""),
        "per_primitive": per_held,
    }
    if any(e["status"] == "ok" for e in per_train.values()):
        heldout["policy"] = policy_heldout(Z, y, prim, lam, fit, k, rng)
    training = {
        "rows": int(d.label.size),
        "labelled": int(keep.sum()),
        "positives": int(y.sum()),
        "per_primitive": per_train,
        "seed": seed,
        "source": _source_meta(data),
    }
    if cv_info:
        training["cv"] = cv_info
    cfg_dict = dataclasses.asdict(cfg)
    return Weights(
        primitives=PRIMITIVES,
        W=W,
        b=b,
        mean=mean,
        std=std,
        lam=float(lam),
        learner=learner,
        layout=list(d.layout),
        training=training,
        heldout=heldout,
        config={"learning": cfg_dict, "config_hash": canonical_hash(cfg)},
    )
