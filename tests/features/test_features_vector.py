"""The assembled vector, the per-scene cache, the codebook artifact, and real RGB-D frames."""

import json

import numpy as np
import pytest

from interseg_cli.features.config import FeatureConfig, PatchMode
from interseg_cli.features.errors import FeatureError
from interseg_cli.features.layout import DEFAULT_LAYOUT
from interseg_cli.features.synthetic import Box, render
from interseg_cli.features.textons import TextonCodebook
from interseg_cli.features.vector import FeatureExtractor, compute_features


@pytest.fixture(scope="module")
def scene():
    return render(
        [
            Box(0.0, 0.0, 0.10, 0.08, 0.05, (200, 30, 30), 1, 0),
            Box(0.065, 0.0, 0.03, 0.06, 0.10, (30, 30, 200), 2, 0),
            Box(-0.2, 0.1, 0.06, 0.06, 0.04, (30, 200, 30), 0, 1),
        ]
    ).scene


@pytest.fixture(scope="module")
def book():
    return TextonCodebook.default()


def test_vector_shape_and_blocks(scene, book):
    g = scene.graphs[0]
    f = compute_features(scene, g, g.max_degree_vertex(), codebook=book)
    assert f.shape == (112,) and f.dtype == np.float32 and np.isfinite(f).all()
    L = DEFAULT_LAYOUT
    assert f[L.block("color_hist").slice].sum() == pytest.approx(1.0, abs=1e-5)
    assert f[L.block("textons").slice].sum() == pytest.approx(1.0, abs=1e-5)
    assert (f[L.block("entropy").slice] >= 0).all()
    push = f[L.block("push_template").slice].reshape(3, 11)
    assert push.sum(axis=1) == pytest.approx([1, 1, 1], abs=1e-4)


def test_cached_extractor_matches_one_shot_and_is_deterministic(scene, book):
    fx = FeatureExtractor(FeatureConfig(), book)
    for g in scene.graphs:
        for pos in range(0, len(g.vertices), 4):
            a = fx.at(scene, g, pos)
            b = compute_features(scene, g, pos, codebook=book)
            assert np.array_equal(a, b)
    assert len(fx._caches) == 1  # one scene, one cache
    assert all(t > 0 for t in fx.timings_ms.values())


def test_features_distinguish_vertices(scene, book):
    fx = FeatureExtractor(codebook=book)
    red_box = fx.at(scene, scene.graphs[0], 0)
    green_box = fx.at(scene, scene.graphs[1], 0)
    L = DEFAULT_LAYOUT.block("color_hist").slice
    assert np.argmax(red_box[L]) // 6 == 0 and np.argmax(green_box[L]) // 6 == 1


def test_bbox_patch_mode(scene, book):
    g = scene.graphs[0]
    f = FeatureExtractor(FeatureConfig(patch=PatchMode.BBOX), book).at(scene, g, 0)
    assert f.shape == (112,) and np.isfinite(f).all()


def test_bad_inputs_raise_feature_errors(scene, book):
    g = scene.graphs[0]
    with pytest.raises(FeatureError, match=r"vertex position 999 is outside graph of cluster 0"):
        compute_features(scene, g, 999, codebook=book)
    small = TextonCodebook(book.centers[:8], book.bank)
    with pytest.raises(FeatureError, match="k=8 but features.texton_k is 24"):
        FeatureExtractor(FeatureConfig(), small)


def test_codebook_round_trip_and_errors(tmp_path, book):
    p = book.save(tmp_path / "book.json")
    again = TextonCodebook.load(p)
    assert again.id == book.id and np.array_equal(again.centers, book.centers)
    assert again.k == 24 and again.bank.dim == 12
    with pytest.raises(FeatureError, match="nope.json: texton codebook file does not exist"):
        TextonCodebook.load(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(FeatureError, match="bad.json: not a texton codebook"):
        TextonCodebook.load(bad)
    data = json.loads(p.read_text())
    data["version"] = 99
    bad.write_text(json.dumps(data))
    with pytest.raises(FeatureError, match="version 99 is not supported"):
        TextonCodebook.load(bad)
    data["version"] = 1
    data["centers"] = data["centers"][:3]
    data["k"] = 24
    bad.write_text(json.dumps(data))
    with pytest.raises(FeatureError, match="k=24 but has 3 centers"):
        TextonCodebook.load(bad)


def test_codebook_fit_is_seeded(scene):
    imgs = [scene.rgb, np.ascontiguousarray(scene.rgb[::-1])]
    a = TextonCodebook.fit(imgs, k=5, seed=1, samples_per_image=3000)
    b = TextonCodebook.fit(imgs, k=5, seed=1, samples_per_image=3000)
    assert a.id == b.id
    with pytest.raises(FeatureError, match="no training images"):
        TextonCodebook.fit([], k=5)


def test_real_rgbd_frames(real_rgbd):
    from interseg_cli.perception.pipeline import perceive
    from interseg_cli.perception.realrgbd import load_rgbd_folder

    obs = load_rgbd_folder(real_rgbd / "scene_02")
    scene = perceive(obs)
    assert scene.graphs
    fx = FeatureExtractor()
    vecs = np.array([fx.at(scene, g, g.max_degree_vertex()) for g in scene.graphs])
    assert np.isfinite(vecs).all()
    # different objects of a real frame have different features
    assert len({v.tobytes() for v in vecs}) == len(vecs)
    grasp = vecs[:, DEFAULT_LAYOUT.block("grasp_template").slice]
    assert (grasp[:, 32] > 0.01).any()  # some object stands above the table


def test_texton_map_of_the_object_crop_equals_the_full_image(scene, book):
    labels = FeatureExtractor(codebook=book).cache_for(scene).texton_labels
    objects = np.flatnonzero(np.asarray(scene.cluster_labels).reshape(-1) >= 0)
    full = book.assign(book.bank.responses(scene.rgb).reshape(-1, book.bank.dim)[objects])
    assert np.array_equal(labels[objects], full)
    assert (np.delete(labels, objects) == -1).all()


def test_patch_hsv_and_textons_equal_the_whole_view(scene, book):
    from interseg_cli.features.color import rgb_to_hsv

    view = FeatureExtractor(codebook=book).cache_for(scene).xtion_view
    h, w = scene.rgb.shape[:2]
    full = book.assign(book.bank.responses(scene.rgb).reshape(-1, book.bank.dim))
    hsv = rgb_to_hsv(scene.rgb).reshape(-1, 3)
    for g in scene.graphs:
        for v in g.vertices:
            px = np.asarray(v.pixels, dtype=np.int64)
            assert np.array_equal(view.hsv_at(px), hsv[px])
            assert np.array_equal(view.texton_labels_at(px), full[px])
    box = (np.arange(20, 60)[:, None] * w + np.arange(100, 140)[None, :]).ravel()  # not only objects
    assert np.array_equal(view.texton_labels_at(box), full[box])
