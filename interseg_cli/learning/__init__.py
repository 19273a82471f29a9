"""interseg_cli.learning: labels, the max-ent learner (L1 logistic regression by L-BFGS-B), the
SVM baseline, the weights artifact and the Gibbs policy (paper Sections III, IV-B).

Data flow: features table -> :mod:`labels` (or :mod:`interactive`) -> labelled table ->
:func:`train.train` -> :class:`weights.Weights` (JSON) -> :class:`gibbs.GibbsPolicy`.

Names are loaded on first use (scipy and scikit-learn are slow to import).
"""

from __future__ import annotations

from interseg_cli._lazy import lazy_exports

_EXPORTS = {
    "GibbsPolicy": "gibbs",
    "Weights": "weights",
    "load_weights": "weights",
    "fit_l1_logistic": "maxent",
    "objective": "maxent",
    "train": "train",
}

__getattr__, __all__ = lazy_exports("interseg_cli.learning", _EXPORTS)
