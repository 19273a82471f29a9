"""The candidate ranker: it learns a within-state order a linear score cannot express, round-trips
through its JSON exactly, is deterministic, and refuses bad files and layouts with one line."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from interseg_cli.eval.counterfactual import judge
from interseg_cli.io.types import PRIMITIVES
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.ranker import Ranker, RankerParams, fit_ranker, load_ranker
from interseg_cli.learning.table import state_groups
from interseg_cli.online.demonstrate import rows_table

LAYOUT = [{"name": "a", "offset": 0, "size": 1}, {"name": "b", "offset": 1, "size": 1}]
SMALL = RankerParams(models=2, trees=150, leaves=7, min_leaf=5, learning_rate=0.1, colsample=1.0, threads=1)


def xor_rows(n_states: int, seed: int, per_state: int = 6) -> list[dict[str, object]]:
    """Candidates whose label is ``(a > 0) xor (b > 0)`` for push_left and the opposite for
    push_right: no weight vector per primitive ranks them, trees do."""
    rng = np.random.default_rng(seed)
    rows: list[dict[str, object]] = []
    for s in range(n_states):
        for c in range(per_state):
            prim = "push_left" if c % 2 == 0 else "push_right"
            f = rng.uniform(-1, 1, 2)
            xor = bool((f[0] > 0) ^ (f[1] > 0))
            good = xor if prim == "push_left" else not xor
            rows.append(
                {
                    "recording": "synthetic",
                    "episode": s // 4,
                    "step": s % 4,
                    "primitive": prim,
                    "features": f.astype(np.float32),
                    "label": int(good),
                    "reachable": True,
                    "location": c // 2,
                    "target_degree_before": 1,
                    "chosen": c == 0,
                    "label_source": "counterfactual",
                }
            )
    return rows


def table(n_states: int, seed: int) -> pa.Table:
    return rows_table(xor_rows(n_states, seed), LAYOUT)


def good_share(model: Ranker, t: pa.Table) -> float:
    X = np.stack([np.asarray(v) for v in t.column("features").to_pylist()])
    acts = np.array([PRIMITIVES.index(p) for p in t.column("primitive").to_pylist()])
    y = np.array(t.column("label").to_pylist())
    s = model.scores(X, acts)
    return float(np.mean([y[q][np.argmax(s[q])] for q in state_groups(t)]))


def test_ranker_learns_an_order_a_linear_score_cannot() -> None:
    model = fit_ranker(table(300, seed=0), SMALL)
    test = table(200, seed=1)
    # every test state has a good candidate (3 push_left + 3 push_right, complementary rules)
    assert good_share(model, test) >= 0.95
    # a linear score per primitive (logistic regression, as the max-ent learner) cannot
    from sklearn.linear_model import LogisticRegression

    train = table(300, seed=0)
    X = np.stack([np.asarray(v) for v in train.column("features").to_pylist()])
    y = np.array(train.column("label").to_pylist())
    prim = np.array(train.column("primitive").to_pylist())
    Xt = np.stack([np.asarray(v) for v in test.column("features").to_pylist()])
    pt = np.array(test.column("primitive").to_pylist())
    yt = np.array(test.column("label").to_pylist())
    lin = np.zeros(len(yt))
    for p in ("push_left", "push_right"):
        fit = LogisticRegression().fit(X[prim == p], y[prim == p])
        lin[pt == p] = fit.decision_function(Xt[pt == p])
    assert np.mean([yt[q][np.argmax(lin[q])] for q in state_groups(test)]) < 0.8
    # the judge reads the same scores: its ranker-greedy share is the share computed here
    report = judge(test, ranker=model)
    assert report["ranker-greedy"]["good_share"] == pytest.approx(good_share(model, test))
    assert report["ranker-greedy"]["within_state_auc"] >= 0.95


def test_ranker_round_trips_and_is_deterministic(tmp_path: Path) -> None:
    t = table(120, seed=2)
    a, b = fit_ranker(t, SMALL), fit_ranker(t, SMALL)
    assert a.models == b.models  # same data, same seed: the same trees
    two = fit_ranker(t, dataclasses.replace(SMALL, threads=2))  # thread count: same scores
    path = a.save(tmp_path / "ranker.json")
    back = load_ranker(path, layout=LAYOUT)
    X = np.random.default_rng(3).uniform(-1, 1, (40, 2))
    acts = np.arange(40) % len(PRIMITIVES)
    assert np.array_equal(back.scores(X, acts), a.scores(X, acts))
    assert np.array_equal(two.scores(X, acts), a.scores(X, acts))
    assert back.training["states"] == a.training["states"] > 0
    other = fit_ranker(t, RankerParams(models=2, trees=60, leaves=7, min_leaf=5, threads=1, seed=5))
    assert len(other.models) == 2
    assert other.models != a.models


def test_ranker_file_errors_name_the_file(tmp_path: Path) -> None:
    good = fit_ranker(table(60, seed=4), SMALL).save(tmp_path / "r.json")
    with pytest.raises(LearningError, match=r"r\.json: feature layout mismatch at block 1"):
        load_ranker(good, layout=[LAYOUT[0], {"name": "c", "offset": 1, "size": 1}])
    missing = tmp_path / "none.json"
    with pytest.raises(LearningError, match=r"none\.json: ranker file does not exist"):
        load_ranker(missing)
    weights_like = tmp_path / "w.json"
    weights_like.write_text(json.dumps({"format": "interseg.weights"}))
    with pytest.raises(
        LearningError, match=r'w\.json: not an interseg ranker file \(no "format": "interseg.ranker"\)'
    ):
        load_ranker(weights_like)
    doc = json.loads(good.read_text())
    doc["models"] = ["tree soup"]
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps(doc))
    with pytest.raises(LearningError, match=r"broken\.json: ranker model is not a LightGBM text model"):
        load_ranker(broken)
    truncated = tmp_path / "truncated.json"
    truncated.write_text(good.read_text()[:100])
    with pytest.raises(LearningError, match=r"truncated\.json: not a readable ranker JSON"):
        load_ranker(truncated)


def test_ranker_needs_states_with_an_order() -> None:
    rows = xor_rows(10, seed=5)
    for r in rows:
        r["label"] = 1  # every candidate good: no state has an order to learn
    with pytest.raises(LearningError, match="0 state\\(s\\) with both a good and a bad candidate"):
        fit_ranker(rows_table(rows, LAYOUT), SMALL)


def test_ranker_scores_check_the_feature_width() -> None:
    model = fit_ranker(table(60, seed=6), SMALL)
    with pytest.raises(LearningError, match=r"shape \(3, 5\), the ranker expects \(C, 2\)"):
        model.scores(np.zeros((3, 5)), np.zeros(3, dtype=int))


def test_ranker_keeps_its_standardisation_as_the_zero_residual_of_the_online_update(tmp_path: Path) -> None:
    from interseg_cli.features.action import Location
    from interseg_cli.learning.standardize import fit_standardizer
    from interseg_cli.online.candidates import Candidate
    from interseg_cli.online.choosers import RankerChooser

    t = table(60, seed=6)
    X = np.stack([np.asarray(v) for v in t.column("features").to_pylist()])
    model = fit_ranker(t, SMALL)
    mean, std = fit_standardizer(X)
    back = load_ranker(model.save(tmp_path / "r.json"))
    residual = back.residual_weights("r.json")
    np.testing.assert_allclose(residual.mean, mean)
    np.testing.assert_allclose(residual.std, std)
    assert not residual.W.any() and not residual.b.any() and residual.learner == "residual"
    # the residual adds to the ranker's scores: zero leaves the choice alone, a bias moves it
    loc = Location(None, 0, True)  # type: ignore[arg-type]
    cands = [Candidate(0, loc, PRIMITIVES.index(p)) for p in ("push_left", "push_right")]
    feats = X[:2]
    chooser = RankerChooser(back)
    rng = np.random.default_rng(0)
    plain, _ = chooser.choose_candidate(feats, cands, rng, weights=None)
    assert chooser.choose_candidate(feats, cands, rng, weights=residual)[0] == plain
    pushed = residual.copy()
    pushed.b[cands[1 - plain].action] = 100.0
    assert chooser.choose_candidate(feats, cands, rng, weights=pushed)[0] == 1 - plain
    doc = json.loads((tmp_path / "r.json").read_text())
    del doc["standardization"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(doc))
    with pytest.raises(
        LearningError,
        match=r"old\.json: the ranker holds no feature standardisation, which the online update needs; "
        r"refit it with `interseg demonstrate`",
    ):
        load_ranker(old).residual_weights(str(old))
