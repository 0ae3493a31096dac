"""AI2-THOR / ProcTHOR house JSON to a `seek.site/v1` site.

A ProcTHOR house (Deitke et al., "ProcTHOR", NeurIPS 2022) lists `rooms` (`id`,
`roomType`, `floorPolygon`), `walls` (`id`, `roomId`, `polygon`, optional `empty` for an
open wall), `doors` (`room0`, `room1`, `wall0`, `holePolygon`) and `objects` whose `id`
starts with the object type (`Bed|4|2`, `Houseplant_7|4|2|0`), small ones nested under
`children`. Positions are metres in Unity's frame: y is up and the floor plane is (x, z).

Mapping (pure: a decoded dict in, a validated `Site` out):

- frame: site (x, y, z) = THOR (x, z, y). Swapping two axes turns Unity's left-handed frame
  into the right-handed, z-up frame of Contract 1; seen from above the plan is unchanged.
- rooms: one per THOR room, id kept, label from `roomType` ("LivingRoom" -> "Living
  Room"), polygon from `floorPolygon`; one floor "F1" whose height is the tallest wall.
- connections: a door between two different rooms becomes a `door` connection at the
  door's centre on its wall (the hole's x offsets run along the wall from its first base
  point), width the hole's width; a door with room0 == room1 leads outside and is skipped.
  Two `empty` walls on the same segment of two rooms become an `opening` connection at
  the segment's middle, width its length.
- objects: every object and every child, recursively; the class is the id prefix made
  readable ("CellPhone" -> "cell phone", "Wall_Decor_Photo_3V" -> "wall decor photo",
  "RoboTHOR_chair_mella" -> "chair", "CountertopIx" -> "countertop"); the room is the one
  whose floor polygon contains the object (else the nearest); size is not in the format,
  so the site default (0.3 m cube) is used.

Bad input raises `ProcthorError` naming the field and the id at fault.
"""

from __future__ import annotations

import math
import re
from typing import Any

from shapely.geometry import LineString, Point, Polygon

from mission.site import Site, SiteError, site_from_dict


class ProcthorError(ValueError):
    """A ProcTHOR house that cannot be imported; the message names the field at fault."""


_ROBOTHOR_BASES = (
    ("diningtable", "dining table"),
    ("sidetable", "side table"),
    ("coffeetable", "coffee table"),
    ("floorlamp", "floor lamp"),
    ("armchair", "armchair"),
    ("daybed", "bed"),
    ("baseballbat", "baseball bat"),
    ("basketball", "basketball"),
    ("tvstand", "tv stand"),
    ("dresser", "dresser"),
    ("shelving", "shelving unit"),
    ("chair", "chair"),
    ("desk", "desk"),
    ("sofa", "sofa"),
    ("bed", "bed"),
    ("table", "table"),
    ("lamp", "lamp"),
)
_ALIASES = {
    "arm chair": "armchair",
    "houseplant": "house plant",
    "bin": "trash can",
    "garbage can": "trash can",
    "t v stand": "tv stand",
    "fridge": "refrigerator",
    "basket ball": "basketball",
}


def object_class(object_id: str) -> str:
    """The readable object class of a THOR object id (its prefix before the first '|')."""
    prefix = object_id.split("|", 1)[0].strip()
    if not prefix:
        raise ProcthorError(f"object id {object_id!r} has no type prefix")
    m = re.match(r"(?i)robothor_?(.*)", prefix)
    if m:
        compact = re.sub(r"[^a-z]", "", m.group(1).lower())
        for key, label in _ROBOTHOR_BASES:
            if key in compact:
                return label
        prefix = m.group(1) or prefix
    if re.match(r"(?i)countertop", prefix):
        return "countertop"
    prefix = re.sub(r"(_\d+[A-Za-z]?)+$", "", prefix)
    words = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", prefix)
    words = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1 \2", words)
    label = " ".join(words.replace("_", " ").lower().split())
    return _ALIASES.get(label, label)


def room_label(room_type: str) -> str:
    """ "LivingRoom" -> "Living Room"."""
    return " ".join(re.sub(r"([a-z])([A-Z])", r"\1 \2", room_type).replace("_", " ").split())


def _xz(p: Any, where: str) -> tuple[float, float]:
    try:
        x, z = float(p["x"]), float(p["z"])
    except (TypeError, KeyError, ValueError):
        raise ProcthorError(f"{where}: expected a point with numeric x and z, got {p!r}") from None
    if not (math.isfinite(x) and math.isfinite(z)):
        raise ProcthorError(f"{where}: coordinates must be finite, got {p!r}")
    return (x, z)


def _base_segment(
    wall: dict[str, Any], where: str
) -> tuple[tuple[float, float], tuple[float, float]]:
    """A wall's two floor points (lowest y), in polygon order."""
    poly = wall.get("polygon")
    if not isinstance(poly, list) or len(poly) < 2:
        raise ProcthorError(f"{where}.polygon: a wall needs at least two points")
    ys = [float(p.get("y", 0.0)) for p in poly]
    low = min(ys)
    base = [_xz(p, where) for p, y in zip(poly, ys, strict=True) if abs(y - low) < 1e-6]
    uniq: list[tuple[float, float]] = []
    for b in base:
        if not any(math.dist(b, u) < 1e-6 for u in uniq):
            uniq.append(b)
    if len(uniq) < 2:
        raise ProcthorError(f"{where}.polygon: no two distinct base points")
    return uniq[0], uniq[1]


def site_from_procthor(house: Any, name: str) -> Site:
    """Convert a decoded ProcTHOR house to a validated `Site` (see the module docstring)."""
    if not isinstance(house, dict):
        raise ProcthorError("top level must be a JSON object (a ProcTHOR house)")
    rooms_in = house.get("rooms")
    if not isinstance(rooms_in, list) or not rooms_in:
        raise ProcthorError("rooms: a house needs a non-empty list of rooms")
    rooms: list[dict[str, Any]] = []
    polys: dict[str, Polygon] = {}
    for k, r in enumerate(rooms_in):
        where = f"rooms[{k}]"
        if not isinstance(r, dict) or not isinstance(r.get("id"), str):
            raise ProcthorError(f"{where}: a room needs a string id")
        rid = r["id"]
        where = f"rooms[{k}] (id {rid!r})"
        fp = r.get("floorPolygon")
        if not isinstance(fp, list) or len(fp) < 3:
            raise ProcthorError(f"{where}.floorPolygon: needs at least 3 points")
        pts = [_xz(p, f"{where}.floorPolygon[{i}]") for i, p in enumerate(fp)]
        rt = r.get("roomType")
        label = room_label(rt) if isinstance(rt, str) and rt.strip() else "Room"
        rooms.append({"id": rid, "label": label, "floor": "F1", "polygon": [list(p) for p in pts]})
        polys[rid] = Polygon(pts)
    walls_in = house.get("walls", [])
    if not isinstance(walls_in, list):
        raise ProcthorError("walls: must be a list")
    walls: dict[str, dict[str, Any]] = {}
    height = 0.0
    for k, w in enumerate(walls_in):
        if not isinstance(w, dict) or not isinstance(w.get("id"), str):
            raise ProcthorError(f"walls[{k}]: a wall needs a string id")
        walls[w["id"]] = w
        for p in w.get("polygon", []) or []:
            if isinstance(p, dict) and isinstance(p.get("y"), int | float):
                height = max(height, float(p["y"]))
    conns: list[dict[str, Any]] = []
    for k, d in enumerate(house.get("doors", []) or []):
        where = f"doors[{k}]"
        if not isinstance(d, dict):
            raise ProcthorError(f"{where}: must be an object")
        where = f"doors[{k}] (id {d.get('id')!r})"
        a, b = d.get("room0"), d.get("room1")
        if a not in polys or b not in polys:
            raise ProcthorError(f"{where}: room0/room1 {a!r}/{b!r} is not a room of the house")
        if a == b:
            continue  # a door to the outside
        conn: dict[str, Any] = {"rooms": [a, b], "kind": "door"}
        wall = walls.get(str(d.get("wall0"))) or walls.get(str(d.get("wall1")))
        hole = d.get("holePolygon")
        if wall is not None and isinstance(hole, list) and len(hole) >= 2:
            p0, p1 = _base_segment(wall, f"walls (id {wall['id']!r})")
            h0 = float(hole[0].get("x", 0.0))
            h1 = float(hole[1].get("x", 0.0))
            length = math.dist(p0, p1)
            t = (h0 + h1) / 2 / length if length > 0 else 0.5
            pos = (p0[0] + t * (p1[0] - p0[0]), p0[1] + t * (p1[1] - p0[1]))
            on_both = all(polys[r].exterior.distance(Point(pos)) < 0.05 for r in (a, b))
            if on_both:
                conn["position"] = [round(pos[0], 4), round(pos[1], 4)]
            if abs(h1 - h0) > 0:
                conn["width"] = round(abs(h1 - h0), 4)
        conns.append(conn)
    # open walls: two `empty` walls of different rooms on the same segment
    open_walls: dict[tuple[tuple[float, float], tuple[float, float]], set[str]] = {}
    for wid, w in walls.items():
        if not w.get("empty"):
            continue
        rid = w.get("roomId")
        if rid not in polys:
            continue
        p0, p1 = _base_segment(w, f"walls (id {wid!r})")
        key = tuple(sorted((tuple(round(c, 2) for c in p0), tuple(round(c, 2) for c in p1))))
        open_walls.setdefault(key, set()).add(rid)  # type: ignore[arg-type]
    joined = {frozenset(c["rooms"]) for c in conns}
    for (p0, p1), rids in sorted(open_walls.items()):
        rs = sorted(rids)
        for i in range(len(rs)):
            for j in range(i + 1, len(rs)):
                pair = frozenset((rs[i], rs[j]))
                if pair in joined:
                    continue
                mid = LineString([p0, p1]).interpolate(0.5, normalized=True)
                conns.append(
                    {
                        "rooms": [rs[i], rs[j]],
                        "position": [round(mid.x, 4), round(mid.y, 4)],
                        "width": round(math.dist(p0, p1), 4),
                        "kind": "opening",
                    }
                )
                joined.add(pair)
    objects: list[dict[str, Any]] = []

    def add(o: Any, where: str) -> None:
        if not isinstance(o, dict) or not isinstance(o.get("id"), str):
            raise ProcthorError(f"{where}: an object needs a string id")
        oid = o["id"]
        pos = o.get("position")
        if not isinstance(pos, dict):
            raise ProcthorError(f"{where} (id {oid!r}).position: missing")
        x, z = _xz(pos, f"{where} (id {oid!r}).position")
        try:
            y = float(pos.get("y", 0.0))
        except (TypeError, ValueError):
            raise ProcthorError(f"{where} (id {oid!r}).position.y: not a number") from None
        pt = Point(x, z)
        inside = [rid for rid, p in polys.items() if p.covers(pt)]
        room = inside[0] if inside else min(polys, key=lambda rid: polys[rid].distance(pt))
        objects.append(
            {
                "id": oid,
                "label": object_class(oid),
                "room": room,
                "position": [round(x, 4), round(z, 4), round(y, 4)],
            }
        )
        for i, c in enumerate(o.get("children", []) or []):
            add(c, f"{where} (id {oid!r}).children[{i}]")

    for k, o in enumerate(house.get("objects", []) or []):
        add(o, f"objects[{k}]")
    doc = {
        "schema": "seek.site/v1",
        "name": name,
        "building_type": "home",  # ProcTHOR generates houses only
        "floors": [
            {"id": "F1", "elevation": 0.0, "height": round(height, 3) if height > 0 else 2.8}
        ],
        "rooms": rooms,
        "connections": conns,
        "objects": objects,
    }
    try:
        return site_from_dict(doc)
    except SiteError as exc:
        raise ProcthorError(f"the imported site is invalid: {exc}") from exc
