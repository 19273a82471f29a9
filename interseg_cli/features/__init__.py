"""Features (Section IV-A): the 112-d action feature vector at a scene-graph vertex.

One module per family (``color``, ``textons``, ``entropy``, ``push_template``, ``grasp_template``),
the vector ``layout`` (data stored with every artifact), ``vector`` (the assembled vector with a
per-scene cache) and ``job`` (the `interseg extract-features` batch job over recordings).
"""

from interseg_cli.features.config import FeatureConfig, GraspYaw, PatchMode
from interseg_cli.features.layout import DEFAULT_LAYOUT, Block, FeatureLayout

__all__ = ["DEFAULT_LAYOUT", "Block", "FeatureConfig", "FeatureLayout", "GraspYaw", "PatchMode"]
