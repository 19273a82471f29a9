"""Known-answer tests per feature family (issue 5, "Done means")."""

import numpy as np
import pytest

from interseg_cli.features.color import color_histogram
from interseg_cli.features.config import FeatureConfig, GraspYaw
from interseg_cli.features.entropy import entropy_features
from interseg_cli.features.fpfh import mean_fpfh
from interseg_cli.features.grasp_template import OCCLUDED, SOLID, TABLE, heightmap, pool_heightmap
from interseg_cli.features.push_template import best_push_box
from interseg_cli.features.synthetic import Box, render
from interseg_cli.features.textons import TextonCodebook
from interseg_cli.features.vector import FeatureExtractor


def test_uniform_red_patch_fills_one_hue_bin():
    red = np.zeros((8, 8, 3), np.uint8)
    red[..., 0] = 255
    h = color_histogram(red)
    assert h.shape == (18,) and h.dtype == np.float32
    assert h[0 * 6 + 5] == pytest.approx(1.0) and h.sum() == pytest.approx(1.0)
    wrapped = np.zeros((8, 8, 3), np.uint8)
    wrapped[..., 0], wrapped[..., 2] = 255, 6  # hue 179 on OpenCV's scale: still red
    assert np.argmax(color_histogram(wrapped)) == 5
    green = np.zeros((8, 8, 3), np.uint8)
    green[..., 1] = 255
    assert np.argmax(color_histogram(green)) == 1 * 6 + 5
    grey = np.full((8, 8, 3), 128, np.uint8)
    assert color_histogram(grey)[0] == pytest.approx(1.0)  # saturation 0 -> first sat bin


def test_histogram_respects_mask():
    img = np.zeros((4, 4, 3), np.uint8)
    img[:, :2, 0] = 255  # left half red, right half black
    mask = np.zeros((4, 4), bool)
    mask[:, :2] = True
    assert color_histogram(img, mask)[5] == pytest.approx(1.0)
    assert color_histogram(img, np.flatnonzero(mask))[5] == pytest.approx(1.0)
    assert color_histogram(img, np.zeros((4, 4), bool)).sum() == 0.0


def test_entropy_constant_zero_and_two_valued_log2():
    const = np.full((10, 10, 3), 77, np.uint8)
    assert np.allclose(entropy_features(const), 0.0)
    two = np.zeros((10, 10, 3), np.uint8)
    two[:, :5] = 255
    assert np.allclose(entropy_features(two), np.log(2.0), atol=1e-6)
    mixed = two.copy()
    mixed[..., 1] = 9  # green constant
    e = entropy_features(mixed)
    assert e[1] == pytest.approx(0.0) and e[0] == pytest.approx(np.log(2.0))


def _stripes(period: int = 8, size: int = 64) -> np.ndarray:
    x = np.arange(size)
    row = np.where((x // (period // 2)) % 2 == 0, 230, 25).astype(np.uint8)
    img = np.tile(row[None, :, None], (size, 1, 3))
    return img


def test_oriented_stripes_differ_from_their_rotation():
    vertical = _stripes()
    horizontal = np.ascontiguousarray(np.rot90(vertical))
    inner = np.zeros(vertical.shape[:2], bool)
    inner[8:-8, 8:-8] = True  # away from the border
    book = TextonCodebook.default()
    hv, hh = book.histogram(vertical, inner), book.histogram(horizontal, inner)
    assert hv.sum() == pytest.approx(1.0) and hh.sum() == pytest.approx(1.0)
    assert np.abs(hv - hh).sum() > 1.0, (hv, hh)
    # a codebook fitted on both orientations puts their mass on disjoint codewords
    fitted = TextonCodebook.fit([vertical, horizontal], k=6, seed=3, masks=[inner, inner])
    fv, fh = fitted.histogram(vertical, inner), fitted.histogram(horizontal, inner)
    assert np.minimum(fv, fh).sum() < 0.1


def _plane(n=41, step=0.0025):
    g = (np.arange(n) - n // 2) * step
    x, y = np.meshgrid(g, g)
    return np.stack((x.ravel(), y.ravel(), np.zeros(x.size)), 1)


def _corner(n=21, step=0.0025):
    g = np.arange(n) * step
    a, b = np.meshgrid(g, g)
    a, b = a.ravel(), b.ravel()
    z = np.zeros_like(a)
    return np.concatenate([np.stack((a, b, z), 1), np.stack((a, z, b), 1), np.stack((z, a, b), 1)])


def test_fpfh_of_plane_differs_from_box_corner():
    cfg = FeatureConfig(fpfh_voxel=0.002)
    cam = np.array([0.2, 0.3, 0.5])
    fp, fc = mean_fpfh(_plane(), cam, cfg), mean_fpfh(_corner(), cam, cfg)
    assert fp.shape == (33,) and fp.dtype == np.float32
    assert fp.reshape(3, 11).sum(1) == pytest.approx([1, 1, 1], abs=1e-4)
    # a plane has all three pair angles 0: the centre bin of each sub-histogram
    assert fp[[5, 16, 27]].min() > 0.95
    assert fc[[5, 16, 27]].max() < 0.9
    assert np.abs(fp - fc).sum() > 0.5


def test_push_box_runs_along_the_strip_to_the_void():
    cfg = FeatureConfig()
    xs, ys = np.meshgrid(np.arange(-0.03, 0.0301, 0.005), np.arange(-0.1, 0.1001, 0.005))
    uv = np.stack((xs.ravel(), ys.ravel()), 1)
    box, mask = best_push_box(uv, cfg)
    assert box.yaw == pytest.approx(np.pi / 2)  # along +y (first of the two tied long sides)
    assert box.void[1] == pytest.approx(0.105, abs=0.006) and abs(box.void[0]) < 1e-9
    assert box.count == int(mask.sum()) > 0
    inside = uv[mask]
    assert inside[:, 1].min() >= 0.0 and np.abs(inside[:, 0]).max() <= cfg.gripper_width / 2


def _top_vertex(syn, box_index=0):
    """Position of the vertex on the box top nearest the box centre."""
    g = syn.scene.graphs[0]
    b = syn.boxes[box_index]
    c = np.array([v.centroid for v in g.vertices])
    top = np.abs(c[:, 2] - b.sz) < 0.003
    d = np.where(top, np.hypot(c[:, 0] - b.x, c[:, 1] - b.y), np.inf)
    return g, int(np.argmin(d))


@pytest.mark.parametrize("yaw", [GraspYaw.PRINCIPAL, GraspYaw.BASE])
def test_grasp_heightmap_reads_the_box_height(yaw):
    syn = render([Box(0.0, 0.0, 0.06, 0.05, 0.07, (200, 40, 40))], tile=8)
    g, pos = _top_vertex(syn)
    fx = FeatureExtractor(FeatureConfig(grasp_yaw=yaw))
    cache = fx.cache_for(syn.scene)
    v = g.vertices[pos]
    states, heights = heightmap(cache, v.pixels, v.centroid)
    assert states.shape == (30, 30) and states.min() >= 0
    centre = heights[13:17, 13:17]
    assert (states[13:17, 13:17] == SOLID).all()
    assert centre == pytest.approx(np.full((4, 4), 0.07), abs=0.004)
    assert (states == TABLE).sum() > 100  # the free table around the box
    assert (states == OCCLUDED).sum() > 10  # the table hidden behind the box
    pooled = pool_heightmap(states, heights)
    assert pooled.shape == (34,)
    assert pooled[31] == pytest.approx(0.07, abs=0.004) and pooled[32] == pytest.approx(0.07, abs=0.004)
    assert pooled[27:31].sum() == pytest.approx(1.0)


def test_grasp_heightmap_off_the_table_edge_is_empty():
    syn = render([Box(0.0, 0.47, 0.05, 0.05, 0.04, (40, 40, 200))], tile=8)
    g, pos = _top_vertex(syn)
    cache = FeatureExtractor().cache_for(syn.scene)
    v = g.vertices[pos]
    states, _ = heightmap(cache, v.pixels, v.centroid)
    from interseg_cli.features.grasp_template import EMPTY

    assert (states == EMPTY).sum() > 20  # beyond y = 0.5 the ray sees the floor
