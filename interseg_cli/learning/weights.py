"""The weights artifact: one weight vector + bias per primitive, with everything needed to apply it.

Stored as JSON (small, readable, diffable; never pickle). ``W`` lives in standardised feature
space, so :meth:`Weights.scores` standardises raw features with the saved ``mean``/``std`` first.
Loading checks the feature layout against the features it is applied to.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from interseg_cli import __version__
from interseg_cli.atomic import atomic_path
from interseg_cli.features.layout import FeatureLayout
from interseg_cli.io.types import PRIMITIVES
from interseg_cli.jsonsafe import jsonable
from interseg_cli.learning.errors import LearningError

FORMAT = "interseg.weights"
FORMAT_VERSION = 1
LEARNERS = ("maxent", "svm")  # what train-maxent fits
FILE_LEARNERS = (*LEARNERS, "residual")  # residual: the online residual of a ranker (no offline fit)
MAX_ABS_WEIGHT = 1e100
"""Largest |W|, |b| accepted: a score sums D = 112 products with standardised features, which
stays far from float64 overflow (1.8e308) for any feature within 1e100 standard deviations."""


Layout = FeatureLayout | Sequence[Mapping[str, Any]]
"""A feature layout: the :class:`~interseg_cli.features.layout.FeatureLayout` or its JSON form."""


def layout_key(layout: Layout) -> list[tuple[str, int, int]]:
    """Comparable form of a feature layout: [(name, offset, size), ...]."""
    blocks = layout.to_list() if isinstance(layout, FeatureLayout) else layout
    try:
        return [(str(b["name"]), int(b["offset"]), int(b["size"])) for b in blocks]
    except (KeyError, TypeError, ValueError) as err:
        raise LearningError(
            f"feature layout is malformed ({err!r}): expected a list of {{name, offset, size}}"
        ) from err


def check_layout(expected: Layout, actual: Layout, where: str) -> None:
    """Raise LearningError naming the first differing block when two layouts differ."""
    a, b = layout_key(expected), layout_key(actual)
    if a == b:
        return
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            raise LearningError(
                f"{where}: feature layout mismatch at block {i}: weights have {x[0]}"
                f"@{x[1]}+{x[2]}, features have {y[0]}@{y[1]}+{y[2]}"
            )
    raise LearningError(
        f"{where}: feature layout mismatch: weights have {len(a)} blocks "
        f"({sum(s for *_, s in a)} values), features have {len(b)} blocks "
        f"({sum(s for *_, s in b)} values)"
    )


@dataclass
class Weights:
    """Per-primitive linear scorers. ``W`` (A, D) float64 and ``b`` (A,) in standardised feature
    space, ``mean``/``std`` (D,) the standardisation, rows in ``primitives`` order (PRIMITIVES)."""

    primitives: tuple[str, ...]
    W: np.ndarray
    b: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    lam: float
    learner: str
    layout: list[dict[str, Any]]
    training: dict[str, Any] = field(default_factory=dict)
    heldout: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    version: str = __version__

    def __post_init__(self) -> None:
        self.primitives = tuple(self.primitives)
        self.W = np.asarray(self.W, dtype=np.float64)
        self.b = np.asarray(self.b, dtype=np.float64).ravel()
        self.mean = np.asarray(self.mean, dtype=np.float64).ravel()
        self.std = np.asarray(self.std, dtype=np.float64).ravel()
        A, D = len(self.primitives), self.mean.shape[0]
        if self.W.shape != (A, D) or self.b.shape != (A,) or self.std.shape != (D,):
            raise LearningError(
                f"weights: inconsistent shapes W {self.W.shape}, b {self.b.shape}, mean "
                f"{self.mean.shape}, std {self.std.shape} for {A} primitives"
            )
        if self.learner not in FILE_LEARNERS:
            raise LearningError(f"weights: learner {self.learner!r} is not one of {FILE_LEARNERS}")
        for name in ("W", "b", "mean", "std"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise LearningError(f"weights {name} must be finite")
        if np.any(self.std <= 0):
            raise LearningError("weights std must be > 0")
        for name in ("W", "b"):
            top = float(np.max(np.abs(getattr(self, name)), initial=0.0))
            if top > MAX_ABS_WEIGHT:
                raise LearningError(
                    f"weights {name} has |value| up to {top:.3g}; scores would "
                    f"overflow (at most {MAX_ABS_WEIGHT:.0e})"
                )

    @property
    def dim(self) -> int:
        """Feature dimension D."""
        return int(self.mean.shape[0])

    def standardize(self, f: np.ndarray) -> np.ndarray:
        """Raw features (D,) or (N, D) -> standardised; NaN -> 0."""
        f = np.asarray(f, dtype=np.float64)
        if f.shape[-1] != self.dim:
            raise LearningError(f"features have {f.shape[-1]} values, weights expect {self.dim}")
        z = (f - self.mean) / self.std
        return np.where(np.isfinite(z), z, 0.0)

    def scores(self, f: np.ndarray) -> np.ndarray:
        """w_a . z(f) + b_a for raw features ``f`` (D,) -> (A,), or (N, D) -> (N, A)."""
        return self.standardize(f) @ self.W.T + self.b

    def index(self, primitive: str) -> int:
        """Row of ``primitive``; LearningError when unknown."""
        try:
            return self.primitives.index(primitive)
        except ValueError:
            raise LearningError(
                f"unknown primitive {primitive!r}; known: {', '.join(self.primitives)}"
            ) from None

    def copy(self) -> Weights:
        """Deep copy (the online update mutates its own copy, never the loaded weights)."""
        return dataclasses.replace(
            self,
            W=self.W.copy(),
            b=self.b.copy(),
            mean=self.mean.copy(),
            std=self.std.copy(),
            layout=json.loads(json.dumps(self.layout)),
            training=json.loads(json.dumps(jsonable(self.training))),
            heldout=json.loads(json.dumps(jsonable(self.heldout))),
            config=json.loads(json.dumps(jsonable(self.config))),
        )

    def with_row(self, a_index: int, w_row: np.ndarray) -> Weights:
        """Copy with row ``a_index`` of ``W`` replaced by ``w_row`` (D,)."""
        w_row = np.asarray(w_row, dtype=np.float64).ravel()
        if w_row.shape != (self.dim,):
            raise LearningError(f"weight row has shape {w_row.shape}, expected ({self.dim},)")
        out = self.copy()
        out.W[a_index] = w_row
        return out

    def to_json(self) -> dict[str, Any]:
        """The JSON document written by :meth:`save`."""
        return jsonable(
            {
                "format": FORMAT,
                "format_version": FORMAT_VERSION,
                "version": self.version,
                "learner": self.learner,
                "lambda": self.lam,
                "primitives": list(self.primitives),
                "W": self.W,
                "b": self.b,
                "mean": self.mean,
                "std": self.std,
                "feature_layout": self.layout,
                "training": self.training,
                "heldout": self.heldout,
                "config": self.config,
            }
        )

    def save(self, path: str | Path) -> Path:
        """Write the JSON atomically (temp file + rename)."""
        return write_model_json(path, self.to_json())


def write_model_json(path: str | Path, doc: dict[str, Any]) -> Path:
    """Write a model document (weights, ranker) as indented JSON, atomically."""
    path = Path(path)
    with atomic_path(path, suffix=".json") as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
    return path


def read_model_json(path: Path, fmt: str, what: str) -> dict[str, Any]:
    """The JSON object of a model file whose ``format`` is ``fmt``; LearningError naming the file
    and ``what`` it should be (``weights``, ``ranker``) when it is missing, unreadable or another
    document."""
    if not path.is_file():
        raise LearningError(f"{path}: {what} file does not exist")
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise LearningError(f"{path}: not a readable {what} JSON ({err})") from err
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        raise LearningError(f'{path}: not an interseg {what} file (no "format": "{fmt}")')
    return doc


def load_weights(path: str | Path, *, layout: Layout | None = None) -> Weights:
    """Read a weights JSON; with ``layout``, check it matches the features it will score."""
    path = Path(path)
    doc = read_model_json(path, FORMAT, "weights")
    missing = [
        k for k in ("primitives", "W", "b", "mean", "std", "feature_layout", "learner") if k not in doc
    ]
    if missing:
        raise LearningError(f"{path}: weights file lacks key(s) {', '.join(missing)}")
    if tuple(doc["primitives"]) != PRIMITIVES:
        raise LearningError(f"{path}: primitives {doc['primitives']} differ from {list(PRIMITIVES)}")
    try:
        w = Weights(
            primitives=tuple(doc["primitives"]),
            W=np.array(doc["W"], dtype=np.float64),
            b=np.array(doc["b"], dtype=np.float64),
            mean=np.array(doc["mean"], dtype=np.float64),
            std=np.array(doc["std"], dtype=np.float64),
            lam=float(doc.get("lambda") or 0.0),
            learner=str(doc["learner"]),
            layout=list(doc["feature_layout"]),
            training=doc.get("training") or {},
            heldout=doc.get("heldout") or {},
            config=doc.get("config") or {},
            version=str(doc.get("version", "?")),
        )
    except (TypeError, ValueError) as err:
        raise LearningError(f"{path}: corrupt weights ({err})") from err
    except LearningError as err:
        raise LearningError(f"{path}: {err}") from err
    total = sum(s for *_, s in layout_key(w.layout))
    if total != w.dim:
        raise LearningError(f"{path}: feature layout sums to {total} values but weights have {w.dim}")
    if layout is not None:
        check_layout(w.layout, layout, str(path))
    return w
