"""A pure-Python robot for controller and executor tests: no walls, scripted sensing.

It moves like the simulator (speed and turn-rate limits, 0.1 s ticks) but in free space,
and its camera sees the scripted objects in its own room within range and field of view:
true objects of the target class are reported with `p_true` and a high score, look-alikes
as the target with `p_false` and a low score. Seeded, so tests are repeatable.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from mission.robot import Detection, MotionResult, Pose2D, TickFn, Waypoint, wrap_angle


@dataclass(frozen=True)
class FakeObject:
    id: str
    label: str
    position: tuple[float, float, float]
    reported_as: str | None = None  # a look-alike reported as this class
    p: float = 0.9
    confidence: float = 0.85
    min_range: float = 0.0
    """Not reported closer than this (a look-alike confused with the target only from afar)."""


class FakeRobot:
    tick_s = 0.1

    def __init__(
        self,
        start: Pose2D,
        objects: Sequence[FakeObject] = (),
        room_of: Callable[[float, float], str] | None = None,
        seed: int = 0,
        speed: float = 1.0,
        turn_rate_dps: float = 180.0,
        max_range: float = 6.0,
    ) -> None:
        self._pose = start
        self.objects = list(objects)
        self.room_of = room_of
        self.rng = random.Random(seed)
        self.speed = speed
        self.turn = math.radians(turn_rate_dps) * self.tick_s
        self.max_range = max_range
        self.stopped = False
        self.odometer = 0.0
        self.observe_calls = 0

    def pose(self) -> Pose2D:
        return self._pose

    def stop(self) -> None:
        self.stopped = True

    def _commit(self, x: float, y: float, yaw: float, step: float) -> None:
        self._pose = Pose2D(x, y, wrap_angle(yaw), self._pose.z, self._pose.t + self.tick_s)
        self.odometer += step

    def follow_path(
        self,
        path: Sequence[Waypoint],
        final_yaw: float | None = None,
        on_tick: TickFn | None = None,
    ) -> MotionResult:
        self.stopped = False
        t0, d0 = self._pose.t, self.odometer

        def res(status: str) -> MotionResult:
            return MotionResult(status, self._pose, self.odometer - d0, self._pose.t - t0)  # type: ignore[arg-type]

        for wp in path:
            while True:
                if self.stopped:
                    return res("stopped")
                p = self._pose
                dx, dy = wp.x - p.x, wp.y - p.y
                dist = math.hypot(dx, dy)
                if dist < 0.05:
                    break
                err = wrap_angle(math.atan2(dy, dx) - p.yaw)
                turn = max(-self.turn, min(self.turn, err))
                if abs(err - turn) > math.radians(30):
                    self._commit(p.x, p.y, p.yaw + turn, 0.0)
                else:
                    step = min(self.speed * self.tick_s, dist)
                    self._commit(p.x + dx / dist * step, p.y + dy / dist * step, p.yaw + turn, step)
                if on_tick is not None and not on_tick(self._pose):
                    return res("interrupted")
        if final_yaw is not None:
            while abs(wrap_angle(final_yaw - self._pose.yaw)) > 1e-3:
                if self.stopped:
                    return res("stopped")
                p = self._pose
                err = wrap_angle(final_yaw - p.yaw)
                self._commit(p.x, p.y, p.yaw + max(-self.turn, min(self.turn, err)), 0.0)
                if on_tick is not None and not on_tick(self._pose):
                    return res("interrupted")
        return res("reached")

    def observe(self) -> list[Detection]:
        self.observe_calls += 1
        p = self._pose
        out = []
        for o in self.objects:
            r = math.hypot(o.position[0] - p.x, o.position[1] - p.y)
            if r > self.max_range or abs(p.bearing_to(o.position[0], o.position[1])) > math.pi / 2:
                continue
            if r < o.min_range:
                continue
            if self.room_of is not None and self.room_of(p.x, p.y) != self.room_of(*o.position[:2]):
                continue
            if self.rng.random() >= o.p:
                continue
            label = o.reported_as or o.label
            conf = min(0.99, max(0.01, self.rng.gauss(o.confidence, 0.05)))
            pos = tuple(c + self.rng.gauss(0.0, 0.05) for c in o.position)
            out.append(Detection(label, conf, pos, p.t, r, p.bearing_to(*o.position[:2]), o.id))  # type: ignore[arg-type]
        return out
