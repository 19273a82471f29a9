"""The Gibbs policy stays a distribution for scores of any magnitude; weights that would make
scores overflow or that carry NaN/Inf are refused when loaded."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.gibbs import GibbsPolicy, softmax
from interseg_cli.learning.synthetic import default_layout
from interseg_cli.learning.weights import MAX_ABS_WEIGHT, Weights, load_weights


def _weights(W: float = 0.1, b: float = 0.0) -> Weights:
    layout = default_layout()
    d = sum(blk["size"] for blk in layout)
    return Weights(
        primitives=PRIMITIVES,
        W=np.full((5, d), W),
        b=np.full(5, b),
        mean=np.zeros(d),
        std=np.ones(d),
        lam=0.1,
        learner="maxent",
        layout=layout,
    )


def test_softmax_of_huge_finite_scores_is_a_distribution() -> None:
    p = softmax(np.array([1e308, -1e308, 1e308, 0.0, 5.0]))
    np.testing.assert_allclose(p, [0.5, 0.0, 0.5, 0.0, 0.0])
    q = softmax(np.array([[1e300, 1e300 - 1e290, 0, 0, 0], [3.0, 2.0, 1.0, 0.0, -1.0]]))
    assert np.all(np.isfinite(q)) and np.allclose(q.sum(axis=1), 1.0)
    assert q[0, 0] == 1.0
    e = np.exp([3.0, 2.0, 1.0, 0.0, -1.0])
    np.testing.assert_allclose(q[1], e / e.sum())


def test_softmax_infinite_scores() -> None:
    np.testing.assert_allclose(softmax(np.array([np.inf, 0.0, np.inf])), [0.5, 0.0, 0.5])
    np.testing.assert_allclose(softmax(np.array([-np.inf, -np.inf])), [0.5, 0.5])
    with pytest.raises(LearningError, match="policy scores contain NaN"):
        softmax(np.array([0.0, np.nan]))


def test_largest_accepted_weights_give_a_policy_that_samples() -> None:
    pol = GibbsPolicy(_weights(W=MAX_ABS_WEIGHT, b=-MAX_ABS_WEIGHT))
    f = np.full(pol.weights.dim, 1e6)
    p = pol.probabilities(f)
    assert np.all(np.isfinite(p)) and math.isclose(p.sum(), 1.0)
    assert 0 <= pol.sample(f, np.random.default_rng(0)) < 5


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("mean", math.nan, "weights mean must be finite"),
        ("std", math.inf, "weights std must be finite"),
        ("std", 0.0, "weights std must be > 0"),
        ("W", 1e300, "weights W has |value| up to 1e+300; scores would overflow (at most 1e+100)"),
        ("b", -1e200, "weights b has |value| up to 1e+200"),
    ],
)
def test_unusable_weight_files_are_refused(tmp_path: Path, key: str, value: float, message: str) -> None:
    doc = _weights().to_json()
    if key == "W":
        doc[key][2][7] = value
    elif key == "b":
        doc[key][1] = value
    else:
        doc[key][5] = value
    p = tmp_path / "w.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(LearningError) as err:
        load_weights(p)
    assert str(err.value).startswith(f"{p}: {message}")
