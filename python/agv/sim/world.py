"""SimWorld: the simulated cell with its robots, clock, cameras, drop areas and placed objects."""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from agv.map import CellMap, default_map_path, load_map
from agv.sim.cameras import PinholeCamera
from agv.sim.config import SimConfig
from agv.sim.drop_areas import DropAreaTruth, lay_drop_area
from agv.sim.floor import (
    AREA_BGR,
    FloorTexture,
    cell_floor,
    draw_object,
    draw_polygon,
    map_bounds_mm,
)
from agv.sim.kinematics import DriveState, Pose, drive_step
from agv.sim.light_conditions import light_condition
from agv.sim.lighting import Lighting, random_lighting
from agv.sim.onboard_render import OnboardRenderer, floor_pyramid, lit_floor
from agv.sim.remote_render import RemoteRenderer, encode_jpeg
from agv.sim.remote_scene import REMOTE_REGION_MM, remote_camera
from agv.sim.robot_body import remote_polygons
from agv.sim.separation import SeparationRecord, min_separation_mm
from agv.sim.world_robot import RobotSlot, WorldRobot, robot_seed

WHEEL_LIMIT = 1.0 + 1e-9


@dataclass(frozen=True)
class PlacedObject:
    """An object released by the arm: where it was aimed and where it landed (cell frame)."""

    target_mm: tuple[float, float]
    placed_mm: tuple[float, float]
    angle_rad: float


class SimWorld:
    """A deterministic, fixed-step simulated cell; thread-safe for the camera server.

    It holds robot 0 from the start (at the source); add_robot() adds more. The methods without
    a robot index (pose, set_wheels, render_onboard, ...) are robot 0's; robot(i) gives robot
    i's. One clock, floor, set of drop areas and objects, and remote camera for all.
    """

    def __init__(
        self,
        cell_map: CellMap | str | Path | None = None,
        seed: int = 0,
        config: SimConfig | None = None,
    ) -> None:
        self.cell_map = (
            cell_map if isinstance(cell_map, CellMap) else load_map(cell_map or default_map_path())
        )
        self.seed = seed
        self.config = config or SimConfig()
        if self.config.light_condition:
            named = light_condition(self.config.light_condition, seed)
            self.config = replace(self.config, lighting=named.lighting, onboard=named.effects)
        seeds = np.random.SeedSequence(seed).spawn(4)
        self._drive_rng = np.random.default_rng(seeds[0])
        self._place_rng = np.random.default_rng(seeds[1])
        self._area_rng = np.random.default_rng(seeds[2])
        self.lighting = self.config.lighting or random_lighting(
            np.random.default_rng(seeds[3]), 0.5
        )
        self._lock = threading.RLock()
        self._robots: list[RobotSlot] = []
        self._separation = SeparationRecord()
        self._time_s = 0.0
        self._wall_start: float | None = None
        self._make_textures(seed)
        pts = [e.points_mm for e in self.cell_map.edges]
        self._segments = (
            np.vstack([q[:-1] for q in pts]),
            np.vstack([np.diff(q, axis=0) for q in pts]),
        )
        self._areas: dict[int, DropAreaTruth] = {}
        self._objects: list[PlacedObject] = []
        x, y, h = self.cell_map.source_pose()
        self._robots.append(
            RobotSlot(DriveState(x, y, h), self._drive_rng, self._place_rng, self._make_onboard(0))
        )
        self._remote_renderers: dict[int, RemoteRenderer] = {}
        self._remote_frames = 0

    def _make_textures(self, seed: int) -> None:
        """Render the floor textures of the onboard and the remote camera (no drop areas yet)."""
        self._base_floor = cell_floor(
            self.cell_map, map_bounds_mm(self.cell_map), self.config.floor_px_per_mm, seed
        )
        self._base_remote = cell_floor(
            self.cell_map, REMOTE_REGION_MM, self.config.remote_px_per_mm, seed + 1
        )
        self._lit_floor = lit_floor(
            self._base_floor, self.lighting, self.config.onboard.uneven_light
        )
        self._floor = _copy_texture(self._lit_floor)
        self._pyramid = floor_pyramid(self._floor.image_bgr)
        self._remote = _copy_texture(self._base_remote)

    # --- the robots ---------------------------------------------------------------------------
    def add_robot(self, x_mm: float, y_mm: float, heading_rad: float) -> int:
        """Put another robot in the cell at rest at the pose; returns its index."""
        for name, v in (("x_mm", x_mm), ("y_mm", y_mm), ("heading_rad", heading_rad)):
            if not math.isfinite(v):
                raise ValueError(f"robot pose {name}={v!r} must be finite")
        with self._lock:
            index = len(self._robots)
            drive, place = (np.random.default_rng(robot_seed(self.seed, index, k)) for k in (0, 1))
            state = DriveState(x_mm, y_mm, heading_rad)
            robot = RobotSlot(state, drive, place, self._make_onboard(index))
            self._robots.append(robot)
            return index

    def robot(self, index: int) -> WorldRobot:
        """The handle of robot `index` (0 is the first, IndexError when there is no such)."""
        if not 0 <= index < len(self._robots):
            raise IndexError(
                f"robot index {index!r}: the cell holds robots 0..{self.robot_count - 1}"
            )
        return WorldRobot(self, index)

    @property
    def robot_count(self) -> int:
        """How many robots the cell holds."""
        return len(self._robots)

    @property
    def poses(self) -> list[Pose]:
        """Every robot's pose, by index."""
        with self._lock:
            return [self._pose_of(i) for i in range(len(self._robots))]

    def min_separation_mm(self) -> float:
        """The smallest distance between two robots' footprints now (inf with one robot)."""
        return min_separation_mm(self.poses)

    @property
    def closest_approach_mm(self) -> float:
        """The smallest footprint distance after any physics step so far (inf: one robot)."""
        return self._separation.closest_approach_mm

    @property
    def contacts(self) -> list[tuple[float, int, int]]:
        """Each time two footprints started to overlap: (time_s, i, j), i < j."""
        return list(self._separation.contacts)

    def _pose_of(self, index: int) -> Pose:
        with self._lock:  # step() changes the three fields one after the other
            s = self._robots[index].state
            return Pose(s.x_mm, s.y_mm, s.heading_rad)

    # --- clock and motion (robot 0) ----------------------------------------------------------
    @property
    def pose(self) -> Pose:
        """Robot pose (x_mm, y_mm, heading_rad) in the cell frame."""
        return self._pose_of(0)

    @property
    def time_s(self) -> float:
        """Simulated time since the start."""
        return self._time_s

    @property
    def track_speeds_mm_s(self) -> tuple[float, float]:
        """Actual (lagged) left and right track speeds."""
        return self._track_speeds(0)

    def path_offset_mm(self) -> float:
        """Signed distance from the robot centre to the nearest tape centre line (+: tape left)."""
        return self._path_offset(0)

    def set_wheels(self, left: float, right: float) -> None:
        """Set the wheel commands, each in [-1, 1] (ValueError otherwise)."""
        self._set_wheels(0, left, right)

    def set_pose(self, x_mm: float, y_mm: float, heading_rad: float) -> None:
        """Teleport the robot (tests, scenario set-up); track speeds are zeroed."""
        self._set_pose(0, x_mm, y_mm, heading_rad)

    @property
    def wheel_commands(self) -> tuple[float, float]:
        """The left and right wheel commands in force now (ground truth of what drives)."""
        return self._robots[0].cmd

    def _track_speeds(self, index: int) -> tuple[float, float]:
        s = self._robots[index].state
        return s.left_mm_s, s.right_mm_s

    def _path_offset(self, index: int) -> float:
        pose = self._pose_of(index)
        p = np.array([pose.x_mm, pose.y_mm])
        a, d = self._segments
        t = np.clip(((p - a) * d).sum(axis=1) / np.maximum((d * d).sum(axis=1), 1e-12), 0.0, 1.0)
        nearest = a + d * t[:, None]
        i = int(np.argmin(np.hypot(*(nearest - p).T)))
        dx, dy = nearest[i] - p
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        left = dx * s - dy * c  # robot-frame y of the nearest point
        return float(math.copysign(math.hypot(dx, dy), left))

    def _set_wheels(self, index: int, left: float, right: float) -> None:
        for name, v in (("left", left), ("right", right)):
            if not (math.isfinite(v) and abs(v) <= WHEEL_LIMIT):
                raise ValueError(f"wheel command {name}={v!r} must be a number in [-1, 1]")
        self._robots[index].cmd = (float(left), float(right))

    def _set_pose(self, index: int, x_mm: float, y_mm: float, heading_rad: float) -> None:
        with self._lock:
            self._robots[index].state = DriveState(x_mm, y_mm, heading_rad)

    def physics_steps(self, dt_s: float) -> int:
        """How many equal physics steps (each at most physics_dt_s) step(dt_s) takes."""
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s={dt_s!r} must be a finite number >= 0")
        return max(1, math.ceil(dt_s / self.config.physics_dt_s - 1e-9)) if dt_s > 0 else 0

    def step(self, dt_s: float) -> None:
        """Advance every robot by dt_s in equal physics steps of at most physics_dt_s (the
        footprints measured after each)."""
        n = self.physics_steps(dt_s)
        with self._lock:
            for k in range(n):
                for robot in self._robots:
                    left, right = robot.cmd
                    drive_step(
                        robot.state, left, right, dt_s / n, self.config.drive, robot.drive_rng
                    )
                if len(self._robots) > 1:
                    xyh = [(r.state.x_mm, r.state.y_mm, r.state.heading_rad) for r in self._robots]
                    self._separation.update(np.array(xyh), self._time_s + dt_s * (k + 1) / n)
            self._time_s += dt_s
        if self.config.realtime:
            self._follow_wall_clock()

    def _follow_wall_clock(self) -> None:
        """Sleep so that simulated time does not run ahead of the wall clock."""
        now = time.monotonic()
        if self._wall_start is None:
            self._wall_start = now - self._time_s
        ahead = self._wall_start + self._time_s - now
        if ahead > 0:
            time.sleep(ahead)

    # --- cameras -----------------------------------------------------------------------------
    def render_onboard(self) -> np.ndarray:
        """Return the onboard camera's 300 x 300 x 3 uint8 BGR frame at the current pose."""
        return self._render_onboard(0)

    def _render_onboard(self, index: int) -> np.ndarray:
        """Robot index's onboard frame, the other robots in it; rendered outside the world's
        lock (the floor is replaced, never drawn on in place), one frame per camera at a time."""
        with self._lock:
            robot, w = self._robots[index], self.config.drive.track_width_mm
            s = robot.state
            speed = 0.5 * (s.left_mm_s + s.right_mm_s)
            yaw_rate = (s.left_mm_s - s.right_mm_s) / w
            pose, time_s = self._pose_of(index), self._time_s
            others = [self._pose_of(i) for i in range(len(self._robots)) if i != index]
            renderer = robot.onboard
        with robot.render_lock:
            return renderer.render(pose, speed, yaw_rate, time_s, others)

    @property
    def _onboard(self) -> OnboardRenderer:
        """Robot 0's onboard renderer."""
        return self._robots[0].onboard

    def remote_camera(self, width: int | None = None) -> PinholeCamera:
        """Return the remote camera model at the given width (default: full resolution)."""
        spec = self.config.remote_camera
        w = width or spec.width
        h = int(round(spec.height * w / spec.width))
        return remote_camera(None, jitter=False, distortion=True, width=w, height=h, spec=spec)

    def render_remote(self, width: int | None = None) -> np.ndarray:
        """Return the remote camera's BGR frame (drop areas and placed objects included)."""
        with self._lock:
            w = width or self.config.remote_camera.width
            if w not in self._remote_renderers:
                self._remote_renderers[w] = RemoteRenderer(
                    self.remote_camera(w), self._remote, self.lighting
                )
            self._remote_frames += 1
            renderer, seed = self._remote_renderers[w], self.seed + self._remote_frames
            snapshot = self._remote.image_bgr  # replaced, never changed in place, by the drawers
            poses = self.poses
        return renderer.render(seed, snapshot, remote_polygons(renderer.camera, poses))

    def render_remote_jpeg(self, width: int | None = None, quality: int = 90) -> bytes:
        """Return the remote camera's frame as JPEG bytes."""
        return encode_jpeg(self.render_remote(width), quality)

    def markers_px(self, width: int | None = None) -> np.ndarray:
        """Return the true marker centres M0..M9 (10 x 2) in the remote image."""
        return self.remote_camera(width).project(self.cell_map.markers_mm())

    def set_lighting(self, lighting: Lighting) -> None:
        """Change the floor lighting (both cameras)."""
        with self._lock:
            self.lighting = lighting
            self._lit_floor = lit_floor(
                self._base_floor, lighting, self.config.onboard.uneven_light
            )
            self._redraw()
            for index, robot in enumerate(self._robots):
                robot.onboard = self._make_onboard(index)
            for renderer in self._remote_renderers.values():
                renderer.set_lighting(lighting)

    def _make_onboard(self, index: int) -> OnboardRenderer:
        """Robot index's camera over the current floor (its own noise; the mip levels shared)."""
        cfg = self.config
        seed = (
            self.seed if index == 0 else int(robot_seed(self.seed, index, 2).generate_state(1)[0])
        )
        return OnboardRenderer(
            cfg.onboard_camera, self._floor, cfg.onboard, cfg.lights_mm, seed,
            self.lighting.camera, self._pyramid,
        )  # fmt: skip

    # --- the human and the arm ----------------------------------------------------------------
    @property
    def drop_areas(self) -> dict[int, DropAreaTruth]:
        """The drop areas lying in the cell now, by destination."""
        return dict(self._areas)

    @property
    def objects(self) -> list[PlacedObject]:
        """The objects placed so far."""
        return list(self._objects)

    def lay_drop_area(
        self,
        destination: int,
        rng_or_seed: np.random.Generator | int | None = None,
        kind: str | None = None,
        region_mm: tuple[float, float, float, float] | None = None,
    ) -> DropAreaTruth:
        """The human lays a new random dark shape in destination k (replacing any there)."""
        rng = self._area_rng if rng_or_seed is None else rng_or_seed
        area = lay_drop_area(
            destination,
            rng,
            kind=kind,
            spacing_mm=self.cell_map.marker_spacing_mm,
            region_mm=region_mm,
        )
        with self._lock:
            self._areas[destination] = area
            self._redraw()
        return area

    def clear_drop_areas(self) -> None:
        """The human takes away every drop area."""
        with self._lock:
            self._areas.clear()
            self._redraw()

    def place_object(self, x_mm: float, y_mm: float, robot: int = 0) -> PlacedObject:
        """Robot `robot`'s arm releases an object aimed at (x, y); it lands with a small error
        seeded per robot."""
        if not (math.isfinite(x_mm) and math.isfinite(y_mm)):
            raise ValueError(f"object target ({x_mm!r}, {y_mm!r}) mm must be finite")
        with self._lock:
            rng = self._robots[robot].place_rng
            err = rng.normal(0.0, self.config.placement_error_mm, 2)
            obj = PlacedObject(
                (float(x_mm), float(y_mm)),
                (float(x_mm + err[0]), float(y_mm + err[1])),
                float(rng.uniform(0.0, math.pi / 2)),
            )
            self._objects.append(obj)
            floor = _copy_texture(self._floor)
            draw_object(floor, *obj.placed_mm, self.config.object_size_mm, obj.angle_rad)
            self._set_floor(floor)
            remote = _copy_texture(self._remote)
            draw_object(remote, *obj.placed_mm, self.config.object_size_mm, obj.angle_rad)
            self._remote.image_bgr = remote.image_bgr
        return obj

    def clear_objects(self) -> None:
        """Take every placed object away."""
        with self._lock:
            self._objects.clear()
            self._redraw()

    def _redraw(self) -> None:
        """Redraw areas and objects on the base floors, each as a new array, so that a frame
        being rendered in another thread keeps its consistent snapshot."""
        floor = _copy_texture(self._lit_floor)
        remote = _copy_texture(self._base_remote)
        for tex in (floor, remote):
            for area in self._areas.values():
                draw_polygon(tex, area.polygon_mm, AREA_BGR)
            for obj in self._objects:
                draw_object(tex, *obj.placed_mm, self.config.object_size_mm, obj.angle_rad)
        self._remote.image_bgr = remote.image_bgr
        self._set_floor(floor)

    def _set_floor(self, floor: FloorTexture) -> None:
        """Make every onboard camera look at a new floor texture (its mip levels built once)."""
        self._floor = floor
        self._pyramid = floor_pyramid(floor.image_bgr)
        for robot in self._robots:
            robot.onboard.set_texture(floor, self._pyramid)


def _copy_texture(tex: FloorTexture) -> FloorTexture:
    """Return a texture with its own pixel buffer."""
    return replace(tex, image_bgr=tex.image_bgr.copy())
