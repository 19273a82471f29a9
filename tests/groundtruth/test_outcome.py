"""The one ground-truth "good action" rule (groundtruth.outcome), used by the demonstrators'
recorded labels and by ``label --from-ground-truth`` alike."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from interseg_cli.groundtruth.outcome import ActionOutcome, action_outcome, is_good_action
from interseg_cli.io.types import ObjectContacts
from interseg_cli.learning.labels import ground_truth_labels
from interseg_cli.robot.demonstrators import ground_truth_label


def contacts(pairs: list[tuple[int, int]], n: int = 8, removed: tuple[int, ...] = ()) -> ObjectContacts:
    ids = np.array([i for i in range(1, n + 1) if i not in removed], dtype=np.int32)
    return ObjectContacts(
        stamp_ns=0,
        frame_id="base_link",
        object_ids=ids,
        poses=np.zeros((len(ids), 7)),
        pairs=np.array(pairs, dtype=np.int32).reshape(-1, 2),
        removed=np.array(removed, dtype=np.int32),
    )


# The three fixture actions on which two former rules disagreed (sim_6obj_motion episode 0
# step 1, sim_labels_expert episode 2 step 1 and episode 4 step 2), as contact graphs, and one
# plain separation.
@pytest.mark.parametrize(
    ("before", "after", "target", "n", "good"),
    [
        # the target left its pile {1,4,5} and now touches 3 and 6: still two pairs -> bad
        ([(1, 4), (4, 5)], [(3, 4), (4, 6)], 4, 6, False),
        # the pull separated objects 1 and 5 from the pile (singulated 1 -> 3) but pressed 7
        # against 3 and 4: the scene keeps 6 touching pairs and the target still touches others
        # -> not good (the rule counts the scene's touching pairs)
        (
            [(1, 2), (2, 3), (2, 4), (2, 5), (2, 7), (3, 4)],
            [(2, 3), (2, 4), (2, 7), (3, 4), (3, 7), (4, 7)],
            2,
            7,
            False,
        ),
        # a push that parts the target from its only neighbour: 2 pairs -> 1 -> good
        ([(1, 2), (3, 4)], [(3, 4)], 2, 4, True),
        # the target left 1 and now touches 6 and 8 -> bad
        ([(1, 5), (2, 3), (5, 6)], [(2, 3), (5, 6), (5, 8)], 5, 8, False),
    ],
)
def test_known_answers_of_the_rule(before, after, target, n, good):
    out = action_outcome(contacts(before, n), contacts(after, n), target)
    assert is_good_action(out) is good
    assert ground_truth_label(contacts(before, n), contacts(after, n), target) == int(good)


def test_each_clause_of_the_rule():
    assert is_good_action(ActionOutcome(3, 2)) is True  # fewer pairs in the target's pile
    assert is_good_action(ActionOutcome(3, 3, removed=True)) is True  # grasped away
    assert is_good_action(ActionOutcome(3, 3, 1, 2)) is True  # one more object singulated
    assert is_good_action(ActionOutcome(3, 3, 2, 2)) is False
    assert is_good_action(ActionOutcome(2, 4, 1, 1)) is False  # pushed into another pile
    assert is_good_action(ActionOutcome(None, 3)) is None  # no ground truth
    # a grasp removing the target: its pile after is itself, with no pairs
    out = action_outcome(contacts([(1, 2), (2, 3)], 3), contacts([], 3, removed=(2,)), 2)
    assert (out.pairs_before, out.pairs_after, out.removed) == (2, 0, True)


def test_recorded_and_table_labels_agree_on_the_fixtures(fixture_bags: Path):
    """Every fixture action: the demonstrators' rule on its contact graphs equals the label
    computed from its features-table ground-truth columns."""
    from interseg_cli.features.groundtruth import contacts_at, outcome_columns
    from interseg_cli.io.episode import load_episode

    compared = 0
    for path in sorted([*fixture_bags.glob("*.mcap"), *fixture_bags.glob("*.bag")]):
        ep = load_episode(path)
        for ev in ep.actions:
            before, after = ep.observation_before(ev), ep.observation_after(ev)
            if before is None:
                continue
            cols = outcome_columns(ep, ev, before, after, None)
            table_label = int(ground_truth_labels(pa.table({k: [v] for k, v in cols.items()}))[0])
            c0 = contacts_at(ep, before, ev.stamp_ns, after=False)
            c1 = contacts_at(ep, after, ev.end_stamp_ns, after=True)
            assert ground_truth_label(c0, c1, ev.target_object) == table_label, (path.name, ev.step)
            compared += 1
    assert compared == 54
