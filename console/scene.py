"""Scene: the 3D building, the room probabilities, the policy and the robot in viser.

Two halves. The pure half turns a site document (Contract 1, as `GET /api/sites/{id}`
returns it) into a `SiteLayout` (room prisms, walls with door gaps, label anchors) and
the policy into arrows and "search here" rings; it is tested without a browser. The
`SceneView` half owns the viser scene nodes and redraws only the aspects a
`MissionView.apply` reported as changed.

Scene tree names (stable, the browser tests read them):
`/building/walls`, `/building/doors`, `/rooms/rgb-<hex>` (the room slabs of one belief
colour, one mesh per colour), `/labels/<id>`, `/objects/cubes` (every remembered object,
one mesh), `/object-labels/<id>`, `/policy/moves`, `/policy/search` (every ring, one
node), `/policy/route`, `/robot` (`/robot/body`, `/robot/heading`, `/robot/fov`),
`/trail`, `/detections/<key>`. Software WebGL (SwiftShader) pays for every draw call, so
static and same-coloured geometry is merged.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import shapely
import shapely.ops
from shapely.geometry import LineString, Point, Polygon

from console.state import DetectionView, MissionView, PolicyAction

ROOM_SLAB_M = 0.12
WALL_HEIGHT_M = 1.1
WALL_THICKNESS_M = 0.08
WALL_INSET_M = 0.05
DOOR_WIDTH_DEFAULT_M = 0.9
ARROW_Z_M = 0.9
ROUTE_Z_M = 1.05
FOV_DEG_DEFAULT = 90.0
FOV_RANGE_DEFAULT_M = 3.0

# Colour ramp of P(y_G): viridis (perceptually uniform, sequential, readable by the
# colour-blind) in ten visible steps of 0.1, so 0.25 and 0.35 never share a colour.
RAMP_STEPS: tuple[tuple[int, int, int], ...] = (
    (71, 19, 101),
    (70, 52, 128),
    (59, 82, 139),
    (47, 108, 142),
    (37, 132, 142),
    (30, 156, 137),
    (47, 180, 124),
    (94, 201, 98),
    (155, 217, 60),
    (223, 227, 24),
)
NO_BELIEF_COLOR = (205, 205, 205)
ROUTE_COLOR = (255, 90, 0)
ARROW_COLOR = (90, 90, 110)  # the other rooms' moves: faint grey
SEARCH_COLOR = (230, 40, 120)
ROBOT_COLOR = (230, 0, 120)
HEADING_COLOR = (255, 255, 255)
# The material of every surface: software WebGL's frame time is mostly fragment shading.
# toon3 (three bands of diffuse light) draws a frame of the demo office in about half the
# time of "standard" (PBR) on SwiftShader: 67-100 vs 167-200 ms at 1400x900, load 8.5,
# alternating runs; the slabs face the light, so the belief colours look the same.
SURFACE_MATERIAL: Literal["standard", "toon3", "toon5"] = "toon3"
TRAIL_COLOR = (0, 170, 200)
FOV_COLOR = (0, 200, 255)
DETECTION_COLORS = {
    "candidate": (255, 190, 0),
    "confirmed": (0, 200, 70),
    "rejected": (150, 150, 150),
}
OBJECT_COLOR = (120, 90, 170)


def belief_color(p: float | None) -> tuple[int, int, int]:
    """RGB of a room whose P(y_G) is `p` (grey when unknown): the ramp step holding p."""
    if p is None or not math.isfinite(p):
        return NO_BELIEF_COLOR
    p = min(1.0, max(0.0, p))
    return RAMP_STEPS[min(len(RAMP_STEPS) - 1, int(p * len(RAMP_STEPS)))]


def legend_html() -> str:
    """The colour legend of P(y_G) (one swatch per step) and the symbols, as GUI HTML."""
    n = len(RAMP_STEPS)
    cells = "".join(
        f"<div title='{k / n:.1f} to {(k + 1) / n:.1f}' style='flex:1;height:14px;"
        f"background:rgb{c}'></div>"
        for k, c in enumerate(RAMP_STEPS)
    )
    ticks = "".join(
        f"<span style='flex:1;text-align:left'>{k / n:.1f}</span>" for k in range(0, n, 2)
    )
    return (
        "<div id='seek-legend' style='font-size:0.8em'>"
        "<b>P(target in room)</b>, steps of 0.1"
        f"<div style='display:flex;border-radius:3px;overflow:hidden'>{cells}</div>"
        f"<div style='display:flex'>{ticks}<span>1</span></div>"
        f"<div><span style='color:rgb{ROUTE_COLOR}'>&#10148;</span> current route (bold) "
        f"&nbsp; <span style='color:rgb{ARROW_COLOR}'>&#10148;</span> other rooms' moves"
        f" &nbsp; <span style='color:rgb{SEARCH_COLOR}'>&#9711;</span> search here</div>"
        f"<div><span style='color:rgb{ROBOT_COLOR}'>&#9679;</span> robot, white arrow = heading"
        f" &nbsp; <span style='color:rgb{TRAIL_COLOR}'>&#9473;</span> path walked</div>"
        f"<div><span style='color:rgb{DETECTION_COLORS['candidate']}'>&#9679;</span> candidate "
        f"&nbsp; <span style='color:rgb{DETECTION_COLORS['confirmed']}'>&#9679;</span> confirmed"
        f" &nbsp; <span style='color:rgb{OBJECT_COLOR}'>&#9632;</span> remembered object</div>"
        "<div style='color:#666'>Labels that would overlap the robot or each other are "
        "shortened or hidden; zoom in, or click a room, to see more.</div>"
        "</div>"
    )


# --- the pure half: site -> layout ------------------------------------------------------


@dataclass(frozen=True)
class RoomShape:
    """One room as drawn: its footprint on its floor, its label anchor."""

    id: str
    label: str
    floor: str
    z: float
    height: float
    polygon: tuple[tuple[float, float], ...]
    centroid: tuple[float, float]

    @property
    def anchor(self) -> tuple[float, float, float]:
        return (self.centroid[0], self.centroid[1], self.z)


@dataclass(frozen=True)
class Door:
    rooms: tuple[str, str]
    position: tuple[float, float, float]
    width: float


@dataclass(frozen=True)
class WallSegment:
    """A straight piece of wall between two xy points, standing on `z`."""

    a: tuple[float, float]
    b: tuple[float, float]
    z: float


@dataclass
class SiteLayout:
    """Everything static about the building the scene draws."""

    name: str
    rooms: dict[str, RoomShape] = field(default_factory=dict)
    doors: list[Door] = field(default_factory=list)
    walls: list[WallSegment] = field(default_factory=list)
    floors: dict[str, float] = field(default_factory=dict)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        xs = [x for r in self.rooms.values() for x, _ in r.polygon]
        ys = [y for r in self.rooms.values() for _, y in r.polygon]
        return (min(xs), min(ys), max(xs), max(ys))

    @property
    def center(self) -> tuple[float, float, float]:
        x0, y0, x1, y1 = self.bounds
        return ((x0 + x1) / 2, (y0 + y1) / 2, min(self.floors.values(), default=0.0))

    def room_point(self, room_id: str, z_offset: float = 0.0) -> tuple[float, float, float]:
        r = self.rooms[room_id]
        return (r.centroid[0], r.centroid[1], r.z + z_offset)


def site_doc(obj: dict[str, Any]) -> dict[str, Any]:
    """The `seek.site/v1` document inside a `GET /api/sites/{id}` answer.

    Accepts the document itself or a wrapper holding it under `site`/`document`/`data`.
    """
    for key in ("site", "document", "data", "content"):
        inner = obj.get(key)
        if isinstance(inner, dict) and isinstance(inner.get("rooms"), list):
            return inner
    if isinstance(obj.get("rooms"), list):
        return obj
    raise ValueError("site answer holds no seek.site/v1 document (no 'rooms' found)")


def layout_from_site(doc: dict[str, Any]) -> SiteLayout:
    """Room prisms, walls with door gaps and door markers from a site document."""
    doc = site_doc(doc)
    floors = {
        str(f["id"]): (float(f.get("elevation", 0.0)), float(f.get("height", 2.8)))
        for f in doc.get("floors") or []
    }
    layout = SiteLayout(name=str(doc.get("name", "site")))
    polys: dict[str, Polygon] = {}
    for room in doc["rooms"]:
        rid = str(room["id"])
        if room.get("polygon"):
            poly = Polygon([(float(x), float(y)) for x, y in room["polygon"]])
        else:
            cx, cy, _ = (float(v) for v in room["center"])
            sx, sy, _ = (float(v) for v in room["size"])
            poly = Polygon(
                [
                    (cx - sx / 2, cy - sy / 2),
                    (cx + sx / 2, cy - sy / 2),
                    (cx + sx / 2, cy + sy / 2),
                    (cx - sx / 2, cy + sy / 2),
                ]
            )
        poly = shapely.geometry.polygon.orient(poly, sign=1.0)
        floor_id = room.get("floor")
        if floor_id is not None and str(floor_id) in floors:
            z, h = floors[str(floor_id)]
        elif room.get("center") and room.get("size") and not room.get("polygon"):
            z = float(room["center"][2]) - float(room["size"][2]) / 2
            h = float(room["size"][2])
        elif floors:
            z, h = next(iter(floors.values()))
        else:
            z, h = 0.0, 2.8
        floor_key = str(floor_id) if floor_id is not None else "F0"
        layout.floors.setdefault(floor_key, z)
        # The label anchor: the centroid when inside, else a point surely inside.
        c = poly.centroid if poly.contains(poly.centroid) else poly.representative_point()
        coords = tuple((float(x), float(y)) for x, y in list(poly.exterior.coords)[:-1])
        layout.rooms[rid] = RoomShape(
            rid, str(room.get("label", rid)), floor_key, z, h, coords, (float(c.x), float(c.y))
        )
        polys[rid] = poly

    for conn in doc.get("connections") or []:
        a, b = (str(r) for r in conn["rooms"])
        if a not in polys or b not in polys:
            continue
        width = float(conn.get("width") or DOOR_WIDTH_DEFAULT_M)
        if conn.get("position") is not None:
            px, py = (float(v) for v in conn["position"][:2])
        else:
            # Where the two rooms are closest (as the site contract says).
            pa, pb = shapely.ops.nearest_points(polys[a].exterior, polys[b].exterior)
            px, py = (pa.x + pb.x) / 2, (pa.y + pb.y) / 2
        z = layout.rooms[a].z
        layout.doors.append(Door((a, b), (px, py, z), width))

    for rid, poly in polys.items():
        inset = poly.buffer(-WALL_INSET_M, join_style="mitre")
        if inset.is_empty or inset.geom_type != "Polygon":
            inset = poly
        ring = list(inset.exterior.coords)
        z = layout.rooms[rid].z
        doors_here = [d for d in layout.doors if rid in d.rooms]
        for (x0, y0), (x1, y1) in zip(ring, ring[1:], strict=False):
            layout.walls.extend(_wall_with_gaps((x0, y0), (x1, y1), z, doors_here))
    return layout


def _wall_with_gaps(
    a: tuple[float, float], b: tuple[float, float], z: float, doors: list[Door]
) -> list[WallSegment]:
    """One polygon edge as wall pieces, cut open where a door lies on it."""
    line = LineString([a, b])
    length = line.length
    if length < 1e-6:
        return []
    cuts: list[tuple[float, float]] = []
    for d in doors:
        p = Point(d.position[0], d.position[1])
        if line.distance(p) > max(0.45, WALL_INSET_M * 3):
            continue
        s = line.project(p)
        half = d.width / 2
        cuts.append((max(0.0, s - half), min(length, s + half)))
    cuts.sort()
    pieces: list[tuple[float, float]] = []
    cursor = 0.0
    for s0, s1 in cuts:
        if s0 > cursor:
            pieces.append((cursor, s0))
        cursor = max(cursor, s1)
    if cursor < length:
        pieces.append((cursor, length))
    out = []
    for s0, s1 in pieces:
        if s1 - s0 < 0.02:
            continue
        pa = line.interpolate(s0)
        pb = line.interpolate(s1)
        out.append(WallSegment((pa.x, pa.y), (pb.x, pb.y), z))
    return out


def prism_mesh(
    polygon: tuple[tuple[float, float], ...] | list[tuple[float, float]], z0: float, height: float
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and faces (F, 3) of a polygon extruded from z0 by `height`.

    The caps are a constrained Delaunay triangulation, so concave rooms are right.
    """
    poly = Polygon(polygon)
    ring = list(poly.exterior.coords)[:-1]
    n = len(ring)
    verts: list[tuple[float, float, float]] = []
    faces: list[tuple[int, int, int]] = []
    for x, y in ring:
        verts.append((x, y, z0))
    for x, y in ring:
        verts.append((x, y, z0 + height))
    for i in range(n):
        j = (i + 1) % n
        faces.append((i, j, n + j))
        faces.append((i, n + j, n + i))
    tris = shapely.constrained_delaunay_triangles(poly)
    for tri in getattr(tris, "geoms", []):
        pts = list(tri.exterior.coords)[:3]
        base = len(verts)
        for x, y in pts:
            verts.append((x, y, z0 + height))
        # Top faces point up (counter-clockwise seen from above).
        ccw = Polygon(pts).exterior.is_ccw
        faces.append((base, base + 1, base + 2) if ccw else (base, base + 2, base + 1))
    return np.asarray(verts, dtype=np.float32), np.asarray(faces, dtype=np.uint32)


def walls_mesh(
    walls: list[WallSegment], height: float, thickness: float
) -> tuple[np.ndarray, np.ndarray]:
    """All wall pieces as one mesh of thin boxes."""
    verts: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    base = 0
    for w in walls:
        a = np.array(w.a)
        b = np.array(w.b)
        d = b - a
        length = float(np.linalg.norm(d))
        if length < 1e-6:
            continue
        nrm = np.array([-d[1], d[0]]) / length * (thickness / 2)
        quad = [a - nrm, b - nrm, b + nrm, a + nrm]
        v, f = prism_mesh([tuple(q) for q in quad], w.z, height)
        verts.append(v)
        faces.append(f + base)
        base += len(v)
    if not verts:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    return np.concatenate(verts), np.concatenate(faces).astype(np.uint32)


def room_path(layout: SiteLayout, a: str, b: str) -> list[tuple[str, Door | None]] | None:
    """The rooms from `a` to `b` through doors (Dijkstra on centre-door-centre lengths):
    [(a, None), (r1, door a-r1), ..., (b, door rk-b)], or None when `b` is unreachable."""
    import heapq

    if a not in layout.rooms or b not in layout.rooms:
        return None
    adj: dict[str, list[tuple[str, Door, float]]] = {}
    for d in layout.doors:
        r0, r1 = d.rooms
        if r0 not in layout.rooms or r1 not in layout.rooms:
            continue
        dp = d.position[:2]
        w = math.dist(layout.rooms[r0].centroid, dp) + math.dist(dp, layout.rooms[r1].centroid)
        adj.setdefault(r0, []).append((r1, d, w))
        adj.setdefault(r1, []).append((r0, d, w))
    best: dict[str, float] = {a: 0.0}
    prev: dict[str, tuple[str, Door]] = {}
    heap = [(0.0, a)]
    while heap:
        cost, r = heapq.heappop(heap)
        if r == b:
            break
        if cost > best.get(r, math.inf):
            continue
        for nxt, door, w in adj.get(r, []):
            c = cost + w
            if c < best.get(nxt, math.inf) - 1e-12:
                best[nxt] = c
                prev[nxt] = (r, door)
                heapq.heappush(heap, (c, nxt))
    if b not in best:
        return None
    out: list[tuple[str, Door | None]] = []
    r = b
    while r != a:
        p, door = prev[r]
        out.append((r, door))
        r = p
    out.append((a, None))
    return out[::-1]


def path_points(
    layout: SiteLayout,
    rooms: list[str],
    z_offset: float,
    start: tuple[float, float] | None = None,
) -> list[tuple[float, float, float]]:
    """A polyline through `rooms` in order, from door to door (never across a wall):
    from `start` (else the first room's centre) through every door on the way to each
    next room, ending at the last room's centre."""
    pts: list[tuple[float, float, float]] = []

    def add(x: float, y: float, z: float) -> None:
        p = (float(x), float(y), float(z))
        if not pts or math.dist(pts[-1], p) > 1e-6:
            pts.append(p)

    rooms = [r for r in rooms if r in layout.rooms]
    if not rooms:
        return pts
    first = layout.rooms[rooms[0]]
    x0, y0 = start if start is not None else first.centroid
    add(x0, y0, first.z + z_offset)
    for a, b in zip(rooms, rooms[1:], strict=False):
        if a == b:
            continue
        hops = room_path(layout, a, b)
        if hops is None:
            continue  # unreachable on the plan: better no line than one through a wall
        for room, door in hops[1:]:
            assert door is not None
            add(door.position[0], door.position[1], layout.rooms[room].z + z_offset)
    last = layout.rooms[rooms[-1]]
    if len(rooms) > 1:
        add(last.centroid[0], last.centroid[1], last.z + z_offset)
    return pts


@dataclass(frozen=True)
class PolicyDrawing:
    """What the policy looks like: the current route (bold arrows, door to door), one
    faint arrow per other room towards the door its move leaves by, the rooms to search."""

    route: np.ndarray  # (N, 2, 3) arrow segments of the current route
    moves: np.ndarray  # (M, 2, 3) short arrows: other rooms' next moves
    search: list[str]


def policy_geometry(
    layout: SiteLayout,
    actions: dict[str, PolicyAction],
    route: list[str] | None = None,
    robot_room: str | None = None,
    robot_xy: tuple[float, float] | None = None,
) -> PolicyDrawing:
    """The policy as drawable segments; every segment runs inside a room or through a door."""
    route = route or []
    on_route = set(route) | ({robot_room} if robot_room else set())
    chain = ([robot_room] if robot_room in layout.rooms else []) + [
        r for r in route if r in layout.rooms
    ]
    start = robot_xy if robot_room in layout.rooms else None
    route_seg = polyline_segments(path_points(layout, chain, ROUTE_Z_M, start=start))
    moves = []
    search = []
    for room, act in actions.items():
        if room not in layout.rooms:
            continue
        if act.kind == "search" or act.room == room:
            search.append(room)
            continue
        if room in on_route or act.room not in layout.rooms:
            continue
        hops = room_path(layout, room, act.room)
        if hops is None or len(hops) < 2:
            continue
        door = hops[1][1]
        assert door is not None
        p0 = np.array(layout.room_point(room, ARROW_Z_M))
        p1 = np.array((door.position[0], door.position[1], p0[2]))
        d = p1 - p0
        dist = float(np.linalg.norm(d))
        if dist < 0.3:
            continue
        # Start clear of the room's label, stop just inside the door.
        u = d / dist
        moves.append((p0 + u * min(0.5, 0.3 * dist), p1 - u * 0.15))
    return PolicyDrawing(
        route=route_seg.astype(np.float32).reshape(-1, 2, 3),
        moves=np.asarray(moves, dtype=np.float32).reshape(-1, 2, 3),
        search=search,
    )


def ring_points(center: tuple[float, float, float], radius: float, n: int = 32) -> np.ndarray:
    """Line segments (n, 2, 3) of a horizontal circle."""
    angles = np.linspace(0.0, 2 * math.pi, n + 1)
    pts = np.stack(
        [
            center[0] + radius * np.cos(angles),
            center[1] + radius * np.sin(angles),
            np.full_like(angles, center[2]),
        ],
        axis=1,
    )
    return np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)


def polyline_segments(points: list[tuple[float, float, float]]) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    if len(arr) < 2:
        return np.zeros((0, 2, 3), np.float32)
    return np.stack([arr[:-1], arr[1:]], axis=1)


def fov_mesh(fov_deg: float, range_m: float, n: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A flat wedge in the robot frame (x forward), the sensor's field of view."""
    half = math.radians(fov_deg) / 2
    verts = [(0.0, 0.0, 0.02)]
    for k in range(n + 1):
        a = -half + 2 * half * k / n
        verts.append((range_m * math.cos(a), range_m * math.sin(a), 0.02))
    faces = [(0, k, k + 1) for k in range(1, n + 1)]
    return np.asarray(verts, np.float32), np.asarray(faces, np.uint32)


# --- screen space: the camera, label boxes, decluttering ------------------------------

# viser draws a "screen" label with a 12 CSS px em times its font_screen_scale, whatever
# the viewport (client/src/label/LabelRenderer.tsx), in the system sans-serif font.
LABEL_EM_PX = 12.0
LABEL_LINE_EM = 1.2  # ascent + descent of the sans-serif stack
LABEL_PAD_EM = 0.2 * LABEL_LINE_EM
LABEL_MARGIN_PX = 3.0
_NARROW = set("iljtfI.,:;'|!() ")
_WIDE = set("mwMWOQGD@%")


def text_width_em(line: str) -> float:
    """A generous estimate of a line's width in em of a sans-serif font (Arial-like)."""
    w = 0.0
    for ch in line:
        if ch in _NARROW:
            w += 0.32
        elif ch in _WIDE:
            w += 0.95
        elif ch.isupper() or ch.isdigit():
            w += 0.70
        else:
            w += 0.58
    return w


@dataclass(frozen=True)
class ScreenCamera:
    """A pinhole camera as the browser draws it: position, orientation, vertical FOV and
    the canvas size in CSS px. `wxyz` follows viser's camera frame (x right, y down,
    z forward), as `viser.CameraHandle.wxyz` reports it."""

    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]
    fov_y: float
    width: float
    height: float

    @classmethod
    def looking_at(
        cls,
        position: tuple[float, float, float],
        target: tuple[float, float, float],
        fov_y: float,
        width: float,
        height: float,
        up: tuple[float, float, float] = (0.0, 0.0, 1.0),
    ) -> ScreenCamera:
        f = np.subtract(target, position).astype(float)
        f /= np.linalg.norm(f)
        r = np.cross(f, up)
        if np.linalg.norm(r) < 1e-9:  # looking straight down: any right vector
            r = np.array([1.0, 0.0, 0.0])
        r /= np.linalg.norm(r)
        d = np.cross(f, r)
        rot = np.stack([r, d, f], axis=1)  # camera axes as columns (world from camera)
        return cls(position, _wxyz_from_matrix(rot), fov_y, width, height)

    def project(self, point: tuple[float, float, float]) -> tuple[float, float] | None:
        """CSS px (from the canvas' top left) of a world point; None behind the camera."""
        rot = _matrix_from_wxyz(self.wxyz)
        pc = rot.T @ (np.asarray(point, float) - np.asarray(self.position, float))
        if pc[2] <= 1e-6:
            return None
        fy = (self.height / 2) / math.tan(self.fov_y / 2)
        return (self.width / 2 + fy * pc[0] / pc[2], self.height / 2 + fy * pc[1] / pc[2])


def _matrix_from_wxyz(q: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _wxyz_from_matrix(m: np.ndarray) -> tuple[float, float, float, float]:
    t = float(np.trace(m))
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s)
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s)
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


LabelAnchor = Literal["center-center", "bottom-center", "top-center"]


@dataclass(frozen=True)
class LabelItem:
    """A label that wants to be drawn: its texts from fullest to shortest, its priority
    (higher is placed first) and its size."""

    key: str
    position: tuple[float, float, float]
    texts: tuple[str, ...]
    priority: float
    scale: float = 0.7


@dataclass(frozen=True)
class LabelPlacement:
    text: str | None  # None: hidden (no room for it)
    anchor: LabelAnchor = "center-center"
    box: tuple[float, float, float, float] | None = None  # CSS px: x0, y0, x1, y1


def label_box(
    uv: tuple[float, float], text: str, scale: float, anchor: LabelAnchor
) -> tuple[float, float, float, float]:
    """The screen box (CSS px) a viser label of `text` covers at `uv`, with a margin."""
    em = LABEL_EM_PX * scale
    lines = text.split("\n")
    w = max(text_width_em(ln) for ln in lines) * em + LABEL_PAD_EM * em
    h = len(lines) * LABEL_LINE_EM * em + LABEL_PAD_EM * em
    u, v = uv
    if anchor == "bottom-center":
        y0, y1 = v - h, v
    elif anchor == "top-center":
        y0, y1 = v, v + h
    else:
        y0, y1 = v - h / 2, v + h / 2
    m = LABEL_MARGIN_PX
    return (u - w / 2 - m, y0 - m, u + w / 2 + m, y1 + m)


def _overlaps(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _hits_circle(box: tuple[float, ...], c: tuple[float, float, float]) -> bool:
    cx, cy, r = c
    nx = min(max(cx, box[0]), box[2])
    ny = min(max(cy, box[1]), box[3])
    return (nx - cx) ** 2 + (ny - cy) ** 2 < r * r


def declutter(
    items: list[LabelItem],
    camera: ScreenCamera,
    avoid: list[tuple[float, float, float]] = (),  # type: ignore[assignment]
    previous: dict[str, LabelPlacement] | None = None,
) -> dict[str, LabelPlacement]:
    """Place labels by priority so that none overlaps another or an `avoid` circle
    (u, v, radius in CSS px: the robot): each label tries its texts (full, then shorter)
    centred, above and below its point; a label that fits nowhere is hidden. A label
    keeps its `previous` text and anchor while they still fit (no flicker as the robot
    walks by, and fewer updates for the page)."""
    placed: list[tuple[float, float, float, float]] = []
    out: dict[str, LabelPlacement] = {}
    anchors: tuple[LabelAnchor, ...] = ("center-center", "bottom-center", "top-center")
    previous = previous or {}
    for item in sorted(items, key=lambda it: -it.priority):
        uv = camera.project(item.position)
        choice = LabelPlacement(None)
        if uv is not None and 0 <= uv[0] <= camera.width and 0 <= uv[1] <= camera.height:
            options = [(t, a) for t in item.texts for a in anchors]
            before = previous.get(item.key)
            if before is not None and before.text in item.texts:
                # The fullest text first still (a shortened label grows back when it can),
                # but at the same fullness the anchor it had.
                options.sort(
                    key=lambda ta: (
                        item.texts.index(ta[0]),
                        0 if ta == (before.text, before.anchor) else 1,
                    )
                )
            for text, anchor in options:
                box = label_box(uv, text, item.scale, anchor)
                if any(_hits_circle(box, c) for c in avoid):
                    continue
                if any(_overlaps(box, b) for b in placed):
                    continue
                choice = LabelPlacement(text, anchor, box)
                break
        if choice.box is not None:
            placed.append(choice.box)
        out[item.key] = choice
    return out


def fit_camera(
    bounds: tuple[float, float, float, float],
    z: float,
    fov_y: float,
    width: float,
    height: float,
    tilt_deg: float = 30.0,
    margin: float = 0.04,
    top: float = WALL_HEIGHT_M,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Camera position and look-at point that show the whole building (all corners, up
    to wall height) inside the canvas with `margin` on every side, seen from the south
    tilted `tilt_deg` from straight down. Found by bisection on the distance."""
    x0, y0, x1, y1 = bounds
    target = ((x0 + x1) / 2, (y0 + y1) / 2, z)
    t = math.radians(tilt_deg)
    direction = np.array([0.0, -math.sin(t), math.cos(t)])
    corners = [(x, y, zz) for x in (x0, x1) for y in (y0, y1) for zz in (z, z + top)]

    def fits(dist: float) -> bool:
        pos = tuple(float(v) for v in np.asarray(target) + direction * dist)
        cam = ScreenCamera.looking_at(pos, target, fov_y, width, height)  # type: ignore[arg-type]
        for c in corners:
            uv = cam.project(c)
            if uv is None:
                return False
            if not (
                margin * width <= uv[0] <= (1 - margin) * width
                and margin * height <= uv[1] <= (1 - margin) * height
            ):
                return False
        return True

    lo, hi = 0.5, 10.0 * max(x1 - x0, y1 - y0, 4.0)
    while not fits(hi):
        hi *= 2
    for _ in range(40):
        mid = (lo + hi) / 2
        if fits(mid):
            hi = mid
        else:
            lo = mid
    pos = tuple(float(v) for v in np.asarray(target) + direction * hi)
    return pos, target  # type: ignore[return-value]


def yaw_wxyz(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def dsg_objects(dsg: dict[str, Any]) -> list[tuple[str, str, tuple[float, float, float]]]:
    """Object nodes (id, label, position) of a DSG as `GET /api/sites/{id}/dsg` returns it."""
    nodes = dsg.get("nodes") if isinstance(dsg, dict) else None
    if isinstance(dsg, dict) and isinstance(dsg.get("graph"), dict) and nodes is None:
        nodes = dsg["graph"].get("nodes")
    out = []
    if isinstance(nodes, dict):
        nodes = [{"id": k, **v} for k, v in nodes.items() if isinstance(v, dict)]
    for node in nodes or []:
        if not isinstance(node, dict) or node.get("layer") != "object":
            continue
        pos = node.get("position")
        if not isinstance(pos, list | tuple) or len(pos) < 2:
            continue
        z = float(pos[2]) if len(pos) > 2 else 0.0
        nid = str(node.get("id", ""))
        out.append((nid, str(node.get("label", nid)), (float(pos[0]), float(pos[1]), z)))
    return out


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


# --- the viser half ---------------------------------------------------------------------


def room_label_texts(label: str, p: float | None) -> tuple[str, ...]:
    """A room label from fullest to shortest: name and P, the name, a shortened name."""
    short = label if len(label) <= 12 else label[:11].rstrip() + "…"
    texts = ([f"{label}\n{p:.2f}"] if p is not None else []) + [label, short]
    return tuple(dict.fromkeys(texts))


def detection_label_texts(d: DetectionView) -> tuple[str, ...]:
    word = {"confirmed": "FOUND", "candidate": "maybe", "rejected": "not it"}[d.status]
    return tuple(
        dict.fromkeys([f"{word}: {d.label} {d.confidence:.2f}", f"{word}: {d.label}", d.label])
    )


TIP_SECONDS = 6.0  # how long a clicked room's full label stays
ROBOT_TOP_M = WALL_HEIGHT_M + 0.15  # the robot's heading disc floats just above the walls


def merge_meshes(
    parts: list[tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray]:
    """Several meshes (vertices, faces) as one: one draw call in the page instead of many."""
    parts = [(v, f) for v, f in parts if len(v)]
    if not parts:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    return (
        np.concatenate([v for v, _ in parts]).astype(np.float32),
        np.concatenate([f + o for (_, f), o in zip(parts, offsets, strict=True)]).astype(np.uint32),
    )


def _ray_plane_hit(
    origin: tuple[float, float, float], direction: tuple[float, float, float], z: float
) -> tuple[float, float, float] | None:
    """Where the ray meets the horizontal plane at `z`: (t, x, y), None when it does not."""
    dz = float(direction[2])
    if abs(dz) < 1e-9:
        return None
    t = (z - float(origin[2])) / dz
    if t <= 0:
        return None
    return (
        t,
        float(origin[0]) + t * float(direction[0]),
        float(origin[1]) + t * float(direction[1]),
    )


def room_at_ray(
    layout: SiteLayout,
    rooms: list[str] | set[str] | frozenset[str],
    origin: tuple[float, float, float],
    direction: tuple[float, float, float],
) -> str | None:
    """The room among `rooms` whose slab top a click ray meets first (rooms of one colour
    share one mesh in the page, so the page reports a click on the mesh, not the room)."""
    best: tuple[float, str] | None = None
    for rid in rooms:
        room = layout.rooms.get(rid)
        if room is None:
            continue
        hit = _ray_plane_hit(origin, direction, room.z + ROOM_SLAB_M)
        if hit is None:
            continue
        t, x, y = hit
        if Polygon(room.polygon).buffer(0.05).contains(Point(x, y)) and (
            best is None or t < best[0]
        ):
            best = (t, rid)
    return None if best is None else best[1]


def object_at_ray(
    objects: list[tuple[str, tuple[float, float, float]]],
    origin: tuple[float, float, float],
    direction: tuple[float, float, float],
    radius: float = 0.25,
) -> str | None:
    """The object (id, centre) nearest the camera whose centre lies within `radius` of a
    click ray (all object cubes are one mesh in the page)."""
    o = np.asarray(origin, float)
    d = np.asarray(direction, float)
    n = float(np.linalg.norm(d))
    if n < 1e-12:
        return None
    d = d / n
    best: tuple[float, str] | None = None
    for oid, c in objects:
        w = np.asarray(c, float) - o
        t = float(w @ d)
        if t <= 0:
            continue
        if float(np.linalg.norm(w - t * d)) <= radius and (best is None or t < best[0]):
            best = (t, oid)
    return None if best is None else best[1]


def box_mesh(center: tuple[float, float, float], size: float) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned cube of edge `size` around `center`."""
    h = size / 2
    x, y, z = center
    square = [(x - h, y - h), (x + h, y - h), (x + h, y + h), (x - h, y + h)]
    return prism_mesh(square, z - h, size)


@dataclass(frozen=True)
class BuildingMeshes:
    """A site's static geometry (vertices, faces), the same for every tab."""

    rooms: dict[str, tuple[np.ndarray, np.ndarray]]
    room_areas: dict[str, float]
    walls: tuple[np.ndarray, np.ndarray]
    doors: tuple[np.ndarray, np.ndarray] | None


_MESHES: dict[int, tuple[SiteLayout, BuildingMeshes]] = {}
_MESHES_LOCK = threading.Lock()


def building_meshes(layout: SiteLayout) -> BuildingMeshes:
    """The building's meshes, computed once per layout (a new tab only sends them: the
    shapely work is a few hundred ms on a loaded machine, before the page's first frame)."""
    with _MESHES_LOCK:
        hit = _MESHES.get(id(layout))
        if hit is not None and hit[0] is layout:
            return hit[1]
    rooms = {rid: prism_mesh(r.polygon, r.z, ROOM_SLAB_M) for rid, r in layout.rooms.items()}
    areas = {rid: float(Polygon(r.polygon).area) for rid, r in layout.rooms.items()}
    doors = None
    if layout.doors:
        # One mesh for all door markers: fewer draw calls for software WebGL.
        doors = merge_meshes(
            [
                prism_mesh(
                    [
                        (d.position[0] - 0.15, d.position[1] - 0.15),
                        (d.position[0] + 0.15, d.position[1] - 0.15),
                        (d.position[0] + 0.15, d.position[1] + 0.15),
                        (d.position[0] - 0.15, d.position[1] + 0.15),
                    ],
                    d.position[2] + ROOM_SLAB_M,
                    0.03,
                )
                for d in layout.doors
            ]
        )
    meshes = BuildingMeshes(
        rooms=rooms,
        room_areas=areas,
        walls=walls_mesh(layout.walls, WALL_HEIGHT_M, WALL_THICKNESS_M),
        doors=doors,
    )
    with _MESHES_LOCK:
        if len(_MESHES) >= 16:  # sites re-read after an edit: keep the newest few
            _MESHES.pop(next(iter(_MESHES)))
        _MESHES[id(layout)] = (layout, meshes)
    return meshes


class SceneView:
    """Owns one browser tab's scene nodes; `draw(view, changed)` redraws what changed.

    `scene` is a viser `SceneApi` (a client's `client.scene`, so every tab has its own),
    `atomic` the matching `atomic()` context. `relayout(camera)` places the labels for
    that tab's camera so that none covers the robot or another label.
    """

    def __init__(
        self,
        scene: Any,
        atomic: Any,
        fov_deg: float = FOV_DEG_DEFAULT,
        fov_range_m: float = FOV_RANGE_DEFAULT_M,
        flush: Any = None,
    ):
        self.scene = scene
        self._atomic = atomic
        # viser sends a tab's messages in windows of 1/60 s; `flush` sends the window at
        # once (a pose should not wait for the next window).
        self._flush = flush
        self.layout: SiteLayout | None = None
        self.fov_deg = fov_deg
        self.fov_range_m = fov_range_m
        self._lock = threading.RLock()
        # The room slabs, one mesh per belief colour (software WebGL pays per draw call):
        # colour -> (mesh handle, the rooms in it); each room's colour.
        self._room_meshes: dict[tuple[int, int, int], tuple[Any, frozenset[str]]] = {}
        self._room_color: dict[str, tuple[int, int, int]] = {}
        self._objects: list[tuple[str, tuple[float, float, float]]] = []
        self._object_mesh: Any = None
        self._clickable = True  # False while build() sends the building
        self._labels: dict[str, Any] = {}  # key -> label handle ("room:<id>", "det:..", ..)
        self._label_items: dict[str, LabelItem] = {}
        self._label_shown: dict[str, tuple[str | None, str]] = {}
        self._search_nodes: set[str] = set()
        self._detection_nodes: set[str] = set()
        self._robot: Any = None
        self._robot_xyz: tuple[float, float, float] | None = None
        self._trail_len = 0
        self._trail_drawn_at = 0.0
        self._route_key: tuple[Any, ...] | None = None
        self.camera: ScreenCamera | None = None
        self.show_all_moves = True
        self.placements: dict[str, LabelPlacement] = {}
        self.pose_applied_at: float | None = None  # wall clock of the last pose drawn
        self.tip_of: str | None = None  # the label shown in full after a click
        self._tip_token = 0

    # --- building ---------------------------------------------------------------------
    def build(
        self, layout: SiteLayout, objects: list[tuple[str, str, tuple[float, float, float]]]
    ) -> None:
        """Draw the building from scratch (a new site was selected)."""
        with self._lock:
            scene = self.scene
            for name in (
                "/building",
                "/rooms",
                "/labels",
                "/objects",
                "/policy",
                "/robot",
                "/trail",
                "/detections",
                "/tip",
            ):
                scene.remove_by_name(name)
            self.tip_of = None
            self._room_meshes.clear()
            self._room_color.clear()
            self._objects = []
            self._labels.clear()
            self._label_items.clear()
            self._label_shown.clear()
            self._search_nodes.clear()
            self._detection_nodes.clear()
            self._robot = None
            self._robot_xyz = None
            self._trail_len = 0
            self._route_key = None
            self.layout = layout
            self._clickable = False
            self._object_mesh = None
            meshes = building_meshes(layout)
            # No shadows, no environment map, no transparency: each costs frame time on
            # software WebGL (CI, remote desktops), and frame time is the robot's lag.
            # Sent before any mesh, so the page stops preparing its default environment
            # map (an HDR image filtered on the GPU) as early as it can.
            scene.configure_environment_map(None)
            scene.configure_default_lights(cast_shadow=False)
            scene.set_up_direction("+z")
            # Without the environment map the default lights leave vertical faces dark.
            scene.add_light_ambient("/building/ambient", intensity=1.4)
            # The building first, in four meshes (rooms of one colour, walls, doors): the
            # page can draw it as soon as these few messages arrive; labels and objects
            # follow. No ground slab: the page's plain background is one layer less to
            # fill per frame on software WebGL.
            self._color_rooms({rid: NO_BELIEF_COLOR for rid in layout.rooms})
            v, f = meshes.walls
            if len(v):
                scene.add_mesh_simple(
                    "/building/walls",
                    v,
                    f,
                    color=(225, 225, 232),
                    flat_shading=True,
                    material=SURFACE_MATERIAL,
                    cast_shadow=False,
                )
            if meshes.doors is not None:
                scene.add_mesh_simple(
                    "/building/doors",
                    meshes.doors[0],
                    meshes.doors[1],
                    color=(120, 80, 40),
                    flat_shading=True,
                    material=SURFACE_MATERIAL,
                    cast_shadow=False,
                )
            if self._flush is not None:
                self._flush()
            for rid, room in layout.rooms.items():
                self._set_label(
                    f"room:{rid}",
                    f"/labels/{_safe(rid)}",
                    (room.centroid[0], room.centroid[1], room.z + 0.3),
                    room_label_texts(room.label, None),
                    priority=100.0 + 0.01 * meshes.room_areas[rid],
                )
            self.draw_objects(objects)
            # Clicks last: a clickable node makes the page compile its hover-outline
            # shader (software WebGL: a stall), which the building's first frame need
            # not wait for.
            self._clickable = True
            for color, (handle, _) in self._room_meshes.items():
                self._bind_room_click(color, handle)
            if self._object_mesh is not None:
                self._object_mesh.on_click(self._object_clicked)
            self.relayout()

    def _color_rooms(self, colors: dict[str, tuple[int, int, int]]) -> None:
        """Give rooms their colours: one mesh per colour holding all its rooms; only the
        meshes whose rooms changed are re-sent."""
        assert self.layout is not None
        self._room_color.update(colors)
        groups: dict[tuple[int, int, int], set[str]] = {}
        for rid, c in self._room_color.items():
            groups.setdefault(tuple(c), set()).add(rid)  # type: ignore[arg-type]
        meshes = building_meshes(self.layout)
        scene = self.scene
        for color in list(self._room_meshes):
            if color not in groups:
                handle, _ = self._room_meshes.pop(color)
                handle.remove()
        for color, rooms in groups.items():
            members = frozenset(rooms)
            old = self._room_meshes.get(color)
            if old is not None and old[1] == members:
                continue
            v, f = merge_meshes([meshes.rooms[r] for r in sorted(members)])
            if old is not None:
                handle = old[0]
                handle.vertices = v
                handle.faces = f
            else:
                handle = scene.add_mesh_simple(
                    "/rooms/rgb-{:02x}{:02x}{:02x}".format(*color),
                    v,
                    f,
                    color=color,
                    flat_shading=True,
                    material=SURFACE_MATERIAL,
                    cast_shadow=False,
                )
                if self._clickable:
                    self._bind_room_click(color, handle)
            self._room_meshes[color] = (handle, members)

    def _bind_room_click(self, color: tuple[int, int, int], handle: Any) -> None:
        # A click on a room shows its full label, even one hidden to keep the view
        # legible (viser reports clicks on scene nodes and has no hover event; clickable
        # nodes get viser's hover outline).
        handle.on_click(lambda ev: self._room_clicked(color, ev))

    def _room_clicked(self, color: tuple[int, int, int], event: Any) -> None:
        with self._lock:
            entry = self._room_meshes.get(color)
            if entry is None or self.layout is None:
                return
            rid = room_at_ray(
                self.layout, entry[1], tuple(event.ray_origin), tuple(event.ray_direction)
            )
        if rid is not None:
            self.show_tip(f"room:{rid}")

    def _object_clicked(self, event: Any) -> None:
        with self._lock:
            oid = object_at_ray(self._objects, tuple(event.ray_origin), tuple(event.ray_direction))
        if oid is not None:
            self.show_tip(f"obj:{oid}")

    def room_colors(self) -> dict[str, tuple[int, int, int]]:
        """Each room's colour as drawn now."""
        return dict(self._room_color)

    def room_meshes(self) -> dict[str, frozenset[str]]:
        """Scene node name -> the rooms drawn by that mesh."""
        return {
            "/rooms/rgb-{:02x}{:02x}{:02x}".format(*c): rooms
            for c, (_, rooms) in self._room_meshes.items()
        }

    # --- labels -----------------------------------------------------------------------
    def _set_label(
        self,
        key: str,
        name: str,
        position: tuple[float, float, float],
        texts: tuple[str, ...],
        priority: float,
        scale: float = 0.7,
    ) -> None:
        """Create or update a label; `relayout` decides its text, anchor and visibility."""
        item = LabelItem(key, position, texts, priority, scale)
        old = self._label_items.get(key)
        self._label_items[key] = item
        handle = self._labels.get(key)
        if handle is None:
            self._labels[key] = self.scene.add_label(
                name,
                texts[0],
                position=position,
                anchor="center-center",
                font_screen_scale=scale,
            )
            self._label_shown[key] = (texts[0], "center-center")
        elif old is not None and old.position != position:
            handle.position = position

    def show_tip(self, key: str) -> None:
        """Show the label `key` in full for TIP_SECONDS, placed before every other label
        (the others make way; none covers the robot still)."""
        with self._lock:
            item = self._label_items.get(key)
            if item is None:
                return
            self._tip_token += 1
            token = self._tip_token
            self._set_label(
                "tip", "/tip", item.position, (item.texts[0],), priority=1e9, scale=0.85
            )
            self.tip_of = key
            self.relayout()
        timer = threading.Timer(TIP_SECONDS, self._clear_tip, args=(token,))
        timer.daemon = True
        timer.start()

    def _clear_tip(self, token: int) -> None:
        with self._lock:
            if token != self._tip_token or "tip" not in self._label_items:
                return
            self._drop_label("tip")
            self.tip_of = None
            self.relayout()

    def _drop_label(self, key: str) -> None:
        self._label_items.pop(key, None)
        self._label_shown.pop(key, None)
        handle = self._labels.pop(key, None)
        if handle is not None:
            handle.remove()

    def robot_circle(self) -> tuple[float, float, float] | None:
        """The robot's disc on screen (u, v, radius in CSS px), labels keep out of it."""
        if self.camera is None or self._robot_xyz is None:
            return None
        x, y, z = self._robot_xyz
        centre = self.camera.project((x, y, z + ROBOT_TOP_M / 2))
        if centre is None:
            return None
        r = 0.0
        for a in np.linspace(0, 2 * math.pi, 9)[:-1]:
            for zz in (z, z + ROBOT_TOP_M):
                uv = self.camera.project((x + 0.6 * math.cos(a), y + 0.6 * math.sin(a), zz))
                if uv is not None:
                    r = max(r, math.dist(uv, centre))
        return (centre[0], centre[1], r + 6.0)

    def relayout(self, camera: ScreenCamera | None = None) -> None:
        """Place every label for `camera` (the last one when None): by priority, none over
        the robot or another label; without a camera every label shows in full."""
        with self._lock:
            if camera is not None:
                self.camera = camera
            if self.camera is None:
                placements = {k: LabelPlacement(it.texts[0]) for k, it in self._label_items.items()}
            else:
                circle = self.robot_circle()
                placements = declutter(
                    list(self._label_items.values()),
                    self.camera,
                    [circle] if circle is not None else [],
                    previous=self.placements,
                )
            self.placements = placements
            for key, place in placements.items():
                handle = self._labels.get(key)
                if handle is None:
                    continue
                shown = (place.text, place.anchor)
                if self._label_shown.get(key) == shown:
                    continue
                self._label_shown[key] = shown
                if place.text is None:
                    handle.visible = False
                    continue
                if handle.text != place.text:
                    handle.text = place.text
                if handle.anchor != place.anchor:
                    handle.anchor = place.anchor
                if not handle.visible:
                    handle.visible = True

    def draw_objects(self, objects: list[tuple[str, str, tuple[float, float, float]]]) -> None:
        """The object nodes the site remembers from earlier deployments: all their cubes
        as one mesh (one draw call), each with its label."""
        with self._lock:
            scene = self.scene
            scene.remove_by_name("/objects")
            for key in [k for k in self._label_items if k.startswith("obj:")]:
                self._drop_label(key)
            self._objects = []
            cubes = []
            for oid, label, pos in objects:
                z = max(pos[2], 0.11)
                self._objects.append((oid, (pos[0], pos[1], z)))
                cubes.append(box_mesh((pos[0], pos[1], z), 0.22))
                self._set_label(
                    f"obj:{oid}",
                    f"/object-labels/{_safe(oid)}",
                    (pos[0], pos[1], z + 0.25),
                    (label,),
                    priority=10.0,
                    scale=0.6,
                )
            if cubes:
                v, f = merge_meshes(cubes)
                handle = scene.add_mesh_simple(
                    "/objects/cubes",
                    v,
                    f,
                    color=OBJECT_COLOR,
                    flat_shading=True,
                    material=SURFACE_MATERIAL,
                    cast_shadow=False,
                )
                if self._clickable:
                    handle.on_click(self._object_clicked)
                self._object_mesh = handle
            else:
                self._object_mesh = None
            self.relayout()

    # --- mission state ----------------------------------------------------------------
    def clear_mission(self) -> None:
        """Remove everything drawn about a mission (the building stays)."""
        with self._lock:
            scene = self.scene
            for name in ("/policy", "/robot", "/trail", "/detections"):
                scene.remove_by_name(name)
            for key in [k for k in self._label_items if k.startswith("det:")]:
                self._drop_label(key)
            self._search_nodes.clear()
            self._detection_nodes.clear()
            self._robot = None
            self._robot_xyz = None
            self._trail_len = 0
            self._route_key = None
            if self.layout is not None:
                self._color_rooms({rid: NO_BELIEF_COLOR for rid in self.layout.rooms})
                for rid in self.layout.rooms:
                    self._update_room_label(rid, None)
            self.relayout()

    def clear_policy(self) -> None:
        """The mission ended: its route and policy are no longer what the robot does."""
        with self._lock:
            self.scene.remove_by_name("/policy")
            self._search_nodes.clear()
            self._route_key = ("ended",)

    def draw(self, view: MissionView, changed: set[str], full: bool = False) -> None:
        """Redraw the aspects in `changed` (all of them when `full`)."""
        if self.layout is None:
            return
        with self._lock, self._atomic():
            if full or "belief" in changed:
                self._draw_belief(view.belief)
            if view.result is not None:
                if self._route_key != ("ended",):
                    self.clear_policy()
            elif full or "policy" in changed or "pose" in changed:
                self._draw_policy(view)
            if full or "pose" in changed:
                self._draw_pose(view, force_trail=full)
            if full or "detections" in changed:
                self._draw_detections(list(view.detections.values()))
            self.relayout()
        if self._flush is not None:
            self._flush()
        if "pose" in changed or full:
            self.pose_applied_at = time.time()

    def draw_belief(self, belief: dict[str, float]) -> None:
        """Colour and label the rooms by `belief` alone (a preview before any mission)."""
        if self.layout is None:
            return
        with self._lock:
            self._draw_belief(belief)
            self.relayout()

    def room_label_text(self, room: str) -> str | None:
        """The text the room's label shows now (None when hidden to keep things legible)."""
        shown = self._label_shown.get(f"room:{room}")
        return shown[0] if shown else None

    def _update_room_label(self, rid: str, p: float | None) -> None:
        assert self.layout is not None
        room = self.layout.rooms[rid]
        prio = 100.0 + 0.01 * Polygon(room.polygon).area + (20.0 * p if p is not None else 0.0)
        self._set_label(
            f"room:{rid}",
            f"/labels/{_safe(rid)}",
            (room.centroid[0], room.centroid[1], room.z + 0.3),
            room_label_texts(room.label, p),
            priority=prio,
        )

    def _draw_belief(self, belief: dict[str, float]) -> None:
        assert self.layout is not None
        self._color_rooms({rid: belief_color(belief.get(rid)) for rid in self.layout.rooms})
        for rid in self.layout.rooms:
            self._update_room_label(rid, belief.get(rid))

    def _draw_policy(self, view: MissionView) -> None:
        assert self.layout is not None
        scene = self.scene
        room = view.pose.room if view.pose is not None else None
        xy = (view.pose.x, view.pose.y) if view.pose is not None else None
        # The route starts at the robot: redraw it when the robot moved 0.5 m or the plan changed.
        key = (
            tuple(sorted((r, a.kind, a.room) for r, a in view.actions.items())),
            tuple(view.route),
            room,
            (round(xy[0] * 2), round(xy[1] * 2)) if xy else None,
            self.show_all_moves,
        )
        if key == self._route_key:
            return
        self._route_key = key
        drawing = policy_geometry(self.layout, view.actions, view.route, room, xy)
        if len(drawing.route):
            scene.add_arrows(
                "/policy/route",
                drawing.route,
                ROUTE_COLOR,
                shaft_radius=0.09,
                head_radius=0.26,
                head_length=0.45,
            )
        else:
            scene.remove_by_name("/policy/route")
        if len(drawing.moves) and self.show_all_moves:
            scene.add_arrows(
                "/policy/moves",
                drawing.moves,
                ARROW_COLOR,
                shaft_radius=0.025,
                head_radius=0.12,
                head_length=0.25,
            )
        else:
            scene.remove_by_name("/policy/moves")
        # Every "search here" ring in one node (one draw call).
        wanted = set(drawing.search)
        if wanted != self._search_nodes:
            if wanted:
                scene.add_line_segments(
                    "/policy/search",
                    np.concatenate(
                        [
                            ring_points(self.layout.room_point(r, ARROW_Z_M), 0.7)
                            for r in sorted(wanted)
                        ]
                    ),
                    SEARCH_COLOR,
                    thickness=0.1,
                )
            else:
                scene.remove_by_name("/policy/search")
            self._search_nodes = wanted

    def set_show_all_moves(self, show: bool, view: MissionView) -> None:
        with self._lock:
            self.show_all_moves = show
            if view.result is None and self.layout is not None:
                self._draw_policy(view)

    def _ensure_robot(self) -> Any:
        if self._robot is None:
            scene = self.scene
            self._robot = scene.add_frame("/robot", show_axes=False)
            circle = [
                (0.4 * math.cos(a), 0.4 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 17)[:-1]
            ]
            # The body and, just above the walls, a disc with a white heading arrow: seen
            # from any angle above, never hidden by a wall. One mesh (one draw call).
            angles = np.linspace(0, 2 * math.pi, 25)[:-1]
            disc = [(0.55 * math.cos(a), 0.55 * math.sin(a)) for a in angles]
            v, f = merge_meshes(
                [prism_mesh(circle, 0.0, 0.6), prism_mesh(disc, ROBOT_TOP_M - 0.04, 0.04)]
            )
            scene.add_mesh_simple(
                "/robot/body",
                v,
                f,
                color=ROBOT_COLOR,
                flat_shading=True,
                material=SURFACE_MATERIAL,
                cast_shadow=False,
            )
            scene.add_arrows(
                "/robot/heading",
                np.array([[[-0.35, 0.0, ROBOT_TOP_M + 0.06], [0.75, 0.0, ROBOT_TOP_M + 0.06]]]),
                HEADING_COLOR,
                shaft_radius=0.07,
                head_radius=0.2,
                head_length=0.35,
            )
            v, f = fov_mesh(self.fov_deg, self.fov_range_m)
            scene.add_mesh_simple(
                "/robot/fov",
                v,
                f,
                color=FOV_COLOR,
                opacity=0.3,
                side="double",
                cast_shadow=False,
                receive_shadow=False,
            )
        return self._robot

    def _draw_pose(self, view: MissionView, force_trail: bool = False) -> None:
        pose = view.pose
        if pose is None:
            return
        robot = self._ensure_robot()
        z = pose.z
        if self.layout is not None and pose.room in self.layout.rooms:
            z = self.layout.rooms[pose.room].z
        robot.position = (pose.x, pose.y, z + ROOM_SLAB_M)
        robot.wxyz = yaw_wxyz(pose.yaw)
        self._robot_xyz = (pose.x, pose.y, z + ROOM_SLAB_M)
        now = time.monotonic()
        grown = len(view.trail) - self._trail_len
        # The trail is re-sent whole; throttle it so 10+ Hz poses stay cheap.
        if len(view.trail) >= 2 and (
            force_trail or grown >= 8 or (grown > 0 and now - self._trail_drawn_at > 0.5)
        ):
            pts = [(x, y, z + ROOM_SLAB_M + 0.03) for x, y, _ in view.trail]
            self.scene.add_line_segments(
                "/trail", polyline_segments(pts), TRAIL_COLOR, thickness=0.12
            )
            self._trail_len = len(view.trail)
            self._trail_drawn_at = now

    def _draw_detections(self, detections: list[DetectionView]) -> None:
        scene = self.scene
        wanted = {f"/detections/{_safe(d.key)}": d for d in detections}
        for name in self._detection_nodes - wanted.keys():
            scene.remove_by_name(name)
            self._drop_label(f"det:{name}")
        for name, d in wanted.items():
            color = DETECTION_COLORS[d.status]
            radius = 0.3 if d.status == "confirmed" else 0.18
            z = max(d.position[2], radius)
            scene.add_icosphere(
                name,
                radius=radius,
                color=color,
                position=(d.position[0], d.position[1], z),
                cast_shadow=False,
            )
            prio = {"confirmed": 1000.0, "candidate": 900.0, "rejected": 500.0}[d.status]
            self._set_label(
                f"det:{name}",
                f"/detection-labels/{_safe(d.key)}",
                (d.position[0], d.position[1], z + radius + 0.15),
                detection_label_texts(d),
                priority=prio + d.confidence,
                scale=0.75,
            )
        self._detection_nodes = set(wanted)
