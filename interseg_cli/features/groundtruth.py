"""Ground-truth outcome columns of an action, from the simulator's contact graph.

A "pile" is a connected component of the graph whose vertices are objects and whose edges are the
touching pairs; an object is singulated when it touches nothing (or was removed by a grasp).
"""

from __future__ import annotations

import numpy as np

from interseg_cli.groundtruth import contacts as contact_graph
from interseg_cli.groundtruth.contacts import singulation
from interseg_cli.io.types import ActionEvent, Episode, ObjectContacts, Observation


def contacts_at(episode: Episode, obs: Observation | None, stamp_ns: int, *, after: bool) -> ObjectContacts | None:
    """The contacts of ``obs`` or else the episode's contact message nearest ``stamp_ns`` on the
    requested side (latest at/before it, or earliest at/after it)."""
    if obs is not None and obs.contacts is not None:
        return obs.contacts
    best = None
    for c in episode.contacts:
        if after and c.stamp_ns >= stamp_ns and (best is None or c.stamp_ns < best.stamp_ns):
            best = c
        if not after and c.stamp_ns <= stamp_ns and (best is None or c.stamp_ns > best.stamp_ns):
            best = c
    return best


def pile_of(contacts: ObjectContacts, obj: int) -> set[int]:
    """Object ids in the connected component of the contact graph holding ``obj``."""
    return contact_graph.pile_of(contacts.pairs, obj, removed=np.asarray(contacts.removed).reshape(-1))


def pile_pairs(contacts: ObjectContacts, obj: int) -> int:
    """Touching pairs inside ``obj``'s pile."""
    return contact_graph.pairs_within(contacts.pairs, pile_of(contacts, obj))


def singulated(contacts: ObjectContacts) -> int:
    """Objects touching nothing, plus the removed ones."""
    return int(singulation(contacts)["singulated"])


def target_object(event: ActionEvent, obs: Observation, pixel: tuple[int, int] | None) -> int | None:
    """Ground-truth id of the action's target: the recorded one, else the instance image at the
    target's pixel (u, v); None when neither is known."""
    if event.target_object > 0:
        return int(event.target_object)
    if obs.instances is not None and pixel is not None:
        u, v = pixel
        h, w = obs.instances.shape
        if 0 <= v < h and 0 <= u < w and obs.instances[v, u] > 0:
            return int(obs.instances[v, u])
    return None


def outcome_columns(
    episode: Episode, event: ActionEvent, before: Observation, after: Observation | None,
    pixel: tuple[int, int] | None,
) -> dict[str, object]:
    """The ``gt_*`` columns of docs/FORMATS.md (all None without ground truth)."""
    cols: dict[str, object] = dict.fromkeys(
        ("gt_target_object", "gt_pairs_before", "gt_pairs_after", "gt_singulated_before",
         "gt_singulated_after", "gt_removed"))
    c0 = contacts_at(episode, before, event.stamp_ns, after=False)
    c1 = contacts_at(episode, after, event.end_stamp_ns, after=True)
    tgt = target_object(event, before, pixel)
    cols["gt_target_object"] = tgt
    if c0 is not None:
        cols["gt_singulated_before"] = singulated(c0)
        if tgt is not None:
            cols["gt_pairs_before"] = pile_pairs(c0, tgt)
    if c1 is not None:
        cols["gt_singulated_after"] = singulated(c1)
        if tgt is not None:
            cols["gt_pairs_after"] = pile_pairs(c1, tgt)
        if c0 is not None:
            r0 = set(np.asarray(c0.removed).reshape(-1).tolist())
            r1 = set(np.asarray(c1.removed).reshape(-1).tolist())
            cols["gt_removed"] = bool(r1 - r0)
    return cols
