"""The ground-truth outcome of one action and the one rule that calls an action good.

Both the simulator's demonstrators (the label they record in each ActionEvent) and ``interseg
label --from-ground-truth`` (the ``gt_*`` columns of a features table) go through
:func:`action_outcome` and :func:`is_good_action`, so a recording's labels and its table's labels
agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interseg_cli.groundtruth.contacts import degree, pairs_within, pile_of, singulation
from interseg_cli.io.types import ObjectContacts


@dataclass(frozen=True)
class ActionOutcome:
    """What the contact graph says an action did (None: not known, e.g. no contacts after).

    pairs_before / pairs_after: touching pairs within the target's pile, each in its own graph
    (the pile after is the connected component holding the target after the action);
    singulated_before / singulated_after: objects of the scene touching nothing (or removed);
    removed: an object left the scene during the action (grasped into the bin, fell off).
    scene_pairs_before / scene_pairs_after: touching pairs in the whole scene;
    target_degree_before / target_degree_after: objects the target touches; grasped: the object
    a grasp took away (0: none) and grasped_degree_before the objects it touched; fallen: objects
    that left the scene otherwise (knocked off the table). The scene fields are None where they
    are not recorded (features tables carry the pile fields only).
    """

    pairs_before: int | None
    pairs_after: int | None
    singulated_before: int | None = None
    singulated_after: int | None = None
    removed: bool = False
    scene_pairs_before: int | None = None
    scene_pairs_after: int | None = None
    target_degree_before: int | None = None
    target_degree_after: int | None = None
    grasped: int = 0
    grasped_degree_before: int = 0
    fallen: int = 0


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


def action_outcome(
    before: ObjectContacts, after: ObjectContacts, target: int, *, grasped: int | None = None
) -> ActionOutcome:
    """The outcome of an action on object ``target`` between two contact graphs. ``grasped``:
    the object a grasp took away (0: none); None (unknown) takes a single object that left the
    scene as grasped and more than one as knocked off."""
    r0 = set(np.asarray(before.removed).reshape(-1).tolist())
    gone = set(np.asarray(after.removed).reshape(-1).tolist()) - r0
    if grasped is None:
        grasped = next(iter(gone)) if len(gone) == 1 else 0
    pb, pa = np.asarray(before.pairs).reshape(-1, 2), np.asarray(after.pairs).reshape(-1, 2)
    return ActionOutcome(
        pairs_before=pile_pairs(before, target),
        pairs_after=pile_pairs(after, target),
        singulated_before=singulated_count(before),
        singulated_after=singulated_count(after),
        removed=bool(gone),
        scene_pairs_before=len(pb),
        scene_pairs_after=len(pa),
        target_degree_before=degree(pb, target) if target else 0,
        target_degree_after=degree(pa, target) if target else 0,
        grasped=int(grasped),
        grasped_degree_before=degree(pb, int(grasped)) if grasped else 0,
        fallen=len(gone - {int(grasped)}),
    )


def is_good_action(outcome: ActionOutcome) -> bool | None:
    """The ground-truth label (the one good-action rule).

    Bad whenever an object left the scene other than by the grasp (knocked off the table). A
    grasp that took an object away is good when that object touched another, or when no two
    objects touched (the scene was otherwise singulated): grasping an isolated object out of a
    scene that still has touching pairs is not good. Any other action is good when the scene has
    fewer touching pairs after it, or when it singulated the target (touched something before,
    nothing after) without adding pairs.

    Outcomes without the scene fields (features tables, which carry the pile fields only) are
    read on the target's pile: good when the pile has fewer touching pairs, an object was
    removed, or more objects are singulated; None when the pile's pairs are not known."""
    o = outcome
    if o.scene_pairs_before is not None and o.scene_pairs_after is not None:
        if o.fallen:
            return False
        if o.grasped:
            return o.grasped_degree_before > 0 or o.scene_pairs_before == 0
        if o.scene_pairs_after < o.scene_pairs_before:
            return True
        return bool(
            o.target_degree_before
            and o.target_degree_after == 0
            and o.scene_pairs_after <= o.scene_pairs_before
        )
    if outcome.pairs_before is None or outcome.pairs_after is None:
        return None
    good = outcome.pairs_after < outcome.pairs_before or outcome.removed
    if outcome.singulated_before is not None and outcome.singulated_after is not None:
        good = good or outcome.singulated_after > outcome.singulated_before
    return bool(good)
