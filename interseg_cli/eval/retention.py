"""How well tracking + matching keep a pushed object's vertices on that object.

For one action with ground-truth instance images before and after: the vertices of the old
scene whose majority instance is the target object, and how many of them the matching maps
(``mapping_all``: one-to-one or merged) to an observed vertex whose majority instance is the
same object. Lost vertices are kept with the reason, so a failure can be read, not guessed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from interseg_cli.eval.errors import EvalError
from interseg_cli.eval.metrics import overlap_prf
from interseg_cli.io.types import Observation
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.graph import object_hypotheses
from interseg_cli.perception.matching import GraphMatch, match, update_scene
from interseg_cli.perception.pipeline import perceive
from interseg_cli.perception.tracking import Prediction, track
from interseg_cli.perception.types import PerceivedScene

if TYPE_CHECKING:
    from interseg_cli.sim.config import SimConfig


def vertex_instance(scene: PerceivedScene, key: tuple[int, int], instances: np.ndarray) -> int:
    """Majority ground-truth instance id under vertex ``key`` (0 = table/background)."""
    v = scene.graphs[key[0]].vertices[key[1]]
    lab = instances.ravel()[v.pixels].astype(np.int64)
    return int(np.bincount(lab[lab >= 0]).argmax()) if len(lab) else 0


@dataclass
class RetentionCase:
    """One action: ``kept`` of ``total`` target-object vertices matched to the same object;
    ``lost`` holds (key, reason) with reason ``unmatched`` or ``other:<id>``; ``right_share``
    the share of all one-to-one matches joining the same object."""

    total: int
    kept: int
    right_share: float
    lost: list[tuple[tuple[int, int], str]] = field(default_factory=list)
    fragments_observed: int = 0
    fragments_updated: int = 0
    f_observed: float = 0.0
    f_updated: float = 0.0


def retention(
    s0: PerceivedScene,
    inst0: np.ndarray,
    s1: PerceivedScene,
    inst1: np.ndarray,
    prediction: Prediction,
    m: GraphMatch,
    target_object: int,
) -> RetentionCase:
    """Score one matched action against the instance images before (``inst0``) and after."""
    mapping = m.mapping_all
    mine = [k for k in prediction.keys if vertex_instance(s0, k, inst0) == target_object]
    kept = 0
    lost: list[tuple[tuple[int, int], str]] = []
    for k in mine:
        if k not in mapping:
            lost.append((k, "unmatched"))
            continue
        got = vertex_instance(s1, mapping[k], inst1)
        if got == target_object:
            kept += 1
        else:
            lost.append((k, f"other:{got}"))
    right = [vertex_instance(s0, a, inst0) == vertex_instance(s1, b, inst1) for a, b in m.matches]
    updated = update_scene(s0, m, s1)
    return RetentionCase(
        len(mine),
        kept,
        float(np.mean(right)) if right else 1.0,
        lost,
        fragments(s1, inst1, target_object),
        fragments(updated, inst1, target_object),
        overlap_prf(object_hypotheses(s1), inst1).f,
        overlap_prf(object_hypotheses(updated), inst1).f,
    )


def fragments(scene: PerceivedScene, instances: np.ndarray, obj: int) -> int:
    """How many of ``scene``'s graphs hold a vertex of ground-truth object ``obj`` (1 = the
    object is one graph; more = it was split, e.g. by an update that dropped its edges)."""
    return sum(
        any(vertex_instance(scene, (gi, vi), instances) == obj for vi in range(len(g.vertices)))
        for gi, g in enumerate(scene.graphs)
    )


def action_retention(
    before: Observation,
    frames: Sequence[Observation],
    after: Observation,
    target_object: int,
    config: PerceptionConfig | None = None,
) -> RetentionCase:
    """Perceive before/after, track through ``frames``, match, and score (instances required)."""
    if before.instances is None or after.instances is None:
        raise EvalError("retention needs ground-truth instance images (simulator recordings)")
    s0, s1 = perceive(before, config), perceive(after, config)
    pred = track(s0, [f.rgb for f in frames], config, depths=[f.depth for f in frames])
    m = match(pred, s1, config)
    return retention(s0, before.instances, s1, after.instances, pred, m, target_object)


def sim_push_retention(
    seeds: Sequence[int],
    *,
    actions: int = 3,
    config: PerceptionConfig | None = None,
    sim_config: SimConfig | None = None,
    on_case: Callable[[dict[str, Any]], None] | None = None,
    max_frames: int | None = None,
) -> list[dict[str, Any]]:
    """Score every successful push/pull of the expert demonstrator on live simulated scenes.

    Per seed: up to ``actions`` expert actions (stopping once no two objects touch); each
    successful non-grasp action is tracked through its recorded frames, matched and scored.
    ``max_frames`` tracks through only that many evenly spaced frames of each motion, as the
    online loop does (``online.max_track_frames``). Returns one dict per scored action (seed,
    step, primitive, object, frames, and the fields of :class:`RetentionCase`).
    """
    from interseg_cli.online.loop import subsample
    from interseg_cli.robot.demonstrators import ExpertPolicy
    from interseg_cli.robot.sim_robot import SimRobot
    from interseg_cli.sim.config import SimConfig

    sim_cfg = sim_config if sim_config is not None else SimConfig()
    cases: list[dict[str, Any]] = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        with SimRobot(int(seed), config=sim_cfg) as robot:
            policy = ExpertPolicy(table_z=float(sim_cfg.table_center[2]))
            obs = robot.observe()
            for step in range(actions):
                if obs.contacts is None or len(obs.contacts.pairs) == 0:  # nothing left touching
                    break
                prim, target, obj = policy.choose(obs, robot, rng)
                res = robot.execute(prim, np.asarray(target, float))
                policy.feedback(prim, obj, bool(res.success))
                after = res.frames[-1]
                if res.success and prim != "grasp":
                    during = res.frames[:-1] if max_frames is None else subsample(res.frames[:-1], max_frames)
                    c = action_retention(obs, during, after, int(obj), config)
                    row = {
                        "seed": int(seed),
                        "step": step,
                        "primitive": prim,
                        "object": int(obj),
                        "frames": len(during),
                        **asdict(c),
                    }
                    row["lost"] = [[list(k), r] for k, r in c.lost]
                    cases.append(row)
                    if on_case is not None:
                        on_case(row)
                obs = after
    return cases


def summarise(cases: Sequence[dict[str, Any]]) -> dict[str, float | int]:
    """Totals over scored actions: kept/total vertices and their share, the share counting only
    actions whose object is still segmented afterwards, mean right share, graphs per pushed
    object (observed / updated) and overlap F of the observed and updated hypotheses."""
    seen = [c for c in cases if c["fragments_observed"] > 0]
    with_obj = [c for c in cases if c["total"]]
    kept, total = sum(c["kept"] for c in cases), sum(c["total"] for c in cases)
    kept_v, total_v = sum(c["kept"] for c in seen), sum(c["total"] for c in seen)

    def mean(xs: Sequence[float]) -> float:
        return float(np.mean(xs)) if len(xs) else float("nan")

    return {
        "actions": len(cases),
        "kept": kept,
        "total": total,
        "share": kept / total if total else float("nan"),
        "kept_visible": kept_v,
        "total_visible": total_v,
        "share_visible": kept_v / total_v if total_v else float("nan"),
        "right_share": mean([c["right_share"] for c in cases]),
        "graphs_per_pushed_object_observed": mean([c["fragments_observed"] for c in with_obj]),
        "graphs_per_pushed_object_updated": mean([c["fragments_updated"] for c in with_obj]),
        "f_observed": mean([c["f_observed"] for c in cases]),
        "f_updated": mean([c["f_updated"] for c in cases]),
    }
