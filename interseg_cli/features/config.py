"""``[features]`` table of the pipeline TOML: parameters of the five feature families."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from interseg_cli.config import canonical_hash
from interseg_cli.errors import ConfigError
from interseg_cli.features.layout import FeatureLayout
from interseg_cli.perception.config import PerceptionConfig

FPFH_BINS = 33
GRASP_POOLED = 34


class PatchMode(str, Enum):
    """Which pixels form the "image patch" of a vertex for colour, textons and entropy."""

    SUPERPIXEL = "superpixel"  # the vertex's own pixels (default)
    BBOX = "bbox"  # every cluster pixel inside the vertex bounding box


class ColourSource(str, Enum):
    """Which image the colour, texton and entropy blocks come from."""

    AUTO = "auto"  # the Bumblebee2 image when the view has it with a pose, else the Xtion's
    XTION = "xtion"  # always the Xtion image


class GraspYaw(str, Enum):
    """How the top-down gripper frame of the grasp template is oriented about the plane normal."""

    PRINCIPAL = "principal"  # x along the principal axis of the vertex points (rotation invariant)
    BASE = "base"  # x along the base frame x axis projected on the plane


@dataclass(frozen=True)
class FeatureConfig:
    """Feature parameters; lengths in metres, angles in bins. Validated on construction."""

    patch: PatchMode = PatchMode.SUPERPIXEL
    # colour source (paper VI: the Bumblebee2 RGB image); a patch covering fewer Bumblebee2
    # pixels than colour_min_pixels (out of its view, hidden from it) uses the Xtion image
    colour_camera: ColourSource = ColourSource.AUTO
    colour_min_pixels: int = 20
    # colour histogram (HSV): hue bins are centred on red, green, blue when hue_bins == 3
    hue_bins: int = 3
    sat_bins: int = 6
    # textons: Gabor bank (orientations x pyramid levels), codebook size
    texton_k: int = 24
    gabor_orientations: int = 6
    gabor_scales: int = 2
    gabor_ksize: int = 11
    gabor_sigma: float = 2.0
    gabor_lambda: float = 5.0
    gabor_gamma: float = 0.5
    # entropy: bins per RGB channel
    entropy_bins: int = 16
    # push template
    gripper_width: float = 0.08
    push_box_length: float = 0.10
    push_yaws: int = 8
    void_cell: float = 0.01
    void_search_radius: float = 0.15
    fpfh_voxel: float = 0.005
    fpfh_normal_radius: float = 0.015
    fpfh_radius: float = 0.03
    # grasp template (Herzog et al.: 30 x 30 cells over 0.15 m)
    grasp_cells: int = 30
    grasp_extent: float = 0.15
    grasp_yaw: GraspYaw = GraspYaw.PRINCIPAL
    table_tolerance: float = 0.01
    occlusion_margin: float = 0.01
    # extract-features: graphs after the action "in the same region" lie within this distance
    after_region_margin: float = 0.05

    def __post_init__(self) -> None:
        ints = (
            "hue_bins",
            "sat_bins",
            "texton_k",
            "gabor_orientations",
            "gabor_scales",
            "entropy_bins",
            "push_yaws",
            "grasp_cells",
            "colour_min_pixels",
        )
        for name in ints:
            if getattr(self, name) < 1:
                raise ConfigError(f"config key 'features.{name}': must be >= 1, got {getattr(self, name)}")
        if self.gabor_ksize < 3 or self.gabor_ksize % 2 == 0:
            raise ConfigError(
                f"config key 'features.gabor_ksize': must be odd and >= 3, got {self.gabor_ksize}"
            )
        if self.grasp_cells % 3:
            raise ConfigError(
                f"config key 'features.grasp_cells': must be a multiple of 3, got {self.grasp_cells}"
            )
        for name in (
            "gabor_sigma",
            "gabor_lambda",
            "gabor_gamma",
            "gripper_width",
            "push_box_length",
            "void_cell",
            "void_search_radius",
            "fpfh_voxel",
            "fpfh_normal_radius",
            "fpfh_radius",
            "grasp_extent",
            "table_tolerance",
        ):
            if getattr(self, name) <= 0:
                raise ConfigError(f"config key 'features.{name}': must be > 0, got {getattr(self, name)}")

    @property
    def layout(self) -> FeatureLayout:
        """The vector layout these parameters produce (112-d with the defaults)."""
        return FeatureLayout.from_sizes(
            [
                ("color_hist", self.hue_bins * self.sat_bins),
                ("textons", self.texton_k),
                ("entropy", 3),
                ("push_template", FPFH_BINS),
                ("grasp_template", GRASP_POOLED),
            ]
        )


def feature_config_hash(perception: PerceptionConfig, features: FeatureConfig) -> str:
    """Hash of the two tables a feature vector depends on: recorded in a features table and in
    the weights trained on it, compared where the weights are applied."""
    return canonical_hash({"perception": perception, "features": features})
