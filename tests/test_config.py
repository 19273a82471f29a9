"""Pipeline TOML lookup and loading (interseg_cli.config)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from interseg_cli import config
from interseg_cli.errors import ConfigError
from interseg_cli.perception.config import PerceptionConfig, load_perception_config

REPO = Path(__file__).resolve().parent.parent


def test_checkout_pipelines_are_the_default():
    assert config.pipelines_dir() == REPO / "pipelines"
    # the shipped TOML and the dataclass defaults agree (a key changed in one but not the other
    # would silently differ between library use and the CLI)
    assert load_perception_config() == PerceptionConfig()


def test_environment_variable_wins(tmp_path, monkeypatch):
    monkeypatch.setenv("INTERSEG_PIPELINES", str(tmp_path))
    assert config.pipelines_dir() == tmp_path


def test_installed_copy_under_the_prefix(tmp_path, monkeypatch):
    # a wheel installs pipelines/ as data files under <prefix>/share/interseg/pipelines
    share = tmp_path / "share" / "interseg" / "pipelines"
    share.mkdir(parents=True)
    (share / "default.toml").write_text("[perception]\nmin_cluster_points = 7\n")
    monkeypatch.delenv("INTERSEG_PIPELINES", raising=False)
    monkeypatch.setattr(sys, "prefix", str(tmp_path))
    monkeypatch.setattr(config, "__file__", str(tmp_path / "site" / "interseg_cli" / "config.py"))
    assert config.pipelines_dir() == share
    assert load_perception_config(share / "default.toml").min_cluster_points == 7


def test_missing_and_broken_files_name_the_path(tmp_path):
    with pytest.raises(ConfigError, match="nope.toml: config file does not exist"):
        config.load_toml(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[perception\n")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        config.load_toml(bad)
