"""Tracking started on the backend's worker thread gives the association tracking inline does."""

from __future__ import annotations

import numpy as np

from interseg_cli.online.backend import PerceptionBackend
from interseg_cli.perception import synthetic as sy
from interseg_cli.perception.pipeline import perceive


def test_prefetched_tracking_gives_the_same_association() -> None:
    obs0, frames = sy.push_sequence(4, index=3)  # the yellow box pushed 4 cm along +x
    backend = PerceptionBackend(with_features=False, overlap_tracking=True)
    scene = perceive(obs0)
    observed = perceive(frames[-1])
    keyed = dict(enumerate(scene.graphs))
    moving, after = frames[:-1], frames[-1]
    plain = backend.associate(scene, keyed, moving, after, observed)
    pending = backend.prefetch_tracking(scene, keyed, moving, after)
    try:
        ahead = backend.associate(scene, keyed, moving, after, observed, prefetched=pending)
    finally:
        pending.close()
    assert ahead.changed == plain.changed and ahead.norm_after == plain.norm_after
    moved = max(float(np.nanmax(np.linalg.norm(d, axis=1), initial=0.0)) for d in ahead.displacement.values())
    assert moved > 10.0  # the pushed box was tracked
    for k in keyed:
        np.testing.assert_array_equal(ahead.displacement[k], plain.displacement[k])
        np.testing.assert_array_equal(ahead.observed_cluster[k], plain.observed_cluster[k])
        np.testing.assert_array_equal(ahead.dynamic[k], plain.dynamic[k])
    # other graphs than the prefetched ones: tracked again, the prefetched prediction unused
    fewer = {k: g for k, g in keyed.items() if k != 0}
    pending = backend.prefetch_tracking(scene, keyed, moving, after)
    try:
        other = backend.associate(scene, fewer, moving, after, observed, prefetched=pending)
    finally:
        pending.close()
    assert other.stats["tracked_vertices"] == sum(len(g.vertices) for g in fewer.values())
