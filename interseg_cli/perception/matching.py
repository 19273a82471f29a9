"""Match the predicted graph with the newly observed one and update the graphs (Section V-B).

One-to-one assignment (Hungarian, scipy) on the Bhattacharyya distance ``-log sum sqrt(p q)`` of
appearance histograms plus a small 3-D distance term, gated by ``match_bhattacharyya_max`` and
``match_distance_max``; vertices left over are matched again where their matched graph
neighbours say they went (neighbour consensus) and then on appearance alone in a wider radius
(re-detection). An old edge is *dynamic* when its matched ends moved apart (their 3-D or
tracked 2-D separation changed: rigid motion preserves it; or different observed clusters); graphs with a dynamic edge changed, the rest are
rigid. ``update_graphs`` removes dynamic edges and splits graphs that separated.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.graph import graph_components
from interseg_cli.perception.tracking import Prediction
from interseg_cli.perception.types import PerceivedScene, SceneGraph

EDGE_RIGID, EDGE_DYNAMIC, EDGE_UNKNOWN = 0, 1, 2
"""Per old edge: both ends matched and moved together / moved apart / an end not matched."""

Key = tuple[int, int]  # (graph index, vertex position)


@dataclass
class GraphMatch:
    """Correspondence between the old (predicted) graphs and the observed graphs.

    ``matches``: list of ((old graph, old pos), (new graph, new pos)), one-to-one; ``merged``:
    old vertices left over by the one-to-one assignment whose best feasible partner is already
    taken (re-segmentation joined two superpixels: many-to-one); ``appeared``: observed
    vertices without a partner; ``disappeared``: old vertices with neither; ``edge_state[g]``
    (E_g,) int EDGE_* per edge of old graph g; ``changed[g]`` True when graph g lost an edge;
    ``distances``: Bhattacharyya distance of each match.
    """

    matches: list[tuple[Key, Key]]
    appeared: list[Key]
    disappeared: list[Key]
    edge_state: list[np.ndarray]
    changed: list[bool]
    distances: np.ndarray = field(default_factory=lambda: np.zeros(0))
    merged: list[tuple[Key, Key]] = field(default_factory=list)

    @property
    def mapping(self) -> dict[Key, Key]:
        """One-to-one matches, old key -> new key."""
        return dict(self.matches)

    @property
    def mapping_all(self) -> dict[Key, Key]:
        """Matches plus merged vertices, old key -> new key (what edges are judged on)."""
        return {**dict(self.merged), **dict(self.matches)}

    @property
    def dynamic(self) -> list[np.ndarray]:
        """Per old graph, (E,) bool: the edge was found dynamic."""
        return [s == EDGE_DYNAMIC for s in self.edge_state]

    @property
    def rigid(self) -> list[bool]:
        return [not c for c in self.changed]


def bhattacharyya(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """(N, M) Bhattacharyya distances ``-log sum_k sqrt(p_k q_k)`` between rows of (N, B) P and
    (M, B) Q (each row a normalised histogram); identical histograms give 0."""
    bc = np.sqrt(np.clip(P, 0, None)) @ np.sqrt(np.clip(Q, 0, None)).T
    return -np.log(np.clip(bc, 1e-12, None))


def match(
    prediction: Prediction, observed: PerceivedScene, config: PerceptionConfig | None = None
) -> GraphMatch:
    """One-to-one match of predicted vertices to observed vertices, then classify old edges."""
    from scipy.optimize import linear_sum_assignment

    cfg = config or PerceptionConfig()
    new_keys = [(gi, vi) for gi, g in enumerate(observed.graphs) for vi in range(len(g.vertices))]
    new_verts = [observed.graphs[gi].vertices[vi] for gi, vi in new_keys]
    n, m = len(prediction.keys), len(new_keys)
    matches: list[tuple[Key, Key]] = []
    merged: list[tuple[Key, Key]] = []
    recovered: set[Key] = set()  # matched in the re-detection pass: their tracked flow is wrong
    dists: list[float] = []
    if n and m:
        Q = np.stack([v.hist for v in new_verts])
        C = np.array([v.centroid for v in new_verts], dtype=np.float64)
        B = bhattacharyya(prediction.hists, Q)
        D = np.linalg.norm(prediction.centroids[:, None, :] - C[None, :, :], axis=2)
        ok = (B <= cfg.match_bhattacharyya_max) & (D <= cfg.match_distance_max)
        ok &= np.isfinite(D)
        cost = np.where(ok, B + cfg.match_distance_weight * np.nan_to_num(D), 1e6)
        rows, cols = linear_sum_assignment(cost)
        taken = np.zeros(n, dtype=bool)
        used = np.zeros(m, dtype=bool)
        for r, c in zip(rows, cols):
            if ok[r, c]:
                matches.append((prediction.keys[r], new_keys[c]))
                dists.append(float(B[r, c]))
                taken[r] = used[c] = True
        row_of = {k: i for i, k in enumerate(prediction.keys)}
        col_of = {k: i for i, k in enumerate(new_keys)}
        old_c = np.array(
            [prediction.scene.graphs[g].vertices[v].centroid for g, v in prediction.keys], dtype=np.float64
        ).reshape(n, 3)

        def consensus() -> None:
            """Vertices whose own flow failed (hand in front, a toppled face) move like their
            matched graph neighbours: predict them by the neighbours' median 3-D motion and
            match again among the leftovers, hop by hop."""
            nonlocal ok, cost
            for _ in range(cfg.match_consensus_hops):
                seen = {row_of[a_]: C[col_of[b_]] for a_, b_ in matches}
                guess = _neighbour_guess(prediction, row_of, taken, old_c, seen)
                rows_g = np.array(sorted(guess), dtype=np.int64)
                ci = np.flatnonzero(~used)
                if not len(rows_g) or not len(ci):
                    return
                Dg = np.linalg.norm(np.stack([guess[r] for r in rows_g])[:, None, :] - C[None, :, :], axis=2)
                D[rows_g] = np.minimum(D[rows_g], np.nan_to_num(Dg, nan=np.inf))
                ok = (B <= cfg.match_bhattacharyya_max) & (D <= cfg.match_distance_max) & np.isfinite(D)
                cost = np.where(ok, B + cfg.match_distance_weight * np.nan_to_num(D), 1e6)
                added = 0
                for r, c in zip(*linear_sum_assignment(cost[np.ix_(rows_g, ci)])):
                    if ok[rows_g[r], ci[c]]:
                        matches.append((prediction.keys[rows_g[r]], new_keys[ci[c]]))
                        recovered.add(prediction.keys[rows_g[r]])
                        dists.append(float(B[rows_g[r], ci[c]]))
                        taken[rows_g[r]] = used[ci[c]] = True
                        added += 1
                if not added:
                    return

        if cfg.match_neighbour_consensus:
            consensus()
        if cfg.match_recover_distance > 0 and (~taken).any() and (~used).any():
            # re-detection: vertices the tracker lost (toppled, occluded by the hand) are
            # matched among the leftovers on a stricter appearance gate and a wider 3-D one
            ri, ci = np.flatnonzero(~taken), np.flatnonzero(~used)
            sub_ok = (B[np.ix_(ri, ci)] <= cfg.match_recover_bhattacharyya) & (
                D[np.ix_(ri, ci)] <= cfg.match_recover_distance
            )
            sub = np.where(
                sub_ok, B[np.ix_(ri, ci)] + cfg.match_distance_weight * np.nan_to_num(D[np.ix_(ri, ci)]), 1e6
            )
            for r, c in zip(*linear_sum_assignment(sub)):
                if sub_ok[r, c]:
                    matches.append((prediction.keys[ri[r]], new_keys[ci[c]]))
                    recovered.add(prediction.keys[ri[r]])
                    dists.append(float(B[ri[r], ci[c]]))
                    taken[ri[r]] = used[ci[c]] = True
            if cfg.match_neighbour_consensus:
                consensus()
        if cfg.match_merged:
            for r in np.flatnonzero(~taken & ok.any(axis=1)):
                merged.append((prediction.keys[r], new_keys[int(np.argmin(cost[r]))]))
    matched_old = {a for a, _ in matches} | {a for a, _ in merged}
    matched_new = {b for _, b in matches}
    mapping = {**dict(merged), **dict(matches)}
    strict = dict(matches)
    old = prediction.scene
    disp = {k: prediction.displacement[i] for i, k in enumerate(prediction.keys)}
    w = old.superpixels.shape[1]
    centre2d = {
        (gi, vi): np.array([np.mean(v.pixels % w), np.mean(v.pixels // w)])
        for gi, g in enumerate(old.graphs)
        for vi, v in enumerate(g.vertices)
    }
    new_vertex = {k: v for k, v in zip(new_keys, new_verts)}
    new_adj = [_edge_set(g) for g in observed.graphs]
    edge_state: list[np.ndarray] = []
    changed: list[bool] = []
    for gi, g in enumerate(old.graphs):
        state = np.full(len(g.edges), EDGE_UNKNOWN, dtype=np.int8)
        for ei, (a, b) in enumerate(g.edges):
            ka, kb = (gi, int(a)), (gi, int(b))
            if ka not in mapping or kb not in mapping:
                continue
            na, nb = mapping[ka], mapping[kb]
            # rigid motion preserves distances: compare the ends' separation before and after
            # (3-D: observed centroids; 2-D: tracked image positions), so a rotating object
            # keeps its edges while two objects moving apart lose theirs
            sep0 = np.linalg.norm(g.vertices[a].centroid - g.vertices[b].centroid)
            sep1 = np.linalg.norm(new_vertex[na].centroid - new_vertex[nb].centroid)
            moved3 = abs(sep1 - sep0) if np.isfinite(sep0) and np.isfinite(sep1) else 0.0
            c2a, c2b = centre2d[ka], centre2d[kb]
            moved2 = abs(np.linalg.norm((c2a + disp[ka]) - (c2b + disp[kb])) - np.linalg.norm(c2a - c2b))
            # a merged end's observed centroid is that of a bigger superpixel: its 3-D motion
            # says nothing; two ends merged into one superpixel lie on one surface
            one_to_one = ka in strict and kb in strict
            if na == nb:
                state[ei] = EDGE_RIGID
                continue
            apart = (
                na[0] != nb[0]
                or (one_to_one and bool(moved3 > cfg.motion_threshold))
                or (ka not in recovered and kb not in recovered and bool(moved2 > cfg.motion_threshold_px))
                or (cfg.require_touching and (min(na[1], nb[1]), max(na[1], nb[1])) not in new_adj[na[0]])
            )
            state[ei] = EDGE_DYNAMIC if apart else EDGE_RIGID
        edge_state.append(state)
        changed.append(bool((state == EDGE_DYNAMIC).any()))
    return GraphMatch(
        matches=matches,
        appeared=[k for k in new_keys if k not in matched_new],
        disappeared=[k for k in prediction.keys if k not in matched_old],
        edge_state=edge_state,
        changed=changed,
        distances=np.asarray(dists),
        merged=merged,
    )


def _neighbour_guess(
    prediction: Prediction,
    row_of: dict[Key, int],
    taken: np.ndarray,
    old_c: np.ndarray,
    matched_c: dict[int, np.ndarray],
) -> dict[int, np.ndarray]:
    """Predicted centroid of each unmatched vertex that has matched graph neighbours: its old
    centroid plus the median of their observed 3-D motions (rows of ``prediction.keys``)."""
    out: dict[int, np.ndarray] = {}
    for gi, g in enumerate(prediction.scene.graphs):
        nbrs: dict[int, list[int]] = {}
        for a, b in g.edges:
            ra, rb = row_of[(gi, int(a))], row_of[(gi, int(b))]
            nbrs.setdefault(ra, []).append(rb)
            nbrs.setdefault(rb, []).append(ra)
        for r, ns in nbrs.items():
            if taken[r] or not np.isfinite(old_c[r]).all():
                continue
            motion = [matched_c[n] - old_c[n] for n in ns if n in matched_c and np.isfinite(old_c[n]).all()]
            if motion:
                out[r] = old_c[r] + np.median(np.stack(motion), axis=0)
    return out


def _edge_set(g: SceneGraph) -> set[tuple[int, int]]:
    return {(int(a), int(b)) for a, b in g.edges}


def update_graphs(
    old_scene: PerceivedScene, match_: GraphMatch, observed: PerceivedScene
) -> list[SceneGraph]:
    """The updated graphs G_{t+1} over the observed vertices.

    Edges: the old edges that were not dynamic (carried to their matched vertices), plus the
    observed edges touching a newly appeared vertex or joining two vertices of one old rigid
    body (an old component without dynamic edges); then one graph per connected component,
    so graphs that separated are split. Old knowledge wins over new contacts: two matched
    vertices of different old bodies are not connected now even if they touch.
    """
    new_keys = [(gi, vi) for gi, g in enumerate(observed.graphs) for vi in range(len(g.vertices))]
    index = {k: i for i, k in enumerate(new_keys)}
    mapping = match_.mapping_all
    appeared = set(match_.appeared)
    edges: set[tuple[int, int]] = set()
    for gi, g in enumerate(old_scene.graphs):
        for ei, (a, b) in enumerate(g.edges):
            if match_.edge_state[gi][ei] == EDGE_DYNAMIC:
                continue
            ka, kb = (gi, int(a)), (gi, int(b))
            if ka in mapping and kb in mapping:
                i, j = index[mapping[ka]], index[mapping[kb]]
                if i != j:
                    edges.add((min(i, j), max(i, j)))
    # the old rigid bodies: components of each old graph without its dynamic edges
    body: dict[Key, tuple[int, int]] = {}
    for gi, g in enumerate(old_scene.graphs):
        keep = match_.edge_state[gi] != EDGE_DYNAMIC if len(g.edges) else np.zeros(0, dtype=bool)
        comp = graph_components(replace(g, edges=g.edges[keep].reshape(-1, 2)))
        body.update({(gi, vi): (gi, int(c)) for vi, c in enumerate(comp)})
    bodies_of: dict[Key, set[tuple[int, int]]] = {}
    for ok, nk in mapping.items():
        bodies_of.setdefault(nk, set()).add(body[ok])
    for gi, g in enumerate(observed.graphs):
        for a, b in g.edges:
            ka, kb = (gi, int(a)), (gi, int(b))
            # a touching pair is joined when one end is new, or when both ends come from the
            # same old rigid body (re-segmentation changed which of its faces touch)
            if ka in appeared or kb in appeared or bodies_of.get(ka, set()) & bodies_of.get(kb, set()):
                i, j = index[ka], index[kb]
                edges.add((min(i, j), max(i, j)))
    verts = [observed.graphs[gi].vertices[vi] for gi, vi in new_keys]
    e = np.array(sorted(edges), dtype=np.int64).reshape(-1, 2)
    whole = SceneGraph(cluster=-1, vertices=verts, edges=e)
    comp = graph_components(whole)
    out: list[SceneGraph] = []
    for c in range(int(comp.max()) + 1 if len(comp) else 0):
        members = np.flatnonzero(comp == c)
        pos = -np.ones(len(verts), dtype=np.int64)
        pos[members] = np.arange(len(members))
        sel = (comp[e[:, 0]] == c) if len(e) else np.zeros(0, dtype=bool)
        ge = pos[e[sel]] if len(e) else np.zeros((0, 2), dtype=np.int64)
        vs = [verts[i] for i in members]
        clusters = np.array([v.cluster for v in vs])
        cluster = int(np.bincount(clusters[clusters >= 0]).argmax()) if (clusters >= 0).any() else -1
        out.append(SceneGraph(cluster=cluster, vertices=vs, edges=ge.reshape(-1, 2)))
    return out


def update_scene(old_scene: PerceivedScene, match_: GraphMatch, observed: PerceivedScene) -> PerceivedScene:
    """The observed scene carrying the updated graphs (its ``graph.object_hypotheses`` are the new
    object hypotheses)."""
    return replace(observed, graphs=update_graphs(old_scene, match_, observed))
