"""interseg_cli.viz: Rerun logging (``rerun_log``, ``rrd``) and PNG plots (``plots``).

Submodules import rerun/matplotlib, so they are loaded on first use of a name below (keeps
``interseg --help`` fast).
"""

from __future__ import annotations

from interseg_cli._lazy import lazy_exports

_EXPORTS = {
    "RerunLog": "interseg_cli.viz.rerun_log",
    "verify_rrd": "interseg_cli.viz.rrd",
    "rrd_entity_paths": "interseg_cli.viz.rrd",
    "rrd_entity_timelines": "interseg_cli.viz.rrd",
    "rrd_column": "interseg_cli.viz.rrd",
    "rrd_differences": "interseg_cli.viz.rrd",
    "save_segmentation_overlay": "interseg_cli.viz.plots",
    "save_graph_overlay": "interseg_cli.viz.plots",
    "save_curves": "interseg_cli.viz.plots",
    "save_contact_sheet": "interseg_cli.viz.plots",
    "VizError": "interseg_cli.viz.errors",
}

__getattr__, __all__ = lazy_exports("interseg_cli.viz", _EXPORTS)
