"""The counterfactual diagnostic: every policy judged at identical states by simulation.

Drivers (a policy in its action space) run episodes on the given scenes; at every visited state
each candidate is tried on a copy of the physics and labelled (online.demonstrate). At each state
every policy's choice (or, for a stochastic policy, its expected choice) is read off the same
labelled candidates, so the policies are compared at identical states:

- ``candidates-greedy`` / ``candidates-sampled``: the candidate-space max-ent policy (its weights);
- ``ranker-greedy`` / ``ranker-sampled``: the Gibbs policy over the candidate ranker's scores;
- ``paper-greedy`` / ``paper-sampled``: the paper's max-ent policy at the top graph's max-degree
  vertex (vertex features only, the five primitives whether reachable or not);
- ``random-candidates``: uniform over the reachable candidates; ``random-paper``: uniform over
  the five primitives at the max-degree vertex; ``heuristic``: push away from the cluster centre
  there; ``always-<primitive>``: a constant primitive there;
- ``oracle``: a good reachable candidate when there is one; ``oracle-max-degree-vertex``: the best
  primitive at the max-degree vertex.

Per policy: the share of good actions, the share of actions on an object that touches another
(ground truth), and for scoring policies the within-state AUC of the scores against the labels
(mean over states with both a good and a bad candidate).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa

from interseg_cli.io.types import PRIMITIVES
from interseg_cli.learning.crossval import auc
from interseg_cli.learning.gibbs import softmax
from interseg_cli.learning.table import state_groups
from interseg_cli.learning.weights import Weights

if TYPE_CHECKING:
    from interseg_cli.learning.ranker import Ranker


def _scores(weights: Weights, X: np.ndarray, prim: np.ndarray) -> np.ndarray:
    rows = np.array([PRIMITIVES.index(p) for p in prim])
    z = weights.standardize(X)
    return np.einsum("cd,cd->c", z, np.asarray(weights.W)[rows]) + np.asarray(weights.b)[rows]


class _Tally:
    def __init__(self) -> None:
        self.good: list[float] = []
        self.touch: list[float] = []
        self.auc: list[float] = []

    def add(
        self, probs: np.ndarray, labels: np.ndarray, touching: np.ndarray, scores: np.ndarray | None = None
    ) -> None:
        self.good.append(float(probs @ labels))
        self.touch.append(float(probs @ touching))
        if scores is not None and 0 < labels.sum() < len(labels):
            self.auc.append(auc(labels, scores))

    def summary(self) -> dict[str, Any]:
        return {
            "states": len(self.good),
            "good_share": float(np.mean(self.good)) if self.good else None,
            "touching_share": float(np.mean(self.touch)) if self.touch else None,
            "within_state_auc": float(np.mean(self.auc)) if self.auc else None,
            "auc_states": len(self.auc),
        }


def _onehot(n: int, i: int) -> np.ndarray:
    p = np.zeros(n)
    p[i] = 1.0
    return p


def judge(
    table: pa.Table,
    *,
    candidate_weights: Weights | None = None,
    paper_weights: Weights | None = None,
    temperature: float = 1.0,
    ranker: Ranker | None = None,
) -> dict[str, Any]:
    """Per-policy good share / touching share / within-state AUC over the states of ``table``
    (candidate rows of online.demonstrate)."""
    from interseg_cli.learning.table import features_matrix

    X = features_matrix(table)
    prim = np.array(table.column("primitive").to_pylist(), dtype=object)
    label = np.array(table.column("label").to_pylist(), dtype=np.float64)
    reach = np.array(table.column("reachable").to_pylist(), dtype=bool)
    loc = np.array(table.column("location").to_pylist())
    touching = (np.array(table.column("target_degree_before").to_pylist()) > 0).astype(float)
    chosen = np.array(table.column("chosen").to_pylist(), dtype=bool)
    heur = (
        np.array(table.column("heuristic").to_pylist(), dtype=bool)
        if "heuristic" in table.column_names
        else np.zeros(len(prim), bool)
    )
    cand_s = _scores(candidate_weights, X, prim) if candidate_weights is not None else None
    rank_s = None
    if ranker is not None:
        rank_s = ranker.scores(X, np.array([PRIMITIVES.index(p) for p in prim], dtype=np.int64))
    paper_s = None
    if paper_weights is not None:
        paper_s = _scores(paper_weights, X[:, : paper_weights.dim], prim)
    tallies: dict[str, _Tally] = {}

    def tally(name: str) -> _Tally:
        return tallies.setdefault(name, _Tally())

    def scoring_policy(
        name: str, s: np.ndarray, allowed: np.ndarray, lab: np.ndarray, tch: np.ndarray
    ) -> None:
        """``<name>-greedy`` (with its within-state AUC among the reachable candidates) and
        ``<name>-sampled`` of scores ``s`` at one state."""
        n = len(s)
        greedy = tally(f"{name}-greedy")
        greedy.add(_onehot(n, int(allowed[int(np.argmax(s[allowed]))])), lab, tch)
        if 0 < lab[allowed].sum() < len(allowed):
            greedy.auc.append(auc(lab[allowed], s[allowed]))
        p = np.zeros(n)
        p[allowed] = softmax(s[allowed], temperature)
        tally(f"{name}-sampled").add(p, lab, tch)

    for idx in state_groups(table):
        lab, tch = label[idx], touching[idx]
        ok = reach[idx]
        allowed = np.flatnonzero(ok) if ok.any() else np.arange(len(idx))
        top = np.flatnonzero(loc[idx] == 0)
        n = len(idx)
        tally("driver").add(chosen[idx].astype(float), lab, tch)
        good_allowed = allowed[lab[allowed] == 1]
        best = good_allowed[0] if len(good_allowed) else allowed[0]
        tally("oracle").add(_onehot(n, int(best)), lab, tch)
        best_top = top[np.argmax(lab[top])]
        tally("oracle-max-degree-vertex").add(_onehot(n, int(best_top)), lab, tch)
        u = np.zeros(n)
        u[allowed] = 1.0 / len(allowed)
        tally("random-candidates").add(u, lab, tch)
        u = np.zeros(n)
        u[top] = 1.0 / len(top)
        tally("random-paper").add(u, lab, tch)
        for i in top:
            tally(f"always-{prim[idx][i]}").add(_onehot(n, int(i)), lab, tch)
        h = np.flatnonzero(heur[idx])
        if len(h):
            tally("heuristic").add(_onehot(n, int(h[0])), lab, tch)
        if cand_s is not None:
            s = cand_s[idx]
            scoring_policy("candidates", s, allowed, lab, tch)
            # the within-state AUC of the scores, all candidates (also the unreachable)
            t = tally("candidates-all-auc")
            if 0 < lab.sum() < n:
                t.auc.append(auc(lab, s))
        if rank_s is not None:
            scoring_policy("ranker", rank_s[idx], allowed, lab, tch)
        if paper_s is not None:
            s = paper_s[idx][top]
            g = top[int(np.argmax(s))]
            tally("paper-greedy").add(_onehot(n, int(g)), lab, tch)
            p = np.zeros(n)
            p[top] = softmax(s, temperature)
            tally("paper-sampled").add(p, lab, tch)
            if 0 < lab[top].sum() < len(top):
                tally("paper-greedy").auc.append(auc(lab[top], s))
    out = {k: v.summary() for k, v in sorted(tallies.items())}
    out.pop("candidates-all-auc", None)
    if "candidates-all-auc" in tallies:
        a = tallies["candidates-all-auc"].auc
        out.setdefault("candidates-greedy", {})["within_state_auc_all_candidates"] = (
            float(np.mean(a)) if a else None
        )
    consts = {k: v["good_share"] for k, v in out.items() if k.startswith("always-")}
    if consts:
        best_c = max(consts, key=lambda k: consts[k] or 0.0)
        out["best-constant"] = {"policy": best_c, **out[best_c]}
    return out
