"""Ground truth read from the physics state: touching object pairs, poses, piles.

"Touching" means geoms of two different objects are closer than ``tol`` (3 mm); a pile is a connected component of that contact graph.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from interseg_cli.io.types import ObjectContacts

if TYPE_CHECKING:  # the scene module uses touching_pairs while it settles a pile
    from interseg_cli.sim.scene import Scene


def touching_pairs(scene: Scene, present: np.ndarray, tol: float = 3e-3) -> np.ndarray:
    """(K, 2) int array of object id pairs a < b closer than ``tol`` metres, among ids with
    ``present[id]``. Uses exact geom distances (``mj_geomDistance``) so resting neighbours that
    touch without pressing still count, with a bounding-sphere test first."""
    m, d = scene.model, scene.data
    go = scene.geom_object
    geoms = [g for g in np.flatnonzero(go) if present[go[g]]]
    pairs = set()
    for i, g1 in enumerate(geoms):
        for g2 in geoms[i + 1 :]:
            a, b = int(go[g1]), int(go[g2])
            if a == b or (min(a, b), max(a, b)) in pairs:
                continue
            gap = np.linalg.norm(d.geom_xpos[g1] - d.geom_xpos[g2]) - m.geom_rbound[g1] - m.geom_rbound[g2]
            if gap > tol:
                continue
            if mujoco.mj_geomDistance(m, d, int(g1), int(g2), tol, None) < tol:
                pairs.add((min(a, b), max(a, b)))
    return np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)


def object_poses(scene: Scene, ids: np.ndarray) -> np.ndarray:
    """(N, 7) xyz + quaternion xyzw of the object bodies ``ids`` in the world (= base) frame."""
    d = scene.data
    out = np.zeros((len(ids), 7))
    for row, k in enumerate(ids):
        b = scene.body_ids[int(k)]
        w, x, y, z = d.xquat[b]
        out[row, :3] = d.xpos[b]
        out[row, 3:] = (x, y, z, w)
    return out


def contacts_message(
    scene: Scene, present: np.ndarray, stamp_ns: int, frame_id: str = "base_link"
) -> ObjectContacts:
    """ObjectContacts of the current state: ids still in the scene, their pairs, removed ids, poses."""
    ids = np.flatnonzero(present[1:]) + 1
    removed = np.flatnonzero(~present[1:]) + 1
    return ObjectContacts(
        stamp_ns=stamp_ns,
        frame_id=frame_id,
        object_ids=ids.astype(np.int64),
        pairs=touching_pairs(scene, present),
        removed=removed.astype(np.int64),
        poses=object_poses(scene, ids),
    )
