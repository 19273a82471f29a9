"""The candidate ranker: a non-linear score ``f(phi(s, l, a), a)`` learnt to rank the candidates
of a state, for the candidate-space Gibbs policy ``pi(l, a | s) ~ exp(f / T)``.

The paper's learner is linear per primitive (:mod:`interseg_cli.learning.maxent`). On the
counterfactual demonstrations the good candidate depends on conjunctions of features (the
location touches another object *and* the space ahead of the push is free *and* ...), which a
linear score cannot express. The ranker is an ensemble of LightGBM LambdaRank models: gradient
boosted trees over the candidate features plus the primitive (a categorical feature), trained
with one query per visited state, so what is learnt is the within-state order the policy acts on
(the same thing the counterfactual diagnostic measures). ``models`` boosters with different seeds
(row and column subsampling) are averaged, which steadies the argmax.

The artifact is JSON (``format: interseg.ranker``): LightGBM's own text model of every booster,
the feature layout (checked on read, like the weights), the training provenance and the
hyper-parameters. Never pickle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from interseg_cli import __version__
from interseg_cli.io.types import PRIMITIVES
from interseg_cli.jsonsafe import jsonable
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.weights import Layout, check_layout, layout_key, read_model_json, write_model_json

if TYPE_CHECKING:
    import lightgbm
    import pyarrow as pa

    from interseg_cli.learning.weights import Weights

FORMAT = "interseg.ranker"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class RankerParams:
    """Hyper-parameters of the ranker: ``models`` boosters of ``trees`` trees with at most
    ``leaves`` leaves, shrinkage ``learning_rate``, at least ``min_leaf`` rows per leaf, each tree
    on a ``subsample`` share of the rows and a ``colsample`` share of the features; seeds
    ``seed .. seed + models - 1``; ``threads`` LightGBM threads (results do not depend on it)."""

    models: int = 5
    trees: int = 300
    leaves: int = 15
    learning_rate: float = 0.05
    min_leaf: int = 20
    subsample: float = 0.8
    colsample: float = 0.8
    l2: float = 1.0
    seed: int = 0
    threads: int = 2

    def __post_init__(self) -> None:
        for name in ("models", "trees", "min_leaf", "threads"):
            if int(getattr(self, name)) < 1:
                raise LearningError(f"ranker {name} must be >= 1, got {getattr(self, name)}")
        if self.leaves < 2:
            raise LearningError(f"ranker leaves must be >= 2, got {self.leaves}")
        for name in ("subsample", "colsample", "learning_rate"):
            v = float(getattr(self, name))
            if not 0.0 < v <= 1.0:
                raise LearningError(f"ranker {name} must be in (0, 1], got {v}")

    def lightgbm(self, seed: int) -> dict[str, Any]:
        """LightGBM parameters of the booster with ``seed``."""
        return {
            "objective": "lambdarank",
            "num_leaves": int(self.leaves),
            "learning_rate": float(self.learning_rate),
            "min_data_in_leaf": int(self.min_leaf),
            "bagging_fraction": float(self.subsample),
            "bagging_freq": 1 if self.subsample < 1.0 else 0,
            "feature_fraction": float(self.colsample),
            "lambda_l2": float(self.l2),
            "seed": int(seed),
            "deterministic": True,
            "force_col_wise": True,
            "num_threads": int(self.threads),
            "verbosity": -1,
        }


def design_matrix(features: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """(N, D + 1): the candidate features (NaN kept: the trees route missing values) with the
    primitive index appended as the last (categorical) column."""
    X = np.asarray(features, dtype=np.float64)
    if X.ndim != 2:
        raise LearningError(f"candidate features must be (N, D), got shape {X.shape}")
    a = np.asarray(actions, dtype=np.float64).reshape(-1, 1)
    if len(a) != len(X):
        raise LearningError(f"{len(X)} feature rows but {len(a)} actions")
    return np.hstack([X, a])


@dataclass
class Ranker:
    """The fitted ensemble: LightGBM text models, applied to candidates of ``layout``."""

    models: list[str]
    layout: list[dict[str, Any]]
    params: dict[str, Any]
    training: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    version: str = __version__
    # mean/std (D,) of the training candidates' features: the standardisation of the online
    # residual (:meth:`residual_weights`); None in files written before it was saved
    standardization: dict[str, list[float]] | None = None
    _boosters: list[lightgbm.Booster] | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.models:
            raise LearningError("ranker holds no model")
        self.layout = list(self.layout)

    @property
    def dim(self) -> int:
        """Feature dimension D of the candidates it scores."""
        return sum(s for *_, s in layout_key(self.layout))

    def boosters(self) -> list[lightgbm.Booster]:
        """The LightGBM boosters (parsed once from the text models)."""
        if self._boosters is None:
            import lightgbm as lgb

            try:
                self._boosters = [lgb.Booster(model_str=m) for m in self.models]
            except lgb.basic.LightGBMError as err:
                raise LearningError(f"ranker model is not a LightGBM text model ({err})") from err
        return self._boosters

    def scores(self, features: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """(C,) score of every candidate: the mean raw LambdaRank score of the boosters for
        features ``features`` (C, D) and primitive indices ``actions`` (C,)."""
        features = np.asarray(features, dtype=np.float64)
        if features.ndim != 2 or features.shape[1] != self.dim:
            raise LearningError(
                f"candidate features have shape {features.shape}, the ranker expects (C, {self.dim})"
            )
        if len(features) == 0:
            return np.zeros(0)
        X = design_matrix(features, actions)
        out = np.zeros(len(X))
        for b in self.boosters():
            out += np.asarray(b.predict(X, raw_score=True, num_threads=1), dtype=np.float64)
        return out / len(self.models)

    def residual_weights(self, where: str = "ranker") -> Weights:
        """Zero linear weights over the ranker's candidate features, standardised like its
        training rows: the residual ``theta_a . z(phi) + b_a`` the online update adapts on top of
        the ranker's score (:class:`~interseg_cli.online.choosers.RankerChooser`).
        LearningError naming ``where`` for a file without the standardisation."""
        from interseg_cli.learning.weights import Weights

        st = self.standardization
        if not st or "mean" not in st or "std" not in st:
            raise LearningError(
                f"{where}: the ranker holds no feature standardisation, which the online update "
                "needs; refit it with `interseg demonstrate`"
            )
        mean = np.asarray(st["mean"], dtype=np.float64)
        std = np.asarray(st["std"], dtype=np.float64)
        if mean.shape != (self.dim,) or std.shape != (self.dim,):
            raise LearningError(
                f"{where}: ranker standardisation has {mean.shape[0]} values, the layout {self.dim}"
            )
        A = len(PRIMITIVES)
        return Weights(
            primitives=PRIMITIVES,
            W=np.zeros((A, self.dim)),
            b=np.zeros(A),
            mean=mean,
            std=std,
            lam=0.0,
            learner="residual",
            layout=list(self.layout),
            training={"residual_of": "ranker", "ranker_training": self.training},
            config=dict(self.config),
        )

    def to_json(self) -> dict[str, Any]:
        """The JSON document written by :meth:`save`."""
        return jsonable(
            {
                "format": FORMAT,
                "format_version": FORMAT_VERSION,
                "version": self.version,
                "learner": "lightgbm-lambdarank",
                "primitives": list(PRIMITIVES),
                "feature_layout": self.layout,
                "params": self.params,
                "training": self.training,
                "config": self.config,
                "standardization": self.standardization,
                "models": self.models,
            }
        )

    def save(self, path: str | Path) -> Path:
        """Write the JSON atomically (temp file + rename)."""
        return write_model_json(path, self.to_json())


def load_ranker(path: str | Path, *, layout: Layout | None = None) -> Ranker:
    """Read a ranker JSON; with ``layout``, check it matches the candidates it will score."""
    path = Path(path)
    doc = read_model_json(path, FORMAT, "ranker")
    missing = [k for k in ("models", "feature_layout", "primitives") if k not in doc]
    if missing:
        raise LearningError(f"{path}: ranker file lacks key(s) {', '.join(missing)}")
    if tuple(doc["primitives"]) != PRIMITIVES:
        raise LearningError(f"{path}: primitives {doc['primitives']} differ from {list(PRIMITIVES)}")
    models = doc["models"]
    if not isinstance(models, list) or not models or not all(isinstance(m, str) for m in models):
        raise LearningError(f"{path}: 'models' must be a non-empty list of LightGBM text models")
    try:
        layout_key(doc["feature_layout"])
        r = Ranker(
            models=models,
            layout=list(doc["feature_layout"]),
            params=dict(doc.get("params") or {}),
            training=dict(doc.get("training") or {}),
            config=dict(doc.get("config") or {}),
            version=str(doc.get("version", "?")),
            standardization=doc.get("standardization"),
        )
        boosters = r.boosters()
    except LearningError as err:
        raise LearningError(f"{path}: {err}") from err
    want = r.dim + 1
    for i, b in enumerate(boosters):
        if b.num_feature() != want:
            raise LearningError(
                f"{path}: model {i} reads {b.num_feature()} features but the layout gives {r.dim} + 1 (primitive)"
            )
    if layout is not None:
        check_layout(r.layout, layout, str(path))
    return r


def fit_ranker(
    table: pa.Table,
    params: RankerParams | None = None,
    *,
    provenance: dict[str, Any] | None = None,
) -> Ranker:
    """Fit the ensemble on labelled candidate rows (``reachable`` rows only when the column is
    there), one LambdaRank query per visited state. States whose candidates are all good or all
    bad carry no order and are left out (they would add nothing to the LambdaRank gradients)."""
    import lightgbm as lgb

    from interseg_cli.learning.standardize import fit_standardizer
    from interseg_cli.learning.table import feature_layout, features_matrix, reachable_rows, state_groups

    params = params if params is not None else RankerParams()
    layout = feature_layout(table)
    table = reachable_rows(table)
    if "label" not in table.column_names:
        raise LearningError("ranker: the table has no 'label' column (counterfactual demonstrations needed)")
    y_all = np.asarray(table.column("label").to_numpy(zero_copy_only=False), dtype=np.int64)
    prim = [str(p) for p in table.column("primitive").to_pylist()]
    unknown = sorted(set(prim) - set(PRIMITIVES))
    if unknown:
        raise LearningError(f"ranker: unknown primitive(s) {', '.join(unknown)}")
    states = state_groups(table)
    queries = [q for q in states if 0 < int((y_all[q] == 1).sum()) < len(q) and (y_all[q] >= 0).all()]
    if len(queries) < 2:
        raise LearningError(
            f"ranker: {len(queries)} state(s) with both a good and a bad candidate; at least 2 are needed"
        )
    rows = np.concatenate(queries)
    X = design_matrix(features_matrix(table)[rows], np.array([PRIMITIVES.index(p) for p in prim])[rows])
    y = y_all[rows]
    groups = [len(q) for q in queries]
    models = []
    for k in range(params.models):
        data = lgb.Dataset(
            X,
            label=y,
            group=groups,
            categorical_feature=[X.shape[1] - 1],
            free_raw_data=False,
            params={"verbosity": -1},
        )
        booster = lgb.train(params.lightgbm(params.seed + k), data, num_boost_round=params.trees)
        models.append(booster.model_to_string())
    training = {
        "states": len(queries),
        "rows": int(len(rows)),
        "good_rows": int(y.sum()),
        "states_without_order": len(states) - len(queries),
        "lightgbm": lgb.__version__,
    }
    mean, std = fit_standardizer(features_matrix(table))
    return Ranker(
        models=models,
        layout=layout,
        params=jsonable(params.__dict__),
        training=training,
        config=dict(provenance or {}),
        standardization={"mean": mean.tolist(), "std": std.tolist()},
    )
