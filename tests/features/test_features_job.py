"""extract-features: rows, ground truth, determinism, --jobs parity, resume, skips and errors."""

import hashlib

import numpy as np
import pyarrow.parquet as pq
import pytest
from features_fakes import load_fake, write_spec
from typer.testing import CliRunner

from interseg_cli.features import job as job_mod
from interseg_cli.features.config import FeatureConfig
from interseg_cli.features.job import JobSettings, extract_recording, run_pool
from interseg_cli.features.layout import DEFAULT_LAYOUT
from interseg_cli.features.table import read_features, rows_to_table
from interseg_cli.features.textons import TextonCodebook


def _fake_default_loader(path, recover=False, profile=None, sync=None, verify=True):
    return load_fake(path, recover)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    d = tmp_path_factory.mktemp("recs")
    return [str(write_spec(d / f"rec_{i}.json", seed=i, actions=2)) for i in range(2)]


@pytest.fixture(scope="module")
def settings():
    return JobSettings(features=FeatureConfig(), codebook=TextonCodebook.default(), loader=load_fake)


@pytest.fixture(scope="module")
def results_jobs1(recordings, settings):
    return run_pool(recordings, settings, jobs=1)


def test_rows_and_ground_truth(results_jobs1):
    res = results_jobs1[0]
    assert res.skipped is None and res.notes == []
    assert [r["step"] for r in res.rows] == [0, 1]
    r0, r1 = res.rows
    assert r0["primitive"] == "push_left" and r0["policy"] == "expert"
    assert r0["features"].shape == (112,) and r0["features"].dtype == np.float32
    assert r0["graph_vertices"] >= 1 and r0["spectral_norm_before"] >= 0
    assert r0["clusters_before"] >= 2 and r0["clusters_after"] >= 2
    # box 1 touched box 2; pushing box 1 left by 6 cm separates them
    assert r0["gt_target_object"] == 1
    assert (r0["gt_pairs_before"], r0["gt_pairs_after"]) == (1, 0)
    assert (r0["gt_singulated_before"], r0["gt_singulated_after"]) == (1, 3)
    assert r0["gt_removed"] is False
    assert r1["primitive"] == "grasp" and r1["gt_removed"] is True


def test_jobs_2_gives_the_same_rows(recordings, settings, results_jobs1):
    two = run_pool(recordings, settings, jobs=2)
    meta = job_mod.job_meta(settings)
    t1 = rows_to_table([r for res in results_jobs1 for r in res.rows], meta)
    t2 = rows_to_table([r for res in two for r in res.rows], meta)
    assert t1.num_rows == 4 and t1.equals(t2)


def test_missing_stream_and_no_actions_are_skips(tmp_path, settings):
    miss = extract_recording(str(write_spec(tmp_path / "m.json", kind="missing")), settings)
    assert miss.skipped.startswith("missing stream:") and "role 'depth'" in miss.skipped
    empty = extract_recording(str(write_spec(tmp_path / "e.json", kind="empty")), settings)
    assert empty.skipped == "no ActionEvents" and empty.rows == []


def _sha(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.fixture()
def cli(monkeypatch):
    from interseg_cli.cli import app

    monkeypatch.setattr(job_mod, "_default_loader", _fake_default_loader)
    runner = CliRunner()
    return lambda *args: runner.invoke(app, ["extract-features", *map(str, args)])


def test_cli_deterministic_resumable_and_metadata(cli, recordings, tmp_path):
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    r = cli(*recordings, "--out", a)
    assert r.exit_code == 0, r.output
    assert "wrote 4 row(s)" in r.output
    assert cli(*recordings, "--out", b).exit_code == 0
    assert _sha(a) == _sha(b)  # byte-identical
    table, meta = read_features(a, expect=DEFAULT_LAYOUT)
    assert meta.textons["id"] == TextonCodebook.default().id
    assert meta.config["features"]["texton_k"] == 24
    assert pq.read_schema(a).field("features").type.list_size == 112
    assert table.column("recording").to_pylist() == sorted(table.column("recording").to_pylist())
    # resume: recordings already in the output are skipped, the bytes do not change
    r = cli(*recordings, "--out", a)
    assert r.exit_code == 0 and "0 new" in r.output and _sha(a) == _sha(b)
    # resume after a partial run gives the same table as the full run
    c = tmp_path / "c.parquet"
    assert cli(recordings[0], "--out", c).exit_code == 0
    r = cli(*recordings, "--out", c)
    assert r.exit_code == 0 and "2 new" in r.output and _sha(c) == _sha(a)
    assert cli(*recordings, "--out", c, "--force").exit_code == 0 and _sha(c) == _sha(a)


def test_cli_skips_strict_and_errors(cli, recordings, tmp_path):
    miss = write_spec(tmp_path / "miss.json", kind="missing")
    empty = write_spec(tmp_path / "empty.json", kind="empty")
    out = tmp_path / "o.parquet"
    r = cli(recordings[0], miss, empty, "--out", out)
    assert r.exit_code == 0, r.output
    assert f"skipped {miss}: missing stream" in r.output and f"skipped {empty}: no ActionEvents" in r.output
    strict = tmp_path / "s.parquet"
    r = cli(recordings[0], empty, "--out", strict, "--strict")
    assert r.exit_code == 2 and f"error: {empty}: no ActionEvents (--strict" in r.output
    assert not strict.exists()
    corrupt = write_spec(tmp_path / "bad.json", kind="corrupt")
    r = cli(corrupt, "--out", tmp_path / "x.parquet")
    assert r.exit_code == 2 and "error: " in r.output and "bad.json: not a ROS1 bag" in r.output
    assert "Traceback" not in r.output
    r = cli(tmp_path / "absent.bag", "--out", tmp_path / "x.parquet")
    assert r.exit_code == 2 and "absent.bag: recording does not exist" in r.output
    r = cli(recordings[0], "--out", tmp_path / "y.parquet", "--textons", tmp_path / "nope.json")
    assert r.exit_code == 2 and "nope.json: texton codebook file does not exist" in r.output
    notparquet = tmp_path / "z.parquet"
    notparquet.write_text("hello")
    r = cli(recordings[0], "--out", notparquet)
    assert r.exit_code == 2 and "z.parquet: not a readable Parquet features table" in r.output


def test_cli_refuses_to_resume_with_another_config(cli, recordings, tmp_path):
    out = tmp_path / "o.parquet"
    assert cli(recordings[0], "--out", out).exit_code == 0
    cfg = tmp_path / "p.toml"
    cfg.write_text("[features]\nentropy_bins = 8\n")
    r = cli(recordings[0], "--out", out, "--config", cfg)
    assert r.exit_code == 2 and "use --force" in r.output


def test_cli_fit_textons(cli, recordings, tmp_path):
    book = tmp_path / "book.json"
    out = tmp_path / "o.parquet"
    r = cli(recordings[0], "--out", out, "--fit-textons", book)
    assert r.exit_code == 0, r.output
    fitted = TextonCodebook.load(book)
    assert fitted.k == 24
    _, meta = read_features(out)
    assert meta.textons["id"] == fitted.id != TextonCodebook.default().id


def test_cli_resume_is_keyed_on_content_not_path(cli, tmp_path):
    """A recording made again at the same path (other content) is extracted again: its old rows
    go, the new ones come; an unchanged one is not touched."""
    from interseg_cli.features.table import read_meta
    from interseg_cli.io.fingerprint import recording_fingerprint

    d = tmp_path / "recs"
    d.mkdir()
    same = str(write_spec(d / "same.json", seed=0, actions=2))
    redo = str(write_spec(d / "redo.json", seed=1, actions=2))
    out = tmp_path / "o.parquet"
    assert cli(same, redo, "--out", out).exit_code == 0
    before = read_features(out, expect=DEFAULT_LAYOUT)[0]
    meta, _ = read_meta(out)
    assert meta.recordings == {same: recording_fingerprint(same), redo: recording_fingerprint(redo)}
    write_spec(d / "redo.json", seed=7, actions=1)  # re-recorded: one action now, another scene
    r = cli(same, redo, "--out", out)
    assert r.exit_code == 0, r.output
    assert f"{redo}: content differs from when {out} was written" in r.output
    assert "resuming: 1 recording(s)" in r.output and "1 new" in r.output
    after = read_features(out, expect=DEFAULT_LAYOUT)[0]
    recs = after.column("recording").to_pylist()
    assert recs.count(redo) == 1 and recs.count(same) == 2
    fresh = tmp_path / "fresh.parquet"
    assert cli(same, redo, "--out", fresh).exit_code == 0
    assert _sha(fresh) == _sha(out)  # the same table a first run on today's files writes
    assert before.num_rows == 4
