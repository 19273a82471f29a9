"""The wheel installs anywhere and finds its pipeline TOMLs; dependency bounds say what the code
needs."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(REPO)],
        check=True,
        capture_output=True,
    )
    (whl,) = out.glob("interseg-*.whl")
    return whl


def _lookup(python: str, env: dict[str, str], cwd: Path) -> list[str]:
    code = (
        "import interseg_cli.config as c, interseg_cli.io.profile as p; "
        "print(c.__file__); print(c.pipelines_dir()); print(c.load_toml().get('profile')); "
        "print(p.load_profile().name)"
    )
    env = {k: v for k, v in env.items() if k != "INTERSEG_PIPELINES"}
    res = subprocess.run([python, "-c", code], env=env, cwd=cwd, capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    return res.stdout.split()


@pytest.mark.slow
def test_user_install_finds_its_pipelines(wheel: Path, tmp_path: Path) -> None:
    base = Path(sys.base_prefix) / "bin" / "python3"  # a venv disables user site-packages
    userbase = tmp_path / "home" / ".local"
    env = dict(os.environ, HOME=str(tmp_path / "home"), PYTHONUSERBASE=str(userbase))
    env.pop("PYTHONPATH", None)
    subprocess.run(
        [
            str(base),
            "-m",
            "pip",
            "install",
            "--user",
            "--no-deps",
            "-q",
            "--no-warn-script-location",
            str(wheel),
        ],
        env=env,
        check=True,
        capture_output=True,
    )
    mod, where, profile, name = _lookup(str(base), env, tmp_path)
    assert mod.startswith(str(userbase)) and where == str(userbase / "share" / "interseg" / "pipelines")
    assert (profile, name) == ("xtion_openni2", "xtion_openni2")


@pytest.mark.slow
def test_prefix_install_finds_its_pipelines(wheel: Path, tmp_path: Path) -> None:
    prefix = tmp_path / "pfx"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--prefix",
            str(prefix),
            "--no-deps",
            "--ignore-installed",
            "-q",
            "--no-warn-script-location",
            str(wheel),
        ],
        check=True,
        capture_output=True,
    )
    site = prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    env = dict(os.environ, PYTHONPATH=str(site))
    mod, where, profile, name = _lookup(sys.executable, env, tmp_path)
    assert mod.startswith(str(site)) and where == str(prefix / "share" / "interseg" / "pipelines")
    assert (profile, name) == ("xtion_openni2", "xtion_openni2")


def test_dependency_bounds() -> None:
    meta = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    deps = " ".join(meta["dependencies"])
    assert "mcap-ros1-support" not in deps and "mcap-ros2-support" not in deps  # tests only
    test = " ".join(meta["optional-dependencies"]["test"])
    assert "mcap-ros1-support" in test and "mcap-ros2-support" in test
    rerun = next(d for d in meta["dependencies"] if d.startswith("rerun-sdk"))
    assert ">=0.41" in rerun  # viz uses the 0.41 API
    # nothing outside tests imports the test-only packages
    for path in (REPO / "interseg_cli").rglob("*.py"):
        text = path.read_text()
        assert "mcap_ros1" not in text and "mcap_ros2" not in text, path
