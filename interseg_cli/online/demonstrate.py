"""Counterfactual demonstrations, the online side: the simulator oracle the loop asks before a
choice, and the observer turning every visited state's candidates into rows.

One row per candidate (its features ``phi(s, l, a)``, the label, the measured effect, whether the
driving policy chose it), so a learner sees what was *not* done as well as what was. Rows are the
labelled-table format of ``interseg train-maxent``; the episodes themselves are run by
:mod:`interseg_cli.jobs.demonstrate`.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa

from interseg_cli.io.types import Observation
from interseg_cli.online.candidates import Candidate
from interseg_cli.online.loop import Decision, Oracle, Outcome
from interseg_cli.perception.types import PerceivedScene

if TYPE_CHECKING:
    from interseg_cli.robot.counterfactual import Effect
    from interseg_cli.robot.sim_robot import SimRobot

LABEL_SOURCE = "counterfactual"
EFFECT_COLUMNS = (
    "target_object",
    "pairs_before",
    "pairs_after",
    "target_degree_before",
    "target_degree_after",
    "removed",
    "fallen",
    "moved_m",
    "success",
)


def candidate_oracle(robot: SimRobot) -> Oracle:
    """The loop's oracle over a SimRobot: ``oracle(observation, candidates) -> [Effect]``; the
    target object of a location is the ground-truth instance under most of its vertex."""
    from interseg_cli.online.sources import target_object
    from interseg_cli.robot.counterfactual import CounterfactualLabeller

    labeller = CounterfactualLabeller(robot)

    def oracle(obs: Observation, candidates: list[Candidate]) -> list[Effect]:
        objs: dict[int, int] = {}
        actions = []
        for c in candidates:
            key = id(c.location)
            if key not in objs:
                vertex = c.location.graph.vertices[c.location.vertex]
                objs[key] = target_object(obs, np.asarray(vertex.pixels))
            actions.append((c.primitive, c.target, objs[key]))
        return labeller.try_actions(actions)

    return oracle


class CandidateRows:
    """Loop observer turning every step's candidates (with features and effects) into rows."""

    def __init__(
        self, *, recording: str, episode: int, scene_seed: int, driver: str, round_: int = 0
    ) -> None:
        self.meta = {
            "recording": recording,
            "episode": int(episode),
            "scene_seed": int(scene_seed),
            "driver": driver,
            "round": int(round_),
        }
        self.rows: list[dict[str, Any]] = []

    def on_view(self, step: int, obs: Observation, scene: PerceivedScene) -> None:
        return None

    def on_step(
        self,
        record: dict[str, Any],
        decision: Decision,
        outcome: Outcome,
        before: PerceivedScene,
        dynamic: dict[int, np.ndarray],
    ) -> None:
        cands, phi, eff = decision.candidates, decision.candidate_features, decision.effects
        if cands is None or phi is None or eff is None:
            return
        probs = decision.candidate_probabilities
        from interseg_cli.online.choosers import push_away

        first = cands[0].location
        heuristic = push_away(first.graph, first.vertex)
        loc_index: dict[int, int] = {}
        for i, (c, e) in enumerate(zip(cands, eff)):
            li = loc_index.setdefault(id(c.location), len(loc_index))
            t = c.target
            row = {
                **self.meta,
                "step": int(decision.step),
                "primitive": c.primitive,
                "features": phi[i].astype(np.float32),
                "label": int(e.label),
                "label_source": LABEL_SOURCE,
                "candidate": i,
                "location": li,
                "graph_key": int(c.key),
                "vertex_id": int(c.location.graph.vertices[c.location.vertex].id),
                "queued": bool(c.location.queued),
                "reachable": bool(c.reachable),
                "reason": c.reason,
                "chosen": i == decision.chosen,
                "heuristic": c.location is first and c.action == heuristic,
                "probability": float(probs[i]) if probs is not None else float("nan"),
                "target_x": float(t[0]),
                "target_y": float(t[1]),
                "target_z": float(t[2]),
                "message": e.message,
            }
            for k in EFFECT_COLUMNS:
                row[k] = getattr(e, k)
            self.rows.append(row)


def rows_table(
    rows: list[dict[str, Any]], layout: list[dict[str, Any]], provenance: dict[str, Any] | None = None
) -> pa.Table:
    """Arrow table of candidate rows with the feature layout in the schema metadata."""
    dim = sum(int(b["size"]) for b in layout)
    cols: dict[str, Any] = {}
    names = (
        list(rows[0])
        if rows
        else ["recording", "episode", "step", "primitive", "features", "label", "label_source"]
    )
    for name in names:
        vals = [r[name] for r in rows]
        if name == "features":
            flat = (
                np.concatenate([np.asarray(v, dtype=np.float32) for v in vals])
                if vals
                else np.zeros(0, np.float32)
            )
            cols[name] = pa.FixedSizeListArray.from_arrays(pa.array(flat, pa.float32()), dim)
        elif name == "label":
            cols[name] = pa.array(vals, pa.int8())
        else:
            cols[name] = pa.array(vals)
    table = pa.table(cols)
    meta = {
        b"interseg.feature_layout": json.dumps(layout).encode(),
        b"interseg.label_history": json.dumps([LABEL_SOURCE]).encode(),
    }
    if provenance:
        meta[b"interseg.provenance"] = json.dumps(provenance).encode()
    return table.replace_schema_metadata(meta)


__all__ = ["EFFECT_COLUMNS", "LABEL_SOURCE", "CandidateRows", "candidate_oracle", "rows_table"]
