"""Every relative link in README.md and docs/**/*.md points at a file or folder that exists, and so
does every repository path written as inline code (``fixtures/...``, ``interseg_cli/...``) and
every other document named (``FORMATS.md``)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
DOCS = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)|!\[[^\]]*\]\(([^)\s]+)\)")
EXTERNAL = ("http://", "https://", "mailto:", "#")


def relative_links(md: Path) -> list[str]:
    """Targets of the markdown links and images of ``md`` that are paths (no URL, no anchor),
    outside fenced code blocks."""
    text = re.sub(r"```.*?```", "", md.read_text(), flags=re.DOTALL)
    out = []
    for m in LINK.finditer(text):
        target = m.group(1) or m.group(2)
        if not target.startswith(EXTERNAL):
            out.append(target.split("#", 1)[0])
    return out


REPO_DIRS = ("fixtures/", "docs/", "pipelines/", "interseg_cli/", "tests/", "scripts/", "bench/", "ros/")
_DIRS = "|".join(map(re.escape, REPO_DIRS))
CODE_PATH = re.compile(rf"`((?:{_DIRS})[A-Za-z0-9_./-]*[A-Za-z0-9_])`")
DOC_NAME = re.compile(r"(?<![\w./-])([A-Z][A-Za-z_]*\.md)\b")


def missing_mentions(md: Path) -> list[str]:
    """Repository paths in inline code and document names (``X.md``) in ``md`` that exist
    nowhere: paths are taken from the repository root; a document name must be a file next to
    ``md``, in docs/ or at the root, or be written in the same file as a ``../shared/`` path."""
    text = md.read_text()
    out = [p for p in CODE_PATH.findall(text) if "<" not in p and "*" not in p and not (REPO / p).exists()]
    for name in sorted(set(DOC_NAME.findall(text))):
        places = (md.parent / name, REPO / "docs" / name, REPO / name)
        if not any(p.exists() for p in places) and f"/{name}" not in text:
            out.append(name)
    return out


@pytest.mark.parametrize("md", DOCS, ids=[str(p.relative_to(REPO)) for p in DOCS])
def test_named_files_exist(md: Path) -> None:
    assert missing_mentions(md) == [], f"{md.relative_to(REPO)} names missing files"


@pytest.mark.parametrize("md", DOCS, ids=[str(p.relative_to(REPO)) for p in DOCS])
def test_relative_links_resolve(md: Path) -> None:
    missing = [t for t in relative_links(md) if t and not (md.parent / t).exists()]
    assert missing == [], f"{md.relative_to(REPO)} links to missing {missing}"


def test_mentions_of_missing_files_are_found(tmp_path: Path) -> None:
    md = tmp_path / "a.md"
    md.write_text(
        "see DESIGN.md, `fixtures/bags/nope.mcap`, `fixtures/bags/` and "
        "`../shared/design/METHOD.md` then METHOD.md\n"
    )
    assert missing_mentions(md) == ["fixtures/bags/nope.mcap", "DESIGN.md"]


def test_the_link_pattern_finds_links(tmp_path: Path) -> None:
    md = tmp_path / "a.md"
    md.write_text("see [x](b.md#s), ![img](p.png), [web](https://e.org) and\n```\n[c](no.md)\n```\n")
    assert relative_links(md) == ["b.md", "p.png"]
