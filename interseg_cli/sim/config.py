"""``[sim]`` table of the pipeline TOML: scene generation, sensors, hand, primitives, recording.

One frozen dataclass, validated in ``__post_init__`` so a bad value names its TOML key. The
Bumblebee2 calibration numbers are a copy of the real camera's ``bb2_left.yaml`` (so the package
never reads ``../shared`` at runtime).
"""

from __future__ import annotations

from dataclasses import dataclass

from interseg_cli.errors import ConfigError

BB2_K: tuple[float, ...] = (831.560994, 0.0, 510.610429, 0.0, 833.679423, 391.521463, 0.0, 0.0, 1.0)
BB2_D: tuple[float, ...] = (-0.357402, 0.143604, 0.000354, 0.000730, 0.0)
BB2_P: tuple[float, ...] = (
    709.141296,
    0.0,
    511.404714,
    0.0,
    0.0,
    766.309387,
    393.171901,
    0.0,
    0.0,
    0.0,
    1.0,
    0.0,
)


@dataclass(frozen=True)
class SimConfig:
    """Everything the simulated robot needs; defaults reproduce the committed fixtures.

    Lengths in metres, angles in degrees, times in seconds, rates in Hz. Poses are in the robot
    base frame (x forward, y left, z up; the base sits on the floor).
    """

    objects: tuple[int, int] = (3, 8)  # min, max number of objects in a scene (inclusive)
    families: tuple[str, ...] = ("box", "cylinder", "capsule", "ellipsoid", "compound", "mesh")
    object_size: tuple[float, float] = (0.03, 0.12)  # extent of an object's longest side
    drop_area: tuple[float, float] = (0.25, 0.25)  # x, y size of the area objects fall into
    drop_height: float = 0.06  # height above the pile top of each object's release
    settle_time: float = 1.2  # simulated seconds after the last drop
    # table: centre of its top surface and its (x, y) size
    table_center: tuple[float, float, float] = (0.62, 0.0, 0.72)
    table_size: tuple[float, float] = (1.3, 1.5)
    bin_center: tuple[float, float, float] = (0.35, -1.05, 0.45)
    # head and cameras: position of the head and look-at point; pitch follows from them
    head_position: tuple[float, float, float] = (0.0, 0.0, 1.42)
    look_at: tuple[float, float, float] = (0.62, 0.0, 0.72)
    xtion_size: tuple[int, int] = (640, 480)  # width, height
    xtion_focal: float = 570.3  # px, fx = fy, principal point at the image centre
    bumblebee_offset: tuple[float, float, float] = (
        0.0,
        0.06,
        0.08,
    )  # in the head frame (x fwd, y left, z up)
    bumblebee_size: tuple[int, int] = (1024, 768)
    bumblebee_K: tuple[float, ...] = BB2_K
    bumblebee_D: tuple[float, ...] = BB2_D
    bumblebee_P: tuple[float, ...] = BB2_P
    # depth sensor model (structured light)
    noise: bool = True
    depth_range: tuple[float, float] = (0.45, 3.5)
    disparity_focal: float = 580.0
    disparity_baseline: float = 0.075
    disparity_step: float = 0.125  # px (1/8 px sub-pixel disparity)
    grazing_angle: float = 78.0  # deg between view ray and surface normal beyond which no reading
    edge_jump: float = 0.03  # relative depth jump marking a discontinuity with missing readings
    edge_dropout: float = 0.5  # probability a discontinuity pixel has no reading
    # physics and motion
    timestep: float = 0.002
    friction: float = 0.8  # sliding friction of the object and table geoms (MJCF default class)
    hand_speed: float = 2.0  # m/s for free moves (descents and lifts run at half of it)
    push_speed: float = 0.3  # m/s while pushing
    push_distance: float = 0.08
    density: float = 350.0  # kg/m^3 of every object (MJCF default class)
    payload_kg: float = 5.0  # the gripper lifts objects up to this mass; a heavier one slips out
    push_standoffs: tuple[float, ...] = (0.04, 0.06, 0.08, 0.10, 0.12)  # tried in order for a free approach
    approach_height: float = 0.18  # fingertips above the table for moves between primitives
    workspace_margin: float = 0.05  # targets this far inside the table edge are reachable
    gripper_opening: float = 0.14
    record_rate: float = 10.0  # frames per simulated second while a primitive runs
    motion_frames: bool = True  # False: only the settled view after each primitive (small fixtures)
    motion_frames_max: int = 0  # > 0: render only this many motion frames per primitive (evenly spaced)
    start_stamp_ns: int = 1_700_000_000_000_000_000  # stamp of simulated time zero
    episode_stamp_step_s: int = 1_000  # episodes k start k * this many seconds later

    def __post_init__(self) -> None:
        lo, hi = self.objects
        if not 1 <= lo <= hi <= 20:
            raise ConfigError(f"config key 'sim.objects': need 1 <= min <= max <= 20, got {self.objects}")
        from interseg_cli.sim.objects import FAMILIES

        unknown = [f for f in self.families if f not in FAMILIES]
        if unknown or not self.families:
            raise ConfigError(
                f"config key 'sim.families': unknown {unknown}; known: {', '.join(sorted(FAMILIES))}"
            )
        if not 0.01 <= self.object_size[0] <= self.object_size[1] <= 0.3:
            raise ConfigError(f"config key 'sim.object_size': bad range {self.object_size}")
        if self.record_rate < 10.0:
            raise ConfigError(f"config key 'sim.record_rate': must be >= 10 Hz, got {self.record_rate}")
        if not 0.0001 <= self.timestep <= 0.01:
            raise ConfigError(f"config key 'sim.timestep': must be in [1e-4, 1e-2] s, got {self.timestep}")
        if self.motion_frames_max < 0:
            raise ConfigError(
                f"config key 'sim.motion_frames_max': must be >= 0, got {self.motion_frames_max}"
            )
        if self.push_distance <= 0 or self.push_distance > 0.3:
            raise ConfigError(
                f"config key 'sim.push_distance': must be in (0, 0.3] m, got {self.push_distance}"
            )
        if len(self.bumblebee_K) != 9 or len(self.bumblebee_P) != 12:
            raise ConfigError("config keys 'sim.bumblebee_K'/'sim.bumblebee_P': need 9 and 12 numbers")
        for name in (
            "hand_speed",
            "push_speed",
            "settle_time",
            "gripper_opening",
            "friction",
            "density",
            "payload_kg",
        ):
            if getattr(self, name) <= 0:
                raise ConfigError(f"config key 'sim.{name}': must be > 0, got {getattr(self, name)}")

    def with_objects(self, objects: tuple[int, int]) -> SimConfig:
        """A copy with another object-count range (validated)."""
        from dataclasses import replace

        return replace(self, objects=tuple(objects))  # type: ignore[arg-type]
