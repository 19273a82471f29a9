"""Weights JSON: round trip, layout checks, corrupt files, scoring in standardised space."""

from __future__ import annotations

import json

import numpy as np
import pytest

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.synthetic import default_layout
from interseg_cli.learning.weights import Weights, load_weights


def make_weights(seed: int = 0, D: int = 112) -> Weights:
    rng = np.random.default_rng(seed)
    return Weights(
        primitives=PRIMITIVES,
        W=rng.normal(size=(5, D)),
        b=rng.normal(size=5),
        mean=rng.normal(size=D),
        std=rng.uniform(0.5, 2, D),
        lam=1.5,
        learner="maxent",
        layout=default_layout(),
        training={"rows": 3, "auc": float("nan")},
        heldout={"per_primitive": {}},
    )


def test_round_trip_is_exact(tmp_path):
    w = make_weights()
    p = w.save(tmp_path / "w.json")
    back = load_weights(p, layout=default_layout())
    for name in ("W", "b", "mean", "std"):
        np.testing.assert_array_equal(getattr(back, name), getattr(w, name))
    assert back.primitives == PRIMITIVES and back.lam == 1.5 and back.learner == "maxent"
    assert back.training["auc"] is None  # NaN is not JSON: stored as null
    assert back.layout == default_layout()
    assert not list(tmp_path.glob(".w.json*"))  # atomic write left no temp file


def test_scores_standardise_first():
    w = make_weights()
    f = np.random.default_rng(5).normal(size=112)
    np.testing.assert_allclose(w.scores(f), w.W @ ((f - w.mean) / w.std) + w.b)
    F = np.stack([f, f * 2])
    assert w.scores(F).shape == (2, 5)
    np.testing.assert_allclose(w.scores(F)[0], w.scores(f))
    with pytest.raises(LearningError, match="features have 3 values, weights expect 112"):
        w.scores(np.zeros(3))


def test_with_row_and_copy_do_not_touch_the_original():
    w = make_weights()
    W0 = w.W.copy()
    w2 = w.with_row(2, np.ones(112))
    np.testing.assert_array_equal(w2.W[2], np.ones(112))
    np.testing.assert_array_equal(w.W, W0)
    c = w.copy()
    c.W[0, 0] = 99.0
    assert w.W[0, 0] != 99.0
    with pytest.raises(LearningError, match="shape"):
        w.with_row(0, np.ones(3))


def test_layout_mismatch_names_the_block(tmp_path):
    p = make_weights().save(tmp_path / "w.json")
    other = default_layout()
    other[1] = {"name": "textons", "offset": 18, "size": 23}
    other[2] = {"name": "entropy", "offset": 41, "size": 4}
    with pytest.raises(
        LearningError,
        match=r"w.json: feature layout mismatch at block 1: "
        r"weights have textons@18\+24, features have textons@18\+23",
    ):
        load_weights(p, layout=other)
    with pytest.raises(LearningError, match="weights have 5 blocks .112 values., features have 4"):
        load_weights(p, layout=default_layout()[:4])


@pytest.mark.parametrize(
    "content, message",
    [
        ("{not json", "not a readable weights JSON"),
        ('{"W": []}', "not an interseg weights file"),
        ('{"format": "interseg.weights", "W": []}', "lacks key"),
    ],
)
def test_corrupt_files(tmp_path, content, message):
    p = tmp_path / "w.json"
    p.write_text(content)
    with pytest.raises(LearningError, match=message):
        load_weights(p)


def test_missing_file_and_bad_shapes(tmp_path):
    with pytest.raises(LearningError, match="nope.json: weights file does not exist"):
        load_weights(tmp_path / "nope.json")
    doc = make_weights().to_json()
    doc["W"] = doc["W"][:3]
    (tmp_path / "w.json").write_text(json.dumps(doc))
    with pytest.raises(LearningError, match="w.json: .*inconsistent shapes"):
        load_weights(tmp_path / "w.json")
    doc = make_weights().to_json()
    doc["primitives"] = ["grasp"]
    (tmp_path / "w.json").write_text(json.dumps(doc))
    with pytest.raises(LearningError, match="primitives"):
        load_weights(tmp_path / "w.json")


def test_accepts_the_features_layout_object(tmp_path):
    from interseg_cli.features.layout import DEFAULT_LAYOUT, FeatureLayout

    p = make_weights().save(tmp_path / "w.json")
    assert load_weights(p, layout=DEFAULT_LAYOUT).dim == 112
    with pytest.raises(LearningError, match="mismatch"):
        load_weights(p, layout=FeatureLayout.from_sizes([("color_hist", 18), ("rest", 94)]))
