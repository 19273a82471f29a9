"""interseg_cli.learning: labels, the max-ent learner (L1 logistic regression by L-BFGS-B), the
SVM baseline, the weights artifact and the Gibbs policy (paper Sections III, IV-B).

Data flow: features table -> :mod:`labels` (or :mod:`interactive`) -> labelled table ->
:func:`train.train` -> :class:`weights.Weights` (JSON) -> :class:`policy.GibbsPolicy`.
"""

from interseg_cli.learning.maxent import fit_l1_logistic, objective
from interseg_cli.learning.gibbs import GibbsPolicy
from interseg_cli.learning.train import train
from interseg_cli.learning.weights import Weights, load_weights

__all__ = ["GibbsPolicy", "Weights", "fit_l1_logistic", "load_weights", "objective", "train"]
