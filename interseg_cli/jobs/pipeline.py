"""The one pipeline configuration of a run: every table of a pipeline TOML in one frozen object.

:func:`load_pipeline` is called once, at the CLI edge (``--config`` plus ``--set a.b=v``
overrides); the jobs pass its parts (``pipeline.perception``, ``pipeline.sim`` ...) down as
objects, so no library function reads a pipeline file. :meth:`PipelineConfig.hash` is the sha256
of the canonical JSON of the effective configuration (sorted keys, enums by value), written into
every artifact; :meth:`PipelineConfig.section_hash` hashes a subset of tables (what feature
vectors depend on, for instance).
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from interseg_cli.config import canonical_hash, from_dict, load_toml
from interseg_cli.errors import ConfigError
from interseg_cli.features.config import FeatureConfig, feature_config_hash
from interseg_cli.io.sync import SyncConfig
from interseg_cli.jsonsafe import jsonable
from interseg_cli.learning.config import LabelsConfig, LearningConfig
from interseg_cli.online.config import OnlineConfig
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.robot.config import Ros2Config
from interseg_cli.sim.config import SimConfig

TABLES: tuple[str, ...] = ("sync", "perception", "features", "labels", "learning", "online", "sim", "ros2")


@dataclass(frozen=True)
class PipelineConfig:
    """Every table of a pipeline TOML; the defaults are those of ``pipelines/default.toml``."""

    profile: str = "xtion_openni2"  # topic profile: pipelines/profiles/<name>.toml, or a path
    sync: SyncConfig = field(default_factory=SyncConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    features: FeatureConfig = field(default_factory=FeatureConfig)
    labels: LabelsConfig = field(default_factory=LabelsConfig)
    learning: LearningConfig = field(default_factory=LearningConfig)
    online: OnlineConfig = field(default_factory=OnlineConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    ros2: Ros2Config = field(default_factory=Ros2Config)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-safe dict of every table (enums by value, tuples as lists)."""
        return jsonable(dataclasses.asdict(self))

    def section_hash(self, tables: Sequence[str]) -> str:
        """sha256 of the canonical JSON of ``tables`` (names of this config's fields)."""
        d = self.to_dict()
        return canonical_hash({t: d[t] for t in tables})

    def hash(self) -> str:
        """sha256 of the canonical JSON of the whole effective configuration."""
        return canonical_hash(self.to_dict())

    def feature_hash(self) -> str:
        """Hash of the tables feature vectors depend on (``[perception]``, ``[features]``)."""
        return feature_config_hash(self.perception, self.features)

    def to_toml(self) -> str:
        """The effective configuration as a pipeline TOML that :func:`load_pipeline` reads back
        to an equal config."""
        d = self.to_dict()
        lines = [f"profile = {_toml_value(d['profile'])}"]
        for table in TABLES:
            lines += ["", f"[{table}]"]
            lines += [f"{k} = {_toml_value(v)}" for k, v in d[table].items()]
        return "\n".join(lines) + "\n"


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ConfigError(f"cannot write {v!r} as a TOML value")


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"sim.friction=0.5"`` -> (["sim", "friction"], 0.5); the value is read as a TOML value
    (numbers, booleans, quoted strings, lists), else taken as a bare string."""
    key, sep, raw = text.partition("=")
    path = [p.strip() for p in key.split(".")]
    if not sep or not all(path):
        raise ConfigError(f"--set {text!r}: expected TABLE.KEY=VALUE, e.g. sim.friction=0.5")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return path, value


def apply_overrides(data: dict[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Copy of the TOML dict ``data`` with every ``--set`` override applied, in order."""
    out = json.loads(json.dumps(data, default=str))
    for text in overrides:
        path, value = parse_override(text)
        node = out
        for part in path[:-1]:
            if part not in TABLES:
                raise ConfigError(f"--set {text!r}: no table [{part}]; tables: {', '.join(TABLES)}")
            node = node.setdefault(part, {})
        if len(path) == 1 and path[0] != "profile":
            raise ConfigError(f"--set {text!r}: name a table key (TABLE.KEY=VALUE) or profile=NAME")
        node[path[-1]] = value
    return out


def pipeline_from_dict(data: dict[str, Any]) -> PipelineConfig:
    """Validate a pipeline TOML dict (unknown tables/keys and bad values name their key)."""
    unknown = sorted(set(data) - {"profile", *TABLES})
    if unknown:
        raise ConfigError(
            f"config has unknown table(s)/key(s) {', '.join(unknown)}; known: profile, {', '.join(TABLES)}"
        )
    tables: dict[str, Any] = {}
    defaults = PipelineConfig()  # the type of each table is the type of its default
    for table in TABLES:
        raw = data.get(table, {})
        if not isinstance(raw, dict):
            raise ConfigError(f"config key {table!r}: expected a table, got {raw!r}")
        tables[table] = from_dict(type(getattr(defaults, table)), raw, prefix=table)
    profile = data.get("profile", PipelineConfig.profile)
    if not isinstance(profile, str):
        raise ConfigError(f"config key 'profile': expected a profile name or path, got {profile!r}")
    return PipelineConfig(profile=profile, **tables)


def load_pipeline(path: str | Path | None = None, overrides: Sequence[str] = ()) -> PipelineConfig:
    """The effective configuration: the pipeline TOML at ``path`` (the shipped
    ``pipelines/default.toml`` when None) with the ``--set`` ``overrides`` applied."""
    return pipeline_from_dict(apply_overrides(load_toml(path), overrides))


def check_feature_config(
    trained_under: str | None, pipeline: PipelineConfig, *, what: str, allow_mismatch: bool = False
) -> str | None:
    """Refuse to apply an artifact (weights) made under another perception/features config.

    ``trained_under`` is the artifact's recorded :meth:`PipelineConfig.feature_hash` (None when
    it records none: nothing to check). Returns a warning line when the hashes differ and
    ``allow_mismatch``; raises ConfigError when they differ otherwise."""
    if trained_under is None:
        return None
    now = pipeline.feature_hash()
    if trained_under == now:
        return None
    message = (
        f"{what} was trained on features computed under another perception/features "
        f"config ({trained_under[:12]}, this run: {now[:12]})"
    )
    if allow_mismatch:
        return f"{message}; applying it anyway (--allow-config-mismatch)"
    raise ConfigError(f"{message}; retrain it, or pass --allow-config-mismatch")
