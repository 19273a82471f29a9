"""The default viewer layout stored in every log, so ``rerun out.rrd`` opens on useful views
instead of one view per entity: the Xtion image with the graph and the decision over it (tabs
for hypotheses, clusters/superpixels, ground truth, depth), the 3-D base frame, the time series
and the text log."""

from __future__ import annotations

import rerun.blueprint as rrb

IMAGE = "world/camera/xtion/image"


def _image_view(name: str, *keep: str) -> rrb.Spatial2DView:
    """A 2-D view of the Xtion image showing the colour image, ``keep`` layers and the graph."""
    layers = ["rgb", *keep, "graph/**", "action"]
    return rrb.Spatial2DView(origin=IMAGE, name=name, contents=[f"$origin/{layer}" for layer in layers])


def default_blueprint() -> rrb.Blueprint:
    """Layout: images | 3-D world | series and log; the time panel on the ``frame`` timeline."""
    images = rrb.Tabs(
        _image_view("hypotheses", "hypotheses"),
        _image_view("clusters", "clusters"),
        _image_view("superpixels", "superpixels"),
        _image_view("ground truth", "ground_truth"),
        rrb.Spatial2DView(origin=IMAGE, name="depth", contents=["$origin/depth"]),
        rrb.Spatial2DView(origin="world/camera/bumblebee/image", name="Bumblebee2"),
    )
    series = rrb.Tabs(
        rrb.TimeSeriesView(origin="plots/probabilities", name="action probabilities"),
        rrb.TimeSeriesView(origin="plots/reward", name="rewards"),
        rrb.TimeSeriesView(origin="plots/weights", name="weights"),
        rrb.TimeSeriesView(origin="plots", name="all series"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            images,
            rrb.Spatial3DView(origin="world", name="world (base frame)"),
            rrb.Vertical(series, rrb.TextLogView(origin="log", name="log"), row_shares=[3, 1]),
            column_shares=[2, 2, 1.5],
        ),
        rrb.TimePanel(timeline="frame"),
        collapse_panels=False,
    )
