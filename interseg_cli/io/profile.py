"""Topic profiles: which topic of a recording serves which role (xtion rgb, depth, tf, ...).

A profile is a TOML file ``pipelines/profiles/<name>.toml`` with ``name``, ``base_frame`` and a
``[roles]`` table mapping each role to a list of candidate topics. The first candidate is the topic
our writer uses; reading takes the first candidate present in the recording, so recordings made
with the usual openni2/openni launch files work without a custom profile.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from interseg_cli.config import PIPELINES_DIR
from interseg_cli.errors import ConfigError

if TYPE_CHECKING:
    from interseg_cli.io.reader import Recording

ROLES: tuple[str, ...] = (
    "xtion_rgb",
    "xtion_depth",
    "xtion_cloud",
    "xtion_info",
    "bumblebee_image",
    "bumblebee_info",
    "tf",
    "tf_static",
    "actions",
    "gt_instances",
    "gt_contacts",
)
"""Every role a profile names, in display order."""

REQUIRED_ROLES: tuple[str, ...] = ("xtion_rgb", "xtion_depth", "xtion_info")
"""Roles an episode needs (``xtion_depth`` may be replaced by an organised ``xtion_cloud``)."""

TYPE_FALLBACK: dict[str, str] = {
    "xtion_cloud": "sensor_msgs/msg/PointCloud2",
    "actions": "interseg_msgs/msg/ActionEvent",
    "gt_contacts": "interseg_msgs/msg/ObjectContacts",
}
"""Roles that fall back to the recording's only topic of this type when no candidate matches."""

PROFILES_DIR = PIPELINES_DIR / "profiles"
DEFAULT_PROFILE = "xtion_openni2"


@dataclass(frozen=True)
class TopicProfile:
    """Role -> candidate topics (first = the one we write) and the robot base frame."""

    name: str
    candidates: dict[str, tuple[str, ...]]
    base_frame: str = "base_link"
    source: str = field(default="", compare=False)

    def topic(self, role: str) -> str:
        """The topic written for ``role`` (its first candidate)."""
        if role not in self.candidates or not self.candidates[role]:
            raise ConfigError(f"topic profile {self.name!r}: no topic for role {role!r}")
        return self.candidates[role][0]

    def resolve(self, recording: Recording) -> dict[str, str | None]:
        """Role -> the first candidate topic present in ``recording`` (None when absent).

        A role whose type is unambiguous (:data:`TYPE_FALLBACK`) and has no candidate present
        takes the recording's only topic of that type, so e.g. a lone PointCloud2 on a custom
        topic still serves ``xtion_cloud``."""
        present = recording.topics
        out = {role: next((t for t in self.candidates.get(role, ()) if t in present), None) for role in ROLES}
        used = {t for t in out.values() if t}
        for role, msgtype in TYPE_FALLBACK.items():
            if out.get(role) is None:
                of_type = [t for t, (ty, _) in present.items() if ty == msgtype and t not in used]
                if len(of_type) == 1:
                    out[role] = of_type[0]
        return out


def load_profile(name_or_path: str | Path | None = None) -> TopicProfile:
    """Load a profile by name (``pipelines/profiles/<name>.toml``) or by path to a TOML file."""
    if name_or_path is None:
        name_or_path = DEFAULT_PROFILE
    p = Path(name_or_path)
    if p.suffix != ".toml":
        p = PROFILES_DIR / f"{name_or_path}.toml"
    if not p.is_file():
        known = ", ".join(sorted(x.stem for x in PROFILES_DIR.glob("*.toml")))
        raise ConfigError(f"topic profile {name_or_path!r}: {p} does not exist (known: {known})")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{p}: not valid TOML: {err}") from err
    return profile_from_dict(data, source=str(p), default_name=p.stem)


def profile_from_dict(
    data: Mapping[str, object], *, source: str = "", default_name: str = "custom"
) -> TopicProfile:
    """Validate a parsed profile table; unknown keys/roles are errors naming the key."""
    where = source or "topic profile"
    unknown = set(data) - {"name", "base_frame", "roles"}
    if unknown:
        raise ConfigError(f"{where}: unknown key {sorted(unknown)[0]!r} (known: name, base_frame, roles)")
    roles = data.get("roles", {})
    if not isinstance(roles, dict):
        raise ConfigError(f"{where}: key 'roles' must be a table of role = [topics]")
    candidates: dict[str, tuple[str, ...]] = {}
    for role, topics in roles.items():
        if role not in ROLES:
            raise ConfigError(f"{where}: unknown role 'roles.{role}' (known: {', '.join(ROLES)})")
        if isinstance(topics, str):
            topics = [topics]
        if not isinstance(topics, list) or not all(isinstance(t, str) and t.startswith("/") for t in topics):
            raise ConfigError(f"{where}: key 'roles.{role}' must be a list of topic names starting with '/'")
        candidates[role] = tuple(topics)
    base = data.get("base_frame", "base_link")
    if not isinstance(base, str) or not base:
        raise ConfigError(f"{where}: key 'base_frame' must be a non-empty string")
    name = data.get("name", default_name)
    return TopicProfile(name=str(name), candidates=candidates, base_frame=base, source=source)
