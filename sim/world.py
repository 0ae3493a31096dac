"""The pybullet world of a site: floors, walls with door openings, objects and a robot body.

`SimWorld.from_site(site)` builds a static world in its own pybullet client (DIRECT, i.e.
headless, unless `gui=True`); there is no global connection, so several worlds can live in
one process (a benchmark runs them side by side). The world is kinematic: nothing is ever
stepped by the physics engine. The robot is a collision cylinder moved with
`resetBasePositionAndOrientation` and checked against the walls with
`performCollisionDetection`, plus a visual model from `pybullet_data` (the Unitree A1
quadruped by default, a stand-in for the paper's Spot) that neither collides nor blocks rays.

Walls run along every room's footprint boundary (polygon rooms and box rooms alike), with
an opening at each door of `mission.passages`. Objects are boxes of their size with a colour
per class; they block rays (so they can be seen, and can hide each other) but the robot
does not collide with them (the floor plan's location graph knows nothing about them).

Collision groups: walls/floors (WALL), objects (OBJECT), robot (ROBOT). Rays use the
default group, so they hit walls, floors and objects, never the robot.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import math
import os
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from mission.passages import Passage, passages
from mission.robot import Pose2D
from mission.scene_graph import StopFn, checked
from mission.site import Site, SiteObject

log = logging.getLogger(__name__)

RAY_GROUP = 1
OBJECT_GROUP = 2
ROBOT_GROUP = 4
WALL_GROUP = 8

STOP_CHECK_WALLS = 64
"""Room edges cut, or bodies created, between two cancel checks while a world is built: a
body is ~0.3 ms of pybullet (generated-office-500, a dev building of the generator: 2,796
walls and 1,925 objects in 1.2 s at load 10 on 2 cores), so ~20 ms between checks."""

RobotModel = Literal["a1", "r2d2", "husky", "box"]

CLASS_COLOURS: dict[str, tuple[float, float, float]] = {
    "fire extinguisher": (0.85, 0.05, 0.05),
    "coffee mug": (0.95, 0.95, 0.90),
    "trash can": (0.25, 0.25, 0.25),
    "chair": (0.45, 0.30, 0.15),
    "table": (0.60, 0.45, 0.25),
    "sink": (0.75, 0.80, 0.85),
    "laptop": (0.15, 0.15, 0.20),
    "refrigerator": (0.92, 0.92, 0.92),
}


def class_colour(label: str) -> tuple[float, float, float]:
    """A stable RGB colour per object class (fixed for common classes, hashed otherwise)."""
    key = label.strip().lower()
    if key in CLASS_COLOURS:
        return CLASS_COLOURS[key]
    h = hashlib.md5(key.encode("utf-8")).digest()
    return (0.2 + 0.7 * h[0] / 255, 0.2 + 0.7 * h[1] / 255, 0.2 + 0.7 * h[2] / 255)


@dataclass(frozen=True)
class WorldParams:
    """How a site becomes a pybullet world.

    - `wall_thickness` 0.1 m, walls as tall as their floor (`Floor.height`, 2.8 m default).
    - `robot_radius` 0.25 m and `robot_height` 0.6 m: the collision cylinder (a Spot is about
      1.1 x 0.5 m; the A1 model is smaller, the cylinder is what counts for collisions).
    - `camera_height` 0.5 m above the floor: where the semantic camera sits.
    - `robot_model`: the visual model from pybullet_data ("box" draws the cylinder only).
    """

    wall_thickness: float = 0.1
    robot_radius: float = 0.25
    robot_height: float = 0.6
    camera_height: float = 0.5
    robot_model: RobotModel = "a1"
    min_wall_piece: float = 0.02


@dataclass(frozen=True)
class WallPiece:
    """One straight wall box: from (x0, y0) to (x1, y1) on floor height z, `height` tall."""

    room: str
    x0: float
    y0: float
    x1: float
    y1: float
    z: float
    height: float

    @property
    def length(self) -> float:
        return math.hypot(self.x1 - self.x0, self.y1 - self.y0)


def _edges(site: Site) -> list[tuple[str, float, float, float, float, float, float]]:
    """Every room boundary edge: (room, x0, y0, x1, y1, floor z, floor height)."""
    out = []
    for room in site.rooms:
        floor = site.floor_of(room)
        ring = list(room.footprint().exterior.coords)
        for i in range(len(ring) - 1):
            (ax, ay), (bx, by) = ring[i], ring[i + 1]
            if math.hypot(bx - ax, by - ay) > 1e-9:
                out.append((room.id, ax, ay, bx, by, floor.elevation, floor.height))
    return out


def door_segments(
    site: Site, items: list[Passage] | None = None
) -> list[tuple[float, float, float, float, float]]:
    """Each door as segments on its wall lines: (x0, y0, x1, y1, floor z).

    A wall line is the boundary edge of one of the door's rooms nearest the door point
    (within 0.6 m); the segment is centred on the door's projection and `width` long. Each
    room gets its own segment, so rooms drawn with a wall's thickness between them (BIM
    models: outlines at the inner face of each wall) get an opening in both walls; rooms
    sharing a wall line get two coincident segments (cut once).
    """
    items = passages(site) if items is None else items
    edges = _edges(site)
    out = []
    for p in items:
        if p.portal:
            continue
        best: dict[str, tuple[float, float, float, float, float]] = {}
        for room, ax, ay, bx, by, z, _h in edges:
            if room not in (p.a, p.b) or abs(z - p.z) > 1e-6:
                continue
            length = math.hypot(bx - ax, by - ay)
            ux, uy = (bx - ax) / length, (by - ay) / length
            s = min(max((p.x - ax) * ux + (p.y - ay) * uy, 0.0), length)
            d = math.hypot(ax + ux * s - p.x, ay + uy * s - p.y)
            if d <= 0.6 and (room not in best or d < best[room][0]):
                best[room] = (d, ax + ux * s, ay + uy * s, ux, uy)
        h = p.width / 2
        for _d, cx, cy, ux, uy in best.values():
            out.append((cx - ux * h, cy - uy * h, cx + ux * h, cy + uy * h, p.z))
    return out


def wall_pieces(
    site: Site, items: list[Passage] | None = None, should_stop: StopFn | None = None
) -> list[WallPiece]:
    """The walls of a site: every room's boundary edges with the door openings cut out.

    A door opening is cut from every wall collinear with the door (within 5 cm of its line)
    that it overlaps, whichever room the wall belongs to: a door drawn near the end of a
    corridor also opens the neighbouring corridor's wall it overlaps. Shared walls of
    neighbouring rooms are built twice (once per room), which is harmless.

    `should_stop`: checked every `STOP_CHECK_WALLS` room edges; True raises
    `mission.scene_graph.PlanningStopped`.
    """
    doors = door_segments(site, items)
    out: list[WallPiece] = []
    edges = checked(_edges(site), should_stop, "cutting the walls", every=STOP_CHECK_WALLS)
    for room, ax, ay, bx, by, z, height in edges:
        length = math.hypot(bx - ax, by - ay)
        ux, uy = (bx - ax) / length, (by - ay) / length
        pieces = [(0.0, length)]
        for x0, y0, x1, y1, dz in doors:
            if abs(dz - z) > 1e-6:
                continue
            dl = math.hypot(x1 - x0, y1 - y0)
            if dl <= 1e-9 or abs(((x1 - x0) * uy - (y1 - y0) * ux) / dl) > 1e-3:
                continue  # not parallel
            if abs((x0 - ax) * uy - (y0 - ay) * ux) > 0.05:
                continue  # parallel but on another line
            s0 = (x0 - ax) * ux + (y0 - ay) * uy
            s1 = (x1 - ax) * ux + (y1 - ay) * uy
            c0, c1 = min(s0, s1), max(s0, s1)
            nxt: list[tuple[float, float]] = []
            for p0, p1 in pieces:
                if c1 <= p0 or c0 >= p1:
                    nxt.append((p0, p1))
                    continue
                if c0 > p0:
                    nxt.append((p0, c0))
                if c1 < p1:
                    nxt.append((c1, p1))
            pieces = nxt
        for p0, p1 in pieces:
            if p1 - p0 < 0.02:
                continue
            out.append(
                WallPiece(room, ax + ux * p0, ay + uy * p0, ax + ux * p1, ay + uy * p1, z, height)
            )
    return out


def _flush_c_stdout() -> None:
    """Flush the C library's stdout buffer (pybullet prints through it)."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence pybullet's C-level chatter on stdout (it would corrupt `--json` output)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    # Threads (the server runs several missions at once) share fd 1: only the first one in
    # redirects and only the last one out restores, else a thread could "restore" devnull.
    global _quiet_depth, _quiet_saved
    with _quiet_lock:
        if _quiet_depth == 0:
            sys.stdout.flush()
            _quiet_saved = os.dup(fd)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, fd)
            os.close(devnull)
        _quiet_depth += 1
    try:
        yield
    finally:
        with _quiet_lock:
            _quiet_depth -= 1
            if _quiet_depth == 0 and _quiet_saved is not None:
                sys.stdout.flush()
                _flush_c_stdout()
                os.dup2(_quiet_saved, fd)
                os.close(_quiet_saved)
                _quiet_saved = None


@contextlib.contextmanager
def _quiet_first_import() -> Iterator[None]:
    """Hide the "pybullet build time" banner that its first import writes on stderr.

    Only around the first import (a server's other threads may be logging on stderr);
    after that pybullet is in `sys.modules` and nothing is redirected.
    """
    if "pybullet" in sys.modules:
        yield
        return
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)
    try:
        yield
    finally:
        _flush_c_stdout()
        os.dup2(saved, fd)
        os.close(saved)


_quiet_lock = threading.Lock()
_quiet_depth = 0
_quiet_saved: int | None = None


EYE_NUDGE_M = 1.0e-3 * (5**0.5 - 1)
"""How far (about 1.24 mm) the rendering camera sits ahead of the robot's camera point.

pybullet's TinyRenderer spins for hours, holding the GIL, when a face lies exactly in the
camera's eye plane (its near-plane clipping divides 0 by 0 and loops over a NaN bounding
box; bullet3 issue #2297). Axis-aligned walls and a robot on a round-number path make that
common: in the bench's three-room site, (x, 1.6) looking -y puts a wall's end face in the
eye plane, and the frozen worker kept SQLite's write lock for every other process. An
irrational offset, far below a pixel, keeps faces of round-number sites out of that plane."""


def camera_eye_target(
    pose: Pose2D, camera_height: float
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """`(eye, target)` of the robot's forward camera at `pose`, for `computeViewMatrix`;
    the eye is nudged forward by `EYE_NUDGE_M` (see there)."""
    dx, dy = math.cos(pose.yaw), math.sin(pose.yaw)
    z = pose.z + camera_height
    eye = (pose.x + EYE_NUDGE_M * dx, pose.y + EYE_NUDGE_M * dy, z)
    return eye, (eye[0] + dx, eye[1] + dy, z)


def _quat_yaw(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


@dataclass
class SimWorld:
    """A built world: the pybullet client and the ids of what is in it."""

    site: Site
    params: WorldParams
    client: Any
    gui: bool
    passages: list[Passage]
    walls: list[WallPiece]
    wall_bodies: list[int] = field(default_factory=list)
    floor_bodies: list[int] = field(default_factory=list)
    object_bodies: dict[int, SiteObject] = field(default_factory=dict)
    robot_body: int = -1
    robot_visual: int = -1
    _visual_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _placed: tuple[float, float, float, float] | None = None
    _closed: bool = False

    @classmethod
    def from_site(
        cls,
        site: Site,
        params: WorldParams | None = None,
        gui: bool = False,
        should_stop: StopFn | None = None,
    ) -> SimWorld:
        """Build the world of `site` in a new pybullet client (DIRECT unless `gui`).

        `should_stop` (the mission's cancel check): checked while the walls are cut and
        every `STOP_CHECK_WALLS` bodies while they are built; True closes the client and
        raises `mission.scene_graph.PlanningStopped`."""
        params = params or WorldParams()
        items = passages(site)
        walls = wall_pieces(site, items, should_stop)
        with quiet_stdout(), _quiet_first_import():
            import pybullet as pb
            from pybullet_utils import bullet_client

            client = bullet_client.BulletClient(connection_mode=pb.GUI if gui else pb.DIRECT)
        world = cls(site, params, client, gui, items, walls)
        try:
            with quiet_stdout():
                world._build(should_stop)
        except BaseException:
            world.close()
            raise
        return world

    # ------------------------------------------------------------------ building
    def _build(self, should_stop: StopFn | None = None) -> None:
        import pybullet as pb

        def stop_every(items: Any, what: str) -> Any:
            return checked(items, should_stop, what, every=STOP_CHECK_WALLS)

        c = self.client
        if self.gui:
            c.configureDebugVisualizer(pb.COV_ENABLE_RENDERING, 0)
        c.setGravity(0, 0, 0)
        t = self.params.wall_thickness
        wall_colour = (0.82, 0.82, 0.78, 1.0)
        for w in stop_every(self.walls, "building the walls"):
            cx, cy = (w.x0 + w.x1) / 2, (w.y0 + w.y1) / 2
            yaw = math.atan2(w.y1 - w.y0, w.x1 - w.x0)
            half = (w.length / 2 + t / 2, t / 2, w.height / 2)
            col = c.createCollisionShape(pb.GEOM_BOX, halfExtents=half)
            vis = c.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=wall_colour)
            body = c.createMultiBody(
                baseMass=0,
                baseCollisionShapeIndex=col,
                baseVisualShapeIndex=vis,
                basePosition=(cx, cy, w.z + w.height / 2),
                baseOrientation=_quat_yaw(yaw),
            )
            c.setCollisionFilterGroupMask(body, -1, WALL_GROUP, RAY_GROUP | ROBOT_GROUP)
            self.wall_bodies.append(body)
        # One floor slab per floor, covering the rooms on it.
        by_floor: dict[float, list[tuple[float, float, float, float]]] = {}
        for room in self.site.rooms:
            z = self.site.floor_of(room).elevation
            by_floor.setdefault(z, []).append(room.footprint().bounds)
        for z, bounds in by_floor.items():
            x0 = min(b[0] for b in bounds) - 0.5
            y0 = min(b[1] for b in bounds) - 0.5
            x1 = max(b[2] for b in bounds) + 0.5
            y1 = max(b[3] for b in bounds) + 0.5
            half = ((x1 - x0) / 2, (y1 - y0) / 2, 0.025)
            col = c.createCollisionShape(pb.GEOM_BOX, halfExtents=half)
            vis = c.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=(0.55, 0.55, 0.6, 1))
            body = c.createMultiBody(
                0, col, vis, basePosition=((x0 + x1) / 2, (y0 + y1) / 2, z - 0.025)
            )
            c.setCollisionFilterGroupMask(body, -1, WALL_GROUP, RAY_GROUP)
            self.floor_bodies.append(body)
        for obj in stop_every(self.site.objects, "placing the objects"):
            half = tuple(max(s, 0.01) / 2 for s in obj.size)
            r, g, b = class_colour(obj.label)
            col = c.createCollisionShape(pb.GEOM_BOX, halfExtents=half)
            vis = c.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=(r, g, b, 1))
            body = c.createMultiBody(0, col, vis, basePosition=obj.position)
            c.setCollisionFilterGroupMask(body, -1, OBJECT_GROUP, RAY_GROUP)
            self.object_bodies[body] = obj
        self._build_robot()
        if self.gui:
            c.configureDebugVisualizer(pb.COV_ENABLE_RENDERING, 1)

    def _build_robot(self) -> None:
        import pybullet as pb
        import pybullet_data

        c = self.client
        p = self.params
        col = c.createCollisionShape(pb.GEOM_CYLINDER, radius=p.robot_radius, height=p.robot_height)
        vis = -1
        if p.robot_model == "box":
            vis = c.createVisualShape(
                pb.GEOM_CYLINDER,
                radius=p.robot_radius,
                length=p.robot_height,
                rgbaColor=(0.95, 0.75, 0.1, 1),
            )
        # A dynamic (mass 1) body without gravity: Bullet only reports contacts when at least
        # one body of a pair is dynamic; nothing is ever stepped, so it never moves by itself.
        self.robot_body = c.createMultiBody(
            baseMass=1.0,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=(0, 0, p.robot_height / 2 + 0.05),
        )
        c.setCollisionFilterGroupMask(self.robot_body, -1, ROBOT_GROUP, WALL_GROUP)
        if p.robot_model != "box":
            c.setAdditionalSearchPath(pybullet_data.getDataPath())
            urdf = {"a1": "a1/a1.urdf", "r2d2": "r2d2.urdf", "husky": "husky/husky.urdf"}[
                p.robot_model
            ]
            self.robot_visual = c.loadURDF(urdf, useFixedBase=True)
            for link in range(-1, c.getNumJoints(self.robot_visual)):
                c.setCollisionFilterGroupMask(self.robot_visual, link, 0, 0)
            lo, _hi = c.getAABB(self.robot_visual)
            self._visual_offset = (0.0, 0.0, -lo[2] if p.robot_model != "husky" else 0.0)

    # ------------------------------------------------------------------ robot placement
    def place_robot(self, pose: Pose2D) -> None:
        """Put the robot (collision cylinder and visual model) at `pose`."""
        key = (pose.x, pose.y, pose.z, pose.yaw)
        if key == self._placed:
            return
        self._placed = key
        c = self.client
        q = _quat_yaw(pose.yaw)
        c.resetBasePositionAndOrientation(
            self.robot_body, (pose.x, pose.y, pose.z + self.params.robot_height / 2 + 0.05), q
        )
        if self.robot_visual >= 0:
            ox, oy, oz = self._visual_offset
            c.resetBasePositionAndOrientation(
                self.robot_visual, (pose.x + ox, pose.y + oy, pose.z + oz), q
            )

    def robot_collides(self, pose: Pose2D) -> bool:
        """Whether the robot's cylinder at `pose` touches a wall (the robot is moved there)."""
        self.place_robot(pose)
        c = self.client
        c.performCollisionDetection()
        for cp in c.getContactPoints(bodyA=self.robot_body):
            if cp[8] < -1e-4:  # penetration depth (negative contact distance)
                return True
        return False

    # ------------------------------------------------------------------ queries
    def ray_cast(
        self, starts: np.ndarray, ends: np.ndarray
    ) -> list[tuple[int, float, tuple[float, float, float]]]:
        """First hit of each ray: (body id or -1, hit fraction, hit position)."""
        if len(starts) == 0:
            return []
        hits = self.client.rayTestBatch(starts.tolist(), ends.tolist())
        return [(h[0], h[2], h[3]) for h in hits]

    def room_of(self, x: float, y: float, z: float = 0.0) -> str | None:
        """The id of the room whose footprint holds (x, y) on the floor nearest z, else None."""
        from shapely.geometry import Point

        pt = Point(x, y)
        best: tuple[float, str] | None = None
        for room in self.site.rooms:
            fz = self.site.floor_of(room).elevation
            if room.footprint().buffer(1e-6).contains(pt):
                score = abs(fz - z)
                if best is None or score < best[0]:
                    best = (score, room.id)
        return best[1] if best else None

    def rgb_image(
        self, pose: Pose2D, width: int = 320, height: int = 240, fov_deg: float = 70.0
    ) -> np.ndarray:
        """A TinyRenderer RGB image (height x width x 3, uint8) from the robot's camera."""
        import pybullet as pb

        c = self.client
        eye, target = camera_eye_target(pose, self.params.camera_height)
        view = c.computeViewMatrix(eye, target, (0, 0, 1))
        proj = c.computeProjectionMatrixFOV(fov_deg, width / height, 0.05, 30.0)
        img = c.getCameraImage(width, height, view, proj, renderer=pb.ER_TINY_RENDERER)
        rgba = np.reshape(np.asarray(img[2], dtype=np.uint8), (height, width, 4))
        return rgba[:, :, :3].copy()

    def close(self) -> None:
        """Disconnect this world's client (idempotent)."""
        if not self._closed:
            self._closed = True
            with contextlib.suppress(Exception):
                self.client.disconnect()
            # BulletClient.__del__ would disconnect again (noisily at interpreter exit).
            self.client._client = -1

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
