"""Fixtures of the viz tests: a tiny synthetic observation and its perceived scene.

A camera 1 m above a table (base z up, plane z = 0) looks straight down. Two boxes 0.1 m tall
stand on it: cluster 0 is two touching objects (3 superpixels, the edge between objects 1 and 2
is the dynamic one), cluster 1 is one object (2 superpixels).
"""

from __future__ import annotations

import numpy as np
import pytest

from interseg_cli.io.geometry import transform_points, unproject_depth
from interseg_cli.io.types import CameraInfo, Image, ObjectContacts, Observation
from interseg_cli.perception.types import PerceivedScene, Plane, SceneGraph, Vertex

H, W = 48, 64
K = np.array([[50.0, 0.0, 32.0], [0.0, 50.0, 24.0], [0.0, 0.0, 1.0]])
# Optical frame (x right, y down, z forward) looking down from 1 m: z_cam = -z_base, y_cam = -y_base.
BASE_T_CAMERA = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 1.0], [0, 0, 0, 1.0]])
STAMP0 = 1_700_000_000_000_000_000

# superpixel id -> (rows, cols) slice; cluster 0 = superpixels 0, 1, 2; cluster 1 = 3, 4.
SUPERPIXELS = {
    0: (slice(8, 20), slice(6, 16)),
    1: (slice(8, 20), slice(16, 26)),
    2: (slice(8, 20), slice(26, 36)),
    3: (slice(28, 40), slice(40, 50)),
    4: (slice(28, 40), slice(50, 60)),
}
CLUSTER_OF = {0: 0, 1: 0, 2: 0, 3: 1, 4: 1}
OBJECT_OF = {0: 1, 1: 1, 2: 2, 3: 3, 4: 3}


def camera_info(h: int = H, w: int = W, k: np.ndarray = K) -> CameraInfo:
    P = np.zeros((3, 4))
    P[:, :3] = k
    return CameraInfo(STAMP0, "xtion_rgb_optical_frame", w, h, "plumb_bob", k, np.zeros(5), np.eye(3), P)


def _images() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rgb = np.full((H, W, 3), 120, dtype=np.uint8)
    depth = np.full((H, W), 1.0, dtype=np.float32)
    depth[0:3, :] = np.nan  # a band without readings
    clusters = np.full((H, W), -1, dtype=np.int32)
    sp = np.full((H, W), -1, dtype=np.int32)
    inst = np.zeros((H, W), dtype=np.uint16)
    for sid, (rs, cs) in SUPERPIXELS.items():
        depth[rs, cs] = 0.9
        rgb[rs, cs] = (40 * sid + 30, 200 - 30 * sid, 90)
        clusters[rs, cs] = CLUSTER_OF[sid]
        sp[rs, cs] = sid
        inst[rs, cs] = OBJECT_OF[sid]
    return rgb, depth, clusters, sp, inst


def make_observation() -> Observation:
    """An Observation with every optional stream (Bumblebee, ground truth, contacts)."""
    rgb, depth, _, _, inst = _images()
    bb = np.zeros((30, 40, 3), dtype=np.uint8)
    bb[:, :20] = (255, 0, 0)
    bb_T = BASE_T_CAMERA.copy()
    bb_T[0, 3] = 0.1
    contacts = ObjectContacts(
        STAMP0,
        "base_link",
        object_ids=np.array([1, 2, 3]),
        pairs=np.array([[1, 2]]),
        removed=np.zeros(0, dtype=np.int64),
        poses=np.array(
            [[-0.1, 0.1, 0.05, 0, 0, 0, 1], [0.0, 0.1, 0.05, 0, 0, 0, 1], [0.2, -0.1, 0.05, 0, 0, 0, 1]]
        ),
    )
    return Observation(
        stamp_ns=STAMP0,
        rgb=rgb,
        depth=depth,
        camera_info=camera_info(),
        base_T_camera=BASE_T_CAMERA,
        bumblebee=Image(STAMP0, "bumblebee_left_optical", "rgb8", bb),
        bumblebee_info=camera_info(30, 40, np.array([[30.0, 0, 20], [0, 30.0, 15], [0, 0, 1]])),
        base_T_bumblebee=bb_T,
        instances=inst,
        contacts=contacts,
        index=0,
    )


def make_scene() -> PerceivedScene:
    rgb, depth, clusters, sp, _ = _images()
    points = transform_points(BASE_T_CAMERA, unproject_depth(depth, K))
    graphs = []
    for cluster, sids in ((0, [0, 1, 2]), (1, [3, 4])):
        verts = []
        for sid in sids:
            mask = sp == sid
            pix = np.flatnonzero(mask)
            ys, xs = np.nonzero(mask)
            pts = points[mask]
            verts.append(
                Vertex(
                    id=sid,
                    pixels=pix,
                    bbox=(int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1),
                    centroid=pts.mean(axis=0).astype(np.float64),
                    extent=np.ptp(pts, axis=0),
                    hist=np.full(18, 1 / 18),
                    cluster=cluster,
                )
            )
        edges = np.array([[i, i + 1] for i in range(len(sids) - 1)], dtype=np.int64)
        graphs.append(SceneGraph(cluster=cluster, vertices=verts, edges=edges))
    return PerceivedScene(
        rgb=rgb,
        points=points,
        valid=np.isfinite(depth),
        plane=Plane(normal=np.array([0.0, 0.0, 1.0]), offset=0.0),
        cluster_labels=clusters,
        superpixels=sp,
        graphs=graphs,
        K=K,
        base_T_camera=BASE_T_CAMERA,
    )


@pytest.fixture()
def observation() -> Observation:
    """An Observation with every optional stream (Bumblebee, ground truth, contacts)."""
    return make_observation()


@pytest.fixture()
def scene() -> PerceivedScene:
    """The PerceivedScene of the observation fixture (graph 0 edge (1, 2) is dynamic)."""
    return make_scene()
