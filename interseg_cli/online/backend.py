"""The real perception behind the online loop: perceive, features, track -> match -> update.

Association of the queue's graphs with a new view (paper Sections V-B, VI-A): the graphs are
tracked through the frames of the motion (Farneback), matched one-to-one with the observed
vertices (Bhattacharyya, gated in 3-D), and updated (dynamic edges removed, separated graphs
split). Each updated graph inherits the queue key of the old graph most of its matched vertices
came from: the 3-D gate of matching is what restricts a new graph to the plausible queue graphs.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from interseg_cli.io.types import Observation
from interseg_cli.online.errors import OnlineError
from interseg_cli.online.loop import Association
from interseg_cli.online.reward import spectral_norm
from interseg_cli.perception.types import PerceivedScene, SceneGraph

if TYPE_CHECKING:
    from interseg_cli.features.action import HandGeometry
    from interseg_cli.features.config import FeatureConfig
    from interseg_cli.features.textons import TextonCodebook
    from interseg_cli.perception.config import PerceptionConfig


def adjacency_without(graph: SceneGraph, removed: np.ndarray) -> np.ndarray:
    """(V, V) adjacency of ``graph`` with the edges flagged in ``removed`` (E,) bool dropped:
    the acted graph's A_t+1 on its own vertex set, so the spectral-norm change measures the
    edges the action broke and not superpixel churn between views."""
    keep = graph.edges[~np.asarray(removed, dtype=bool)] if len(graph.edges) else graph.edges
    return SceneGraph(graph.cluster, graph.vertices, keep.reshape(-1, 2)).adjacency()


class PrefetchedTracking:
    """Tracking started on a worker thread by :meth:`PerceptionBackend.prefetch_tracking`:
    the queue keys it tracks, in order, and the pending Prediction. BLAS is held at one thread
    (a process-wide limit, so one limit spans both threads) until :meth:`close`."""

    def __init__(self, keys: list[int], future: Any, blas_limit: Any) -> None:
        self.keys = keys
        self._future = future
        self._limit: Any = blas_limit

    def result(self) -> Any:
        """The Prediction (waits for the worker; its exception is raised here)."""
        return self._future.result()

    def close(self) -> None:
        """Wait for the worker to finish (so nothing runs on after the step) and lift the BLAS
        limit; idempotent."""
        if self._limit is None:
            return
        try:
            self._future.exception()  # waits; an error is the consumer's to raise
        finally:
            limit, self._limit = self._limit, None
            limit.__exit__(None, None, None)


class PerceptionBackend:
    """``perceive`` / ``features`` / ``associate`` over interseg_cli.perception and features.

    ``overlap_tracking`` True: :meth:`prefetch_tracking` runs the tracking of an association on
    a worker thread while the loop perceives the new view (the two are independent; OpenCV and
    numpy release the GIL) and :meth:`associate` takes that result when it tracks the same
    graphs, so the association is the same either way. Off by default: on a loaded 2-core
    machine the two threads only share the same CPU and contend for the GIL (``make bench``
    compares both in one process)."""

    def __init__(
        self,
        perception_config: PerceptionConfig | None = None,
        feature_config: FeatureConfig | None = None,
        codebook: TextonCodebook | None = None,
        *,
        with_features: bool = True,
        hand: HandGeometry | None = None,
        overlap_tracking: bool = False,
    ) -> None:
        from interseg_cli.perception.config import PerceptionConfig

        self.pconfig = perception_config or PerceptionConfig()
        self.extractor = None
        if with_features:
            from interseg_cli.features.vector import FeatureExtractor

            self.extractor = FeatureExtractor(feature_config, codebook)
        self.last_timings: dict[str, float] = {}
        from interseg_cli.features.action import HandGeometry

        self.hand = hand or HandGeometry()
        self.last_colour_source: str | None = None  # of the last ``features`` call
        self.overlap_tracking = bool(overlap_tracking)
        self._worker: Any = None  # one-thread ThreadPoolExecutor, made on first prefetch

    @property
    def layout(self) -> list[dict[str, Any]] | None:
        """The feature layout (JSON form) weights must match, None without features."""
        if self.extractor is None:
            return None
        return self.extractor.layout.to_list()

    def perceive(self, obs: Observation) -> PerceivedScene:
        from interseg_cli.perception.pipeline import perceive

        return perceive(obs, self.pconfig)

    def features(self, scene: PerceivedScene, graph: SceneGraph, vertex: int) -> np.ndarray:
        """Features at a vertex; the colour source they used is kept in ``last_colour_source``
        (the Bumblebee2 image when the view has one, as in `extract-features`)."""
        from interseg_cli.perception.pipeline import one_blas_thread

        if self.extractor is None:
            raise OnlineError("this perception backend was built without features (with_features=False)")
        with one_blas_thread():  # tall-thin products over the cloud: threads only contend (same values)
            feats, self.last_colour_source = self.extractor.at_with_source(scene, graph, vertex)
        return feats

    @property
    def candidate_layout(self) -> list[dict[str, Any]] | None:
        """The layout of candidate feature vectors (vertex blocks + action block)."""
        if self.extractor is None:
            return None
        from interseg_cli.features.vector import candidate_layout

        return candidate_layout(self.extractor.config).to_list()

    def candidates(
        self,
        scene: PerceivedScene,
        locations: list[tuple[int, Any]],
        scene_queued: int,
        *,
        with_features: bool = True,
    ) -> tuple[list[Any], np.ndarray | None]:
        """Every (location, primitive) candidate with its reachability and, with
        ``with_features``, the (C, D) candidate features ``phi(s, l, a)``."""
        from interseg_cli.perception.pipeline import one_blas_thread

        with one_blas_thread():  # as in :meth:`features`
            return self._candidates(scene, locations, scene_queued, with_features=with_features)

    def _candidates(
        self,
        scene: PerceivedScene,
        locations: list[tuple[int, Any]],
        scene_queued: int,
        *,
        with_features: bool,
    ) -> tuple[list[Any], np.ndarray | None]:
        """:meth:`candidates` without the BLAS thread limit."""
        from interseg_cli.features.action import ObjectCloud, reachable
        from interseg_cli.io.types import PRIMITIVES
        from interseg_cli.online.candidates import Candidate

        cloud = (
            self.extractor.object_cloud(scene)
            if self.extractor is not None
            else ObjectCloud.from_scene(scene)
        )
        cands: list[Any] = []
        rows: list[np.ndarray] = []
        for key, loc in locations:
            centroid = loc.graph.vertices[loc.vertex].centroid
            for a, prim in enumerate(PRIMITIVES):
                ok, why = reachable(cloud, centroid, prim, self.hand)
                cands.append(Candidate(key, loc, a, ok, why))
            if with_features:
                if self.extractor is None:
                    raise OnlineError("this backend was built without features")
                rows.append(
                    self.extractor.candidate_features(
                        scene, loc, list(PRIMITIVES), scene_queued=scene_queued, hand=self.hand
                    )
                )
        phi = np.concatenate(rows).astype(np.float64) if rows else None
        return cands, phi

    def _track(
        self,
        scene: PerceivedScene,
        keyed: dict[int, SceneGraph],
        frames: list[Observation],
        after: Observation,
    ) -> Any:
        """The Prediction of ``keyed``'s graphs (in key order) through ``frames`` + ``after``."""
        from interseg_cli.perception.tracking import track

        old = replace(scene, graphs=[keyed[k] for k in keyed])
        views = list(frames) + [after]
        images = [np.asarray(f.rgb) for f in views]
        # per-frame depth: the hand passing over a vertex does not drag it along
        return track(old, images, self.pconfig, depths=[np.asarray(f.depth) for f in views])

    def prefetch_tracking(
        self,
        scene: PerceivedScene,
        keyed: dict[int, SceneGraph],
        frames: list[Observation],
        after: Observation,
    ) -> PrefetchedTracking | None:
        """Start tracking ``keyed`` through ``frames`` + ``after`` on the worker thread; pass
        the handle to :meth:`associate` (which uses it when its ``keyed`` has the same keys in
        the same order) and :meth:`PrefetchedTracking.close` it after. None (nothing started)
        unless ``overlap_tracking``."""
        from concurrent.futures import ThreadPoolExecutor

        from interseg_cli.perception.pipeline import one_blas_thread

        if not self.overlap_tracking:
            return None

        if self._worker is None:
            self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="interseg-track")
        limit = one_blas_thread()
        limit.__enter__()
        try:
            future = self._worker.submit(self._track, scene, dict(keyed), list(frames), after)
        except BaseException:
            limit.__exit__(None, None, None)
            raise
        return PrefetchedTracking(list(keyed), future, limit)

    def associate(
        self,
        scene: PerceivedScene,
        keyed: dict[int, SceneGraph],
        frames: list[Observation],
        after: Observation,
        observed: PerceivedScene,
        *,
        prefetched: PrefetchedTracking | None = None,
    ) -> Association:
        """Track (or take ``prefetched`` when it tracked the same graphs), match and update."""
        import time

        from interseg_cli.perception.matching import match, update_graphs

        keys = list(keyed)
        old = replace(scene, graphs=[keyed[k] for k in keys])
        t0 = time.perf_counter()
        if prefetched is not None and prefetched.keys == keys:
            pred = prefetched.result()
        else:
            pred = self._track(scene, keyed, frames, after)
        t1 = time.perf_counter()
        m = match(pred, observed, self.pconfig)
        updated = update_graphs(old, m, observed)
        t2 = time.perf_counter()
        # lineage: observed vertex -> the queue key of the old vertex matched to it
        by_obj = {id(observed.graphs[nk[0]].vertices[nk[1]]): keys[ok[0]] for ok, nk in m.matches}
        children: list[tuple[int, SceneGraph]] = []
        for g in updated:
            votes = [by_obj[id(v)] for v in g.vertices if id(v) in by_obj]
            if votes:
                vals, counts = np.unique(votes, return_counts=True)
                children.append((int(vals[np.argmax(counts)]), g))
            else:
                children.append((-1, g))
        changed = {keys[i]: bool(c) for i, c in enumerate(m.changed)}
        dynamic = {keys[i]: s for i, s in enumerate(m.dynamic)}
        norm_after = {
            keys[i]: spectral_norm(adjacency_without(keyed[keys[i]], dynamic[keys[i]]))
            for i in range(len(keys))
        }
        displacement = {k: np.full((len(keyed[k].vertices), 2), np.nan) for k in keys}
        observed_cluster = {k: np.full(len(keyed[k].vertices), -1, dtype=np.int64) for k in keys}
        for ok, nk in m.matches:
            observed_cluster[keys[ok[0]]][ok[1]] = nk[0]
        for (gi, vi), d in zip(pred.keys, np.asarray(pred.displacement).reshape(-1, 2)):
            displacement[keys[gi]][vi] = d
        n_dyn = int(sum(int(d.sum()) for d in m.dynamic))
        stats = {
            "tracked_vertices": len(pred.keys),
            "tracking_frames": len(frames) + 1,
            "median_displacement_px": float(np.median(np.linalg.norm(pred.displacement, axis=1)))
            if len(pred.displacement)
            else 0.0,
            "matched": len(m.matches),
            "appeared": len(m.appeared),
            "disappeared": len(m.disappeared),
            "mean_bhattacharyya": float(np.mean(m.distances)) if len(m.distances) else None,
            "dynamic_edges": n_dyn,
            "rigid_edges": int(sum(int((s == 0).sum()) for s in m.edge_state)),
            "observed_graphs": len(observed.graphs),
            "updated_graphs": len(updated),
            "track_ms": round((t1 - t0) * 1e3, 3),
            "match_ms": round((t2 - t1) * 1e3, 3),
        }
        return Association(
            children,
            stats,
            changed=changed,
            norm_after=norm_after,
            dynamic=dynamic,
            displacement=displacement,
            observed_cluster=observed_cluster,
        )
