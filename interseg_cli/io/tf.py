"""A TF buffer: the tree of frames of a recording, answering "pose of frame A in frame B at t".

Fed with :class:`~.types.Transform` (``parent_T_child``; static ones hold at every time), it chains
transforms through the tree via the closest common ancestor and interpolates each dynamic edge
between the two samples bracketing the stamp (linear translation, quaternion slerp), like tf2.
Frame names are normalised by dropping a leading ``/`` (ROS1 tf allowed it; tf2 does not).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from interseg_cli.io.errors import RecordingError
from interseg_cli.io.geometry import quat_to_matrix
from interseg_cli.io.types import Transform

DEFAULT_TOLERANCE_NS = 50_000_000
"""How far (ns) beyond the first/last sample of an edge a lookup may reach (the edge is held)."""


class TfError(RecordingError):
    """A TF lookup failed: unknown frame, disconnected frames, or extrapolation."""


def normalize_frame(name: str) -> str:
    return name.lstrip("/")


def slerp(q0: np.ndarray, q1: np.ndarray, a: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions (x, y, z, w), ``a`` in [0, 1]."""
    q0 = q0 / np.linalg.norm(q0)
    q1 = q1 / np.linalg.norm(q1)
    d = float(np.dot(q0, q1))
    if d < 0.0:  # the shorter arc
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + a * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(min(d, 1.0))
    s = np.sin(theta)
    return (np.sin((1 - a) * theta) * q0 + np.sin(a * theta) * q1) / s


@dataclass
class _Edge:
    parent: str
    static: bool
    stamps: list[int] = field(default_factory=list)
    translations: list[np.ndarray] = field(default_factory=list)
    rotations: list[np.ndarray] = field(default_factory=list)
    dirty: bool = False

    def sort(self) -> None:
        if self.dirty:
            order = np.argsort(np.asarray(self.stamps), kind="stable")
            self.stamps = [self.stamps[i] for i in order]
            self.translations = [self.translations[i] for i in order]
            self.rotations = [self.rotations[i] for i in order]
            self.dirty = False


class TfBuffer:
    """Static and dynamic transforms of a recording; see :meth:`lookup`."""

    def __init__(
        self, transforms: Iterable[Transform] = (), *, tolerance_ns: int = DEFAULT_TOLERANCE_NS
    ) -> None:
        self.tolerance_ns = int(tolerance_ns)
        self._edges: dict[str, _Edge] = {}  # child -> edge to its parent
        self.add(transforms)

    def add(self, transforms: Iterable[Transform] | Transform) -> None:
        """Insert transforms (any order). A child re-parented drops its old samples."""
        if isinstance(transforms, Transform):
            transforms = [transforms]
        for t in transforms:
            child, parent = normalize_frame(t.child), normalize_frame(t.parent)
            if child == parent:
                continue
            e = self._edges.get(child)
            if e is None or e.parent != parent or e.static != t.static:
                e = self._edges[child] = _Edge(parent, t.static)
            tr = np.asarray(t.translation, np.float64)
            q = np.asarray(t.rotation_xyzw, np.float64)
            if e.static:  # the latest static transform wins
                e.stamps, e.translations, e.rotations = [t.stamp_ns], [tr], [q]
                continue
            if e.stamps and t.stamp_ns < e.stamps[-1]:
                e.dirty = True
            e.stamps.append(int(t.stamp_ns))
            e.translations.append(tr)
            e.rotations.append(q)

    @property
    def frames(self) -> list[str]:
        names = set(self._edges) | {e.parent for e in self._edges.values()}
        return sorted(names)

    def __len__(self) -> int:
        return sum(len(e.stamps) for e in self._edges.values())

    def has_frame(self, frame: str) -> bool:
        f = normalize_frame(frame)
        return f in self._edges or any(e.parent == f for e in self._edges.values())

    def _chain(self, frame: str) -> list[str]:
        """``frame`` and its ancestors up to the root."""
        chain = [frame]
        while chain[-1] in self._edges:
            nxt = self._edges[chain[-1]].parent
            if nxt in chain:
                raise TfError(f"tf: frames form a loop through {nxt!r}")
            chain.append(nxt)
        return chain

    def _edge_matrix(self, child: str, stamp_ns: int | None) -> np.ndarray:
        e = self._edges[child]
        e.sort()
        st = e.stamps
        if e.static or stamp_ns is None:
            return _matrix(e.translations[-1], e.rotations[-1])
        if stamp_ns <= st[0] or stamp_ns >= st[-1]:
            i = 0 if stamp_ns <= st[0] else len(st) - 1
            if abs(stamp_ns - st[i]) > self.tolerance_ns:
                raise TfError(
                    f"tf: cannot look up {e.parent!r} -> {child!r} at {stamp_ns / 1e9:.6f} s: data "
                    f"covers [{st[0] / 1e9:.6f}, {st[-1] / 1e9:.6f}] s (tolerance "
                    f"{self.tolerance_ns / 1e6:g} ms)"
                )
            return _matrix(e.translations[i], e.rotations[i])
        j = int(np.searchsorted(np.asarray(st), stamp_ns, side="right"))
        t0, t1 = st[j - 1], st[j]
        a = 0.0 if t1 == t0 else (stamp_ns - t0) / (t1 - t0)
        tr = (1 - a) * e.translations[j - 1] + a * e.translations[j]
        return _matrix(tr, slerp(e.rotations[j - 1], e.rotations[j], a))

    def lookup(self, target_frame: str, source_frame: str, stamp_ns: int | None = None) -> np.ndarray:
        """(4, 4) ``target_T_source``: the pose of ``source_frame`` in ``target_frame`` at
        ``stamp_ns`` (None = the latest data of each edge), mapping source coordinates to target."""
        target, source = normalize_frame(target_frame), normalize_frame(source_frame)
        for f in (target, source):
            if not self.has_frame(f):
                known = ", ".join(self.frames[:12]) or "none"
                raise TfError(f"tf: unknown frame {f!r} (known: {known})")
        if target == source:
            return np.eye(4)
        up_s, up_t = self._chain(source), self._chain(target)
        common = next((f for f in up_s if f in up_t), None)
        if common is None:
            raise TfError(
                f"tf: frames {target!r} and {source!r} are not connected "
                f"(roots {up_t[-1]!r} and {up_s[-1]!r})"
            )
        return np.linalg.inv(self._to_ancestor(up_t, common, stamp_ns)) @ self._to_ancestor(
            up_s, common, stamp_ns
        )

    def _to_ancestor(self, chain: list[str], ancestor: str, stamp_ns: int | None) -> np.ndarray:
        """ancestor_T_chain[0] by composing parent_T_child along the chain."""
        T = np.eye(4)
        for child in chain[: chain.index(ancestor)]:
            T = self._edge_matrix(child, stamp_ns) @ T
        return T

    def can_transform(self, target_frame: str, source_frame: str, stamp_ns: int | None = None) -> bool:
        try:
            self.lookup(target_frame, source_frame, stamp_ns)
        except TfError:
            return False
        return True


def _matrix(tr: np.ndarray, q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(q)
    T[:3, 3] = tr
    return T
