"""train(): per-primitive fits, neutral weights, held-out metrics, CV, svm, policy ranking."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.learning.config import LearningConfig
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.labels import label_from_ground_truth
from interseg_cli.learning.synthetic import make_features_table, sparse_weights
from interseg_cli.learning.table import LabeledArrays
from interseg_cli.learning.train import train


def labelled(n: int = 500, seed: int = 0, **kw) -> pa.Table:
    return label_from_ground_truth(make_features_table(n, np.random.default_rng(seed), **kw))


def test_one_vector_per_primitive_with_saved_standardisation():
    t = labelled()
    w = train(t, lam=10.0, seed=0)
    assert w.primitives == PRIMITIVES and w.W.shape == (5, 112) and w.learner == "maxent"
    X = LabeledArrays.from_table(t).X
    np.testing.assert_allclose(w.mean, X.mean(0), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(w.std, X.std(0), rtol=1e-9)
    per = w.training["per_primitive"]
    assert sum(per[a]["examples"] for a in PRIMITIVES) == 500
    assert all(per[a]["status"] == "ok" and 0 < per[a]["nnz"] < 112 for a in PRIMITIVES)
    assert "5-fold" in w.heldout["method"]
    assert w.training["source"]["label_history"][0]["source"] == "ground-truth"
    assert w.training["source"]["config_hash"] == "synthetic"


def test_learned_support_overlaps_the_true_support():
    rng = np.random.default_rng(4)
    W, b = sparse_weights(rng, 112, nnz=3, scale=3.0)
    t = label_from_ground_truth(make_features_table(1500, rng, W=W, b=b))
    w = train(t, lam=15.0)
    for a in range(5):
        true = set(np.flatnonzero(W[a]))
        got = set(np.flatnonzero(w.W[a]))
        assert len(true & got) >= 2, (a, true, got)
        assert np.all(np.sign(w.W[a][list(true & got)]) == np.sign(W[a][list(true & got)]))


def test_policy_ranks_good_actions_above_bad_on_heldout_rows():
    w = train(labelled(600, seed=1), lam=5.0, seed=3)
    pol = w.heldout["policy"]
    # AUC of pi(executed action | s) vs its label on out-of-fold rows; 0.5 is chance. With 600
    # rows the std of a chance AUC is ~0.024, so 0.65 is > 6 sigma above chance.
    assert pol["auc"] > 0.65
    assert pol["mean_pi_good"] > pol["mean_pi_bad"]
    for a in PRIMITIVES:
        assert w.heldout["per_primitive"][a]["auc"] > 0.6


def test_single_class_and_empty_primitives_get_neutral_weights():
    t = labelled(300, primitives=("grasp", "push_left", "push_right"))
    lab = np.array(t.column("label").to_pylist())
    prim = np.array(t.column("primitive").to_pylist())
    lab[prim == "push_left"] = 1  # a single class
    t = t.set_column(t.schema.get_field_index("label"), "label", pa.array(lab.astype(np.int8)))
    w = train(t, lam=5.0)
    per = w.training["per_primitive"]
    assert per["push_forward"]["status"] == "no examples"
    assert per["push_left"]["status"] == "single class (all good)"
    for a in ("push_forward", "pull_backward", "push_left"):
        i = PRIMITIVES.index(a)
        assert not w.W[i].any() and w.b[i] == 0.0
        assert w.heldout["per_primitive"][a]["auc"] is None
    assert per["grasp"]["status"] == "ok"


def test_cv_picks_a_lambda_from_the_grid_by_heldout_log_loss():
    cfg = LearningConfig(lambda_grid=6)
    w = train(labelled(400), cv=3, seed=0, config=cfg)
    path = w.training["cv"]["path"]
    assert len(path) == 6
    best = min(path, key=lambda r: r["heldout_log_loss"])
    assert w.lam == best["lambda"]
    assert "3-fold" in w.heldout["method"] and "not nested" in w.heldout["method"]


def test_same_seed_same_weights_and_metrics():
    t = labelled(300)
    a, b = train(t, lam=5.0, seed=9), train(t, lam=5.0, seed=9)
    np.testing.assert_array_equal(a.W, b.W)
    assert a.heldout == b.heldout


def test_svm_learner_writes_the_same_format(tmp_path):
    from interseg_cli.learning.weights import load_weights

    w = train(labelled(300), learner="svm", lam=10.0)
    assert w.learner == "svm" and w.W.shape == (5, 112)
    back = load_weights(w.save(tmp_path / "svm.json"))
    np.testing.assert_array_equal(back.W, w.W)
    assert w.heldout["policy"]["auc"] > 0.55


def test_arrays_input_and_errors():
    t = labelled(100)
    d = LabeledArrays.from_table(t)
    w = train((d.X, d.primitive, d.label, d.layout), lam=5.0)
    assert w.W.shape == (5, 112)
    with pytest.raises(LearningError, match="either a lambda or --cv"):
        train(t, lam=1.0, cv=3)
    with pytest.raises(LearningError, match="--cv 1 must be >= 2"):
        train(t, cv=1)
    with pytest.raises(LearningError, match="learner 'tree'"):
        train(t, learner="tree")
    none = (d.X, d.primitive, np.full(100, -1), d.layout)
    with pytest.raises(LearningError, match="no labelled rows"):
        train(none)
    bad = (d.X, np.array(["kick"] * 100, dtype=object), d.label, d.layout)
    with pytest.raises(LearningError, match="unknown primitive.*kick"):
        train(bad)


def test_missing_feature_values_standardise_to_the_mean():
    t = labelled(200)
    d = LabeledArrays.from_table(t)
    X = d.X.copy()
    X[::7, 5] = np.nan  # a feature family that failed on some rows
    X[:, 9] = 3.0  # a constant feature
    w = train((X, d.primitive, d.label, d.layout), lam=5.0)
    assert np.isfinite(w.W).all() and np.isfinite(w.mean).all()
    assert w.std[9] == 1.0 and not w.W[:, 9].any()
    assert np.isfinite(w.scores(X[0])).all()


def test_cv_without_usable_primitives_falls_back_to_the_config_lambda():
    t = labelled(12, seed=2)
    w = train(t, cv=5, config=LearningConfig(lam=0.7))
    assert w.lam == 0.7 and "skipped" in w.training["cv"]


def test_group_folds_keep_each_episode_in_one_fold():
    from interseg_cli.learning.crossval import group_folds

    groups = np.repeat(np.arange(12), 7)
    folds = group_folds(groups, 4, np.random.default_rng(0))
    for g in range(12):
        assert len(set(folds[groups == g].tolist())) == 1
    assert sorted(np.bincount(folds).tolist()) == [21, 21, 21, 21]  # 3 episodes per fold


def test_cv_grouped_by_episode_and_refusing_an_all_zero_choice():
    t = labelled(600, seed=3)
    t = t.append_column("episode_id", pa.array(np.arange(600) // 20))
    w = train(t, cv=3, seed=0, groups="episode_id")
    assert w.training["cv"]["grouped_by"] == "episode"
    assert "fallback" not in w.training["cv"]
    # labels unrelated to the features: CV picks lambda_max, whose weights are all zero
    noise = label_from_ground_truth(make_features_table(300, np.random.default_rng(9)))
    rng = np.random.default_rng(1)
    noise = noise.set_column(
        noise.column_names.index("label"), "label", pa.array(rng.integers(0, 2, 300).astype(np.int8))
    )
    noise = noise.append_column("episode_id", pa.array(np.arange(300) // 10))
    cfg = LearningConfig(lam=0.5)
    with pytest.warns(UserWarning, match="zeroes every weight"):
        w = train(noise, cv=3, seed=0, config=cfg, groups="episode_id")
    assert "zeroes every weight" in w.training["cv"]["fallback"]
    assert w.lam == 0.5 and np.count_nonzero(w.W) > 0
