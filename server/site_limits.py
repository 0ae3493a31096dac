"""Site size limits: refuse a site file before any work is done on it.

A site's cost is set by its size: the scene graph samples a location node every
`DsgParams.spacing` metres over every room, the planner searches that graph, shapely works
on every polygon vertex. `check_site_limits(doc, limits)` reads the raw `seek.site/v1`
document (a dict, before `mission.site.site_from_dict` parses it) and refuses it when any
cap is exceeded:

- `max_rooms`: rooms in the file;
- `max_polygon_vertices`: vertices of any one room polygon;
- `max_extent_m`: width or depth of the site's bounding box (room polygons, boxes, objects,
  door points), in metres; a coordinate that is not a finite number counts as unbounded;
- `max_location_nodes`: location nodes the scene graph would sample, estimated from the
  rooms' areas (area / spacing^2 + 1 per room) before the graph is built, and counted
  exactly after it is built (`check_location_nodes`);
- `max_objects`: objects in the file.

The work each check does is linear in the document's size, and the body itself is capped by
`Settings.max_body_bytes`. A refusal is a `SiteLimitError` naming the limit, the value found
and the cap; the API answers it with a 422.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

LimitName = str


@dataclass(frozen=True)
class SiteLimits:
    """Caps on one site (defaults: see `server.settings.Settings`)."""

    max_rooms: int = 500
    max_polygon_vertices: int = 500
    max_extent_m: float = 1000.0
    max_location_nodes: int = 20_000
    max_objects: int = 2000
    spacing_m: float = 1.0
    """Location-node spacing the estimate assumes (`DsgParams.spacing`)."""


class SiteLimitError(ValueError):
    """A site exceeds one of its caps."""

    def __init__(self, limit: LimitName, value: float, maximum: float, where: str) -> None:
        self.limit = limit
        self.value = value
        self.maximum = maximum
        self.where = where
        super().__init__(
            f"{where}: {_fmt(value)} exceeds the limit {limit} = {_fmt(maximum)} "
            f"(set SEEK_SITE_{limit.upper()} to change it)"
        )

    def detail(self) -> dict[str, Any]:
        """The 422 item: field, limit, value, max, msg."""
        return {
            "field": self.where,
            "limit": self.limit,
            "value": self.value if math.isfinite(self.value) else str(self.value),
            "max": self.maximum,
            "msg": str(self),
        }


def _fmt(v: float) -> str:
    if isinstance(v, int) or (math.isfinite(v) and float(v).is_integer() and abs(v) < 1e15):
        return str(int(v))
    return f"{v:.6g}"


def _num(v: Any) -> float | None:
    """A coordinate as float; None when it is not a number at all (left to the parser)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    return float(v)


def _points(doc: dict[str, Any]) -> Iterator[tuple[str, float | None, float | None]]:
    """(where, x, y) of every 2D point the site places: polygon vertices, box corners,
    door points and object positions."""
    rooms = doc.get("rooms")
    for k, room in enumerate(rooms if isinstance(rooms, list) else []):
        if not isinstance(room, dict):
            continue
        poly = room.get("polygon")
        if isinstance(poly, list):
            for p in poly:
                if isinstance(p, list | tuple) and len(p) >= 2:
                    yield f"rooms[{k}].polygon", _num(p[0]), _num(p[1])
        c, s = room.get("center"), room.get("size")
        if (
            isinstance(c, list | tuple)
            and isinstance(s, list | tuple)
            and len(c) >= 2
            and len(s) >= 2
        ):
            cx, cy, sx, sy = _num(c[0]), _num(c[1]), _num(s[0]), _num(s[1])
            if None not in (cx, cy, sx, sy):
                assert cx is not None and cy is not None and sx is not None and sy is not None
                yield f"rooms[{k}].center", cx - sx / 2, cy - sy / 2
                yield f"rooms[{k}].center", cx + sx / 2, cy + sy / 2
    for key in ("connections", "objects"):
        items = doc.get(key)
        for k, item in enumerate(items if isinstance(items, list) else []):
            if not isinstance(item, dict):
                continue
            p = item.get("position")
            if isinstance(p, list | tuple) and len(p) >= 2:
                yield f"{key}[{k}].position", _num(p[0]), _num(p[1])


def _area(room: dict[str, Any]) -> float:
    """Footprint area of a raw room (shoelace for a polygon, width x depth for a box)."""
    poly = room.get("polygon")
    if isinstance(poly, list) and len(poly) >= 3:
        pts = [(p[0], p[1]) for p in poly if isinstance(p, list | tuple) and len(p) >= 2]
        if all(_num(x) is not None and _num(y) is not None for x, y in pts):
            twice = 0.0
            for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True):
                twice += float(x0) * float(y1) - float(x1) * float(y0)
            return abs(twice) / 2.0
    s = room.get("size")
    if isinstance(s, list | tuple) and len(s) >= 2 and _num(s[0]) and _num(s[1]):
        return abs(float(s[0]) * float(s[1]))
    return 0.0


def check_site_limits(doc: Any, limits: SiteLimits) -> None:
    """Raise `SiteLimitError` for the first cap the raw site document exceeds.

    Malformed parts (a room that is not an object, a coordinate that is a string) are left
    for the site parser to report; only their size is judged here.
    """
    if not isinstance(doc, dict):
        return
    rooms = doc.get("rooms")
    rooms = rooms if isinstance(rooms, list) else []
    if len(rooms) > limits.max_rooms:
        raise SiteLimitError("max_rooms", len(rooms), limits.max_rooms, "rooms")
    objects = doc.get("objects")
    n_objects = len(objects) if isinstance(objects, list) else 0
    if n_objects > limits.max_objects:
        raise SiteLimitError("max_objects", n_objects, limits.max_objects, "objects")
    for k, room in enumerate(rooms):
        poly = room.get("polygon") if isinstance(room, dict) else None
        if isinstance(poly, list) and len(poly) > limits.max_polygon_vertices:
            raise SiteLimitError(
                "max_polygon_vertices",
                len(poly),
                limits.max_polygon_vertices,
                f"rooms[{k}].polygon",
            )
    lo = [math.inf, math.inf]
    hi = [-math.inf, -math.inf]
    for where, x, y in _points(doc):
        for axis, v in enumerate((x, y)):
            if v is None:
                continue
            if not math.isfinite(v):
                raise SiteLimitError("max_extent_m", math.inf, limits.max_extent_m, where)
            lo[axis] = min(lo[axis], v)
            hi[axis] = max(hi[axis], v)
            span = hi[axis] - lo[axis]
            if span > limits.max_extent_m:
                raise SiteLimitError("max_extent_m", span, limits.max_extent_m, where)
    estimate = 0.0
    for room in rooms:
        if isinstance(room, dict):
            estimate += _area(room) / (limits.spacing_m**2) + 1.0
    if estimate > limits.max_location_nodes:
        raise SiteLimitError(
            "max_location_nodes", math.ceil(estimate), limits.max_location_nodes, "rooms"
        )


def check_location_nodes(n_nodes: int, limits: SiteLimits) -> None:
    """The exact count of the built scene graph's location nodes against its cap."""
    if n_nodes > limits.max_location_nodes:
        raise SiteLimitError("max_location_nodes", n_nodes, limits.max_location_nodes, "rooms")
