"""Interactive labelling driven by piped answers: quit in the middle, resume, skip, bad input."""

from __future__ import annotations

import io

import pyarrow.parquet as pq
import pytest
from learning_helpers import app, fake_frames, labels_of, sources_of, write_features
from typer.testing import CliRunner

from interseg_cli.learning.errors import LearningError
from interseg_cli.learning.interactive import interactive_label, pending_rows
from interseg_cli.learning.table import read_table, with_labels


def piped(text: str):
    stream = io.StringIO(text)

    def ask(prompt: str) -> str | None:
        line = stream.readline()
        return line or None

    return ask


def test_quit_in_the_middle_then_resume(tmp_path):
    feats = tmp_path / "f.parquet"
    write_features(feats, n=5)
    out = tmp_path / "l.parquet"
    calls: list = []
    t, s = interactive_label(
        read_table(feats),
        out,
        ask=piped("good\nb\nquit\n"),
        frames=fake_frames(calls),
        review_dir=tmp_path / "rev",
        rrd=False,
        echo=lambda m: None,
    )
    assert (s.good, s.bad, s.quit, s.pending) == (1, 1, True, 3)
    assert labels_of(out) == [1, 0, -1, -1, -1]  # saved before quitting
    assert len(calls) == 3  # the quit row was shown too
    png = sorted(p.name for p in (tmp_path / "rev").glob("*.png"))
    assert "sim_00_ep0_step0_before.png" in png and "sim_00_ep0_step0_after.png" in png

    calls.clear()
    t2, s2 = interactive_label(
        read_table(out),
        out,
        ask=piped("skip\n1\nbad\n"),
        frames=fake_frames(calls),
        review_dir=tmp_path / "rev",
        rrd=False,
        echo=lambda m: None,
    )
    assert [c["step"] for c in calls] == [0, 1, 1]  # rows 2, 3, 4 (recordings interleave)
    assert (s2.good, s2.bad, s2.skipped, s2.quit, s2.pending) == (1, 1, 1, False, 0)
    assert labels_of(out) == [1, 0, -1, 1, 0]
    assert sources_of(out) == ["human", "human", "skipped", "human", "human"]
    assert pending_rows(read_table(out)) == []  # the skipped row is not asked again


def test_invalid_answers_are_asked_again_and_eof_quits(tmp_path):
    feats = tmp_path / "f.parquet"
    write_features(feats, n=3)
    said: list[str] = []
    t, s = interactive_label(
        read_table(feats),
        tmp_path / "l.parquet",
        ask=piped("maybe\ng\n"),
        frames=fake_frames(),
        review_dir=tmp_path / "r",
        rrd=False,
        echo=said.append,
    )
    assert any("please answer good, bad, skip or quit" in m for m in said)
    assert (s.good, s.quit, s.pending) == (1, True, 2)
    assert labels_of(tmp_path / "l.parquet") == [1, -1, -1]


def test_overwrite_re_asks_machine_labels_but_not_human_answers(tmp_path):
    t = with_labels(write_features(tmp_path / "f.parquet", n=3))
    from interseg_cli.learning.labels import label_from_ground_truth

    t = label_from_ground_truth(t)
    assert pending_rows(t) == []
    assert pending_rows(t, overwrite=True) == [0, 1, 2]
    t, _ = interactive_label(
        t,
        tmp_path / "l.parquet",
        ask=piped("good\nquit\n"),
        frames=fake_frames(),
        review_dir=tmp_path / "r",
        rrd=False,
        overwrite=True,
        echo=lambda m: None,
    )
    assert pending_rows(t, overwrite=True) == [1, 2]


def test_writes_an_rrd_for_the_rerun_viewer(tmp_path):
    write_features(tmp_path / "f.parquet", n=1)
    interactive_label(
        read_table(tmp_path / "f.parquet"),
        tmp_path / "l.parquet",
        ask=piped("good\n"),
        frames=fake_frames(),
        review_dir=tmp_path / "r",
        echo=lambda m: None,
    )
    rrd = tmp_path / "r" / "sim_00_ep0_step0.rrd"
    assert rrd.is_file() and rrd.stat().st_size > 0


def test_missing_recording_is_a_named_error(tmp_path):
    from interseg_cli.learning.interactive import episode_frames

    frames = episode_frames()
    with pytest.raises(LearningError, match="gone.mcap"):
        frames({"recording": str(tmp_path / "gone.mcap"), "episode": 0, "step": 0})


def test_cli_interactive_with_piped_stdin_resumes(tmp_path, monkeypatch):
    import interseg_cli.learning.interactive as inter

    monkeypatch.setattr(inter, "episode_frames", lambda profile, sync: fake_frames())
    feats, out = tmp_path / "f.parquet", tmp_path / "l.parquet"
    write_features(feats, n=4)
    r = CliRunner().invoke(
        app(), ["label", str(feats), "--out", str(out), "--interactive", "--no-rrd"], input="good\nbad\nq\n"
    )
    assert r.exit_code == 0, r.output
    assert "good/bad/skip/quit?" in r.output and "rerun the same command to resume" in r.output
    assert labels_of(out) == [1, 0, -1, -1]
    r = CliRunner().invoke(
        app(), ["label", str(feats), "--out", str(out), "--interactive", "--no-rrd"], input="bad\n"
    )
    assert r.exit_code == 0, r.output
    assert f"resuming from {out}" in r.output
    assert labels_of(out) == [1, 0, 0, -1]
    assert (tmp_path / "l.review").is_dir()
    assert pq.read_table(out).schema.metadata[b"interseg.feature_layout"]
