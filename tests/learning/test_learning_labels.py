"""Label modes: ground truth, reward (with agreement), CSV join; keep vs overwrite."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pytest

from interseg_cli.errors import ConfigError
from interseg_cli.learning import labels as lab
from interseg_cli.learning.config import LabelsConfig
from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.synthetic import make_features_table
from interseg_cli.learning.table import with_labels


def small_table(**cols) -> pa.Table:
    """4 synthetic rows with some columns overridden."""
    t = make_features_table(4, np.random.default_rng(0))
    for name, values in cols.items():
        typ = t.schema.field(name).type
        t = t.set_column(t.schema.get_field_index(name), name, pa.array(values, type=typ))
    return t


def test_ground_truth_rule():
    t = small_table(
        gt_pairs_before=[3, 3, 2, None],
        gt_pairs_after=[2, 3, 2, None],
        gt_singulated_before=[0, 0, 1, None],
        gt_singulated_after=[0, 0, 2, None],
        gt_removed=[False, False, False, None],
    )
    np.testing.assert_array_equal(lab.ground_truth_labels(t), [1, 0, 1, -1])
    t2 = small_table(
        gt_pairs_before=[1, 1, 1, 1],
        gt_pairs_after=[1, 1, 1, 1],
        gt_singulated_before=[0, 0, 0, 0],
        gt_singulated_after=[0, 0, 0, 0],
        gt_removed=[True, False, None, False],
    )
    np.testing.assert_array_equal(lab.ground_truth_labels(t2), [1, 0, 0, 0])


def test_reward_rule_and_threshold():
    t = small_table(
        spectral_norm_before=[4.0, 4.0, 4.0, float("nan")],
        spectral_norm_after=[3.0, 3.8, 4.0, float("nan")],
        clusters_before=[1, 1, 1, 2],
        clusters_after=[1, 1, 2, 2],
    )
    np.testing.assert_array_equal(lab.reward_labels(t, LabelsConfig(0.1, True)), [1, 0, 1, 0])
    np.testing.assert_array_equal(lab.reward_labels(t, LabelsConfig(0.3, False)), [0, 0, 0, 0])
    np.testing.assert_array_equal(lab.reward_labels(t, LabelsConfig(0.04, False)), [1, 1, 0, 0])
    none = small_table(spectral_norm_before=[float("nan")] * 4, clusters_before=[None] * 4)
    assert (lab.reward_labels(none) == -1).all()


def test_features_table_starts_from_recorded_labels_and_keeps_them():
    t = small_table(
        recorded_label=[1, -1, 0, -1],
        gt_pairs_before=[3, 3, 3, 3],
        gt_pairs_after=[3, 2, 2, 3],
        gt_singulated_before=[0] * 4,
        gt_singulated_after=[0] * 4,
        gt_removed=[False] * 4,
    )
    out = lab.label_from_ground_truth(t)
    assert out.column("label").to_pylist() == [1, 1, 0, 0]
    assert out.column("label_source").to_pylist() == [
        "recording",
        "ground-truth",
        "recording",
        "ground-truth",
    ]
    over = lab.label_from_ground_truth(t, overwrite=True)
    assert over.column("label").to_pylist() == [0, 1, 1, 0]
    s = lab.summarize(t, out)
    assert (s.labelled, s.kept, s.unlabelled, s.good, s.bad) == (2, 2, 0, 2, 2)
    meta = dict(out.schema.metadata)
    assert json.loads(meta.pop(b"interseg.label_history")) == [{"source": "ground-truth", "overwrite": False}]
    assert meta == t.schema.metadata


def test_agreement_counts_and_kappa():
    a = lab.agreement(np.array([1, 1, 0, 0, -1]), np.array([1, 0, 0, 0, 1]))
    assert a["rows"] == 4 and a["agreement"] == 0.75
    assert (a["good_good"], a["good_bad"], a["bad_good"], a["bad_bad"]) == (1, 1, 0, 2)
    assert a["kappa"] == pytest.approx(0.5)
    assert lab.agreement(np.array([-1]), np.array([1]))["agreement"] is None


def test_reward_labels_agree_with_ground_truth_on_synthetic_scenes():
    t = make_features_table(200, np.random.default_rng(2))
    a = lab.agreement(lab.reward_labels(t), lab.ground_truth_labels(t))
    assert a["rows"] == 200 and a["agreement"] > 0.9


def test_csv_join_exact_by_name_and_unmatched(tmp_path):
    t = make_features_table(6, np.random.default_rng(0), recordings=2)
    recs = t.column("recording").to_pylist()
    steps = t.column("step").to_pylist()
    csv = tmp_path / "labels.csv"
    csv.write_text(
        "recording,step,label\n"
        f"{recs[0]},{steps[0]},good\n"
        f"/elsewhere/{recs[1]},{steps[1]},0\n"
        f"{recs[2]},{steps[2]},BAD\n"
        "nowhere.mcap,3,1\n"
        f"{recs[0]},99,1\n"
    )
    out, unmatched = lab.label_from_csv(t, csv)
    assert out.column("label").to_pylist()[:3] == [1, 0, 0]
    assert out.column("label").to_pylist()[3:] == [-1, -1, -1]
    assert out.column("label_source").to_pylist()[:3] == ["csv"] * 3
    assert [u["line"] for u in unmatched] == [5, 6]


@pytest.mark.parametrize(
    "text, message",
    [
        ("recording,label\nx,1\n", "lacks column.*step"),
        ("recording,step,label\nx,1,maybe\n", r"labels.csv:2: label 'maybe' is not one of"),
        ("recording,step,label\nx,one,1\n", r"labels.csv:2: step 'one' is not an integer"),
        ("recording,step,label\n", "has no rows"),
    ],
)
def test_csv_errors_name_file_and_line(tmp_path, text, message):
    csv = tmp_path / "labels.csv"
    csv.write_text(text)
    with pytest.raises(LearningError, match=message):
        lab.label_from_csv(make_features_table(3, np.random.default_rng(0)), csv)


def test_csv_contradiction_and_missing_file(tmp_path):
    t = make_features_table(3, np.random.default_rng(0))
    r, s = t.column("recording")[0].as_py(), t.column("step")[0].as_py()
    csv = tmp_path / "labels.csv"
    csv.write_text(f"recording,step,label\n{r},{s},1\n{r},{s},0\n")
    with pytest.raises(LearningError, match="labels.csv:3: contradicts"):
        lab.label_from_csv(t, csv)
    with pytest.raises(LearningError, match="label CSV does not exist"):
        lab.label_from_csv(t, tmp_path / "none.csv")


def test_with_labels_is_idempotent():
    t = with_labels(make_features_table(5, np.random.default_rng(0)))
    assert with_labels(t) is t
    assert t.column("label").type == pa.int8()


def test_label_from_reward_threshold_override():
    t = small_table(
        spectral_norm_before=[4.0] * 4,
        spectral_norm_after=[3.0, 3.5, 3.9, 4.0],
        clusters_before=[1] * 4,
        clusters_after=[1] * 4,
    )
    assert lab.label_from_reward(t, threshold=0.1).column("label").to_pylist() == [1, 1, 0, 0]
    assert lab.label_from_reward(t, threshold=0.2).column("label").to_pylist() == [1, 0, 0, 0]
    with pytest.raises(ConfigError, match=r"'labels.min_relative_drop': must be in \[0, 1\], got 2.0"):
        lab.label_from_reward(t, threshold=2.0)
