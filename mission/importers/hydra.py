"""Hydra's scene graphs (Spark-DSG 1.1) to and from sites: `seek site export/import spark-dsg`.

Robotics teams that build scene graphs from sensors use MIT SPARK's Hydra, whose graphs are
`spark_dsg.DynamicSceneGraph` objects. This module converts values both ways: a `Site` to
a graph (`spark_dsg_from_site`) and a graph to a validated `Site` (`site_from_spark_dsg`).
It never opens files; `storage.scene_graph_files` loads and saves them, so this module
stays pure in the sense of `mission/` (graph and site values in and out).

Export (our DSG, `mission.scene_graph.SceneGraph.from_site`, in Hydra's layers):

- BUILDINGS (5): one node `B(0)`, name = the site name; the site's name, building type and
  floors ride in its metadata (`{"seek": {...}}`): Spark-DSG 1.1 has no floor layer
  (Hydra's layers are objects, places, rooms, buildings), so floors are metadata there and
  on every room (`floor`, `elevation`, `height`).
- ROOMS (4): `R(k)` per room, name = the room's label, `semantic_label` its index in the
  ROOMS labelspace (the distinct labels), position = footprint centroid at floor
  elevation, bounding box = footprint box x [elevation, elevation + height]; metadata keeps
  the id, label, floor and exact polygon/box. Room-room edges: one per pair of rooms the
  site connects, the connections (kind, door position, width, length) in its metadata.
- PLACES (3): `p(k)` per location node of our DSG (the robot's free-space samples),
  `distance` = the wall margin, edges = our traversal edges with their weights (`weighted`).
- OBJECTS (2): `O(k)` per site object, name = label, `semantic_label` from the OBJECTS
  labelspace, bounding box from its size; parent = the nearest place in its room.
- Parents: building -> room -> place -> object, as Hydra links them.

Import (a graph from Hydra or from our export):

- rooms: every ROOMS node. Label: metadata label, else the ROOMS labelspace name of its
  semantic label, else its name, else "room". Footprint: metadata polygon/box, else its
  bounding box, else the convex hull of its places buffered by `place_radius`, else a
  `place_radius` square around it. Floor: metadata, else rooms grouped by height (a new
  floor where room elevations differ by more than `floor_gap`).
- connections: the metadata connections of room-room edges, else one connection per
  room-room edge, plus one per place-place edge whose places belong to two rooms the
  edges do not already join (at the edge's middle): Hydra often joins rooms through places.
- objects: every OBJECTS node; label as for rooms; room from metadata, else its place's
  room, else the room whose footprint holds it, else the nearest.

A graph without rooms raises `HydraGraphError` naming what is missing; one whose rooms are
not connected raises it naming the unreachable rooms (nothing is half-imported).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from shapely.geometry import MultiPoint, Point, Polygon, box

from mission.scene_graph import DsgParams, SceneGraph
from mission.site import Site, SiteError, site_from_dict

LAYER_OBJECTS, LAYER_PLACES, LAYER_ROOMS, LAYER_BUILDINGS = 2, 3, 4, 5


class HydraGraphError(ValueError):
    """A scene graph that cannot become a site; the message names what is wrong."""


@dataclass(frozen=True)
class HydraImportParams:
    """place_radius: metres of free space around a place when a room has no bounding box
    (Hydra's places are spheres of free space; 0.5 m is a corridor's half width).
    floor_gap: rooms whose elevations differ by more than this are on different floors
    (storeys are 2.5 m or more apart; furniture-level noise is well below 1 m)."""

    place_radius: float = 0.5
    floor_gap: float = 1.0


def _sym(value: int) -> Any:
    import spark_dsg

    return spark_dsg.NodeSymbol(value)


def _meta(attrs: Any) -> dict[str, Any]:
    try:
        m = attrs.metadata.get()
    except Exception:  # graphs from older tools may carry no metadata
        return {}
    seek = m.get("seek") if m else None
    return dict(seek) if isinstance(seek, dict) else {}


def _bbox(center: np.ndarray, dims: np.ndarray) -> Any:
    import spark_dsg

    return spark_dsg.BoundingBox(
        np.asarray(dims, dtype=np.float32), np.asarray(center, dtype=np.float32)
    )


def spark_dsg_from_site(site: Site, params: DsgParams = DsgParams()) -> Any:
    """Our DSG of `site` as a `spark_dsg.DynamicSceneGraph` (module docstring)."""
    import spark_dsg

    dsg = SceneGraph.from_site(site, params)
    g = spark_dsg.DynamicSceneGraph()
    room_labels = sorted({r.label for r in site.rooms})
    object_labels = sorted({o.label for o in site.objects})
    g.set_labelspace(spark_dsg.Labelspace(dict(enumerate(room_labels))), LAYER_ROOMS)
    g.set_labelspace(spark_dsg.Labelspace(dict(enumerate(object_labels))), LAYER_OBJECTS)
    floors = [
        {"id": f.id, "elevation": f.elevation, "height": f.height, "label": f.label}
        for f in site.floors
    ]
    g.metadata.add(
        {"seek": {"schema": "seek.site/v1", "name": site.name, "building_type": site.building_type}}
    )

    all_xy = np.array([p for r in site.rooms for p in r.footprint().exterior.coords])
    b = spark_dsg.SemanticNodeAttributes()
    b.name = site.name
    lo, hi = all_xy.min(axis=0), all_xy.max(axis=0)
    b.position = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0])
    b.metadata.set(
        {"seek": {"name": site.name, "building_type": site.building_type, "floors": floors}}
    )
    building = spark_dsg.NodeSymbol("B", 0)
    g.add_node(LAYER_BUILDINGS, building, b)

    room_sym: dict[str, Any] = {}
    for k, r in enumerate(site.rooms):
        f = site.floor_of(r)
        fp = r.footprint()
        c = fp.centroid
        x0, y0, x1, y1 = fp.bounds
        a = spark_dsg.RoomNodeAttributes()
        a.name = r.label
        a.semantic_label = room_labels.index(r.label)
        a.position = np.array([c.x, c.y, f.elevation])
        a.bounding_box = _bbox(
            np.array([(x0 + x1) / 2, (y0 + y1) / 2, f.elevation + f.height / 2]),
            np.array([x1 - x0, y1 - y0, f.height]),
        )
        meta: dict[str, Any] = {
            "id": r.id,
            "label": r.label,
            "elevation": f.elevation,
            "height": f.height,
        }
        if r.floor is not None:
            meta["floor"] = r.floor
        if r.polygon is not None:
            meta["polygon"] = [list(p) for p in r.polygon]
        else:
            meta["center"], meta["size"] = list(r.center or ()), list(r.size or ())
        a.metadata.set({"seek": meta})
        sym = spark_dsg.NodeSymbol("R", k)
        g.add_node(LAYER_ROOMS, sym, a)
        g.insert_edge(building, sym)
        room_sym[r.id] = sym

    by_pair: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for i, c in enumerate(site.connections):
        key = (c.rooms[0], c.rooms[1]) if c.rooms[0] <= c.rooms[1] else (c.rooms[1], c.rooms[0])
        # `index` keeps the site's order of connections through the round trip
        by_pair.setdefault(key, []).append(
            {**c.model_dump(exclude_none=True, mode="json"), "index": i}
        )
    for (ra, rb), conns in by_pair.items():
        e = spark_dsg.EdgeAttributes()
        e.metadata.set({"seek": {"connections": conns}})
        g.insert_edge(room_sym[ra], room_sym[rb], e)

    place_sym: dict[str, Any] = {}
    room_places: dict[str, list[tuple[str, np.ndarray]]] = {r.id: [] for r in site.rooms}
    k = 0
    for n, d in dsg.graph.nodes(data=True):
        if d.get("layer") != "location":
            continue
        p = spark_dsg.PlaceNodeAttributes()
        pos = np.asarray(d["position"], dtype=float)
        p.position = pos
        p.distance = params.wall_margin
        p.metadata.set({"seek": {"id": n, "room": d["room"]}})
        sym = spark_dsg.NodeSymbol("p", k)
        k += 1
        g.add_node(LAYER_PLACES, sym, p)
        g.insert_edge(room_sym[d["room"]], sym)
        place_sym[n] = sym
        room_places[d["room"]].append((n, pos))
    for u, v, d in dsg.graph.edges(data=True):
        if d.get("kind") != "traverse":
            continue
        e = spark_dsg.EdgeAttributes()
        e.weight = float(d["weight"])
        e.weighted = True
        extra = {key: d[key] for key in ("door", "fixed") if key in d}
        if extra:
            e.metadata.set({"seek": extra})
        g.insert_edge(place_sym[u], place_sym[v], e)

    for k, o in enumerate(site.objects):
        a = spark_dsg.ObjectNodeAttributes()
        a.name = o.label
        a.semantic_label = object_labels.index(o.label)
        pos = np.asarray(o.position, dtype=float)
        a.position = pos
        a.bounding_box = _bbox(pos, np.asarray(o.size, dtype=float))
        a.metadata.set(
            {"seek": {"id": o.id, "label": o.label, "room": o.room, "size": list(o.size)}}
        )
        sym = spark_dsg.NodeSymbol("O", k)
        g.add_node(LAYER_OBJECTS, sym, a)
        places = room_places[o.room]
        if places:
            nearest = min(places, key=lambda t: float(np.linalg.norm(t[1] - pos)))
            g.insert_edge(place_sym[nearest[0]], sym)
    return g


def _labels(graph: Any, layer: int) -> dict[int, str]:
    try:
        ls = graph.get_labelspace(layer, 0)
    except Exception:  # no labelspace for this layer
        return {}
    return dict(ls.labels_to_names) if ls is not None else {}


def _label_of(attrs: Any, meta: dict[str, Any], names: dict[int, str], fallback: str) -> str:
    label = meta.get("label")
    if isinstance(label, str) and label.strip():
        return label
    sem = getattr(attrs, "semantic_label", None)
    if isinstance(sem, int) and sem in names and names[sem].strip():
        return names[sem]
    name = getattr(attrs, "name", "")
    if isinstance(name, str) and name.strip():
        return name
    return fallback


def _valid_box(attrs: Any) -> tuple[np.ndarray, np.ndarray] | None:
    bb = getattr(attrs, "bounding_box", None)
    if bb is None or not bb.is_valid():
        return None
    dims = np.asarray(bb.dimensions, dtype=float)
    if dims[0] <= 0 or dims[1] <= 0:
        return None
    return np.asarray(bb.world_P_center, dtype=float), dims


def site_from_spark_dsg(
    graph: Any, name: str | None = None, params: HydraImportParams = HydraImportParams()
) -> Site:
    """A validated `Site` from a `spark_dsg.DynamicSceneGraph` (module docstring).

    `name` defaults to the site name the graph's metadata carries, else "scene graph".
    """
    if not graph.has_layer(LAYER_ROOMS) or graph.get_layer(LAYER_ROOMS).num_nodes() == 0:
        places = graph.get_layer(LAYER_PLACES).num_nodes() if graph.has_layer(LAYER_PLACES) else 0
        raise HydraGraphError(
            f"the scene graph has no rooms (ROOMS layer {LAYER_ROOMS} is empty; it has "
            f"{places} places): run Hydra's room detection or export rooms"
        )
    site_meta: dict[str, Any] = {}
    if graph.has_layer(LAYER_BUILDINGS):
        for n in graph.get_layer(LAYER_BUILDINGS).nodes:
            site_meta = site_meta or _meta(n.attributes)
    floors_meta = site_meta.get("floors")
    room_names = _labels(graph, LAYER_ROOMS)
    object_names = _labels(graph, LAYER_OBJECTS)

    # places: position and room
    place_pos: dict[int, np.ndarray] = {}
    place_room: dict[int, int] = {}
    if graph.has_layer(LAYER_PLACES):
        for n in graph.get_layer(LAYER_PLACES).nodes:
            place_pos[n.id.value] = np.asarray(n.attributes.position, dtype=float)
    rooms_out: list[dict[str, Any]] = []
    room_id: dict[int, str] = {}
    room_fp: dict[int, Polygon] = {}
    room_z: dict[int, float] = {}
    used_ids: set[str] = set()
    for n in graph.get_layer(LAYER_ROOMS).nodes:
        sym = n.id
        a = n.attributes
        m = _meta(a)
        meta_id = m.get("id")
        rid: str = meta_id if isinstance(meta_id, str) and meta_id else str(sym.str())
        if rid in used_ids:
            rid = f"{rid}-{sym.str()}"
        used_ids.add(rid)
        label = _label_of(a, m, room_names, "room")
        pos = np.asarray(a.position, dtype=float)
        children = [c for c in n.children() if c in place_pos]
        for c in children:
            place_room[c] = sym.value
        room: dict[str, Any] = {"id": rid, "label": label}
        if isinstance(m.get("polygon"), list) and len(m["polygon"]) >= 3:
            room["polygon"] = [[float(x), float(y)] for x, y in m["polygon"]]
            fp = Polygon(room["polygon"])
        elif isinstance(m.get("center"), list) and isinstance(m.get("size"), list):
            room["center"], room["size"] = m["center"], m["size"]
            cx, cy, _ = m["center"]
            sx, sy, _ = m["size"]
            fp = box(cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2)
        else:
            bb = _valid_box(a)
            if bb is not None:
                c, d = bb
                fp = box(c[0] - d[0] / 2, c[1] - d[1] / 2, c[0] + d[0] / 2, c[1] + d[1] / 2)
            elif len(children) >= 3:
                hull = MultiPoint([place_pos[c][:2] for c in children]).convex_hull
                fp = hull.buffer(params.place_radius, join_style="mitre")
            else:
                fp = Point(pos[:2]).buffer(params.place_radius, cap_style="square")
            fp = fp.simplify(0.01)
            room["polygon"] = [[round(x, 4), round(y, 4)] for x, y in fp.exterior.coords[:-1]]
        z = float(m["elevation"]) if isinstance(m.get("elevation"), int | float) else pos[2]
        if isinstance(m.get("floor"), str):
            room["floor"] = m["floor"]
        rooms_out.append(room)
        room_id[sym.value] = rid
        room_fp[sym.value] = fp
        room_z[sym.value] = float(z)

    # floors: from metadata, else rooms grouped by elevation
    floors_out: list[dict[str, Any]] = []
    if isinstance(floors_meta, list):  # our export: the site's floors, maybe none
        for f in floors_meta:
            if not isinstance(f, dict):
                continue
            fl = {k: f[k] for k in ("id", "elevation", "height", "label") if f.get(k) is not None}
            floors_out.append(fl)
    else:
        zs = sorted(set(room_z.values()))
        levels: list[list[float]] = []
        for z in zs:
            if levels and z - levels[-1][-1] <= params.floor_gap:
                levels[-1].append(z)
            else:
                levels.append([z])
        for k, lv in enumerate(levels):
            floors_out.append({"id": f"F{k + 1}", "elevation": round(min(lv), 4)})
        for room, key in zip(rooms_out, room_id, strict=True):
            z = room_z[key]
            k = next(i for i, lv in enumerate(levels) if lv[0] - 1e-9 <= z <= lv[-1] + 1e-9)
            room["floor"] = f"F{k + 1}"

    # connections
    conns: list[dict[str, Any]] = []
    joined: set[frozenset[str]] = set()
    for e in graph.get_layer(LAYER_ROOMS).edges:
        if e.source not in room_id or e.target not in room_id:
            continue
        a_id, b_id = room_id[e.source], room_id[e.target]
        if a_id == b_id:
            continue
        m = _meta(e.info)
        listed = [c for c in m.get("connections", []) if isinstance(c, dict)]
        if listed:
            for c in listed:
                conns.append({**c, "rooms": list(c.get("rooms", [a_id, b_id]))})
                conns[-1].setdefault("index", math.inf)
        else:
            conns.append({"rooms": [a_id, b_id], "index": math.inf})
        joined.add(frozenset((a_id, b_id)))
    conns.sort(key=lambda c: c.pop("index"))
    if graph.has_layer(LAYER_PLACES):
        for e in graph.get_layer(LAYER_PLACES).edges:
            ra, rb = place_room.get(e.source), place_room.get(e.target)
            if ra is None or rb is None or ra == rb:
                continue
            pair = frozenset((room_id[ra], room_id[rb]))
            if pair in joined:
                continue
            mid = (place_pos[e.source] + place_pos[e.target]) / 2
            conns.append(
                {
                    "rooms": [room_id[ra], room_id[rb]],
                    "position": [round(float(mid[0]), 4), round(float(mid[1]), 4)],
                }
            )
            joined.add(pair)

    # objects
    objects: list[dict[str, Any]] = []
    if graph.has_layer(LAYER_OBJECTS):
        known = set(room_id.values())
        for n in graph.get_layer(LAYER_OBJECTS).nodes:
            a = n.attributes
            om = _meta(a)
            pos = np.asarray(a.position, dtype=float)
            meta_room = om.get("room")
            oroom: str | None = (
                meta_room if isinstance(meta_room, str) and meta_room in known else None
            )
            if oroom is None:
                for parent in n.parents():
                    if parent in place_room:
                        oroom = room_id[place_room[parent]]
                    elif parent in room_id:
                        oroom = room_id[parent]
            if oroom is None:
                p = Point(pos[:2])
                inside = [k for k, fp in room_fp.items() if fp.covers(p)]
                if inside:
                    key = min(inside, key=lambda k: abs(room_z[k] - pos[2]))
                else:
                    key = min(room_fp, key=lambda k: room_fp[k].distance(p))
                oroom = room_id[key]
            bb = _valid_box(a)
            size = [float(v) for v in bb[1]] if bb is not None else [0.3, 0.3, 0.3]
            if isinstance(om.get("size"), list) and len(om["size"]) == 3:
                size = [float(v) for v in om["size"]]
            oid = om.get("id") if isinstance(om.get("id"), str) and om.get("id") else n.id.str()
            objects.append(
                {
                    "id": oid,
                    "label": _label_of(a, om, object_names, "object"),
                    "room": oroom,
                    "position": [float(v) for v in pos],
                    "size": [max(v, 0.01) for v in size],
                }
            )

    if name is None:
        meta_name = site_meta.get("name")
        name = meta_name if isinstance(meta_name, str) and meta_name.strip() else "scene graph"
    doc: dict[str, Any] = {
        "schema": "seek.site/v1",
        "name": name,
        "floors": floors_out,
        "rooms": rooms_out,
        "connections": conns,
        "objects": objects,
    }
    bt = site_meta.get("building_type")
    if isinstance(bt, str) and bt.strip():
        doc["building_type"] = bt
    try:
        return site_from_dict(doc)
    except SiteError as exc:
        raise HydraGraphError(f"the imported site is invalid: {exc}") from exc
