"""The ground-truth contact graph (objects = vertices, touching pairs = edges) and its piles.

Pure numpy: used by the simulator (labels of its demonstrations) and by the features job (the
ground-truth outcome columns), so both read a recording's ObjectContacts the same way.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from interseg_cli.io.types import ObjectContacts


def pile_of(pairs: np.ndarray, obj: int, removed: Iterable[int] = ()) -> set[int]:
    """Ids of the connected component of the contact graph holding ``obj`` (``{obj}`` alone);
    pairs touching a ``removed`` id are ignored (a grasped object left the pile)."""
    gone = {int(r) for r in removed}
    adj: dict[int, set[int]] = {}
    for a, b in np.asarray(pairs, dtype=np.int64).reshape(-1, 2).tolist():
        if a in gone or b in gone:
            continue
        adj.setdefault(a, set()).add(b)
        adj.setdefault(b, set()).add(a)
    seen, stack = {int(obj)}, [int(obj)]
    while stack:
        for nb in adj.get(stack.pop(), ()):
            if nb not in seen:
                seen.add(nb)
                stack.append(nb)
    return seen


def pairs_within(pairs: np.ndarray, ids: set[int]) -> int:
    """Number of touching pairs with both ends in ``ids``."""
    return int(
        sum(
            1
            for a, b in np.asarray(pairs, dtype=np.int64).reshape(-1, 2).tolist()
            if a in ids and b in ids and a != b
        )
    )


def degree(pairs: np.ndarray, obj: int) -> int:
    """How many objects ``obj`` touches."""
    p = np.asarray(pairs).reshape(-1, 2)
    return int(((p[:, 0] == obj) | (p[:, 1] == obj)).sum())


def singulation(contacts: ObjectContacts) -> dict[str, float | int | bool]:
    """Share of objects touching no other object (or removed by a grasp), and whether all are."""
    ids = {int(i) for i in np.asarray(contacts.object_ids).ravel()}
    removed = {int(i) for i in np.asarray(contacts.removed).ravel()}
    ids |= removed
    touching: set[int] = set()
    for a, b in np.asarray(contacts.pairs, dtype=np.int64).reshape(-1, 2):
        touching.update((int(a), int(b)))
    single = {i for i in ids if i in removed or i not in touching}
    n = len(ids)
    return {
        "objects": n,
        "singulated": len(single),
        "singulated_share": len(single) / n if n else 1.0,
        "all_singulated": len(single) == n,
    }
