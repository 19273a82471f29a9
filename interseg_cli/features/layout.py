"""The layout of the action feature vector: named blocks (name, offset, size), stored as data.

Every artifact that holds feature vectors (features table, labelled table, weights) carries the
layout as JSON, and readers call :meth:`FeatureLayout.check` so that weights trained on one layout
are never applied to vectors of another.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from interseg_cli.features.errors import FeatureError

FAMILIES: tuple[str, ...] = ("color_hist", "textons", "entropy", "push_template", "grasp_template")
"""The five feature families of Section IV-A, in vector order."""


@dataclass(frozen=True)
class Block:
    """One contiguous family of the vector: ``vector[offset:offset + size]``."""

    name: str
    offset: int
    size: int

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.size)


@dataclass(frozen=True)
class FeatureLayout:
    """Ordered, contiguous blocks covering ``[0, total)``."""

    blocks: tuple[Block, ...]

    def __post_init__(self) -> None:
        pos = 0
        names = set()
        for b in self.blocks:
            if b.name in names:
                raise FeatureError(f"feature layout: block {b.name!r} appears twice")
            if b.offset != pos or b.size <= 0:
                raise FeatureError(
                    f"feature layout: block {b.name!r} at offset {b.offset} size {b.size} "
                    f"is not contiguous (expected offset {pos}, size > 0)"
                )
            names.add(b.name)
            pos += b.size

    @classmethod
    def from_sizes(cls, sizes: dict[str, int] | list[tuple[str, int]]) -> FeatureLayout:
        """Build contiguous blocks from (name, size) pairs in order."""
        items = list(sizes.items()) if isinstance(sizes, dict) else list(sizes)
        blocks, pos = [], 0
        for name, size in items:
            blocks.append(Block(str(name), pos, int(size)))
            pos += int(size)
        return cls(tuple(blocks))

    @property
    def total(self) -> int:
        return sum(b.size for b in self.blocks)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.blocks)

    def __iter__(self) -> Iterator[Block]:
        return iter(self.blocks)

    def __len__(self) -> int:
        return self.total

    def block(self, name: str) -> Block:
        """The block called ``name`` (FeatureError listing the known names otherwise)."""
        for b in self.blocks:
            if b.name == name:
                return b
        raise FeatureError(f"feature layout has no block {name!r}; blocks: {', '.join(self.names)}")

    def to_list(self) -> list[dict[str, Any]]:
        return [{"name": b.name, "offset": b.offset, "size": b.size} for b in self.blocks]

    def to_json(self) -> str:
        """Compact JSON list of ``{name, offset, size}`` (the form stored in artifacts)."""
        return json.dumps(self.to_list(), separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str | bytes | list[dict[str, Any]]) -> FeatureLayout:
        """Parse :meth:`to_json` output (or the already-decoded list)."""
        try:
            data = json.loads(text) if isinstance(text, (str, bytes)) else text
            blocks = tuple(Block(str(d["name"]), int(d["offset"]), int(d["size"])) for d in data)
        except (ValueError, TypeError, KeyError) as err:
            raise FeatureError(f"feature layout JSON is malformed: {err}") from err
        return cls(blocks)

    def check(self, other: FeatureLayout, *, what: str = "artifact") -> None:
        """Raise FeatureError naming both layouts if ``other`` differs from this one."""
        if self.blocks != other.blocks:
            raise FeatureError(
                f"{what}: feature layout mismatch: expected {self.describe()}, got {other.describe()}"
            )

    def describe(self) -> str:
        """Short human form, e.g. ``color_hist:18+textons:24+... = 112``."""
        return "+".join(f"{b.name}:{b.size}" for b in self.blocks) + f" = {self.total}"


DEFAULT_LAYOUT = FeatureLayout.from_sizes(
    [("color_hist", 18), ("textons", 24), ("entropy", 3), ("push_template", 33), ("grasp_template", 34)]
)
"""The paper's 112-d layout: 18 + 24 + 3 + 33 + 34."""
