"""The robot interface: what the mission executor needs from any robot, simulated or real.

The executor and the local controller drive a robot only through the `Robot` Protocol
below (pose, follow a path, observe, stop), so the pybullet simulator (`sim.robot.SimRobot`)
and a real robot adapter are interchangeable. Everything here is a plain value type.

Frames: all positions are metres in the site's world frame (right-handed, z up); `yaw` is
the robot's heading about z in radians, 0 along +x. Time `t` is mission time in seconds
(simulated time for the simulator, wall time for a real robot).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Pose2D:
    """A planar robot pose on a floor: position (x, y), floor height z, heading yaw."""

    x: float
    y: float
    yaw: float = 0.0
    z: float = 0.0
    t: float = 0.0

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x, self.y)

    def distance_to(self, x: float, y: float) -> float:
        return math.hypot(x - self.x, y - self.y)

    def bearing_to(self, x: float, y: float) -> float:
        """Angle of the point (x, y) in the robot frame, in (-pi, pi]."""
        return wrap_angle(math.atan2(y - self.y, x - self.x) - self.yaw)


def wrap_angle(a: float) -> float:
    """An angle wrapped to (-pi, pi]."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


@dataclass(frozen=True)
class Waypoint:
    """A point of a path on a floor at height z.

    `portal` marks the segment that ends here as a passage the floor plan gives no geometry
    for (stairs, an elevator, a connection with only a `length`): a simulator moves through
    it without wall collisions, a real robot hands it to its own navigation stack.
    `length` (portals only): how long that passage is on the scene graph (its edge weight:
    a connection's `length`, or the way through its door `position`). A simulator charges
    the segment this distance and the time it takes at its speed, not the straight line
    it draws, so the path it reports comes from the same graph as the planner's costs and
    the SPL reference (`mission.shortest`).
    """

    x: float
    y: float
    z: float = 0.0
    portal: bool = False
    length: float | None = None


@dataclass(frozen=True)
class Detection:
    """One semantic observation of an object (Atanasov et al. 2016 style).

    `label` is the detected class, `confidence` the detector's score in [0, 1], `position`
    the measured 3D position in the world frame, `range_m` and `bearing` where it was seen
    from the robot. `source_id` is the ground-truth object id a simulator knows (None for a
    false positive or a real robot); the mission logic never reads it, only evaluation does.
    """

    label: str
    confidence: float
    position: Vec3
    t: float = 0.0
    range_m: float = 0.0
    bearing: float = 0.0
    source_id: str | None = None


MotionStatus = Literal["reached", "interrupted", "blocked", "stopped"]


@dataclass(frozen=True)
class MotionResult:
    """How a `follow_path` call ended and how far the robot travelled during it."""

    status: MotionStatus
    pose: Pose2D
    distance: float
    duration: float
    reason: str = ""


TickFn = Callable[[Pose2D], bool]
"""Called by `follow_path` at every control tick with the current pose; return False to stop."""


@runtime_checkable
class Robot(Protocol):
    """A mobile robot the mission executor can drive.

    - `pose()`: the current pose with the current mission time in `t`.
    - `follow_path(path, final_yaw, on_tick)`: move along the waypoints (blocking), calling
      `on_tick(pose)` at least every `tick_s` of mission time; a False return stops the motion
      (status "interrupted"). "blocked" means an obstacle stopped it; "stopped" that `stop()`
      was called. With `final_yaw` the robot turns in place to that heading at the end.
    - `observe()`: semantic detections from the current pose.
    - `stop()`: stop moving now (safe to call from another thread).
    """

    tick_s: float

    def pose(self) -> Pose2D: ...

    def follow_path(
        self,
        path: Sequence[Waypoint],
        final_yaw: float | None = None,
        on_tick: TickFn | None = None,
    ) -> MotionResult: ...

    def observe(self) -> list[Detection]: ...

    def stop(self) -> None: ...
