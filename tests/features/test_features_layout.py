import pytest

from interseg_cli.features.config import FeatureConfig
from interseg_cli.features.errors import FeatureError
from interseg_cli.features.layout import DEFAULT_LAYOUT, FeatureLayout
from interseg_cli.jobs.pipeline import load_pipeline


def test_default_layout_is_the_papers_112():
    assert DEFAULT_LAYOUT.total == 112
    assert [(b.name, b.offset, b.size) for b in DEFAULT_LAYOUT] == [
        ("color_hist", 0, 18),
        ("textons", 18, 24),
        ("entropy", 42, 3),
        ("push_template", 45, 33),
        ("grasp_template", 78, 34),
    ]
    assert FeatureConfig().layout == DEFAULT_LAYOUT


def test_json_round_trip():
    assert FeatureLayout.from_json(DEFAULT_LAYOUT.to_json()) == DEFAULT_LAYOUT


def test_check_names_both_layouts():
    other = FeatureConfig(hue_bins=4).layout
    assert other.total == 118
    with pytest.raises(
        FeatureError,
        match=r"weights.json: feature layout mismatch: expected color_hist:18.*= 112, got color_hist:24.*= 118",
    ):
        DEFAULT_LAYOUT.check(other, what="weights.json")
    DEFAULT_LAYOUT.check(FeatureLayout.from_json(DEFAULT_LAYOUT.to_json()))


def test_malformed_layouts():
    with pytest.raises(FeatureError, match="malformed"):
        FeatureLayout.from_json('[{"name": "a"}]')
    with pytest.raises(FeatureError, match="not contiguous"):
        FeatureLayout.from_json('[{"name":"a","offset":0,"size":2},{"name":"b","offset":3,"size":1}]')
    with pytest.raises(FeatureError, match="appears twice"):
        FeatureLayout.from_sizes([("a", 1), ("a", 2)])
    with pytest.raises(FeatureError, match="no block 'nope'"):
        DEFAULT_LAYOUT.block("nope")


def test_config_validation_names_the_key(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[features]\ngrasp_cells = 31\n")
    from interseg_cli.errors import ConfigError

    with pytest.raises(ConfigError, match="'features.grasp_cells': must be a multiple of 3"):
        load_pipeline(p).features
    p.write_text("[features]\nhue_binz = 3\n")
    with pytest.raises(ConfigError, match="unknown key.*hue_binz"):
        load_pipeline(p).features
    p.write_text('[features]\npatch = "window"\n')
    with pytest.raises(ConfigError, match="features.patch"):
        load_pipeline(p).features
    assert load_pipeline().features == FeatureConfig()
