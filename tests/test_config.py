"""Pipeline TOML lookup and loading (interseg_cli.config) and the one PipelineConfig
(interseg_cli.jobs.pipeline): defaults, overrides, canonical TOML and hash."""

from __future__ import annotations

import dataclasses
import sys
import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from interseg_cli import config
from interseg_cli.cli import app
from interseg_cli.errors import ConfigError
from interseg_cli.jobs.pipeline import (
    TABLES,
    PipelineConfig,
    check_feature_config,
    load_pipeline,
    parse_override,
)
from interseg_cli.jsonsafe import jsonable

REPO = Path(__file__).resolve().parent.parent


def test_checkout_pipelines_are_the_default():
    assert config.pipelines_dir() == REPO / "pipelines"


def test_every_dataclass_default_is_the_shipped_toml_value():
    """Every key of every table: the dataclass default equals pipelines/default.toml, and the
    TOML lists every key (a key changed in one but not the other would differ between library
    use and the CLI)."""
    raw = tomllib.loads((REPO / "pipelines" / "default.toml").read_text())
    defaults = PipelineConfig().to_dict()
    assert set(raw) == {"profile", *TABLES}
    assert raw["profile"] == defaults["profile"]
    for table in TABLES:
        shipped = jsonable(raw[table])
        assert sorted(shipped) == sorted(defaults[table]), table
        for key, value in defaults[table].items():
            assert shipped[key] == value, f"{table}.{key}: dataclass {value!r}, TOML {shipped[key]!r}"
    assert load_pipeline() == PipelineConfig()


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
    assert load_pipeline(share / "default.toml").perception.min_cluster_points == 7


def test_missing_and_broken_files_name_the_path(tmp_path):
    with pytest.raises(ConfigError, match="nope.toml: config file does not exist"):
        config.load_toml(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[perception\n")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        config.load_toml(bad)


def test_overrides_are_typed_validated_and_named():
    cfg = load_pipeline(
        overrides=[
            "sim.friction=0.5",
            'online.mode="greedy"',
            "sim.objects=[2, 4]",
            "labels.split_is_good=false",
        ]
    )
    assert cfg.sim.friction == 0.5 and cfg.online.mode.value == "greedy"
    assert cfg.sim.objects == (2, 4) and cfg.labels.split_is_good is False
    assert parse_override("online.mode=greedy") == (["online", "mode"], "greedy")  # bare string
    with pytest.raises(ConfigError, match="unknown key.*frict"):
        load_pipeline(overrides=["sim.frict=1"])
    with pytest.raises(ConfigError, match="'sim.friction': must be > 0"):
        load_pipeline(overrides=["sim.friction=0"])
    with pytest.raises(ConfigError, match=r"no table \[simm\]"):
        load_pipeline(overrides=["simm.friction=1"])
    with pytest.raises(ConfigError, match="expected TABLE.KEY=VALUE"):
        load_pipeline(overrides=["sim.friction"])


def test_canonical_toml_round_trips_and_the_hash_follows_the_content(tmp_path):
    cfg = load_pipeline(overrides=["sim.friction=0.3", "online.alpha=0.1"])
    p = tmp_path / "effective.toml"
    p.write_text(cfg.to_toml())
    back = load_pipeline(p)
    assert back == cfg and back.hash() == cfg.hash()
    assert len(cfg.hash()) == 64 and cfg.hash() != PipelineConfig().hash()
    # only the perception/features tables make the feature hash
    assert cfg.feature_hash() == PipelineConfig().feature_hash()
    other = dataclasses.replace(cfg, features=dataclasses.replace(cfg.features, hue_bins=4))
    assert other.feature_hash() != cfg.feature_hash()


def test_feature_config_mismatch_is_an_error_or_a_warning():
    cfg = PipelineConfig()
    assert check_feature_config(cfg.feature_hash(), cfg, what="weights w.json") is None
    assert check_feature_config(None, cfg, what="weights w.json") is None
    with pytest.raises(
        ConfigError,
        match="weights w.json was trained on features computed under "
        "another perception/features config.*--allow-config-mismatch",
    ):
        check_feature_config("0" * 64, cfg, what="weights w.json")
    line = check_feature_config("0" * 64, cfg, what="weights w.json", allow_mismatch=True)
    assert line is not None and line.endswith("applying it anyway (--allow-config-mismatch)")


def test_config_show_prints_the_effective_toml(tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["config", "show", "--set", "sim.friction=0.25"])
    assert res.exit_code == 0, res.output
    first, _, body = res.stdout.partition("\n")
    cfg = load_pipeline(overrides=["sim.friction=0.25"])
    assert first == f"# pipeline hash {cfg.hash()}"
    assert tomllib.loads(body)["sim"]["friction"] == 0.25
    p = tmp_path / "shown.toml"
    p.write_text(res.stdout)
    assert load_pipeline(p) == cfg
    bad = runner.invoke(app, ["config", "show", "--set", "sim.friction=-1"])
    assert bad.exit_code == 2
    assert bad.stderr == "error: config key 'sim.friction': must be > 0, got -1.0\n"
