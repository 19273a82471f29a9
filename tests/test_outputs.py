"""interseg_cli.outputs: outputs refused before any work, by resolved path, creating nothing."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from interseg_cli.atomic import atomic_path
from interseg_cli.errors import OutputError
from interseg_cli.outputs import check_outputs


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_an_output_that_resolves_to_an_input_is_refused(tmp_path: Path) -> None:
    src = tmp_path / "L.parquet"
    src.write_bytes(b"x")
    (tmp_path / "link.parquet").symlink_to(src)
    (tmp_path / "sub").mkdir()
    for out in (src, tmp_path / "sub" / ".." / "L.parquet", tmp_path / "link.parquet"):
        with pytest.raises(OutputError, match=rf"^--out {out}: is also the input LABELED; "):
            check_outputs(inputs={"LABELED": src}, files={"--out": out})


def test_two_outputs_on_one_path_are_refused(tmp_path: Path) -> None:
    x = tmp_path / "x.mcap"
    with pytest.raises(OutputError, match=r"--report .*x\.mcap: is also the output --record"):
        check_outputs(files={"--record": x, "--report": x})


def test_writable_outputs_pass_and_nothing_is_created(tmp_path: Path) -> None:
    before = _tree(tmp_path)
    check_outputs(
        inputs={"IN": tmp_path / "a"},
        files={"--out": tmp_path / "new" / "deep" / "o.json", "--rrd": None},
        dirs={"--record-dir": tmp_path / "runs"},
    )
    assert _tree(tmp_path) == before  # missing folders checked creatable, not made


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: (d / "o.json").mkdir(), "is a directory, not a file"),
        (lambda d: (d / "o.json").symlink_to("/dev/null"), "exists and is not a regular file"),
        (lambda d: (d / "f").write_text("x"), "is not a directory"),
    ],
)
def test_unwritable_files_are_refused(tmp_path: Path, make, message: str) -> None:
    make(tmp_path)
    target = tmp_path / "f" / "o.json" if message == "is not a directory" else tmp_path / "o.json"
    with pytest.raises(OutputError, match=message):
        check_outputs(files={"--out": target})


def test_a_folder_without_write_permission_is_refused(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match=r"^--out /proc/x\.json: cannot write in /proc \("):
        check_outputs(files={"--out": Path("/proc/x.json")})
    if os.geteuid() != 0:  # root writes anywhere: only /proc refuses it
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        with pytest.raises(OutputError, match="cannot write in"):
            check_outputs(files={"--out": ro / "o.json"})


def test_atomic_path_reports_an_unwritable_target_as_output_error(tmp_path: Path) -> None:
    (tmp_path / "f").write_text("x")
    with (
        pytest.raises(OutputError, match=r"f/o\.json: cannot write \(File exists\)"),
        atomic_path(tmp_path / "f" / "o.json") as tmp,
    ):
        tmp.write_text("never")
