"""Known answers on synthetic frames for the rules that make perception hold on real frames:
the table's extent, the noise-scaled height threshold, thin objects by colour, depth
artefacts (smear, holes), stacked parts, the support plane among several, and the numpy
geometry against open3d."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from interseg_cli.io.depth_noise import axial_sigma
from interseg_cli.io.types import Observation
from interseg_cli.perception import synthetic as sy
from interseg_cli.perception.artefacts import flying_pixels
from interseg_cli.perception.clusters import (
    dbscan_from_pairs,
    dbscan_grid,
    dbscan_open3d,
    voxel_pairs,
)
from interseg_cli.perception.config import PerceptionConfig
from interseg_cli.perception.graph import object_hypotheses
from interseg_cli.perception.pipeline import perceive
from interseg_cli.perception.plane import (
    fit_support_plane,
    hashed_integers,
    height_threshold,
    noise_scale,
)
from interseg_cli.perception.table import table_region
from interseg_cli.perception.types import Plane

CFG = PerceptionConfig()


def _obs(boxes, *, table_half=(0.6, 0.45), depth_noise=0.001, seed=0, depth=None) -> Observation:
    info, T = sy.default_camera()
    rgb, d, inst = sy.render(
        boxes, info, T, np.random.default_rng(seed), depth_noise=depth_noise, table_half=table_half
    )
    return Observation(
        stamp_ns=0,
        rgb=rgb,
        depth=d if depth is None else depth(d, inst),
        camera_info=info,
        base_T_camera=T,
        instances=inst,
    )


def _share_found(scene, inst: np.ndarray, obj: int) -> float:
    """Share of object ``obj``'s pixels inside some cluster."""
    px = inst == obj
    return float((scene.cluster_labels[px] >= 0).mean())


def _clusters_on(scene, inst: np.ndarray, obj: int) -> set[int]:
    """Clusters holding at least 100 pixels of object ``obj``."""
    lab = scene.cluster_labels[inst == obj]
    ids, counts = np.unique(lab[lab >= 0], return_counts=True)
    return {int(i) for i, c in zip(ids, counts) if c >= 100}


def test_box_off_the_table_edge_is_rejected():
    # the table ends at x = 0.25 m; one box stands on it, one floats beyond its edge at the
    # table's height (a chair seat, a second table's top)
    on = sy.Box((0.05, 0.05), (0.07, 0.07, 0.08), 0.0, (200, 40, 40))
    off = sy.Box((0.36, 0.05), (0.07, 0.07, 0.08), 0.0, (40, 60, 200))
    obs = _obs([on, off], table_half=(0.25, 0.45))
    scene = perceive(obs, CFG)
    assert _share_found(scene, obs.instances, 1) > 0.9
    assert _share_found(scene, obs.instances, 2) == 0.0
    # without the table's extent the floating box is an object: the rule is what rejects it
    loose = perceive(obs, replace(CFG, hull_crop=False))
    assert _share_found(loose, obs.instances, 2) > 0.9


def test_a_1cm_slab_is_found_and_placed_on_the_table():
    slab = sy.Box((0.02, -0.02), (0.09, 0.05, 0.01), 0.4, (40, 90, 210))
    box = sy.Box((-0.15, 0.08), (0.06, 0.06, 0.09), 0.0, (200, 40, 40))
    obs = _obs([slab, box])
    scene = perceive(obs, CFG)
    assert _share_found(scene, obs.instances, 1) > 0.8
    (c,) = _clusters_on(scene, obs.instances, 1)
    assert c not in _clusters_on(scene, obs.instances, 2)  # its own object, not the box's
    g = next(g for g in scene.graphs if g.cluster == c)
    cent = np.median(np.array([v.centroid for v in g.vertices]), axis=0)
    assert np.linalg.norm(cent[:2] - np.array([0.02, -0.02])) < 0.02
    assert abs(cent[2]) < 0.012  # on the table


def test_a_lid_flatter_than_the_noise_is_found_by_colour_only():
    lid = sy.Box((0.0, 0.0), (0.08, 0.08, 0.002), 0.2, (30, 160, 60))
    obs = _obs([lid])
    assert _share_found(perceive(obs, replace(CFG, thin_objects=False)), obs.instances, 1) < 0.2
    scene = perceive(obs, CFG)
    assert _share_found(scene, obs.instances, 1) > 0.8
    lab = scene.cluster_labels[obs.instances == 1]
    assert len(np.unique(lab[lab >= 0])) == 1
    # its points are the feet of its pixels' rays on the plane: 0 m high
    h = scene.plane.signed_distance(scene.points[(obs.instances == 1) & (scene.cluster_labels >= 0)])
    assert np.nanmax(np.abs(h)) < 1e-3


def test_table_texture_and_noise_make_no_object():
    obs = _obs([])
    scene = perceive(obs, CFG)
    assert (scene.cluster_labels >= 0).sum() == 0


def _smear(width: int):
    """Depth with every jump > 3 cm between row neighbours replaced by a linear ramp over
    ``width`` pixels (the mixed returns of a real sensor)."""

    def apply(depth: np.ndarray, inst: np.ndarray) -> np.ndarray:
        d = depth.copy()
        for r in range(d.shape[0]):
            row = depth[r]
            jumps = np.flatnonzero(np.abs(np.diff(row)) > 0.03)
            for j in jumps:
                a, b = row[j], row[min(j + 1 + width, len(row) - 1)]
                if np.isfinite(a) and np.isfinite(b):
                    d[r, j + 1 : j + 1 + width] = np.linspace(a, b, width + 2)[1:-1]
        return d

    return apply


def test_a_smeared_edge_is_removed():
    # the red box stands 4 cm in front of the blue one (seen from the camera): apart, but the
    # smear across the occlusion edge chains them into one cluster
    front = sy.Box((0.0, -0.08), (0.08, 0.05, 0.06), 0.0, (200, 40, 40))
    back = sy.Box((0.02, 0.0), (0.10, 0.05, 0.12), 0.0, (40, 60, 200))
    obs = _obs([front, back], depth=_smear(6))
    # the smear really chains them without the artefact rule
    off = perceive(obs, replace(CFG, flying_radius=0))
    assert _clusters_on(off, obs.instances, 1) & _clusters_on(off, obs.instances, 2)
    scene = perceive(obs, CFG)
    a, b = _clusters_on(scene, obs.instances, 1), _clusters_on(scene, obs.instances, 2)
    assert a and b and not (a & b)
    assert object_hypotheses(scene).max() == 2


def test_flying_pixels_are_the_ramp_not_the_surfaces():
    z = np.full((40, 60), 1.0, dtype=np.float32)
    z[:, 30:] = 0.9  # a step edge: both sides are surfaces
    assert not flying_pixels(z, 570.0, CFG).any()
    ramp = z.copy()
    ramp[:, 27:33] = np.linspace(1.0, 0.9, 8)[1:-1]  # six interpolated pixels between them
    fly = flying_pixels(ramp, 570.0, CFG)
    assert fly[:, 28:32].all() and not fly[:, :25].any() and not fly[:, 35:].any()
    slope = 1.0 + 0.0015 * np.arange(60, dtype=np.float32)[None, :].repeat(40, 0)  # 40 deg surface
    assert not flying_pixels(slope, 570.0, CFG).any()


def test_depth_holes_inside_a_colour_segment_fill_the_mask_not_the_geometry():
    box = sy.Box((0.0, 0.0), (0.10, 0.08, 0.10), 0.0, (200, 40, 40))

    def holes(depth, inst):
        d = depth.copy()
        ys, xs = np.nonzero(inst == 1)
        cy, cx = int(np.median(ys)), int(np.median(xs))
        d[cy - 6 : cy + 6, cx - 6 : cx + 6] = np.nan  # a specular patch on its face
        return d

    obs = _obs([box], depth=holes)
    hole = np.isnan(obs.depth) & (obs.instances == 1)
    assert hole.sum() == 144
    scene = perceive(obs, CFG)
    filled = scene.cluster_labels[hole] >= 0
    # from every side a single superpixel reaches; where two of the face's superpixels meet
    # the pixels stay empty by design (filling never joins two pieces)
    assert filled.mean() > 0.5
    assert (scene.superpixels[hole][filled] >= 0).all()
    assert np.isnan(scene.points[hole]).all()  # the mask is filled, not the geometry


def test_depth_dropouts_beside_a_silhouette_stay_table():
    # the sensor drops readings on both sides of a depth edge: the table pixels in a 2-pixel
    # ring around the box have no depth, but they have the table's colour, so no mask takes them
    import cv2

    box = sy.Box((0.0, 0.0), (0.10, 0.08, 0.10), 0.0, (200, 40, 40))

    def around(inst):
        obj = (inst == 1).astype(np.uint8)
        return (cv2.dilate(obj, np.ones((5, 5), np.uint8)) > 0) & (obj == 0)

    def ring(depth, inst):
        d = depth.copy()
        d[around(inst)] = np.nan
        return d

    obs = _obs([box], depth=ring)
    dropped = around(obs.instances)
    assert dropped.sum() > 200 and np.isnan(obs.depth[dropped]).all()
    scene = perceive(obs, CFG)
    assert (scene.cluster_labels[dropped] >= 0).mean() < 0.03
    assert _share_found(scene, obs.instances, 1) > 0.9
    # without the colour test the ring is taken by the box's mask
    loose = perceive(obs, replace(CFG, smear_color_distance=0.0))
    assert (loose.cluster_labels[dropped] >= 0).mean() > 0.1


def test_stacked_parts_are_one_object():
    # a wide lid on a narrow stem, the stem hidden behind a gap of missing depth: two clusters
    # for DBSCAN, one stack on the table
    stem = sy.Box((0.0, 0.0), (0.03, 0.03, 0.06), 0.0, (60, 60, 200))
    top = sy.Box((0.0, 0.0), (0.10, 0.10, 0.02), 0.0, (60, 60, 200))
    info, T = sy.default_camera()
    rgb_s, d_s, i_s = sy.render([stem], info, T, np.random.default_rng(0))
    top_lifted = sy.Box(top.center, top.size, 0.0, top.color)
    rgb_t, d_t, i_t = sy.render([top_lifted], info, T, np.random.default_rng(0))
    # lift the top plate to rest on the stem: shift its depth by the ray length of 6 cm up
    lifted = np.where(i_t == 1, d_t, np.nan)
    R = T[:3, :3]
    scale = 0.06 / -R[2, 2]  # depth change of a point moved 6 cm up along the view axis
    lifted = lifted - scale
    depth = np.where(np.isfinite(lifted), lifted, d_s)
    gap = (i_s == 1) & ~np.isfinite(lifted)
    depth[gap] = np.nan  # the stem shows no depth
    inst = np.where(i_t == 1, 1, np.where(i_s == 1, 1, 0)).astype(np.uint16)
    rgb = np.where((i_t == 1)[..., None], rgb_t, rgb_s)
    obs = Observation(
        stamp_ns=0, rgb=rgb, depth=depth.astype(np.float32), camera_info=info, base_T_camera=T, instances=inst
    )
    scene = perceive(obs, CFG)
    lab = object_hypotheses(scene)
    ids = np.unique(lab[(inst == 1) & (lab > 0)])
    assert len(ids) == 1


def _plane_points(z: float, half: float, n: int, rng: np.random.Generator, x0: float = 0.0) -> np.ndarray:
    xy = rng.uniform(-half, half, size=(n, 2)) + np.array([x0, 0.0])
    return np.column_stack((xy, np.full(n, z) + rng.normal(0, 0.001, n)))


def test_the_table_is_the_plane_nearest_the_camera_or_the_largest():
    rng = np.random.default_rng(1)
    floor = _plane_points(-0.7, 1.5, 20000, rng)
    table = _plane_points(0.0, 0.4, 9000, rng)
    pts = np.concatenate((floor, table)).astype(np.float32).reshape(-1, 1, 3)
    valid = np.ones(pts.shape[:2], dtype=bool)
    T = np.eye(4)
    T[:3, 3] = (0.0, -0.6, 0.6)  # a camera above the table: base frame, z up
    near = fit_support_plane(pts, valid, T, CFG)
    assert abs(near.offset) < 0.005 and near.normal[2] > 0.99
    big = fit_support_plane(pts, valid, T, replace(CFG, table_plane="largest"))
    assert abs(big.offset - 0.7) < 0.005


def test_the_table_region_is_the_inlier_region_nearest_the_robot():
    rng = np.random.default_rng(2)
    near = _plane_points(0.0, 0.3, 20000, rng, x0=0.5)
    far = _plane_points(0.0, 0.3, 20000, rng, x0=1.5)  # a second table of the same height
    pts = np.concatenate((near, far)).astype(np.float32).reshape(-1, 1, 3)
    region = table_region(
        pts, np.ones(pts.shape[:2], bool), Plane(np.array([0.0, 0.0, 1.0]), 0.0), np.zeros(3), CFG
    )
    assert region is not None
    q = np.array([[0.5, 0.0, 0.05], [1.5, 0.0, 0.05], [0.5, 0.31, 0.05], [0.5, 0.36, 0.05]], np.float32)
    assert region.contains(q).tolist() == [
        True,
        False,
        True,
        False,
    ]  # 1 cm past its edge: within the 2 cm margin; 6 cm: not


def test_height_threshold_follows_the_axial_noise():
    z = np.array([0.6, 1.0, 2.0], dtype=np.float32)
    t = height_threshold(z, 1.0, CFG)
    assert t[0] == pytest.approx(CFG.min_height)
    assert t[2] == pytest.approx(CFG.height_noise_k * float(axial_sigma(np.float32(2.0))), rel=1e-5)
    assert np.all(np.diff(t) >= 0)
    # the noise scale is measured on the table: heights twice as noisy as the model -> ~2
    rng = np.random.default_rng(3)
    zz = rng.uniform(0.6, 1.4, 20000).astype(np.float32)
    h = (rng.normal(0, 1, 20000) * 2.0 * axial_sigma(zz)).astype(np.float32)
    on = np.abs(h) < 0.02
    assert noise_scale(h, zz, on) == pytest.approx(2.0, rel=0.1)
    assert noise_scale(h / 4, zz, on) == 1.0  # never below the model


def test_sim_noise_is_the_shared_axial_model():
    from interseg_cli.sim import sensors

    assert sensors.axial_sigma is axial_sigma
    z = np.float32(1.2)
    assert float(axial_sigma(z)) == pytest.approx(0.0012 + 0.0019 * 0.8**2, rel=1e-6)


def test_numpy_dbscan_agrees_with_open3d():
    pytest.importorskip("open3d")
    rng = np.random.default_rng(4)
    coords = np.unique(
        np.concatenate(
            [
                np.round(rng.normal(c, 4.0, (1500, 3))).astype(np.int64)
                for c in ((0, 0, 0), (30, 0, 0), (0, 40, 10))
            ]
            + [rng.integers(-20, 60, (300, 3))]
        ),
        axis=0,
    )
    ours = dbscan_from_pairs(len(coords), *voxel_pairs(coords, 2.5), 4)
    ref = dbscan_open3d((coords + 0.5).astype(np.float64), 2.5, 4)
    assert np.array_equal(ours < 0, ref < 0)
    ok = ours >= 0
    assert len(set(zip(ours[ok].tolist(), ref[ok].tolist()))) == len(set(ours[ok])) == len(set(ref[ok]))
    pts = rng.normal(0, 0.02, (2000, 3))
    a, b = dbscan_grid(pts, 0.01, 5), dbscan_open3d(pts, 0.01, 5)
    assert np.array_equal(a < 0, b < 0)


def test_hashed_integers_are_seeded_and_in_range():
    a = hashed_integers(7, 0, 1000, 37)
    assert np.array_equal(a, hashed_integers(7, 0, 1000, 37))
    assert not np.array_equal(a, hashed_integers(8, 0, 1000, 37))
    assert a.min() >= 0 and a.max() < 37 and len(np.unique(a)) == 37


def test_voxel_table_pairs_are_the_grid_and_its_pairs():
    """The one-table voxelisation gives the voxels and neighbour pairs of ``voxel_grid`` and
    ``voxel_pairs``, in the same order, and the clusters DBSCAN makes of them."""
    from interseg_cli.perception.clusters import connected_labels, voxel_grid, voxel_grid_pairs

    rng = np.random.default_rng(7)
    sparse = rng.normal(0, 1.0, (500, 3))  # a box of ~10^9 voxels for 500 points: no table
    assert voxel_grid_pairs(sparse, 0.006, 2.5) is None
    for scale in (0.01, 0.03, 0.06):
        pts = np.concatenate([rng.normal(c, scale, (3000, 3)) for c in ((0, 0, 1), (0.2, 0, 1))])
        inverse, coords = voxel_grid(pts, 0.006)
        i, j = voxel_pairs(coords, 2.5)
        table = voxel_grid_pairs(pts, 0.006, 2.5)
        assert table is not None
        assert np.array_equal(table[0], inverse) and table[1] == len(coords)
        assert np.array_equal(table[2], i) and np.array_equal(table[3], j)
        # components: the smallest member of each, as a plain union-find says
        parent = list(range(len(coords)))

        def find(x: int) -> int:
            while parent[x] != x:
                x = parent[x]
            return x

        for a, b in zip(i.tolist(), j.tolist()):
            ra, rb = find(a), find(b)
            parent[max(ra, rb)] = min(ra, rb)
        assert connected_labels(len(coords), i, j).tolist() == [find(x) for x in range(len(coords))]
