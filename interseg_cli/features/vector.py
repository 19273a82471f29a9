"""The action feature vector at a scene-graph vertex: the five families concatenated (112-d).

:class:`FeatureExtractor` keeps the per-scene work (HSV, texton maps, the Bumblebee2 projection,
FPFH cloud, camera depth) of the last few scenes, so the online loop can ask for many vertices of
one view cheaply; :func:`compute_features` is the one-shot form. The colour, texton and entropy
blocks come from the Bumblebee2 image when the scene has one (paper Section VI), else from the
Xtion image; :meth:`FeatureExtractor.at_with_source` says which.
"""

from __future__ import annotations

import time
from collections import OrderedDict

import numpy as np

from interseg_cli.features._scene import SceneCache
from interseg_cli.features.action import (
    ACTION_BLOCK,
    ACTION_SIZE,
    HandGeometry,
    Location,
    ObjectCloud,
    action_block,
)
from interseg_cli.features.color import hs_histogram
from interseg_cli.features.config import FeatureConfig, PatchMode
from interseg_cli.features.entropy import channel_entropy
from interseg_cli.features.errors import FeatureError
from interseg_cli.features.grasp_template import grasp_template
from interseg_cli.features.layout import FeatureLayout
from interseg_cli.features.push_template import push_template
from interseg_cli.features.textons import TextonCodebook
from interseg_cli.perception.types import PerceivedScene, SceneGraph, Vertex


class FeatureExtractor:
    """Features at vertices of scenes, with a small LRU of per-scene caches.

    ``timings_ms`` accumulates the time spent per family (for the benchmark).
    """

    def __init__(
        self,
        config: FeatureConfig | None = None,
        codebook: TextonCodebook | None = None,
        *,
        max_scenes: int = 4,
    ) -> None:
        self.config = config or FeatureConfig()
        self.codebook = codebook or TextonCodebook.default()
        if self.codebook.k != self.config.texton_k:
            raise FeatureError(
                f"texton codebook {self.codebook.id} has k={self.codebook.k} but "
                f"features.texton_k is {self.config.texton_k}"
            )
        self.layout: FeatureLayout = self.config.layout
        self._caches: OrderedDict[int, SceneCache] = OrderedDict()
        self._max = max_scenes
        self.timings_ms: dict[str, float] = {b.name: 0.0 for b in self.layout}

    def cache_for(self, scene: PerceivedScene) -> SceneCache:
        """The per-scene cache (created on first use; scenes are compared by identity)."""
        key = id(scene)
        c = self._caches.get(key)
        if c is not None and c.scene is scene:
            self._caches.move_to_end(key)
            return c
        c = SceneCache(scene, self.config, self.codebook)
        self._caches[key] = c
        while len(self._caches) > self._max:
            self._caches.popitem(last=False)
        return c

    def patch(self, cache: SceneCache, vertex: Vertex) -> np.ndarray:
        """(M,) flat pixel indices of the vertex's image patch (see :class:`PatchMode`)."""
        px = np.asarray(vertex.pixels, dtype=np.int64)
        if self.config.patch is PatchMode.BBOX:
            x0, y0, x1, y1 = vertex.bbox
            lab = np.asarray(cache.scene.cluster_labels)[y0:y1, x0:x1]
            ys, xs = np.nonzero(lab >= 0)
            px = (ys + y0) * cache.w + (xs + x0)
        return px

    def vertex_features(self, scene: PerceivedScene, vertex: Vertex) -> np.ndarray:
        """(layout.total,) float32 features of one vertex of ``scene``."""
        return self.vertex_features_and_source(scene, vertex)[0]

    def vertex_features_and_source(self, scene: PerceivedScene, vertex: Vertex) -> tuple[np.ndarray, str]:
        """The features of one vertex and the image its colour, texton and entropy blocks came
        from (``"bumblebee"`` or ``"xtion"``, see :meth:`SceneCache.colour_patch`)."""
        cache = self.cache_for(scene)
        cfg = self.config
        px = self.patch(cache, vertex)
        if len(px) and (px.min() < 0 or px.max() >= cache.h * cache.w):
            raise FeatureError(f"vertex {vertex.id}: pixel indices outside the {cache.w}x{cache.h} image")
        parts: dict[str, np.ndarray] = {}
        t = time.perf_counter()
        view, vpx = cache.colour_patch(px)
        parts["color_hist"] = hs_histogram(view.hsv_at(vpx), hue_bins=cfg.hue_bins, sat_bins=cfg.sat_bins)
        t = self._tick("color_hist", t)
        parts["textons"] = self.codebook.histogram_of_labels(view.texton_labels_at(vpx))
        t = self._tick("textons", t)
        parts["entropy"] = channel_entropy(view.rgb_flat[vpx], bins=cfg.entropy_bins)
        t = self._tick("entropy", t)
        centroid = np.asarray(vertex.centroid, dtype=np.float64)
        if not np.isfinite(centroid).all():
            raise FeatureError(f"vertex {vertex.id}: centroid {centroid} is not finite")
        parts["push_template"] = push_template(cache, centroid)
        t = self._tick("push_template", t)
        parts["grasp_template"] = grasp_template(cache, px, centroid)
        self._tick("grasp_template", t)
        out = np.empty(self.layout.total, dtype=np.float32)
        for b in self.layout:
            out[b.slice] = parts[b.name]
        return out, view.source

    def at(self, scene: PerceivedScene, graph: SceneGraph, vertex_pos: int) -> np.ndarray:
        """(112,) float32 features at ``graph.vertices[vertex_pos]`` of ``scene``."""
        return self.at_with_source(scene, graph, vertex_pos)[0]

    def at_with_source(
        self, scene: PerceivedScene, graph: SceneGraph, vertex_pos: int
    ) -> tuple[np.ndarray, str]:
        """:meth:`at` and the colour source of the vector (``"bumblebee"`` or ``"xtion"``)."""
        if not 0 <= vertex_pos < len(graph.vertices):
            raise FeatureError(
                f"vertex position {vertex_pos} is outside graph of cluster {graph.cluster} "
                f"with {len(graph.vertices)} vertices"
            )
        return self.vertex_features_and_source(scene, graph.vertices[vertex_pos])

    def object_cloud(self, scene: PerceivedScene) -> ObjectCloud:
        """The scene's :class:`~interseg_cli.features.action.ObjectCloud` (once per scene)."""
        cache = self.cache_for(scene)
        if cache.object_cloud is None:
            cache.object_cloud = ObjectCloud.from_scene(scene)
        return cache.object_cloud

    def cached_vertex_features(self, scene: PerceivedScene, vertex: Vertex) -> np.ndarray:
        """:meth:`vertex_features`, computed once per (scene, vertex id)."""
        cache = self.cache_for(scene)
        key = int(vertex.id)
        if key not in cache.vertex_features:
            cache.vertex_features[key] = self.vertex_features(scene, vertex)
        return cache.vertex_features[key]

    def candidate_features(
        self,
        scene: PerceivedScene,
        loc: Location,
        primitives: list[str],
        *,
        scene_queued: int,
        hand: HandGeometry,
    ) -> np.ndarray:
        """(len(primitives), candidate_layout.total) float32: the location's vertex features
        followed by each primitive's action block (:func:`candidate_layout`)."""
        base = self.cached_vertex_features(scene, loc.graph.vertices[loc.vertex])
        cloud = self.object_cloud(scene)
        t = time.perf_counter()
        out = np.empty((len(primitives), self.layout.total + ACTION_SIZE), dtype=np.float32)
        out[:, : self.layout.total] = base
        for r, prim in enumerate(primitives):
            out[r, self.layout.total :] = action_block(cloud, loc, prim, scene_queued=scene_queued, hand=hand)
        self.timings_ms[ACTION_BLOCK] = (
            self.timings_ms.get(ACTION_BLOCK, 0.0) + (time.perf_counter() - t) * 1e3
        )
        return out

    def _tick(self, name: str, t0: float) -> float:
        t1 = time.perf_counter()
        self.timings_ms[name] += (t1 - t0) * 1e3
        return t1


def candidate_layout(config: FeatureConfig | None = None) -> FeatureLayout:
    """The layout of candidate feature vectors: the vertex layout plus the action block."""
    base = (config or FeatureConfig()).layout
    return FeatureLayout.from_sizes([(b.name, b.size) for b in base] + [(ACTION_BLOCK, ACTION_SIZE)])


def compute_features(
    scene: PerceivedScene,
    graph: SceneGraph,
    vertex_pos: int,
    *,
    codebook: TextonCodebook,
    config: FeatureConfig | None = None,
) -> np.ndarray:
    """(112,) float32 feature vector at one vertex (no cache kept between calls)."""
    return FeatureExtractor(config, codebook, max_scenes=1).at(scene, graph, vertex_pos)
