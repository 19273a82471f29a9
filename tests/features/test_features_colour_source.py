"""Colour blocks from the Bumblebee2 image: the projected patches land on the right object (the
simulator's Bumblebee2 ground truth), the source is recorded, the Xtion serves without the stream."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from interseg_cli.features.config import ColourSource, FeatureConfig
from interseg_cli.features.job import JobSettings, extract_recording
from interseg_cli.features.textons import TextonCodebook
from interseg_cli.features.vector import FeatureExtractor
from interseg_cli.perception.pipeline import perceive


def _majority(ids: np.ndarray) -> tuple[int, float]:
    ids = ids[ids > 0].astype(np.int64)
    if not len(ids):
        return 0, 0.0
    counts = np.bincount(ids)
    return int(counts.argmax()), float(counts.max() / len(ids))


@pytest.fixture(scope="module")
def sim_view():
    from interseg_cli.robot.sim_robot import SimRobot

    with SimRobot(3) as robot:
        obs = robot.observe()
        truth = robot.cameras().render_bumblebee_instances(robot.scene.data, visible=robot.present)
    return obs, perceive(obs), truth


def test_projected_patches_land_on_the_object_they_show_in_the_xtion(sim_view):
    obs, scene, truth = sim_view
    assert scene.colour_camera is not None and scene.colour_camera.rgb.shape == (768, 1024, 3)
    fx = FeatureExtractor()
    cache = fx.cache_for(scene)
    xtion_ids = np.asarray(obs.instances).reshape(-1)
    bb_ids = truth.reshape(-1)
    checked, same, shares = 0, 0, []
    for g in scene.graphs:
        for v in g.vertices:
            obj, purity = _majority(xtion_ids[v.pixels])
            if obj == 0 or purity < 0.9:  # a superpixel straddling objects has no single answer
                continue
            view, px = cache.colour_patch(np.asarray(v.pixels))
            if view.source != "bumblebee":
                continue
            checked += 1
            hit, _ = _majority(bb_ids[px])
            same += hit == obj
            shares.append(float((bb_ids[px] == obj).mean()))
    assert checked >= 8  # seed 3: 11 vertices, one straddles two objects
    assert same / checked >= 0.9
    # the projected pixels of a vertex lie on its object, a few on the silhouette rim aside
    # (measured on seeds 0, 1, 3: mean share 0.97-0.99, lowest vertex 0.93)
    assert np.median(shares) >= 0.95 and np.mean(shares) >= 0.9


def test_the_source_is_bumblebee_with_the_stream_and_xtion_without(sim_view):
    obs, scene, _ = sim_view
    g = max(scene.graphs, key=lambda g: len(g.vertices))
    pos = g.max_degree_vertex()
    with_bb, src = FeatureExtractor().at_with_source(scene, g, pos)
    assert src == "bumblebee"
    plain = perceive(replace(obs, bumblebee=None, bumblebee_info=None, base_T_bumblebee=None))
    assert plain.colour_camera is None
    g2 = max(plain.graphs, key=lambda g: len(g.vertices))
    xt, src2 = FeatureExtractor().at_with_source(plain, g2, g2.max_degree_vertex())
    assert src2 == "xtion"
    # the geometric blocks do not depend on the colour source; the colour ones do
    layout = FeatureConfig().layout

    def cols(*names: str) -> np.ndarray:
        return np.concatenate([np.arange(layout.total)[layout.block(n).slice] for n in names])

    colour = cols("color_hist", "textons", "entropy")
    geometric = cols("push_template", "grasp_template")
    np.testing.assert_array_equal(with_bb[geometric], xt[geometric])
    assert not np.array_equal(with_bb[colour], xt[colour])
    forced = FeatureExtractor(FeatureConfig(colour_camera=ColourSource.XTION))
    f3, src3 = forced.at_with_source(scene, g, pos)
    assert src3 == "xtion"
    np.testing.assert_array_equal(f3, xt)


def test_a_raw_image_is_projected_with_its_distortion(sim_view):
    # the same view declared raw: K and D instead of P move every projected pixel
    from interseg_cli.perception.pipeline import project_masks_to_camera

    _, scene, truth = sim_view
    cam = scene.colour_camera
    rect = project_masks_to_camera(scene, cam.info, cam.base_T_camera)
    raw = project_masks_to_camera(scene, cam.info, cam.base_T_camera, rectified=False)
    on_obj_rect = (truth[rect >= 0] > 0).mean()
    on_obj_raw = (truth[raw >= 0] > 0).mean()
    assert on_obj_rect > 0.95 > on_obj_raw  # the simulator publishes the rectified image


def test_extract_features_records_the_colour_source(fixture_bags):
    from interseg_cli.features.job import _default_loader

    path = str(fixture_bags / "sim_3obj_full.mcap")
    settings = JobSettings(features=FeatureConfig(), codebook=TextonCodebook.default())
    res = extract_recording(path, settings)
    assert res.rows and {r["colour_source"] for r in res.rows} == {"bumblebee"}
    assert {r["target_colour_source"] for r in res.rows} == {"bumblebee"}

    def without_bumblebee(p, recover=False):
        ep = _default_loader(p, recover=recover)
        ep.observations = [
            replace(o, bumblebee=None, bumblebee_info=None, base_T_bumblebee=None) for o in ep.observations
        ]
        return ep

    res2 = extract_recording(path, replace(settings, loader=without_bumblebee))
    assert {r["colour_source"] for r in res2.rows} == {"xtion"}
    assert {r["target_colour_source"] for r in res2.rows} == {"xtion"}


def test_rectified_topics_by_their_image_proc_names():
    from interseg_cli.io.episode import is_rectified_topic

    assert is_rectified_topic("/bumblebee/left/image_rect_color")
    assert is_rectified_topic("/bumblebee/left/image_rect/")
    assert not is_rectified_topic("/bumblebee/left/image_color")
    assert not is_rectified_topic("/bumblebee/left/image_raw")
