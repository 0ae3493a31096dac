"""Scene: the 3D building, the room probabilities, the policy and the robot in viser.

Two halves. The pure half turns a site document (Contract 1, as `GET /api/sites/{id}`
returns it) into a `SiteLayout` (room prisms, walls with door gaps, label anchors) and
the policy into arrows and "search here" rings; it is tested without a browser. The
`SceneView` half owns the viser scene nodes and redraws only the aspects a
`MissionView.apply` reported as changed.

Scene tree names (stable, the browser tests read them):
`/building/...` (floors, walls, doors, labels), `/rooms/<id>` (coloured prism),
`/labels/<id>`, `/objects/<id>` (remembered object nodes), `/policy/arrows`,
`/policy/search/<room>`, `/policy/route`, `/robot` (body, nose, `/robot/fov`),
`/trail`, `/detections/<key>`.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
import shapely.ops
from shapely.geometry import LineString, Point, Polygon

from console.state import DetectionView, MissionView, PolicyAction

if TYPE_CHECKING:
    import viser

ROOM_SLAB_M = 0.12
WALL_HEIGHT_M = 1.1
WALL_THICKNESS_M = 0.08
WALL_INSET_M = 0.05
DOOR_WIDTH_DEFAULT_M = 0.9
ARROW_Z_M = 0.9
ROUTE_Z_M = 1.05
FOV_DEG_DEFAULT = 90.0
FOV_RANGE_DEFAULT_M = 3.0

# Colour ramp of P(y_G): pale blue (unlikely) -> yellow -> red (likely).
_RAMP: tuple[tuple[float, tuple[int, int, int]], ...] = (
    (0.0, (222, 235, 247)),
    (0.33, (254, 224, 139)),
    (0.66, (252, 141, 89)),
    (1.0, (215, 48, 39)),
)
NO_BELIEF_COLOR = (205, 205, 205)
ROUTE_COLOR = (255, 120, 0)
ARROW_COLOR = (40, 60, 160)
SEARCH_COLOR = (20, 140, 60)
ROBOT_COLOR = (60, 20, 120)
TRAIL_COLOR = (0, 170, 200)
FOV_COLOR = (0, 200, 255)
DETECTION_COLORS = {
    "candidate": (255, 190, 0),
    "confirmed": (0, 200, 70),
    "rejected": (150, 150, 150),
}
OBJECT_COLOR = (120, 90, 170)


def belief_color(p: float | None) -> tuple[int, int, int]:
    """RGB of a room whose P(y_G) is `p` (grey when unknown); monotone along the ramp."""
    if p is None or not math.isfinite(p):
        return NO_BELIEF_COLOR
    p = min(1.0, max(0.0, p))
    for (p0, c0), (p1, c1) in zip(_RAMP, _RAMP[1:], strict=False):
        if p <= p1:
            f = (p - p0) / (p1 - p0)
            return (
                round(c0[0] + f * (c1[0] - c0[0])),
                round(c0[1] + f * (c1[1] - c0[1])),
                round(c0[2] + f * (c1[2] - c0[2])),
            )
    return _RAMP[-1][1]


def legend_html() -> str:
    """The colour legend of P(y_G) and the policy symbols, as GUI HTML."""
    stops = ", ".join(f"rgb{belief_color(p)} {round(p * 100)}%" for p, _ in _RAMP)
    return (
        "<div style='font-size:0.8em'>"
        "<b>P(target in room)</b>"
        f"<div style='height:12px;border-radius:3px;background:linear-gradient(to right,{stops})'>"
        "</div>"
        "<div style='display:flex;justify-content:space-between'><span>0</span>"
        "<span>0.5</span><span>1</span></div>"
        f"<div><span style='color:rgb{ARROW_COLOR}'>&#10148;</span> policy: move to room "
        f"&nbsp; <span style='color:rgb{SEARCH_COLOR}'>&#9711;</span> search here</div>"
        f"<div><span style='color:rgb{ROUTE_COLOR}'>&#9473;</span> current route "
        f"&nbsp; <span style='color:rgb{TRAIL_COLOR}'>&#9473;</span> robot path</div>"
        f"<div><span style='color:rgb{DETECTION_COLORS['candidate']}'>&#9679;</span> candidate "
        f"&nbsp; <span style='color:rgb{DETECTION_COLORS['confirmed']}'>&#9679;</span> confirmed"
        f" &nbsp; <span style='color:rgb{OBJECT_COLOR}'>&#9632;</span> remembered object</div>"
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


def policy_geometry(
    layout: SiteLayout, actions: dict[str, PolicyAction]
) -> tuple[np.ndarray, list[str]]:
    """Arrows (N, 2, 3) from each room to the room its move goes to; rooms to search.

    Arrows stop short of the room centres so the head stays visible beside the label.
    """
    arrows = []
    search = []
    for room, act in actions.items():
        if room not in layout.rooms:
            continue
        if act.kind == "search" or act.room == room:
            search.append(room)
            continue
        if act.room not in layout.rooms:
            continue
        p0 = np.array(layout.room_point(room, ARROW_Z_M))
        p1 = np.array(layout.room_point(act.room, ARROW_Z_M))
        d = p1 - p0
        dist = float(np.linalg.norm(d))
        if dist < 1e-6:
            search.append(room)
            continue
        shrink = min(0.6, dist * 0.2)
        u = d / dist
        arrows.append((p0 + u * shrink, p1 - u * shrink))
    arr = np.asarray(arrows, dtype=np.float32).reshape(-1, 2, 3)
    return arr, search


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


def route_points(
    layout: SiteLayout, route: list[str], room: str | None
) -> list[tuple[float, float, float]]:
    """The current plan's route through room centres, from the robot's room when known."""
    rooms = ([room] if room in layout.rooms else []) + [r for r in route if r in layout.rooms]
    pts: list[tuple[float, float, float]] = []
    for r in rooms:
        p = layout.room_point(r, ROUTE_Z_M)
        if not pts or math.dist(pts[-1], p) > 1e-6:
            pts.append(p)
    return pts


def fov_mesh(fov_deg: float, range_m: float, n: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A flat wedge in the robot frame (x forward), the sensor's field of view."""
    half = math.radians(fov_deg) / 2
    verts = [(0.0, 0.0, 0.02)]
    for k in range(n + 1):
        a = -half + 2 * half * k / n
        verts.append((range_m * math.cos(a), range_m * math.sin(a), 0.02))
    faces = [(0, k, k + 1) for k in range(1, n + 1)]
    return np.asarray(verts, np.float32), np.asarray(faces, np.uint32)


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


class SceneView:
    """Owns the viser scene nodes; `draw(view, changed)` redraws what changed."""

    def __init__(
        self,
        server: viser.ViserServer,
        fov_deg: float = FOV_DEG_DEFAULT,
        fov_range_m: float = FOV_RANGE_DEFAULT_M,
    ):
        self.server = server
        self.layout: SiteLayout | None = None
        self.fov_deg = fov_deg
        self.fov_range_m = fov_range_m
        self._lock = threading.RLock()
        self._rooms: dict[str, Any] = {}
        self._labels: dict[str, Any] = {}
        self._search_nodes: set[str] = set()
        self._detection_nodes: set[str] = set()
        self._object_nodes: set[str] = set()
        self._robot: Any = None
        self._trail_len = 0
        self._trail_drawn_at = 0.0
        self._route_room: str | None = None
        self.pose_applied_at: float | None = None  # wall clock of the last pose drawn

    # --- building ---------------------------------------------------------------------
    def build(
        self, layout: SiteLayout, objects: list[tuple[str, str, tuple[float, float, float]]]
    ) -> None:
        """Draw the building from scratch (a new site was selected)."""
        with self._lock:
            scene = self.server.scene
            for name in (
                "/building",
                "/rooms",
                "/labels",
                "/objects",
                "/policy",
                "/robot",
                "/trail",
                "/detections",
            ):
                scene.remove_by_name(name)
            self._rooms.clear()
            self._labels.clear()
            self._search_nodes.clear()
            self._detection_nodes.clear()
            self._object_nodes.clear()
            self._robot = None
            self._trail_len = 0
            self.layout = layout
            x0, y0, x1, y1 = layout.bounds
            cx, cy, cz = layout.center
            scene.add_grid(
                "/building/ground",
                width=(x1 - x0) + 4,
                height=(y1 - y0) + 4,
                position=(cx, cy, cz - 0.01),
                cell_size=1.0,
                section_size=5.0,
            )
            for rid, room in layout.rooms.items():
                v, f = prism_mesh(room.polygon, room.z, ROOM_SLAB_M)
                self._rooms[rid] = scene.add_mesh_simple(
                    f"/rooms/{_safe(rid)}",
                    v,
                    f,
                    color=NO_BELIEF_COLOR,
                    flat_shading=True,
                    cast_shadow=False,
                )
                self._labels[rid] = scene.add_label(
                    f"/labels/{_safe(rid)}",
                    self._label_text(room, None),
                    position=(room.centroid[0], room.centroid[1], room.z + 0.3),
                    anchor="center-center",
                    font_screen_scale=0.7,
                )
            v, f = walls_mesh(layout.walls, WALL_HEIGHT_M, WALL_THICKNESS_M)
            if len(v):
                scene.add_mesh_simple(
                    "/building/walls",
                    v,
                    f,
                    color=(235, 235, 240),
                    opacity=0.85,
                    flat_shading=True,
                    side="double",
                    cast_shadow=False,
                )
            if layout.doors:
                # One mesh for all door markers: fewer draw calls for software WebGL.
                parts = [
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
                offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
                scene.add_mesh_simple(
                    "/building/doors",
                    np.concatenate([v for v, _ in parts]),
                    np.concatenate(
                        [f + o for (_, f), o in zip(parts, offsets, strict=True)]
                    ).astype(np.uint32),
                    color=(120, 80, 40),
                    flat_shading=True,
                    cast_shadow=False,
                )
            self.draw_objects(objects)
            scene.set_up_direction("+z")
            # No shadows: they cost frame time on software WebGL (CI, remote desktops).
            scene.configure_default_lights(cast_shadow=False)

    @staticmethod
    def _label_text(room: RoomShape, p: float | None) -> str:
        return f"{room.label}\nP={p:.2f}" if p is not None else room.label

    def draw_objects(self, objects: list[tuple[str, str, tuple[float, float, float]]]) -> None:
        """The object nodes the site remembers from earlier deployments."""
        with self._lock:
            scene = self.server.scene
            for name in self._object_nodes:
                scene.remove_by_name(name)
            self._object_nodes.clear()
            for oid, label, pos in objects:
                name = f"/objects/{_safe(oid)}"
                scene.add_box(
                    name,
                    color=OBJECT_COLOR,
                    dimensions=(0.22, 0.22, 0.22),
                    position=(pos[0], pos[1], max(pos[2], 0.11)),
                    cast_shadow=False,
                )
                scene.add_label(
                    f"{name}/label",
                    label,
                    position=(0.0, 0.0, 0.25),
                    anchor="bottom-center",
                    font_screen_scale=0.6,
                )
                self._object_nodes.add(name)

    # --- mission state ----------------------------------------------------------------
    def clear_mission(self) -> None:
        """Remove everything drawn about a mission (the building stays)."""
        with self._lock:
            scene = self.server.scene
            for name in ("/policy", "/robot", "/trail", "/detections"):
                scene.remove_by_name(name)
            self._search_nodes.clear()
            self._detection_nodes.clear()
            self._robot = None
            self._trail_len = 0
            if self.layout is not None:
                for rid, h in self._rooms.items():
                    h.color = NO_BELIEF_COLOR
                    self._labels[rid].text = self._label_text(self.layout.rooms[rid], None)

    def draw(self, view: MissionView, changed: set[str], full: bool = False) -> None:
        """Redraw the aspects in `changed` (all of them when `full`)."""
        if self.layout is None:
            return
        with self._lock, self.server.atomic():
            if full or "belief" in changed:
                self._draw_belief(view.belief)
            if full or "policy" in changed:
                self._draw_policy(view)
            room = view.pose.room if view.pose is not None else None
            if full or "policy" in changed or room != self._route_room:
                self._route_room = room
                self._draw_route(view)
            if full or "pose" in changed:
                self._draw_pose(view, force_trail=full)
            if full or "detections" in changed:
                self._draw_detections(list(view.detections.values()))
        if "pose" in changed or full:
            self.pose_applied_at = time.time()

    def draw_belief(self, belief: dict[str, float]) -> None:
        """Colour and label the rooms by `belief` alone (a preview before any mission)."""
        if self.layout is None:
            return
        with self._lock:
            self._draw_belief(belief)

    def _draw_belief(self, belief: dict[str, float]) -> None:
        assert self.layout is not None
        for rid, handle in self._rooms.items():
            p = belief.get(rid)
            color = belief_color(p)
            if tuple(handle.color) != color:
                handle.color = color
            text = self._label_text(self.layout.rooms[rid], p)
            if self._labels[rid].text != text:
                self._labels[rid].text = text

    def _draw_policy(self, view: MissionView) -> None:
        assert self.layout is not None
        scene = self.server.scene
        arrows, search = policy_geometry(self.layout, view.actions)
        if len(arrows):
            scene.add_arrows(
                "/policy/arrows",
                arrows,
                ARROW_COLOR,
                shaft_radius=0.05,
                head_radius=0.14,
                head_length=0.3,
            )
        else:
            scene.remove_by_name("/policy/arrows")
        wanted = {f"/policy/search/{_safe(r)}": r for r in search}
        for name in self._search_nodes - wanted.keys():
            scene.remove_by_name(name)
        for name, room in wanted.items():
            if name not in self._search_nodes:
                scene.add_line_segments(
                    name,
                    ring_points(self.layout.room_point(room, ARROW_Z_M), 0.6),
                    SEARCH_COLOR,
                    thickness=0.08,
                )
        self._search_nodes = set(wanted)

    def _draw_route(self, view: MissionView) -> None:
        assert self.layout is not None
        scene = self.server.scene
        pts = route_points(
            self.layout, view.route, view.pose.room if view.pose is not None else None
        )
        seg = polyline_segments(pts)
        if len(seg):
            scene.add_line_segments("/policy/route", seg, ROUTE_COLOR, thickness=0.12)
        else:
            scene.remove_by_name("/policy/route")

    def _ensure_robot(self) -> Any:
        if self._robot is None:
            scene = self.server.scene
            self._robot = scene.add_frame("/robot", show_axes=False)
            circle = [
                (0.4 * math.cos(a), 0.4 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 17)[:-1]
            ]
            v, f = prism_mesh(circle, 0.0, 0.6)
            scene.add_mesh_simple("/robot/body", v, f, color=ROBOT_COLOR, flat_shading=True)
            scene.add_box(
                "/robot/nose",
                color=(255, 60, 60),
                dimensions=(0.35, 0.16, 0.12),
                position=(0.45, 0.0, 0.55),
            )
            # A tall pin over the robot so it is found at a glance from far above.
            scene.add_cylinder(
                "/robot/pin",
                radius=0.06,
                height=1.6,
                color=ROBOT_COLOR,
                position=(0.0, 0.0, 1.4),
                cast_shadow=False,
            )
            scene.add_icosphere(
                "/robot/pin_head", radius=0.3, color=(230, 0, 180), position=(0.0, 0.0, 2.3)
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
        now = time.monotonic()
        grown = len(view.trail) - self._trail_len
        # The trail is re-sent whole; throttle it so 10+ Hz poses stay cheap.
        if len(view.trail) >= 2 and (
            force_trail or grown >= 8 or (grown > 0 and now - self._trail_drawn_at > 0.5)
        ):
            pts = [(x, y, z + ROOM_SLAB_M + 0.03) for x, y, _ in view.trail]
            self.server.scene.add_line_segments(
                "/trail", polyline_segments(pts), TRAIL_COLOR, thickness=0.12
            )
            self._trail_len = len(view.trail)
            self._trail_drawn_at = now

    def _draw_detections(self, detections: list[DetectionView]) -> None:
        scene = self.server.scene
        wanted = {f"/detections/{_safe(d.key)}": d for d in detections}
        for name in self._detection_nodes - wanted.keys():
            scene.remove_by_name(name)
        for name, d in wanted.items():
            color = DETECTION_COLORS[d.status]
            radius = 0.22 if d.status == "confirmed" else 0.16
            scene.add_icosphere(
                name,
                radius=radius,
                color=color,
                position=(d.position[0], d.position[1], max(d.position[2], radius)),
                cast_shadow=False,
            )
            scene.add_label(
                f"{name}/label",
                f"{d.label} {d.confidence:.2f} ({d.status})",
                position=(0.0, 0.0, radius + 0.1),
                anchor="bottom-center",
                font_screen_scale=0.7,
            )
        self._detection_nodes = set(wanted)
