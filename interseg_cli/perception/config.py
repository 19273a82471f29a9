"""PerceptionConfig: every parameter of plane, clusters, superpixels, graph, tracking, matching.

Loaded from the ``[perception]`` table of a pipeline TOML (``jobs.pipeline.load_pipeline``); values are
validated in ``__post_init__`` with messages naming the TOML key.
"""

from __future__ import annotations

from dataclasses import dataclass

from interseg_cli.errors import ConfigError


@dataclass(frozen=True)
class PerceptionConfig:
    """Parameters of static perception (Sections V-A, VI-A) and data association (Section V-B).

    Distances are metres, angles degrees, sizes pixels of the full-resolution Xtion image.
    """

    # --- support plane (RANSAC, open3d) ---
    ransac_distance: float = 0.012  # inlier band of the RANSAC plane
    ransac_iterations: int = 200
    ransac_seed: int = 0
    ransac_max_points: int = 5000  # RANSAC runs on a random subsample of this many points
    plane_refit_distance: float = 0.008  # least-squares refit on points this close to the plane
    plane_max_planes: int = 3  # planes tried when looking for one whose normal is the base z axis
    plane_up_max_angle: float = 20.0  # with TF: the table normal is within this of base +z
    plane_min_support: float = 0.3  # a candidate plane needs this share of the biggest's inliers
    table_plane: str = "nearest"  # the table: "nearest" plane to the camera or the "largest"
    # --- the table's extent on its plane (perception/table.py) ---
    hull_crop: bool = True  # keep only points whose foot lies on the table region
    table_cell: float = 0.01  # grid cell of the table region on the plane
    table_close: float = 0.03  # gaps in the plane inliers up to this wide are closed
    table_min_share: float = 0.2  # an inlier region needs this share of the largest's area
    table_margin: float = 0.02  # the table region's convex hull grown by this
    table_inset: float = 0.04  # half a cluster's footprint must lie this far inside the hull
    stack_overlap: float = 0.5  # clusters sharing this much footprint are one stack (0 = off)
    # --- object candidates: height above the plane against the sensor noise ---
    min_height: float = 0.012  # object points are at least this far above the plane ...
    height_noise_k: float = 3.0  # ... and this many axial noise sigmas at their range
    max_height: float = 0.5  # ... and at most this far (drops walls, people)
    max_range: float = 3.0  # depth beyond this is ignored (metres, along the optical axis)
    # --- depth artefacts (perception/artefacts.py) ---
    flying_radius: int = 3  # window radius (pixels) of the flying-pixel test (0 = off)
    flying_angle: float = 75.0  # a ramp steeper than a surface at this angle to the ray, both ways
    fill_share: float = 0.5  # depth holes join a cluster when their colour segment is this much in it
    smear_color_distance: float = 3.0  # candidates this close to the table colour are smear (0 = off)
    # --- thin objects by colour on the table (perception/thin.py) ---
    thin_objects: bool = True
    thin_scale: float = 0.5  # the colour test runs on the image resized by this factor
    thin_color_distance: float = 5.0  # Mahalanobis distance (RGB) from the table colour model
    thin_min_solidity: float = 0.75  # blob area / convex hull area
    thin_min_width: float = 0.008  # blob's short side on the table, metres
    thin_max_length: float = 0.3  # blob's long side on the table, metres
    thin_max_height: float = 0.03  # pixels measured higher than this are not thin
    thin_exclusion_px: int = 6  # pixels this close to a cluster are not searched
    thin_min_depth_share: float = 0.5  # share of a blob's pixels with depth near the plane
    # --- Euclidean clusters (DBSCAN, open3d, on a voxel grid) ---
    voxel_size: float = 0.006
    dbscan_eps: float = 0.015
    dbscan_min_points: int = 4
    min_cluster_points: int = 200  # clusters with fewer pixels are dropped (a 4x3 cm face at 1.1 m is ~250)
    geometry_backend: str = "numpy"  # RANSAC plane + DBSCAN: "numpy" (no open3d start-up) or "open3d"
    # --- superpixels (Felzenszwalb, OpenCV contrib ximgproc) ---
    felzenszwalb_sigma: float = 0.8
    felzenszwalb_k: float = 100.0
    felzenszwalb_min_size: int = 40
    superpixel_per_cluster: bool = True  # segment each cluster's box, not the union box
    superpixel_scale: float = 0.5  # run the segmentation on the image resized by this factor
    min_superpixel_pixels: int = 120  # smaller segments are merged into a touching neighbour
    # --- scene graph ---
    touch_pixels: int = 2  # superpixels touch when within this many pixels in the image
    adjacency_distance: float = 0.02  # ... and their touching pixels are this close in 3-D
    min_touching_pairs: int = 3  # number of close touching pixel pairs that make an edge
    hist_hue_bins: int = 16  # appearance histogram for matching: hue x saturation bins
    hist_sat_bins: int = 4
    # --- tracking (Farneback optical flow, OpenCV) ---
    flow_scale: float = 0.5  # flow computed on images resized by this factor
    farneback_pyr_scale: float = 0.5
    farneback_levels: int = 3
    farneback_winsize: int = 9
    farneback_iterations: int = 3
    farneback_poly_n: int = 5
    farneback_poly_sigma: float = 1.2
    flow_warm_start: bool = True  # start each frame's flow from the previous one
    flow_roi_pad: int = 128  # flow only on the vertices' box padded by this (px; 0 = whole image)
    occlusion_margin: float = 0.03  # a pixel this much nearer than its vertex is occluded
    min_visible_share: float = 0.3  # vertices less visible than this hold still for a frame
    # --- matching (Hungarian on Bhattacharyya, gated in 3-D) ---
    match_bhattacharyya_max: float = 0.6
    match_distance_max: float = 0.10
    match_distance_weight: float = 2.0  # cost += weight * 3-D distance (metres): breaks ties
    match_recover_distance: float = 0.25  # second pass for lost vertices (0 = off) ...
    match_recover_bhattacharyya: float = 0.3  # ... on this stricter appearance gate
    match_neighbour_consensus: bool = True  # lost vertices move like their matched neighbours
    match_consensus_hops: int = 2  # ... passes, so motion spreads this many graph hops
    match_merged: bool = True  # leftover old vertices join their best, already taken partner
    motion_threshold: float = 0.03  # ends whose 3-D separation changes by more: dynamic edge
    motion_threshold_px: float = 10.0  # ... or whose tracked 2-D separation changes by more px
    require_touching: bool = False  # also call an edge dynamic when the matched ends stop touching

    def __post_init__(self) -> None:
        positive = (
            "ransac_distance",
            "plane_refit_distance",
            "voxel_size",
            "dbscan_eps",
            "felzenszwalb_sigma",
            "felzenszwalb_k",
            "adjacency_distance",
            "max_height",
            "max_range",
            "match_distance_max",
            "motion_threshold",
            "motion_threshold_px",
            "table_cell",
            "table_close",
            "flying_angle",
            "thin_color_distance",
            "thin_max_length",
            "thin_max_height",
        )
        for key in positive:
            if not getattr(self, key) > 0:
                raise ConfigError(f"config key 'perception.{key}': must be > 0, got {getattr(self, key)!r}")
        at_least_one = (
            "ransac_iterations",
            "ransac_max_points",
            "plane_max_planes",
            "dbscan_min_points",
            "min_cluster_points",
            "felzenszwalb_min_size",
            "min_superpixel_pixels",
            "touch_pixels",
            "min_touching_pairs",
            "hist_hue_bins",
            "hist_sat_bins",
            "farneback_levels",
            "farneback_winsize",
            "farneback_iterations",
            "farneback_poly_n",
            "match_consensus_hops",
        )
        for key in at_least_one:
            if getattr(self, key) < 1:
                raise ConfigError(f"config key 'perception.{key}': must be >= 1, got {getattr(self, key)!r}")
        for key in (
            "superpixel_scale",
            "flow_scale",
            "thin_scale",
            "table_min_share",
            "fill_share",
            "thin_min_solidity",
            "thin_min_depth_share",
        ):
            if not 0 < getattr(self, key) <= 1:
                raise ConfigError(
                    f"config key 'perception.{key}': must be in (0, 1], got {getattr(self, key)!r}"
                )
        if not 0 < self.farneback_pyr_scale < 1:
            raise ConfigError(
                f"config key 'perception.farneback_pyr_scale': must be in (0, 1), got {self.farneback_pyr_scale!r}"
            )
        if not 0 < self.plane_up_max_angle < 90:
            raise ConfigError(
                f"config key 'perception.plane_up_max_angle': must be in (0, 90), got {self.plane_up_max_angle!r}"
            )
        if self.min_height < 0 or self.min_height >= self.max_height:
            raise ConfigError("config key 'perception.min_height': must be >= 0 and below max_height")
        if not 0 < self.match_bhattacharyya_max:
            raise ConfigError("config key 'perception.match_bhattacharyya_max': must be > 0")
        if not 0 < self.min_visible_share <= 1:
            raise ConfigError(
                f"config key 'perception.min_visible_share': must be in (0, 1], got {self.min_visible_share!r}"
            )
        if not self.occlusion_margin > 0:
            raise ConfigError(
                f"config key 'perception.occlusion_margin': must be > 0, got {self.occlusion_margin!r}"
            )
        if not 0 < self.plane_min_support <= 1:
            raise ConfigError(
                f"config key 'perception.plane_min_support': must be in (0, 1], got {self.plane_min_support!r}"
            )
        if self.match_recover_distance < 0 or self.match_recover_bhattacharyya < 0:
            raise ConfigError(
                "config keys 'perception.match_recover_distance' / 'match_recover_bhattacharyya': must be >= 0"
            )
        if self.flow_roi_pad < 0:
            raise ConfigError(
                f"config key 'perception.flow_roi_pad': must be >= 0, got {self.flow_roi_pad!r}"
            )
        if self.table_plane not in ("nearest", "largest"):
            raise ConfigError(
                f"config key 'perception.table_plane': must be 'nearest' or 'largest', got {self.table_plane!r}"
            )
        if not 0 < self.flying_angle < 90:
            raise ConfigError(
                f"config key 'perception.flying_angle': must be in (0, 90), got {self.flying_angle!r}"
            )
        for key in (
            "stack_overlap",
            "table_inset",
            "smear_color_distance",
            "table_margin",
            "height_noise_k",
            "flying_radius",
            "thin_min_width",
            "thin_exclusion_px",
        ):
            if getattr(self, key) < 0:
                raise ConfigError(f"config key 'perception.{key}': must be >= 0, got {getattr(self, key)!r}")
        if self.geometry_backend not in ("numpy", "open3d"):
            raise ConfigError(
                f"config key 'perception.geometry_backend': must be 'numpy' or 'open3d', got {self.geometry_backend!r}"
            )
        if self.match_distance_weight < 0:
            raise ConfigError("config key 'perception.match_distance_weight': must be >= 0")
