"""Shared pytest fixtures: where the shared real data lives, where the fixture bags live."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

REPO = Path(__file__).resolve().parent.parent
SHARED = Path(os.environ.get("INTERSEG_SHARED", REPO.parent / "shared"))
FIXTURES = REPO / "fixtures" / "bags"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """../shared (or $INTERSEG_SHARED); tests needing it skip when it is absent."""
    if not SHARED.is_dir():
        pytest.skip(f"shared data folder {SHARED} is absent")
    return SHARED


@pytest.fixture(scope="session")
def real_bags(shared_dir: Path) -> Path:
    p = shared_dir / "real-bags"
    if not p.is_dir():
        pytest.skip(f"{p} is absent")
    return p


@pytest.fixture(scope="session")
def real_rgbd(shared_dir: Path) -> Path:
    p = shared_dir / "real-rgbd"
    if not p.is_dir():
        pytest.skip(f"{p} is absent")
    return p


@pytest.fixture(scope="session")
def fixture_bags() -> Path:
    """The committed simulator recordings (regenerate with `make fixtures`)."""
    if not any(FIXTURES.glob("*")):
        pytest.skip("fixtures/bags is empty; run `make fixtures`")
    return FIXTURES
