"""Progress readings of one action on hand-built graphs with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from online_fakes import make_world, pile_graph

from interseg_cli.online.progress import READINGS, cluster_count, progress_readings, relative_motion


def chain() -> object:
    # two objects of two superpixels each: edges (0,1) rigid, (1,2) between objects, (2,3) rigid
    return pile_graph(make_world([[1, 2]]), [1, 2], 0)


def test_relative_motion_of_the_pushed_vertex_against_its_neighbours() -> None:
    g = chain()
    d = np.array([[0.0, 0.0], [0.0, 0.0], [30.0, 40.0], [30.0, 40.0]])
    # vertex 2's neighbours are 1 (still) and 3 (moved with it): median (15, 20) -> m = 25
    assert relative_motion(g, 2, d, 25.0) == pytest.approx(0.5)
    # vertex 3 moved with its only neighbour: no relative motion
    assert relative_motion(g, 3, d, 10.0) == 0.0
    d_lost = d.copy()
    d_lost[2] = np.nan
    assert relative_motion(g, 2, d_lost, 10.0) == 0.0  # not tracked: no evidence
    assert relative_motion(g, 2, None, 10.0) == 0.0


def test_readings_of_a_split_and_of_nothing() -> None:
    g = chain()
    d = np.array([[0.0, 0.0], [0.0, 0.0], [6.0, 8.0], [6.0, 8.0]])
    r = progress_readings(
        g,
        2,
        norm_before=2.0,
        norm_after=1.0,
        dynamic=np.array([False, True, False]),
        children=2,
        separated=1,
        displacement=d,
        child_vertices=3,
        observed_cluster=np.array([0, 0, 1, -1]),
        motion_scale_px=10.0,
        clusters_before=1,
        clusters_after=2,
    )
    assert set(r) == set(READINGS)
    assert r["clusters_gained"] == 1.0  # one pile became two in 3-D
    assert r["separation"] == pytest.approx(0.5 * (1.0 + 0.25))
    assert r["norm_drop"] == pytest.approx(0.5)
    assert r["broken_edges"] == pytest.approx(1 / 3)
    assert r["split"] == 1.0 and r["separated"] == 1.0
    assert r["removed"] == pytest.approx(0.25)  # one of four vertices gone
    assert r["cluster_split"] == 1.0  # both matched others are in another cluster than vertex 2
    m = np.linalg.norm([6.0, 8.0]) / 2  # median of the neighbours (0,0) and (6,8)
    assert r["relative_motion"] == pytest.approx(m / (m + 10.0))
    assert r["progress"] == pytest.approx(np.mean([1 / 3, 1.0, 1.0, 1.0, 0.25, m / (m + 10.0)]))
    none = progress_readings(
        g,
        2,
        norm_before=2.0,
        norm_after=2.0,
        dynamic=np.zeros(3, bool),
        children=1,
        separated=0,
        displacement=np.zeros((4, 2)),
        child_vertices=4,
        observed_cluster=np.zeros(4, dtype=int),
        clusters_before=2,
        clusters_after=2,
    )
    assert all(v == 0.0 for v in none.values())


def test_cluster_count_counts_distinct_labels_and_a_lost_cluster_is_no_gain() -> None:
    labels = np.full((4, 5), -1, dtype=np.int32)
    labels[0, :2], labels[2, 3:], labels[3, 0] = 0, 4, 7  # ids need not be contiguous
    assert cluster_count(labels) == 3 and cluster_count(np.full((2, 2), -1)) == 0
    g = chain()
    r = progress_readings(
        g, 2, norm_before=2.0, norm_after=2.0, dynamic=None, children=1, separated=0,
        displacement=None, clusters_before=3, clusters_after=2,
    )  # fmt: skip
    assert r["clusters_gained"] == 0.0 and r["separation"] == 0.0


def test_cluster_split_counts_matched_vertices_in_other_clusters() -> None:
    from interseg_cli.online.progress import cluster_split

    assert cluster_split(0, np.array([2, 2, 3, 3])) == pytest.approx(2 / 3)
    assert cluster_split(0, np.array([-1, 0, 1])) == 0.0  # acted vertex lost: no evidence
    assert cluster_split(1, np.array([-1, 0, 0])) == 0.0  # unmatched others do not count
    assert cluster_split(0, None) == 0.0
