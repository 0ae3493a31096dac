"""`SimRobot`: the `mission.robot.Robot` protocol on a pybullet `SimWorld`.

Motion is kinematic: at every control tick (0.1 s of mission time by default) the robot
turns towards the next waypoint at a limited turn rate and, once roughly facing it, moves
towards it at a limited speed. Each new pose is checked against the walls; a blocked step
first tries to slide along the wall (the x or y part of the step) and the motion ends as
"blocked" after a second without progress. Portal segments (stairs, elevators; see
`mission.passages`) are traversed without wall checks.

Mission time advances by the tick, not by the wall clock. `MotionParams.pace` sets how
simulated time relates to real time: None runs as fast as the machine allows (benchmarks,
tests), 1.0 at real time (the live console), 2.0 twice as fast, and so on.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mission.robot import Detection, MotionResult, Pose2D, TickFn, Waypoint, wrap_angle
from sim.camera import CameraParams, SemanticCamera
from sim.world import SimWorld

RECENT_DETECTIONS_S = 1.0


@dataclass(frozen=True)
class MotionParams:
    """Kinematic limits of the simulated robot.

    - `speed_mps` 1.0: forward speed (a Spot walks at up to 1.6 m/s).
    - `turn_rate_dps` 90: turn rate in degrees per second.
    - `tick_s` 0.1: control period in mission time (pose callbacks run at 10 Hz).
    - `heading_tolerance_deg` 30: above this heading error the robot turns in place.
    - `waypoint_tolerance_m` 0.05: a waypoint closer than this counts as reached.
    - `blocked_after_s` 1.0: stop as "blocked" after this long without progress.
    - `pace`: None (as fast as possible) or a real-time factor (1.0 = real time).
    """

    speed_mps: float = 1.0
    turn_rate_dps: float = 90.0
    tick_s: float = 0.1
    heading_tolerance_deg: float = 30.0
    waypoint_tolerance_m: float = 0.05
    blocked_after_s: float = 1.0
    pace: float | None = None


class SimRobot:
    """A simulated robot in a `SimWorld` with a `SemanticCamera`."""

    def __init__(
        self,
        world: SimWorld,
        start: Pose2D,
        motion: MotionParams | None = None,
        camera: CameraParams | None = None,
        seed: int = 0,
    ):
        self.world = world
        self.motion = motion or MotionParams()
        self.tick_s = self.motion.tick_s
        self.camera = SemanticCamera(world, camera, seed=seed)
        self._pose = Pose2D(start.x, start.y, start.yaw, start.z, 0.0)
        self._recent: deque[tuple[float, list[Detection]]] = deque()
        self._stop = threading.Event()
        self.odometer = 0.0
        self._wall_start: float | None = None
        self._t_start = 0.0
        world.place_robot(self._pose)

    # ------------------------------------------------------------------ protocol
    def pose(self) -> Pose2D:
        return self._pose

    def observe(self) -> list[Detection]:
        dets = self.camera.observe(self._pose)
        self._recent.append((self._pose.t, dets))
        while self._recent and self._recent[0][0] < self._pose.t - RECENT_DETECTIONS_S:
            self._recent.popleft()
        return dets

    def recent_detections(self) -> list[Detection]:
        """Detections of the last `RECENT_DETECTIONS_S` of mission time (the operator's
        camera image boxes them)."""
        return [d for _, dets in self._recent for d in dets]

    def stop(self) -> None:
        self._stop.set()

    def follow_path(
        self,
        path: Sequence[Waypoint],
        final_yaw: float | None = None,
        on_tick: TickFn | None = None,
    ) -> MotionResult:
        self._stop.clear()
        start_t, start_d = self._pose.t, self.odometer
        m = self.motion

        def result(status: str, reason: str = "") -> MotionResult:
            return MotionResult(
                status,  # type: ignore[arg-type]
                self._pose,
                self.odometer - start_d,
                self._pose.t - start_t,
                reason,
            )

        for wp in path:
            stuck_s = 0.0
            if wp.portal:
                ended = self._cross_portal(wp, on_tick)
                if ended is not None:
                    return result(*ended)
                continue
            while True:
                if self._stop.is_set():
                    return result("stopped", "stop requested")
                dx, dy = wp.x - self._pose.x, wp.y - self._pose.y
                dz = wp.z - self._pose.z
                dist = math.hypot(dx, dy)
                if math.hypot(dist, dz) <= m.waypoint_tolerance_m:
                    if dz:  # snap onto the waypoint's floor height
                        p = self._pose
                        self._pose = Pose2D(p.x, p.y, p.yaw, wp.z, p.t)
                    break
                moved = self._tick_towards(wp, dist)
                if moved:
                    stuck_s = 0.0
                else:
                    stuck_s += m.tick_s
                    if stuck_s >= m.blocked_after_s:
                        return result(
                            "blocked", f"a wall blocks the way to ({wp.x:.2f}, {wp.y:.2f})"
                        )
                if on_tick is not None and not on_tick(self._pose):
                    return result("interrupted", "interrupted by the controller")
        if final_yaw is not None:
            while abs(wrap_angle(final_yaw - self._pose.yaw)) > 1e-3:
                if self._stop.is_set():
                    return result("stopped", "stop requested")
                err = wrap_angle(final_yaw - self._pose.yaw)
                turn = max(-self._max_turn(), min(self._max_turn(), err))
                self._advance(self._pose.x, self._pose.y, self._pose.z, self._pose.yaw + turn, 0.0)
                if on_tick is not None and not on_tick(self._pose):
                    return result("interrupted", "interrupted by the controller")
        return result("reached")

    # ------------------------------------------------------------------ motion
    def _max_turn(self) -> float:
        return math.radians(self.motion.turn_rate_dps) * self.motion.tick_s

    def _tick_towards(self, wp: Waypoint, dist: float) -> bool:
        """One control tick towards `wp`; returns whether the robot made progress."""
        m = self.motion
        p = self._pose
        dx, dy = wp.x - p.x, wp.y - p.y
        if dist <= m.waypoint_tolerance_m:
            # Straight up or down: no turning.
            dz = wp.z - p.z
            step = min(m.speed_mps * m.tick_s, abs(dz))
            self._advance(p.x, p.y, p.z + math.copysign(step, dz), p.yaw, step)
            return True
        desired = math.atan2(dy, dx)
        err = wrap_angle(desired - p.yaw)
        turn = max(-self._max_turn(), min(self._max_turn(), err))
        yaw = wrap_angle(p.yaw + turn)
        if abs(err - turn) > math.radians(m.heading_tolerance_deg):
            self._advance(p.x, p.y, p.z, yaw, 0.0)  # turn in place
            return True
        step = min(m.speed_mps * m.tick_s, dist)
        ux, uy = dx / dist, dy / dist
        nz = p.z + (wp.z - p.z) * (step / dist)
        for mx, my in ((ux * step, uy * step), (ux * step, 0.0), (0.0, uy * step)):
            if abs(mx) + abs(my) < 1e-6:
                continue
            cand = Pose2D(p.x + mx, p.y + my, yaw, nz, p.t)
            if not self.world.robot_collides(cand):
                self._advance(cand.x, cand.y, nz, yaw, math.hypot(mx, my))
                return True
        self._advance(p.x, p.y, p.z, yaw, 0.0)
        return False

    def _cross_portal(self, wp: Waypoint, on_tick: TickFn | None) -> tuple[str, str] | None:
        """Go through a portal (stairs, an elevator, a connection without geometry) to `wp`.

        The portal costs its length on the scene graph (`Waypoint.length`; the straight
        line when None), so the distance this robot reports comes from the same graph as
        the planner's costs and the SPL reference (`mission.shortest`): the robot moves
        along the straight line without wall collisions at its speed, the odometer counts
        the graph's length in proportion, and when the portal is longer than the line the
        robot waits at its end for the time the rest takes. A portal is atomic: stopped or
        interrupted on the way, the robot comes out at its far end with the whole length
        counted and the mission clock at least at the time the length takes (never halfway
        inside a wall, never through it for less). Returns None on arrival, else (status,
        reason)."""
        m = self.motion
        p0 = self._pose
        seg = math.hypot(math.hypot(wp.x - p0.x, wp.y - p0.y), wp.z - p0.z)
        length = seg if wp.length is None else max(0.0, float(wp.length))
        k = length / seg if seg > 1e-9 else 0.0  # odometer metres per metre moved
        start_odo = self.odometer
        start_t = p0.t

        def come_out(status: str, reason: str) -> tuple[str, str]:
            """Out at the far end with the whole length counted, and at least the time the
            length takes (one pose jump: the robot was inside the portal)."""
            self._advance(wp.x, wp.y, wp.z, self._pose.yaw, length - (self.odometer - start_odo))
            due = start_t + length / m.speed_mps
            if due > self._pose.t:
                q = self._pose
                self._pose = Pose2D(q.x, q.y, q.yaw, q.z, due)
                self.world.place_robot(self._pose)
            return status, reason

        while True:
            p = self._pose
            dx, dy, dz = wp.x - p.x, wp.y - p.y, wp.z - p.z
            flat = math.hypot(dx, dy)
            rem = math.hypot(flat, dz)
            if rem <= 1e-9:
                break
            if self._stop.is_set():
                return come_out("stopped", "stop requested")
            yaw = p.yaw
            turn_only = False
            if flat > m.waypoint_tolerance_m:
                err = wrap_angle(math.atan2(dy, dx) - p.yaw)
                turn = max(-self._max_turn(), min(self._max_turn(), err))
                yaw = wrap_angle(p.yaw + turn)
                turn_only = abs(err - turn) > math.radians(m.heading_tolerance_deg)
            if turn_only:
                self._advance(p.x, p.y, p.z, yaw, 0.0)
            else:
                f = min(1.0, m.speed_mps * m.tick_s / rem)
                self._advance(p.x + dx * f, p.y + dy * f, p.z + dz * f, yaw, rem * f * k)
            if on_tick is not None and not on_tick(self._pose):
                return come_out("interrupted", "interrupted by the controller")
        left = length - (self.odometer - start_odo)  # a portal whose ends coincide
        if left > 1e-12:
            self.odometer += left
        wait = max(0.0, length - seg) / m.speed_mps  # the rest of the portal's time
        while wait > 1e-9:
            if self._stop.is_set():
                return come_out("stopped", "stop requested")
            p = self._pose
            self._advance(p.x, p.y, p.z, p.yaw, 0.0)
            wait -= m.tick_s
            if on_tick is not None and not on_tick(self._pose):
                return come_out("interrupted", "interrupted by the controller")
        return None

    def _advance(self, x: float, y: float, z: float, yaw: float, step: float) -> None:
        """Commit a pose one tick later, pacing against the wall clock when asked."""
        t = self._pose.t + self.motion.tick_s
        self._pose = Pose2D(float(x), float(y), wrap_angle(float(yaw)), float(z), t)
        self.odometer += step
        self.world.place_robot(self._pose)
        pace = self.motion.pace
        if pace is not None and pace > 0:
            now = time.monotonic()
            if self._wall_start is None:
                self._wall_start, self._t_start = now, t
            due = self._wall_start + (t - self._t_start) / pace
            if due > now:
                time.sleep(due - now)

    # ------------------------------------------------------------------ extras
    def rgb_image(self, width: int = 320, height: int = 240) -> np.ndarray:
        """A TinyRenderer RGB image from the robot's camera (for the console)."""
        return self.world.rgb_image(self._pose, width, height)
