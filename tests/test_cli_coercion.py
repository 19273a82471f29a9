"""Option values converted without pydantic (``cli._plain_coercion``) are exactly typer's: the
same value and type where the direct conversion is taken, typer's adapter (its value, its
message) for everything else, so a command line ends the same with or without it."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from interseg_cli import cli

typer_coercion = pytest.importorskip("typer._coercion")

TEXTS = [
    "0",
    "-0",
    "-0.0",
    "7",
    "-3",
    "12345678901234567",
    "007",
    "+4",
    " 5",
    "5 ",
    "1_000",
    "1.5",
    "-0.25",
    "0.0",
    "1e3",
    "1.",
    ".5",
    "inf",
    "nan",
    "abc",
    "",
    "a/b",
    "../shared/real-rgbd/scene_00",
    "./x",
    "a//b",
    "x/",
    "/abs/path.toml",
    "with space",
    "é.png",
]


def _typer_value(kind: type, value: object) -> tuple[bool, object]:
    """typer's own conversion of ``value`` to ``kind`` (through its pydantic adapter)."""
    from typer._coercion import build_runtime_param, resolve_type_descriptor
    from typer.models import OptionInfo

    param = build_runtime_param(resolve_type_descriptor(kind, OptionInfo()))
    try:
        return True, param._coerce_value(value, param=None, ctx=None)  # type: ignore[arg-type]
    except Exception:  # noqa: BLE001 - a rejected value
        return False, None


@pytest.mark.parametrize("kind", [str, int, float, Path, bool])
def test_direct_conversions_equal_typers(kind: type) -> None:
    taken = 0
    for text in [*TEXTS, 3, -7, 2.5, True, Path("a/b")]:
        ok, value = cli._plain_value(kind, text)
        if not ok:
            continue
        taken += 1
        accepted, expected = _typer_value(kind, text)
        assert accepted, (kind, text)
        assert repr(value) == repr(expected) and type(value) is type(expected), (kind, text, value, expected)
    assert taken >= (1 if kind is bool else 3)  # the usual values take the direct way


@pytest.mark.parametrize(
    "kind, text",
    [
        (int, "0"),
        (int, "-3"),
        (float, "0.5"),
        (Path, "../shared/real-rgbd/scene_00"),
        (str, "sim.friction=0.5"),
    ],
)
def test_usual_values_need_no_adapter(kind: type, text: str) -> None:
    assert cli._plain_value(kind, text)[0]


@pytest.mark.parametrize(
    "argv",
    [
        "segment nope --frame abc",
        "segment nope --frame 1.5",
        "segment nope --frame 007",
        "segment nope --frame=",
        "segment nope --frame 3",
        "segment ./nope --png a//b.png",
        "segment --config {ws} nope",
        "segment",
        "extract-features nope --out {ws}/o.parquet --jobs 0",
        "extract-features nope --out {ws}/o.parquet --jobs x",
        "drive-robot --max-actions -1.5",
        "segment -h",
    ],
)
def test_command_lines_end_as_with_typers_coercion(
    argv: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    args = argv.format(ws=tmp_path).split()
    ours = CliRunner().invoke(cli.make_app(), args, env={"COLUMNS": "160"})
    monkeypatch.setattr(cli, "_plain_coercion", lambda param: None)
    theirs = CliRunner().invoke(cli.make_app(), args, env={"COLUMNS": "160"})
    assert (ours.exit_code, ours.stdout, ours.stderr) == (theirs.exit_code, theirs.stdout, theirs.stderr)
