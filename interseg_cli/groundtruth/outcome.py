"""The ground-truth outcome of one action and the one rule that calls an action good.

Both the simulator's demonstrators (the label they record in each ActionEvent) and ``interseg
label --from-ground-truth`` (the ``gt_*`` columns of a features table) go through
:func:`action_outcome` and :func:`is_good_action`, so a recording's labels and its table's labels
agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interseg_cli.groundtruth.contacts import pairs_within, pile_of, singulation
from interseg_cli.io.types import ObjectContacts


@dataclass(frozen=True)
class ActionOutcome:
    """What the contact graph says an action did (None: not known, e.g. no contacts after).

    pairs_before / pairs_after: touching pairs within the target's pile, each in its own graph
    (the pile after is the connected component holding the target after the action);
    singulated_before / singulated_after: objects of the scene touching nothing (or removed);
    removed: an object left the scene during the action (grasped into the bin, fell off).
    """

    pairs_before: int | None
    pairs_after: int | None
    singulated_before: int | None = None
    singulated_after: int | None = None
    removed: bool = False


def target_pile(contacts: ObjectContacts, obj: int) -> set[int]:
    """Object ids in the connected component of the contact graph holding ``obj`` (removed
    objects left the graph)."""
    return pile_of(contacts.pairs, obj, removed=np.asarray(contacts.removed).reshape(-1))


def pile_pairs(contacts: ObjectContacts, obj: int) -> int:
    """Touching pairs inside ``obj``'s pile."""
    return pairs_within(contacts.pairs, target_pile(contacts, obj))


def singulated_count(contacts: ObjectContacts) -> int:
    """Objects touching nothing, plus the removed ones."""
    return int(singulation(contacts)["singulated"])


def newly_removed(before: ObjectContacts, after: ObjectContacts) -> bool:
    """True when an object is removed in ``after`` that was not in ``before``."""
    r0 = set(np.asarray(before.removed).reshape(-1).tolist())
    r1 = set(np.asarray(after.removed).reshape(-1).tolist())
    return bool(r1 - r0)


def action_outcome(before: ObjectContacts, after: ObjectContacts, target: int) -> ActionOutcome:
    """The outcome of an action on object ``target`` between two contact graphs."""
    return ActionOutcome(pairs_before=pile_pairs(before, target),
                         pairs_after=pile_pairs(after, target),
                         singulated_before=singulated_count(before),
                         singulated_after=singulated_count(after),
                         removed=newly_removed(before, after))


def is_good_action(outcome: ActionOutcome) -> bool | None:
    """The ground-truth label: good when the target's pile has fewer touching pairs after the
    action (each pile in its own graph), an object was removed, or more objects of the scene are
    singulated; None when the pile's pairs are not known."""
    if outcome.pairs_before is None or outcome.pairs_after is None:
        return None
    good = outcome.pairs_after < outcome.pairs_before or outcome.removed
    if outcome.singulated_before is not None and outcome.singulated_after is not None:
        good = good or outcome.singulated_after > outcome.singulated_before
    return bool(good)
