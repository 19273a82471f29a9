"""Ground-truth outcome columns of an action, from the simulator's contact graph.

The columns are the fields of :class:`interseg_cli.groundtruth.outcome.ActionOutcome` (the
ground-truth label is :func:`~interseg_cli.groundtruth.outcome.is_good_action` of them).
"""

from __future__ import annotations

from interseg_cli.groundtruth.outcome import action_outcome, newly_removed, pile_pairs, singulated_count
from interseg_cli.io.types import ActionEvent, Episode, ObjectContacts, Observation


def contacts_at(
    episode: Episode, obs: Observation | None, stamp_ns: int, *, after: bool
) -> ObjectContacts | None:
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
    episode: Episode,
    event: ActionEvent,
    before: Observation,
    after: Observation | None,
    pixel: tuple[int, int] | None,
) -> dict[str, object]:
    """The ``gt_*`` columns of docs/FORMATS.md (all None without ground truth)."""
    cols: dict[str, object] = dict.fromkeys(
        (
            "gt_target_object",
            "gt_pairs_before",
            "gt_pairs_after",
            "gt_singulated_before",
            "gt_singulated_after",
            "gt_removed",
            "gt_scene_pairs_before",
            "gt_scene_pairs_after",
            "gt_target_degree_before",
            "gt_target_degree_after",
            "gt_grasped",
            "gt_grasped_degree_before",
            "gt_fallen",
        )
    )
    c0 = contacts_at(episode, before, event.stamp_ns, after=False)
    c1 = contacts_at(episode, after, event.end_stamp_ns, after=True)
    tgt = target_object(event, before, pixel)
    cols["gt_target_object"] = tgt
    if c0 is not None:
        cols["gt_singulated_before"] = singulated_count(c0)
        if tgt is not None:
            cols["gt_pairs_before"] = pile_pairs(c0, tgt)
    if c1 is not None:
        cols["gt_singulated_after"] = singulated_count(c1)
        if tgt is not None:
            cols["gt_pairs_after"] = pile_pairs(c1, tgt)
        if c0 is not None:
            cols["gt_removed"] = newly_removed(c0, c1)
            if tgt is not None:  # the scene fields the rule reads (as the demonstrators do)
                o = action_outcome(c0, c1, tgt, grasped=_grasped(event))
                cols["gt_scene_pairs_before"] = o.scene_pairs_before
                cols["gt_scene_pairs_after"] = o.scene_pairs_after
                cols["gt_target_degree_before"] = o.target_degree_before
                cols["gt_target_degree_after"] = o.target_degree_after
                cols["gt_grasped"] = o.grasped
                cols["gt_grasped_degree_before"] = o.grasped_degree_before
                cols["gt_fallen"] = o.fallen
    return cols


def _grasped(event: ActionEvent) -> int | None:
    """The object a grasp took away as the demonstrators record it: unknown (None) for a
    successful grasp, none (0) for any other action."""
    return None if event.primitive == "grasp" and event.success else 0
