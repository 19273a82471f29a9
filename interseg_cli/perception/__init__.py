"""interseg_cli.perception: RGB-D view -> support plane, clusters, superpixels, scene graphs;
tracking (Farneback) and matching (Bhattacharyya + Hungarian) across actions.

Names below load their module on first use (OpenCV / open3d / scipy stay out of ``--help``).
"""

from __future__ import annotations

from interseg_cli._lazy import lazy_exports

_EXPORTS = {
    "PerceptionConfig": "interseg_cli.perception.config",
    "perceive": "interseg_cli.perception.pipeline",
    "project_masks_to_camera": "interseg_cli.perception.pipeline",
    "object_hypotheses": "interseg_cli.perception.graph",
    "graph_stats": "interseg_cli.perception.graph",
    "load_rgbd_folder": "interseg_cli.perception.realrgbd",
    "track": "interseg_cli.perception.tracking",
    "Prediction": "interseg_cli.perception.tracking",
    "match": "interseg_cli.perception.matching",
    "GraphMatch": "interseg_cli.perception.matching",
    "update_graphs": "interseg_cli.perception.matching",
    "update_scene": "interseg_cli.perception.matching",
    "Plane": "interseg_cli.perception.types",
    "Vertex": "interseg_cli.perception.types",
    "SceneGraph": "interseg_cli.perception.types",
    "PerceivedScene": "interseg_cli.perception.types",
}

__getattr__, __all__ = lazy_exports("interseg_cli.perception", _EXPORTS)
