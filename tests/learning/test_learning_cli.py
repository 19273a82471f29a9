"""`interseg label` and `interseg train-maxent` through typer: outputs, tables, user errors."""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest
from learning_helpers import app, labels_of, sources_of, write_features
from typer.testing import CliRunner

from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.table import feature_layout, read_table
from interseg_cli.learning.weights import load_weights


def run(*args: str, input: str | None = None):
    return CliRunner().invoke(app(), [str(a) for a in args], input=input)


@pytest.fixture()
def feats(tmp_path):
    p = tmp_path / "f.parquet"
    write_features(p, n=300, seed=1)
    return p


def test_label_from_ground_truth_then_keep(feats, tmp_path):
    out = tmp_path / "l.parquet"
    r = run("label", feats, "--out", out, "--from-ground-truth")
    assert r.exit_code == 0, r.output
    assert "labelled 300 rows (0 existing labels kept, 0 unlabelled)" in r.output
    assert set(sources_of(out)) == {"ground-truth"}
    r = run("label", out, "--out", tmp_path / "again.parquet", "--from-reward")
    assert r.exit_code == 0, r.output
    assert "labelled 0 rows (300 existing labels kept" in r.output
    assert "reward labels vs ground truth" in r.output
    r = run("label", out, "--out", tmp_path / "over.parquet", "--from-reward", "--overwrite")
    assert "labelled 300 rows" in r.output and set(sources_of(tmp_path / "over.parquet")) == {"reward"}


def test_label_from_reward_without_ground_truth(tmp_path):
    feats = tmp_path / "real.parquet"
    write_features(feats, n=20, with_gt=False)
    r = run("label", feats, "--out", tmp_path / "l.parquet", "--from-reward")
    assert r.exit_code == 0, r.output
    assert "no ground truth in the table: agreement not reported" in r.output
    r = run("label", feats, "--out", tmp_path / "g.parquet", "--from-ground-truth")
    assert "labelled 0 rows (0 existing labels kept, 20 unlabelled)" in r.output


def test_label_from_reward_reads_the_config_threshold(feats, tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text("[labels]\nmin_relative_drop = 1.0\nsplit_is_good = false\n")
    r = run("label", feats, "--out", tmp_path / "l.parquet", "--from-reward", "--config", cfg)
    assert r.exit_code == 0, r.output
    assert set(labels_of(tmp_path / "l.parquet")) == {0}
    cfg.write_text("[labels]\nmin_drop = 0.2\n")
    r = run("label", feats, "--out", tmp_path / "l2.parquet", "--from-reward", "--config", cfg)
    assert r.exit_code == 2 and "error: config [labels] has unknown key(s) min_drop" in r.stderr


def test_label_from_csv_reports_unmatched(feats, tmp_path):
    t = pq.read_table(feats)
    csv = tmp_path / "h.csv"
    csv.write_text(f"recording,step,label\n{t['recording'][0]},{t['step'][0]},1\nghost.bag,1,0\n")
    r = run("label", feats, "--out", tmp_path / "l.parquet", "--from-csv", csv)
    assert r.exit_code == 0, r.output
    assert "labelled 1 rows" in r.output
    assert "1 CSV row(s) matched no table row" in r.output and "line 3: ghost.bag step 1" in r.output


@pytest.mark.parametrize("modes", [[], ["--from-ground-truth", "--from-reward"]])
def test_label_needs_exactly_one_mode(feats, tmp_path, modes):
    r = run("label", feats, "--out", tmp_path / "l.parquet", *modes)
    assert r.exit_code == 2
    assert r.stderr.startswith("error: give exactly one of --from-ground-truth")
    assert not (tmp_path / "l.parquet").exists()


def test_label_user_errors(tmp_path):
    r = run("label", tmp_path / "none.parquet", "--out", tmp_path / "l.parquet", "--from-reward")
    assert r.exit_code == 2 and "none.parquet: table does not exist" in r.stderr
    (tmp_path / "junk.parquet").write_text("not parquet")
    r = run("label", tmp_path / "junk.parquet", "--out", tmp_path / "l.parquet", "--from-reward")
    assert r.exit_code == 2 and "junk.parquet: not a readable Parquet table" in r.stderr
    t = pq.read_table(write_features(tmp_path / "f.parquet", n=5) and tmp_path / "f.parquet")
    pq.write_table(t.replace_schema_metadata({}), tmp_path / "nolayout.parquet")
    r = run("label", tmp_path / "nolayout.parquet", "--out", tmp_path / "l.parquet", "--from-reward")
    assert r.exit_code == 2 and "lacks 'interseg.feature_layout'" in r.stderr
    pq.write_table(t.drop_columns(["primitive"]), tmp_path / "noprim.parquet")
    r = run("label", tmp_path / "noprim.parquet", "--out", tmp_path / "l.parquet", "--from-reward")
    assert r.exit_code == 2 and "lacks column(s) primitive" in r.stderr
    assert "Traceback" not in r.output


def test_train_maxent_table_json_and_weights(feats, tmp_path):
    lab = tmp_path / "l.parquet"
    run("label", feats, "--out", lab, "--from-ground-truth")
    r = run("train-maxent", lab, "--out", tmp_path / "w.json", "--lambda", "5")
    assert r.exit_code == 0, r.output
    for word in (
        "primitive",
        "examples",
        "positives",
        "nonzero",
        "accuracy",
        "auc",
        "log_loss",
        "push_forward",
        "stratified 5-fold",
        "held-out AUC",
    ):
        assert word in r.output
    w = load_weights(tmp_path / "w.json", layout=feature_layout(read_table(lab)))
    assert w.lam == 5.0 and w.training["rows"] == 300
    r = run("train-maxent", lab, "--out", tmp_path / "s.json", "--learner", "svm", "--cv", "3", "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["learner"] == "svm" and len(doc["primitives"]) == 5
    assert doc["policy_heldout_auc"] > 0.5
    assert load_weights(tmp_path / "s.json").learner == "svm"


def test_train_maxent_user_errors(feats, tmp_path):
    r = run("train-maxent", feats, "--out", tmp_path / "w.json")
    assert r.exit_code == 2 and "no 'label' column; run `interseg label` first" in r.stderr
    lab = tmp_path / "l.parquet"
    run("label", feats, "--out", lab, "--from-ground-truth")
    r = run("train-maxent", lab, "--out", tmp_path / "w.json", "--learner", "tree")
    assert r.exit_code == 2 and "--learner 'tree' is not one of maxent, svm" in r.stderr
    r = run("train-maxent", lab, "--out", tmp_path / "w.json", "--lambda", "1", "--cv", "3")
    assert r.exit_code == 2 and "either a lambda or --cv" in r.stderr
    r = run("train-maxent", lab, "--out", tmp_path / "w.json", "--lambda", "-1")
    assert r.exit_code == 2 and "--lambda -1.0: must be a finite number >= 0" in r.stderr
    assert not (tmp_path / "w.json").exists()


def test_weights_refuse_features_of_another_layout(feats, tmp_path):
    lab = tmp_path / "l.parquet"
    run("label", feats, "--out", lab, "--from-ground-truth")
    run("train-maxent", lab, "--out", tmp_path / "w.json")
    other = [{"name": "color_hist", "offset": 0, "size": 18}, {"name": "textons", "offset": 18, "size": 94}]
    write_features(tmp_path / "o.parquet", n=10, layout=other)
    with pytest.raises(
        LearningError,
        match="w.json: feature layout mismatch at block 1: weights have "
        r"textons@18\+24, features have textons@18\+94",
    ):
        load_weights(tmp_path / "w.json", layout=feature_layout(read_table(tmp_path / "o.parquet")))
