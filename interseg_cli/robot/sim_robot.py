"""The simulated robot: a MuJoCo pile on a table, a head with Xtion and Bumblebee2, a floating hand.

Implements :class:`interseg_cli.robot.protocol.Robot`. Stamps derive from simulated time
(``SimConfig.start_stamp_ns`` + episode offset + sim time), never wall time, so the same seed gives
byte-identical recordings.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from interseg_cli.io.geometry import matrix_to_quat
from interseg_cli.io.types import (
    PRIMITIVES,
    Image,
    ObjectContacts,
    Observation,
    Transform,
)
from interseg_cli.robot.errors import RobotError
from interseg_cli.robot.protocol import ExecutionResult, evenly_spaced
from interseg_cli.seeds import derived_rng
from interseg_cli.sim.config import SimConfig
from interseg_cli.sim.groundtruth import contacts_message
from interseg_cli.sim.primitives import Hand, run_primitive
from interseg_cli.sim.rollout import PhysicsRollout, Rollout
from interseg_cli.sim.scene import Scene, build_scene, bumblebee_position, camera_axes
from interseg_cli.sim.sensors import Cameras, bumblebee_info, draw_noise, xtion_info

if TYPE_CHECKING:
    import mujoco

BASE = "base_link"
HEAD = "head_link"
XTION = "camera_rgb_optical_frame"
BUMBLEBEE = "bumblebee_left_optical_frame"
HAND = "hand"


def _optical_rotation(pos: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(3, 3) base_R_optical: ROS optical convention, x right, y down, z along the view."""
    right, up, fwd = camera_axes(pos, target)
    return np.stack([right, -up, fwd], axis=1)


class SimRobot:
    """A seeded simulated scene exposing the Robot protocol plus ground-truth accessors.

    ``objects`` overrides ``config.objects`` (default (3, 8)); ``noise`` False renders ideal
    depth (for tests).
    ``episode`` offsets the stamps so episodes recorded into one file do not overlap.
    ``bumblebee`` False never renders the Bumblebee2 (a consumer that reads only the Xtion);
    True renders it on the settled views (and on motion frames when asked).
    """

    def __init__(
        self,
        seed: int,
        *,
        objects: tuple[int, int] | None = None,
        config: SimConfig | None = None,
        noise: bool = True,
        episode: int = 0,
        bumblebee: bool = True,
    ) -> None:
        cfg = config if config is not None else SimConfig()
        self.config = cfg.with_objects((objects[0], objects[1])) if objects is not None else cfg
        self.seed = int(seed)
        self.noise = bool(noise and self.config.noise)
        self.scene = build_scene(self.seed, self.config)
        self._noise_rng = derived_rng(self.seed, 0x5E45)
        self.present = np.ones(self.scene.n_objects + 1, bool)
        self.present[0] = False
        self.hand = Hand(self.scene, self.config, self.present)
        self._stamp0 = self.config.start_stamp_ns + int(episode) * self.config.episode_stamp_step_s * 10**9
        self._cameras: Cameras | None = None
        cfg = self.config
        head, look = np.array(cfg.head_position), np.array(cfg.look_at)
        self._R_xtion = _optical_rotation(head, look)
        bb = bumblebee_position(cfg)
        self._bb_pos = bb
        self._R_bb = _optical_rotation(bb, look)
        right, up, fwd = camera_axes(head, look)
        self._R_head = np.stack([fwd, -right, up], axis=1)  # x forward, y left, z up (pitched)
        self._closed = False
        self._views = 0  # Observation.index: views rendered so far, frames included
        self.bumblebee = bool(bumblebee)
        self._view_data: mujoco.MjData | None = (
            None  # MjData of a captured motion frame while it is being rendered
        )
        self._frame_pool: list[mujoco.MjData] = []  # reusable MjData copies for captured motion frames
        self._rollouts: PhysicsRollout | None = None
        self._drawer: Any = None  # one-thread executor drawing captured frames' depth noise

    # -- protocol ------------------------------------------------------------------------------
    @property
    def n_objects(self) -> int:
        """Objects generated for the scene (ids 1..n_objects), including removed ones."""
        return self.scene.n_objects

    def _data(self) -> mujoco.MjData:
        """The MjData views read: the live state, or a captured motion frame being rendered."""
        return self.scene.data if self._view_data is None else self._view_data

    def stamp_ns(self) -> int:
        """Current stamp: episode start + simulated time, integer nanoseconds."""
        return self._stamp0 + int(round(self._data().time * 1e9))

    def object_ids(self) -> np.ndarray:
        """Ids of the objects still in the scene (not grasped away), ascending."""
        return np.flatnonzero(self.present)

    def contacts(self) -> ObjectContacts:
        """Ground-truth touching pairs, removed ids and poses now."""
        self._mark_fallen()
        return contacts_message(self.scene, self.present, self.stamp_ns(), BASE)

    def cameras(self) -> Cameras:
        if self._closed:
            raise RobotError("SimRobot is closed")
        if self._cameras is None:
            self._cameras = Cameras(self.scene.model, self.config, self.scene.geom_object)
        return self._cameras

    def observe(self, *, bumblebee: bool = True, instances: bool = True) -> Observation:
        """Render one synchronised view (Xtion rgb-d + instances, Bumblebee, contacts).
        ``instances`` False skips the ground-truth instance image (one render pass fewer)."""
        self._mark_fallen()
        return self._render_view(self.scene, self.present, bumblebee=bumblebee, instances=instances)

    def _render_view(
        self,
        scene: Scene,
        present: np.ndarray,
        *,
        bumblebee: bool,
        instances: bool,
        draws: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> Observation:
        """The Observation of ``scene`` (the live one, or a captured frame's copy of it);
        ``draws``: its depth noise, drawn ahead from the noise stream (:meth:`_draw_ahead`)."""
        cams = self.cameras()
        stamp = self.stamp_ns()
        frame = cams.render_xtion(
            scene.data,
            self._noise_rng if self.noise else None,
            visible=present,
            instances=instances,
            draws=draws,
        )
        info = xtion_info(self.config, stamp)
        obs = Observation(
            stamp_ns=stamp,
            rgb=frame.rgb,
            depth=frame.depth,
            camera_info=info,
            base_T_camera=self.base_T_camera(),
            base_frame=BASE,
            instances=frame.instances,
            contacts=contacts_message(scene, present, stamp, BASE),
            index=self._views,
        )
        self._views += 1
        if bumblebee and self.bumblebee:
            obs.bumblebee = Image(stamp, BUMBLEBEE, "rgb8", cams.render_bumblebee(scene.data))
            obs.bumblebee_info = bumblebee_info(self.config, stamp)
            obs.base_T_bumblebee = self.base_T_bumblebee()
        return obs

    def execute(
        self,
        primitive: str,
        target: np.ndarray,
        *,
        on_frame: Callable[[Observation], None] | None = None,
        bumblebee_frames: bool = False,
        max_frames: int | None = None,
        frame_instances: bool = True,
    ) -> ExecutionResult:
        """Run a primitive; frames are captured every 1/record_rate simulated seconds (Xtion and
        ground truth; Bumblebee too with ``bumblebee_frames``), the last one being the settled
        view after the motion, stamped ``end_stamp_ns``.

        ``max_frames`` (None = ``config.motion_frames_max`` when > 0, else all): render only
        that many of the motion frames, evenly spaced
        with the last kept (:func:`~interseg_cli.robot.protocol.evenly_spaced`), plus any frame
        stamped at or after the end. The physics state of every frame is captured while the
        primitive runs (a copy of MjData, ~10 us) and the chosen ones are rendered afterwards, so
        each rendered frame, its stamp, ground truth and hand TF are exactly those of the full
        10 Hz stream, and the depth noise of a skipped frame is drawn and discarded so the noise
        of every later view is unchanged too. ``frame_instances`` False leaves the motion frames
        without instance images (one render pass fewer)."""
        if primitive not in PRIMITIVES:
            raise RobotError(f"unknown primitive {primitive!r}; expected one of {', '.join(PRIMITIVES)}")
        if max_frames is None and self.config.motion_frames_max > 0:
            max_frames = self.config.motion_frames_max
        frames: list[Observation] = []
        # (MjData copy, present copy, its pending noise draws or None) of each frame, in time order
        captured: list[tuple[mujoco.MjData, np.ndarray, Any]] = []

        def tick() -> None:
            if not self.config.motion_frames:
                return
            if max_frames is not None:
                self._mark_fallen()
                captured.append((self._capture(len(captured)), self.present.copy(), self._draw_ahead()))
                return
            obs = self.observe(bumblebee=bumblebee_frames, instances=frame_instances)
            frames.append(obs)
            if on_frame is not None:
                on_frame(obs)

        start = self.stamp_ns()
        self.hand.tick = tick
        self.hand.next_tick = self.scene.data.time + 1.0 / self.config.record_rate
        try:
            out = run_primitive(self.hand, primitive, np.asarray(target, float))
        except BaseException:
            for _, _, pending in captured:  # the noise stream stays in order for what follows
                if pending is not None:
                    pending.exception()
            raise
        finally:
            self.hand.tick = lambda: None
        if not out.success and self.stamp_ns() == start:
            # a refused primitive still takes a frame interval (planning), so the view after it
            # gets its own stamp; the physical state is left exactly as it was
            self.scene.data.time += 1.0 / self.config.record_rate
        if captured:
            self._render_captured(
                captured, max_frames or 0, bumblebee_frames, frame_instances, frames, on_frame
            )
        # the last frame is the settled view after the motion, stamped at the end
        final = self.observe(bumblebee=True)
        frames.append(final)
        if on_frame is not None:
            on_frame(final)
        return ExecutionResult(out.success, start, final.stamp_ns, frames, out.message, out.removed_object)

    def _draw_ahead(self) -> Any:
        """With noise on: a future of the next frame's depth-noise draws (:func:`draw_noise`),
        taken from the noise stream on a worker thread while physics runs (both release the
        GIL), in capture order, so every frame's noise is what drawing it inline gives."""
        if not self.noise:
            return None
        from concurrent.futures import ThreadPoolExecutor

        if self._drawer is None:
            self._drawer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="interseg-noise")
        shape = (self.config.xtion_size[1], self.config.xtion_size[0])
        return self._drawer.submit(draw_noise, shape, self._noise_rng)

    def _capture(self, i: int) -> mujoco.MjData:
        """Copy the live MjData into the ``i``-th reusable frame buffer."""
        import mujoco

        while len(self._frame_pool) <= i:
            self._frame_pool.append(mujoco.MjData(self.scene.model))
        buf = self._frame_pool[i]
        mujoco.mj_copyData(buf, self.scene.model, self.scene.data)
        return buf

    def _render_captured(
        self,
        captured: list[tuple[mujoco.MjData, np.ndarray, Any]],
        max_frames: int,
        bumblebee: bool,
        instances: bool,
        frames: list[Observation],
        on_frame: Callable[[Observation], None] | None,
    ) -> None:
        """Render the chosen captured frames in time order (the others only advance the noise
        stream and the view counter), calling ``on_frame`` for each as the eager path does."""
        from dataclasses import replace

        end = self.stamp_ns()
        stamps = [self._stamp0 + int(round(d.time * 1e9)) for d, *_ in captured]
        during = [i for i, st in enumerate(stamps) if st < end]
        chosen = {during[i] for i in evenly_spaced(len(during), max_frames)}
        chosen |= {i for i, st in enumerate(stamps) if st >= end}
        try:
            for i, (data, present, pending) in enumerate(captured):
                draws = pending.result() if pending is not None else None  # drawn even if skipped
                if i not in chosen:
                    self._views += 1
                    continue
                self._view_data = data
                try:
                    obs = self._render_view(
                        replace(self.scene, data=data),
                        present,
                        bumblebee=bumblebee,
                        instances=instances,
                        draws=draws,
                    )
                    frames.append(obs)
                    if on_frame is not None:
                        on_frame(obs)
                finally:
                    self._view_data = None
        finally:  # if a consumer raised: the worker is done with the noise stream before anyone else
            for _, _, pending in captured:
                if pending is not None:
                    pending.exception()

    def rollout(self, primitive: str, target: np.ndarray, *, exact: bool = False) -> Rollout:
        """Physics-only outcome of ``primitive`` at ``target`` from the current state, on a
        private copy of it: nothing is rendered and the robot's own scene is left untouched.
        See :class:`interseg_cli.sim.rollout.PhysicsRollout` for ``exact``."""
        if self._rollouts is None:
            self._rollouts = PhysicsRollout(self.scene, self.config)
        self._mark_fallen()
        return self._rollouts.run(self.scene.data, self.present, primitive, target, exact=exact)

    def close(self) -> None:
        if self._drawer is not None:
            self._drawer.shutdown(wait=True)
            self._drawer = None
        if self._cameras is not None:
            self._cameras.close()
            self._cameras = None
        self._closed = True

    # -- poses / TF ----------------------------------------------------------------------------
    def base_T_camera(self) -> np.ndarray:
        """(4, 4) pose of camera_rgb_optical_frame in base_link."""
        T = np.eye(4)
        T[:3, :3] = self._R_xtion
        T[:3, 3] = self.config.head_position
        return T

    def base_T_bumblebee(self) -> np.ndarray:
        """(4, 4) pose of bumblebee_left_optical_frame in base_link."""
        T = np.eye(4)
        T[:3, :3] = self._R_bb
        T[:3, 3] = self._bb_pos
        return T

    def transforms(self, static: bool) -> list[Transform]:
        """TF: static head and camera frames (``static`` True) or the moving hand (False)."""
        stamp = self.stamp_ns()
        if not static:
            d = self._data()
            w, x, y, z = d.mocap_quat[self.scene.hand_mocap]
            return [
                Transform(
                    stamp,
                    BASE,
                    HAND,
                    d.mocap_pos[self.scene.hand_mocap].copy(),
                    np.array([x, y, z, w]),
                    False,
                )
            ]
        head = np.array(self.config.head_position)
        Rh = self._R_head
        return [
            Transform(stamp, BASE, HEAD, head.copy(), matrix_to_quat(Rh), True),
            Transform(stamp, HEAD, XTION, np.zeros(3), matrix_to_quat(Rh.T @ self._R_xtion), True),
            Transform(
                stamp, HEAD, BUMBLEBEE, Rh.T @ (self._bb_pos - head), matrix_to_quat(Rh.T @ self._R_bb), True
            ),
        ]

    def _mark_fallen(self) -> None:
        """Objects that fell off the table left the scene, like grasped ones."""
        tz = self.config.table_center[2]
        for k in np.flatnonzero(self.present):
            if self.scene.data.xpos[self.scene.body_ids[k]][2] < tz - 0.05:
                self.present[k] = False

    def __enter__(self) -> SimRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
