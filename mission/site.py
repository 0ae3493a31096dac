"""Site files (`seek.site/v1`): the building a mission runs in.

A site is one building: floors, rooms (a 2D polygon on a floor, or a 3D box), the
connections (doors, openings, stairs) between rooms, and optional ground-truth objects that
only simulators and benchmarks read. This module is the pydantic model of Contract 1 of
ARCHITECTURE.md plus its semantic checks; every importer produces a `Site` and every
consumer reads one.

Validation is split in two, so that callers get every problem at once:

- `Site.model_validate(...)` checks shapes and types (pydantic) and raises
  `pydantic.ValidationError` naming the field at fault.
- `check_site(site)` checks meaning (unknown ids, geometry, reachability) and returns a
  list of `SiteIssue`, errors and warnings, each naming the id at fault.
  `parse_site_text` runs both and raises `SiteError` when any error is present.

Every problem is reported in one pass: when the shape check fails, the references that
can still be read (connections and objects naming rooms) are checked too, and a
non-finite number (NaN, Infinity) names where it is (room id and line/column). Warnings:
an object outside its room, a door `position` more than `DOOR_TOLERANCE_M` (1 m) from
either room's footprint (the robot would walk to a door that is not there), and two rooms
on a floor overlapping by more than `OVERLAP_FRACTION` (10 %) of the smaller one.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from shapely.geometry import LinearRing, Point, Polygon
from shapely.validation import explain_validity

from mission.building_type import BuildingType, normalize_building_type

SCHEMA_ID: Literal["seek.site/v1"] = "seek.site/v1"
MAX_FILE_BYTES = 50 * 1024 * 1024
MAX_JSON_DEPTH = 32

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


def _finite(values: Iterable[float], what: str) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f"{what} must be finite numbers, got {v!r}")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Floor(_Strict):
    """One storey; `elevation` is the floor's z in metres, `height` its ceiling height."""

    id: str = Field(min_length=1)
    elevation: float = 0.0
    height: float = Field(default=2.8, gt=0)
    label: str | None = None

    @field_validator("elevation", "height")
    @classmethod
    def _check_finite(cls, v: float) -> float:
        _finite([v], "floor elevation/height")
        return v


class Room(_Strict):
    """A room or region: `polygon` (2D on its floor) or a box (`center` 3D + `size` 3D)."""

    id: str = Field(min_length=1)
    label: str
    floor: str | None = None
    polygon: list[Vec2] | None = None
    center: Vec3 | None = None
    size: Vec3 | None = None

    @field_validator("label")
    @classmethod
    def _label_not_blank(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("label must not be empty")
        return v

    @field_validator("polygon")
    @classmethod
    def _polygon_finite(cls, v: list[Vec2] | None) -> list[Vec2] | None:
        if v is not None:
            _finite([c for p in v for c in p], "polygon coordinates")
        return v

    @field_validator("center", "size")
    @classmethod
    def _box_finite(cls, v: Vec3 | None) -> Vec3 | None:
        if v is not None:
            _finite(v, "box center/size")
        return v

    @model_validator(mode="after")
    def _has_geometry(self) -> Room:
        has_box = self.center is not None and self.size is not None
        if self.polygon is None and not has_box:
            raise ValueError(f"room {self.id!r} has neither a polygon nor a box (center + size)")
        if self.polygon is None and (self.center is None) != (self.size is None):
            raise ValueError(f"room {self.id!r}: a box needs both center and size")
        if self.size is not None and min(self.size) <= 0:
            raise ValueError(f"room {self.id!r}: box size must be positive, got {self.size}")
        return self

    def footprint(self) -> Polygon:
        """The room's 2D footprint (x, y) as a shapely polygon."""
        if self.polygon is not None:
            return Polygon(self.polygon)
        assert self.center is not None and self.size is not None
        cx, cy, _ = self.center
        sx, sy, _ = self.size
        return Polygon(
            [
                (cx - sx / 2, cy - sy / 2),
                (cx + sx / 2, cy - sy / 2),
                (cx + sx / 2, cy + sy / 2),
                (cx - sx / 2, cy + sy / 2),
            ]
        )


class Connection(_Strict):
    """A passage between two rooms: a door point (`position`), a `width`, or a fixed `length`."""

    rooms: tuple[str, str]
    position: Vec2 | None = None
    width: float | None = Field(default=None, gt=0)
    length: float | None = Field(default=None, ge=0)
    kind: Literal["door", "opening", "stairs", "elevator"] | None = None

    @field_validator("position")
    @classmethod
    def _pos_finite(cls, v: Vec2 | None) -> Vec2 | None:
        if v is not None:
            _finite(v, "connection position")
        return v

    @field_validator("width", "length")
    @classmethod
    def _num_finite(cls, v: float | None) -> float | None:
        if v is not None:
            _finite([v], "connection width/length")
        return v


class SiteObject(_Strict):
    """A ground-truth object instance (read by simulators and benchmarks, never the planner)."""

    id: str = Field(min_length=1)
    label: str
    room: str
    position: Vec3
    size: Vec3 = (0.3, 0.3, 0.3)

    @field_validator("label")
    @classmethod
    def _label_not_blank(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("label must not be empty")
        return v

    @field_validator("position", "size")
    @classmethod
    def _vec_finite(cls, v: Vec3) -> Vec3:
        _finite(v, "object position/size")
        return v


class Site(_Strict):
    """A `seek.site/v1` document: one building."""

    schema_: Literal["seek.site/v1"] = Field(default=SCHEMA_ID, alias="schema")
    name: str = Field(min_length=1)
    building_type: str | None = Field(
        default=None,
        max_length=200,
        description=(
            "Free text, the kind of building ('home', 'office', 'warehouse', 'clinic', ...);"
            " mapped onto home/office/industrial/hospital/school/retail/unknown by"
            " mission.building_type.normalize_building_type. Absent means unknown."
        ),
    )
    floors: list[Floor] = Field(default_factory=list)
    rooms: list[Room] = Field(min_length=1)
    connections: list[Connection] = Field(default_factory=list)
    objects: list[SiteObject] = Field(default_factory=list)

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    @field_validator("building_type")
    @classmethod
    def _building_type_not_blank(cls, v: str | None) -> str | None:
        if v is not None and not v.strip():
            raise ValueError("building_type must not be empty (leave it out when unknown)")
        return v

    def building_kind(self) -> BuildingType:
        """`building_type` normalised onto the closed set ("unknown" when absent)."""
        return normalize_building_type(self.building_type)

    def room(self, room_id: str) -> Room:
        for r in self.rooms:
            if r.id == room_id:
                return r
        raise KeyError(room_id)

    def room_ids(self) -> list[str]:
        return [r.id for r in self.rooms]

    def floor_of(self, room: Room) -> Floor:
        """The room's floor; a box room on no listed floor sits at its box's bottom."""
        for f in self.floors:
            if f.id == room.floor:
                return f
        if self.floors and room.floor is None:
            return self.floors[0]
        if room.polygon is None and room.center is not None and room.size is not None:
            return Floor(
                id=room.floor or "F0",
                elevation=room.center[2] - room.size[2] / 2,
                height=room.size[2],
            )
        return Floor(id=room.floor or "F0")

    def to_json(self, indent: int | None = 2) -> str:
        return self.model_dump_json(by_alias=True, exclude_none=True, indent=indent)

    def to_dict(self) -> dict[str, Any]:
        return self.model_dump(by_alias=True, exclude_none=True, mode="json")


@dataclass(frozen=True)
class SiteIssue:
    """One problem found in a site: `level` error refuses the file, warning only reports."""

    level: Literal["error", "warning"]
    where: str
    message: str

    def __str__(self) -> str:
        return f"{self.level}: {self.where}: {self.message}"


class SiteError(ValueError):
    """A site file that cannot be used; `issues` lists every problem found."""

    def __init__(self, issues: list[SiteIssue]):
        self.issues = issues
        errors = [i for i in issues if i.level == "error"]
        super().__init__("; ".join(str(i) for i in errors) or "invalid site")


def _json_depth(text: str) -> int:
    """Maximum nesting depth of brackets outside strings (cheap, before json.loads)."""
    depth = best = 0
    in_str = esc = False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            best = max(best, depth)
        elif ch in "]}":
            depth -= 1
    return best


DOOR_TOLERANCE_M = 1.0
OVERLAP_FRACTION = 0.10


class _NonFinite:
    """A NaN/Infinity token as decoded, so its place in the document can be named."""

    def __init__(self, name: str) -> None:
        self.name = name


def _constant_positions(text: str) -> list[tuple[int, int]]:
    """(line, column) of each NaN / Infinity / -Infinity token outside strings, in order."""
    out: list[tuple[int, int]] = []
    in_str = esc = False
    line, col = 1, 1
    i = 0
    while i < len(text):
        ch = text[i]
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        else:
            for tok in ("-Infinity", "Infinity", "NaN"):
                if text.startswith(tok, i):
                    out.append((line, col))
                    i += len(tok)
                    col += len(tok)
                    break
            else:
                tok = ""
            if tok:
                continue
        if ch == "\n":
            line, col = line + 1, 1
        else:
            col += 1
        i += 1
    return out


def _non_finite_paths(node: Any, path: list[Any]) -> list[tuple[list[Any], str]]:
    if isinstance(node, _NonFinite):
        return [(path, node.name)]
    found: list[tuple[list[Any], str]] = []
    if isinstance(node, dict):
        for k, v in node.items():
            found += _non_finite_paths(v, [*path, k])
    elif isinstance(node, list):
        for k, v in enumerate(node):
            found += _non_finite_paths(v, [*path, k])
    return found


def parse_site_text(text: str) -> Site:
    """Parse and shape-check a site document; raises `SiteError` on any problem.

    Semantic checks (`check_site`) run too, so a returned `Site` is usable.
    """
    if len(text.encode("utf-8", errors="ignore")) > MAX_FILE_BYTES:
        raise SiteError([SiteIssue("error", "file", f"larger than {MAX_FILE_BYTES} bytes")])
    depth = _json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise SiteError(
            [SiteIssue("error", "file", f"JSON nested {depth} deep (limit {MAX_JSON_DEPTH})")]
        )
    try:
        data = json.loads(text, parse_constant=_NonFinite)
    except ValueError as exc:
        raise SiteError([SiteIssue("error", "file", f"not valid JSON: {exc}")]) from exc
    bad = _non_finite_paths(data, [])
    if bad:
        where = _constant_positions(text)
        issues = []
        for k, (path, name) in enumerate(bad):
            at = f" (line {where[k][0]}, column {where[k][1]})" if k < len(where) else ""
            loc = _describe_loc(data, path) if isinstance(data, dict) else "file"
            issues.append(SiteIssue("error", loc + at, f"non-finite number {name} is not allowed"))
        raise SiteError(issues)
    return site_from_dict(data)


def site_from_dict(data: Any) -> Site:
    """Validate a decoded site document (shape, then meaning); raises `SiteError`."""
    from pydantic import ValidationError

    if not isinstance(data, dict):
        raise SiteError([SiteIssue("error", "file", "top level must be a JSON object")])
    try:
        site = Site.model_validate(data)
    except ValidationError as exc:
        issues = []
        for err in exc.errors():
            loc = list(err["loc"])
            where = _describe_loc(data, loc)
            issues.append(SiteIssue("error", where, err["msg"]))
        # what the shape errors do not hide: references to rooms that do not exist
        issues += [i for i in _raw_reference_issues(data) if i not in issues]
        raise SiteError(issues) from exc
    problems = check_site(site)
    if any(p.level == "error" for p in problems):
        raise SiteError(problems)
    return site


def _raw_reference_issues(data: dict[str, Any]) -> list[SiteIssue]:
    """Unknown rooms named by connections and objects, read from the raw document (so a
    shape error elsewhere, e.g. a missing label, does not hide them)."""
    rooms = data.get("rooms")
    ids = {
        r["id"] for r in rooms if isinstance(r, dict) and isinstance(r.get("id"), str)
    } if isinstance(rooms, list) else set()  # fmt: skip
    out: list[SiteIssue] = []
    conns = data.get("connections")
    for k, c in enumerate(conns if isinstance(conns, list) else []):
        pair = c.get("rooms") if isinstance(c, dict) else None
        if not isinstance(pair, list) or len(pair) != 2:
            continue
        where = f"connections[{k}] ({pair[0]!r}, {pair[1]!r})"
        for rid in pair:
            if isinstance(rid, str) and rid not in ids:
                out.append(SiteIssue("error", where, f"unknown room {rid!r}"))
    objs = data.get("objects")
    for o in objs if isinstance(objs, list) else []:
        if isinstance(o, dict) and isinstance(o.get("room"), str) and o["room"] not in ids:
            out.append(SiteIssue("error", f"object {o.get('id')!r}", f"unknown room {o['room']!r}"))
    return out


def _describe_loc(data: dict[str, Any], loc: list[Any]) -> str:
    """Turn a pydantic error location into 'rooms[3] (id 'r-kitchen').polygon'."""
    parts: list[str] = []
    node: Any = data
    for item in loc:
        if isinstance(item, int):
            label = f"[{item}]"
            try:
                node = node[item]
                if isinstance(node, dict) and "id" in node:
                    label += f" (id {node['id']!r})"
            except (IndexError, KeyError, TypeError):
                node = None
            parts.append(label)
        else:
            parts.append(("." if parts else "") + str(item))
            node = node.get(item) if isinstance(node, dict) else None
    return "".join(parts) or "file"


def check_site(site: Site) -> list[SiteIssue]:
    """Every semantic problem of a shape-valid site, errors first then warnings."""
    issues: list[SiteIssue] = []
    err = lambda where, msg: issues.append(SiteIssue("error", where, msg))  # noqa: E731
    warn = lambda where, msg: issues.append(SiteIssue("warning", where, msg))  # noqa: E731

    def dupes(kind: str, ids: list[str]) -> set[str]:
        seen: set[str] = set()
        bad: set[str] = set()
        for i in ids:
            (bad if i in seen else seen).add(i)
        for i in sorted(bad):
            err(f"{kind} {i!r}", "duplicate id")
        return seen

    floor_ids = dupes("floor", [f.id for f in site.floors])
    room_ids = dupes("room", [r.id for r in site.rooms])
    dupes("object", [o.id for o in site.objects])

    footprints: dict[str, Polygon] = {}
    for r in site.rooms:
        if r.floor is not None and site.floors and r.floor not in floor_ids:
            err(f"room {r.id!r}", f"unknown floor {r.floor!r}")
        if r.polygon is not None:
            if len(r.polygon) < 3:
                err(f"room {r.id!r}", f"polygon has {len(r.polygon)} points, needs at least 3")
                continue
            poly = Polygon(r.polygon)
            pts = np.asarray(r.polygon, dtype=float)
            collinear = np.linalg.matrix_rank(pts - pts.mean(axis=0), tol=1e-9) < 2
            if collinear or poly.area <= 1e-9 and LinearRing(r.polygon).is_simple:
                err(f"room {r.id!r}", "polygon has zero area")
                continue
            if not poly.is_valid:
                err(f"room {r.id!r}", f"polygon is not simple ({explain_validity(poly)})")
                continue
            footprints[r.id] = poly
        else:
            footprints[r.id] = r.footprint()

    for k, c in enumerate(site.connections):
        a, b = c.rooms
        where = f"connections[{k}] ({a!r}, {b!r})"
        for rid in c.rooms:
            if rid not in room_ids:
                err(where, f"unknown room {rid!r}")
        if a == b:
            err(where, "a connection must join two different rooms")

    grown: dict[str, Polygon] = {}  # each room's footprint + 5 cm, built once per room
    for o in site.objects:
        if o.room not in room_ids:
            err(f"object {o.id!r}", f"unknown room {o.room!r}")
        elif o.room in footprints:
            if o.room not in grown:
                grown[o.room] = footprints[o.room].buffer(0.05)
            if not grown[o.room].contains(Point(o.position[0], o.position[1])):
                warn(f"object {o.id!r}", f"position {o.position[:2]} lies outside room {o.room!r}")

    # A door far from a room it joins: the robot would be sent to a door that is not there.
    for k, c in enumerate(site.connections):
        if c.position is None:
            continue
        pt = Point(c.position[0], c.position[1])
        for rid in dict.fromkeys(c.rooms):
            fp = footprints.get(rid)
            if fp is None:
                continue
            d = float(fp.distance(pt))
            if d > DOOR_TOLERANCE_M:
                warn(
                    f"connections[{k}] ({c.rooms[0]!r}, {c.rooms[1]!r})",
                    f"door position {list(c.position)} is {d:.1f} m from room {rid!r} "
                    f"(more than {DOOR_TOLERANCE_M:g} m)",
                )
    _overlap_warnings(site, footprints, warn)

    # Reachability: every room must be reachable from the first through connections.
    if not any(i.level == "error" for i in issues) and len(site.rooms) > 1:
        adj: dict[str, set[str]] = {r.id: set() for r in site.rooms}
        for c in site.connections:
            a, b = c.rooms
            adj[a].add(b)
            adj[b].add(a)
        start = site.rooms[0].id
        seen = {start}
        stack = [start]
        while stack:
            for n in adj[stack.pop()]:
                if n not in seen:
                    seen.add(n)
                    stack.append(n)
        unreachable = [r.id for r in site.rooms if r.id not in seen]
        if unreachable:
            err(
                "connections",
                f"rooms not reachable from {start!r} through any connection: "
                + ", ".join(repr(u) for u in unreachable),
            )
    issues.sort(key=lambda i: i.level != "error")
    return issues


def _overlap_warnings(site: Site, footprints: dict[str, Polygon], warn: Any) -> None:
    """Two rooms on a floor overlapping by more than `OVERLAP_FRACTION` of the smaller."""
    from shapely.strtree import STRtree

    by_floor: dict[str, list[str]] = {}
    for r in site.rooms:
        if r.id in footprints:
            try:
                floor = site.floor_of(r).id  # a room on no floor is on the first
            except (KeyError, ValueError):
                floor = r.floor or ""
            by_floor.setdefault(floor, []).append(r.id)
    for ids in by_floor.values():
        ids = list(dict.fromkeys(ids))
        polys = [footprints[i] for i in ids]
        tree = STRtree(polys)
        for i, p in enumerate(polys):
            for j in sorted(int(x) for x in tree.query(p)):
                if j <= i:
                    continue
                q = polys[j]
                smaller = min(p.area, q.area)
                inter = float(p.intersection(q).area) if smaller > 0 else 0.0
                if smaller > 0 and inter > OVERLAP_FRACTION * smaller:
                    warn(
                        f"room {ids[i]!r}",
                        f"overlaps room {ids[j]!r} by {inter:.1f} m2 "
                        f"({100 * inter / smaller:.0f} % of the smaller room)",
                    )


def site_json_schema() -> dict[str, Any]:
    """JSON Schema of the site file (what `seek site schema` prints)."""
    schema = Site.model_json_schema(by_alias=True)
    schema["$id"] = "https://seek.example/schemas/seek.site/v1.json"
    schema["title"] = "seek.site/v1"
    return schema
