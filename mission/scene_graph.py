"""Dynamic Scene Graph: the hierarchical map SEEK plans on (paper, section III.B and V.A).

Layers, top to bottom: building, floor, room, location, object. Each node has at most one
parent in the layer above and edges only within its layer or to an adjacent layer:

- building - floor - room - location - object are parent edges (`kind="parent"`);
- location - location are traversal edges (`kind="traverse"`, weight = Euclidean distance
  in metres, or a connection's fixed `length`);
- room - room are adjacency edges (`kind="adjacent"`), one per site connection.

Location nodes are sampled on a regular grid (`DsgParams.spacing`, default 1.0 m) over each
room's free area: its footprint shrunk by `wall_margin` so the robot keeps off walls; every
room gets at least one (its representative point). Grid neighbours (8-neighbourhood) are
joined when the segment stays inside the room. Each connection joins the location node of
each room nearest the door (`position`, else the rooms' closest points); the edge weight is
the distance through the door point. A connection with `length` instead joins the two
rooms' anchors with that weight, overriding geometry.

Planning queries run on the location layer: A* shortest paths (Euclidean heuristic when it
is admissible), the room-to-room travel cost table (anchor to anchor, all-pairs Dijkstra in
scipy), and the cost to search a room (an open coverage tour over its location nodes from
the anchor: nearest neighbour, then 2-opt).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal, TypeVar

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import nearest_points
from shapely.prepared import prep

from mission.site import Site

Layer = Literal["building", "floor", "room", "location", "object"]
LAYER_RANK: dict[str, int] = {"object": 0, "location": 1, "room": 2, "floor": 3, "building": 4}
DSG_SCHEMA = "seek.dsg/v1"


@dataclass(frozen=True)
class DsgParams:
    """How the location layer is sampled.

    spacing: grid step in metres between location nodes (the paper samples uniformly).
    wall_margin: free-area inset from the room outline, so nodes are not on walls.
    two_opt_rounds: improvement passes of 2-opt on each room's coverage tour.
    search_radius: a search tour stops at viewpoints chosen so that every location node of
        the room lies within this distance of one (greedy set cover). 1.5 m (a 3 x 3 block
        of the 1 m grid per viewpoint) keeps every object within ~2.3 m of a viewpoint
        (objects lie within ~0.8 m of their nearest node), inside the 2.5 m at which a
        searching robot turning its cameras around sees even a mug
        (`mission.perception.GeometricParams.search_range`); 0 visits every node.
    """

    spacing: float = 1.0
    wall_margin: float = 0.3
    two_opt_rounds: int = 3
    search_radius: float = 1.5

    def __post_init__(self) -> None:
        if not (self.spacing > 0 and math.isfinite(self.spacing)):
            raise ValueError(f"spacing must be a positive number, got {self.spacing}")
        if self.wall_margin < 0:
            raise ValueError(f"wall_margin must be >= 0, got {self.wall_margin}")


@dataclass(frozen=True)
class RoomCosts:
    """The planner's cost look-up table (paper, section V.C).

    travel[i, j]: path length in metres from room i's anchor to room j's anchor.
    search[i]: length of the coverage tour that searches room i from its anchor.
    """

    rooms: tuple[str, ...]
    travel: np.ndarray
    search: np.ndarray

    def index(self, room_id: str) -> int:
        return self.rooms.index(room_id)


def room_node(room_id: str) -> str:
    return f"room:{room_id}"


def floor_node(floor_id: str) -> str:
    return f"floor:{floor_id}"


class PlanningStopped(RuntimeError):
    """A long solve was stopped by its `should_stop` check (the mission was cancelled)."""


StopFn = Callable[[], bool]
"""A cancel check: True means stop now (the server passes the mission's stop flag)."""

STOP_CHECK_ITEMS = 2000
"""Nodes or edges inserted between two `should_stop` checks while a graph is built, restored
or copied: 2,000 networkx insertions take a few ms (generated-office-500, a dev building of
the generator: 12k nodes and 46k edges restored in 0.15 s, its navigation graph copied in
0.4 s at load 10 on 2 cores), so a check every 2,000 costs nothing and keeps the gap small."""

STOP_CHECK_SOURCES = 32
"""Dijkstra sources (room anchors) solved per scipy call between two `should_stop` checks
in `room_costs`: scipy holds the interpreter for the whole call (500 sources on
generated-office-500: 0.95 s at load 10); 32 per call is ~60 ms there."""

_T = TypeVar("_T")


def checked(
    items: Iterable[_T], should_stop: StopFn | None, what: str, every: int = STOP_CHECK_ITEMS
) -> Iterator[_T]:
    """`items`, calling `should_stop` before the first and every `every` items after it;
    True raises `PlanningStopped` ("stopped while `what`")."""
    if should_stop is None:
        yield from items
        return
    for i, item in enumerate(items):
        if i % every == 0 and should_stop():
            raise PlanningStopped(f"stopped while {what}")
        yield item


class SceneGraph:
    """A DSG over a site: networkx graph plus the planning queries SEEK needs."""

    def __init__(
        self, graph: nx.Graph, params: DsgParams = DsgParams(), should_stop: StopFn | None = None
    ) -> None:
        """`should_stop`: checked while the indexes are built (`PlanningStopped` when True)."""
        self.graph = graph
        self.params = params
        self._rebuild_index(should_stop)

    # -- construction -------------------------------------------------------------
    @classmethod
    def from_site(
        cls, site: Site, params: DsgParams = DsgParams(), should_stop: StopFn | None = None
    ) -> SceneGraph:
        """Build the DSG of a validated site (rooms, floors, connections; not its objects).

        `should_stop`: checked before each room is sampled, every `STOP_CHECK_ITEMS`
        connections and while the indexes are built; True raises `PlanningStopped`."""
        g = nx.Graph()
        g.add_node("building", layer="building", label=site.name, position=(0.0, 0.0, 0.0))
        floors: dict[str, float] = {}
        for room in site.rooms:
            f = site.floor_of(room)
            if f.id not in floors:
                floors[f.id] = f.elevation
                g.add_node(
                    floor_node(f.id),
                    layer="floor",
                    label=f.label or f.id,
                    position=(0.0, 0.0, f.elevation),
                    elevation=f.elevation,
                )
                g.add_edge("building", floor_node(f.id), kind="parent")
        footprints: dict[str, Polygon] = {}
        elevation: dict[str, float] = {}
        for room in checked(site.rooms, should_stop, "sampling the rooms", every=1):
            f = site.floor_of(room)
            fp = room.footprint()
            footprints[room.id] = fp
            elevation[room.id] = f.elevation
            c = fp.centroid
            rn = room_node(room.id)
            g.add_node(
                rn,
                layer="room",
                label=room.label,
                position=(c.x, c.y, f.elevation),
                floor=f.id,
                height=f.height,
                footprint=[list(p) for p in fp.exterior.coords[:-1]],
            )
            g.add_edge(floor_node(f.id), rn, kind="parent")
            _add_locations(g, room.id, fp, f.elevation, params)
        for conn in checked(site.connections, should_stop, "joining the rooms", every=50):
            a, b = conn.rooms
            g.add_edge(room_node(a), room_node(b), kind="adjacent")
            anchors = {r: _anchor_of(g, r, footprints[r]) for r in (a, b)}
            if conn.length is not None:
                g.add_edge(
                    anchors[a], anchors[b], kind="traverse", weight=float(conn.length), fixed=True
                )
                continue
            if conn.position is not None:
                door = np.array(conn.position, dtype=float)
            else:
                pa, pb = nearest_points(footprints[a], footprints[b])
                door = np.array([(pa.x + pb.x) / 2, (pa.y + pb.y) / 2])
            za, zb = elevation[a], elevation[b]
            na = _nearest_in_room(g, a, door)
            nb = _nearest_in_room(g, b, door)
            p_door_a = np.array([door[0], door[1], za])
            p_door_b = np.array([door[0], door[1], zb])
            w = float(
                np.linalg.norm(np.array(g.nodes[na]["position"]) - p_door_a)
                + np.linalg.norm(p_door_a - p_door_b)
                + np.linalg.norm(p_door_b - np.array(g.nodes[nb]["position"]))
            )
            prev = g.get_edge_data(na, nb)
            if prev is None or prev.get("weight", math.inf) > w:
                g.add_edge(na, nb, kind="traverse", weight=w, door=[float(door[0]), float(door[1])])
        for rid, fp in footprints.items():
            g.nodes[room_node(rid)]["anchor"] = _anchor_of(g, rid, fp)
        return cls(g, params, should_stop)

    def _rebuild_index(self, should_stop: StopFn | None = None) -> None:
        def stop_here() -> None:
            if should_stop is not None and should_stop():
                raise PlanningStopped("stopped while indexing the scene graph")

        stop_here()
        g = self.graph
        self._rooms: list[str] = [n[5:] for n, d in g.nodes(data=True) if d.get("layer") == "room"]
        self._room_locs: dict[str, list[str]] = {r: [] for r in self._rooms}
        self._loc_ids: list[str] = []
        for n, d in g.nodes(data=True):
            if d.get("layer") == "location":
                self._room_locs[d["room"]].append(n)
                self._loc_ids.append(n)
        self._loc_index = {n: i for i, n in enumerate(self._loc_ids)}
        self._loc_xyz = np.array([g.nodes[n]["position"] for n in self._loc_ids], dtype=float)
        self._loc_room = [g.nodes[n]["room"] for n in self._loc_ids]
        self._footprints = {r: Polygon(g.nodes[room_node(r)]["footprint"]) for r in self._rooms}
        self._prepared = {r: prep(p) for r, p in self._footprints.items()}
        self._heuristic_ok = True
        what = "indexing the scene graph"
        for u, v, d in checked(g.edges(data=True), should_stop, what):
            if d.get("kind") == "traverse" and d.get("fixed"):
                if d["weight"] + 1e-9 < float(
                    np.linalg.norm(np.subtract(g.nodes[u]["position"], g.nodes[v]["position"]))
                ):
                    self._heuristic_ok = False
        # `edge_subgraph(...).copy()` as networkx's `Graph.copy` does it (same node and
        # adjacency order), with cancel checks: the copy is the long part on a big site
        sub = g.edge_subgraph(
            [(u, v) for u, v, d in g.edges(data=True) if d.get("kind") == "traverse"]
        )
        nav = nx.Graph()
        nav.graph.update(sub.graph)
        nav.add_nodes_from(
            checked(((n, d.copy()) for n, d in sub._node.items()), should_stop, what)
        )
        nav.add_edges_from(
            checked(
                ((u, v, d.copy()) for u, nbrs in sub._adj.items() for v, d in nbrs.items()),
                should_stop,
                what,
            )
        )
        self._nav = nav
        stop_here()
        for n in self._loc_ids:
            self._nav.add_node(n)
        for n, d in g.nodes(data=True):
            if d.get("layer") == "object":
                parent = d["parent"]
                self._nav.add_edge(n, parent, weight=d.get("offset", 0.0))
        self._tour_cache: dict[tuple[str, str | None], list[str]] = {}
        self._costs: RoomCosts | None = None

    def clear_cache(self) -> None:
        """Forget the cost table and tours (after editing edges, or to time their build)."""
        self._tour_cache = {}
        self._costs = None

    # -- layer access -------------------------------------------------------------
    def room_ids(self) -> list[str]:
        """Room ids in site order."""
        return list(self._rooms)

    def room_label(self, room_id: str) -> str:
        return str(self.graph.nodes[room_node(room_id)]["label"])

    def room_labels(self) -> list[str]:
        return [self.room_label(r) for r in self._rooms]

    def footprint(self, room_id: str) -> Polygon:
        return self._footprints[room_id]

    def locations(self, room_id: str) -> list[str]:
        return list(self._room_locs[room_id])

    def anchor(self, room_id: str) -> str:
        """The room's representative location node (nearest its centroid)."""
        return str(self.graph.nodes[room_node(room_id)]["anchor"])

    def position(self, node: str) -> np.ndarray:
        return np.asarray(self.graph.nodes[node]["position"], dtype=float)

    def layer(self, node: str) -> str:
        return str(self.graph.nodes[node]["layer"])

    def room_of_node(self, node: str) -> str:
        """The room a location or object node belongs to."""
        return str(self.graph.nodes[node]["room"])

    def parent(self, node: str) -> str | None:
        """The node's parent in the layer above, if any."""
        rank = LAYER_RANK[self.layer(node)]
        for nb in self.graph.neighbors(node):
            if LAYER_RANK[self.layer(nb)] == rank + 1:
                return str(nb)
        return None

    def objects(self) -> list[str]:
        return [n for n, d in self.graph.nodes(data=True) if d.get("layer") == "object"]

    # -- geometry queries ---------------------------------------------------------
    def room_of(self, position: Sequence[float] | np.ndarray) -> str:
        """The room of a pose: the room containing it on its storey, else the nearest there."""
        p = np.asarray(position, dtype=float)
        z = p[2] if p.shape[0] > 2 else None
        candidates = self._rooms
        if z is not None:
            # The storey whose [elevation, elevation + height) holds z; below every floor,
            # the lowest; above, the highest floor at or below z.
            zs = {r: float(self.graph.nodes[room_node(r)]["position"][2]) for r in self._rooms}
            hs = {r: float(self.graph.nodes[room_node(r)].get("height", 2.8)) for r in self._rooms}
            within = [r for r in self._rooms if zs[r] - 1e-6 <= z < zs[r] + hs[r]]
            if within:
                candidates = within
            else:
                below = [zs[r] for r in self._rooms if zs[r] <= z]
                level = max(below) if below else min(zs.values())
                candidates = [r for r in self._rooms if abs(zs[r] - level) < 1e-6]
        pt = Point(float(p[0]), float(p[1]))
        inside = [r for r in candidates if self._prepared[r].covers(pt)]
        if len(inside) == 1:
            return inside[0]
        pool = inside or candidates

        def key(r: str) -> tuple[float, float]:
            fp = self._footprints[r]
            return (fp.distance(pt), fp.centroid.distance(pt))

        return min(pool, key=key)

    def nearest_location(
        self, position: Sequence[float] | np.ndarray, room_id: str | None = None
    ) -> str:
        """The location node nearest a position (optionally only among one room's nodes)."""
        p = np.asarray(position, dtype=float)
        ids = self._loc_ids if room_id is None else self._room_locs[room_id]
        xyz = self._loc_xyz if room_id is None else np.array([self.position(n) for n in ids])
        d = xyz[:, : p.shape[0]] - p[: xyz.shape[1]]
        return ids[int(np.argmin(np.einsum("ij,ij->i", d, d)))]

    # -- paths --------------------------------------------------------------------
    def shortest_path(self, a: str, b: str) -> list[str]:
        """A* over location (and object) nodes; raises `nx.NetworkXNoPath` if disconnected."""
        if a == b:
            return [a]
        if self._heuristic_ok:

            def h(u: str, v: str) -> float:
                return float(np.linalg.norm(self.position(u) - self.position(v)))

            return list(nx.astar_path(self._nav, a, b, heuristic=h, weight="weight"))
        return list(nx.dijkstra_path(self._nav, a, b, weight="weight"))

    def path_length(self, path: Sequence[str]) -> float:
        total = 0.0
        for u, v in zip(path, path[1:], strict=False):
            total += float(self._nav.edges[u, v]["weight"])
        return total

    def distance(self, a: str, b: str) -> float:
        return self.path_length(self.shortest_path(a, b))

    def distances_from(self, source: str) -> dict[str, float]:
        """Shortest path lengths from one node to every reachable node."""
        return dict(nx.single_source_dijkstra_path_length(self._nav, source, weight="weight"))

    # -- planning tables ----------------------------------------------------------
    def room_costs(self, should_stop: Callable[[], bool] | None = None) -> RoomCosts:
        """Travel (anchor to anchor) and search (coverage tour) costs for every room.

        `should_stop`: checked between Dijkstra calls of `STOP_CHECK_SOURCES` anchors and
        before each room's coverage tour; True raises `PlanningStopped` and nothing is
        cached.
        """
        if self._costs is not None:
            return self._costs
        idx = self._loc_index
        rows, cols, vals = [], [], []
        what = "computing room costs"
        for u, v, d in checked(self._nav.edges(data=True), should_stop, what):
            if u in idx and v in idx:
                rows += [idx[u], idx[v]]
                cols += [idx[v], idx[u]]
                vals += [d["weight"], d["weight"]]
        n = len(self._loc_ids)
        # scipy treats explicit zeros as missing edges; keep zero-length edges tiny instead.
        vals_arr = np.maximum(np.asarray(vals, dtype=float), 1e-9)
        mat = csr_matrix((vals_arr, (rows, cols)), shape=(n, n))
        anchors = [idx[self.anchor(r)] for r in self._rooms]
        # one scipy call per chunk of sources (each source's row does not depend on the
        # others, so the table is the one a single call gives)
        parts = []
        for k in range(0, len(anchors), STOP_CHECK_SOURCES):
            if should_stop is not None and should_stop():
                raise PlanningStopped("stopped while computing room costs")
            chunk = anchors[k : k + STOP_CHECK_SOURCES]
            parts.append(dijkstra(mat, directed=False, indices=chunk)[:, anchors])
        travel = np.vstack(parts) if parts else np.zeros((0, 0))
        tours = []
        for r in self._rooms:
            if should_stop is not None and should_stop():
                raise PlanningStopped("stopped while computing room costs")
            tours.append(self.path_length(self.search_tour(r)))
        search = np.array(tours)
        self._costs = RoomCosts(tuple(self._rooms), travel, search)
        return self._costs

    def search_tour(self, room_id: str, start: str | None = None) -> list[str]:
        """An open coverage tour of the room, expanded to a walkable path of location nodes.

        Stops: `start` (default the anchor) plus viewpoints chosen greedily until every
        location node of the room is within `DsgParams.search_radius` of a stop. Visiting
        order: nearest neighbour from `start`, improved by 2-opt on in-room shortest path
        distances; consecutive stops are joined by their shortest paths, so the result is a
        node path the robot can follow.
        """
        key = (room_id, start)
        if key in self._tour_cache:
            return list(self._tour_cache[key])
        start = start or self.anchor(room_id)
        stops = [start] + self._viewpoints(room_id, start)
        if len(stops) == 1:
            self._tour_cache[key] = [start]
            return [start]
        local = {n: i for i, n in enumerate(stops)}
        rows, cols, vals = [], [], []
        for u in stops:
            for v, e in self._nav.adj[u].items():
                if v in local:
                    rows.append(local[u])
                    cols.append(local[v])
                    vals.append(max(float(e["weight"]), 1e-9))
        mat = csr_matrix((vals, (rows, cols)), shape=(len(stops), len(stops)))
        d, pred = dijkstra(mat, directed=False, return_predecessors=True)
        order = _nearest_neighbour_order(_finite_or_large(d))
        order = _two_opt_open(order, _finite_or_large(d), self.params.two_opt_rounds)
        path: list[str] = [stops[order[0]]]
        for i, j in zip(order, order[1:], strict=False):
            if np.isfinite(d[i, j]):
                seg_idx = [j]
                while seg_idx[-1] != i:
                    seg_idx.append(int(pred[i, seg_idx[-1]]))
                path.extend(stops[k] for k in reversed(seg_idx[:-1]))
            else:
                # The room's free area splits in parts: cross through the rest of the graph.
                path.extend(self.shortest_path(stops[i], stops[j])[1:])
        self._tour_cache[key] = path
        return list(path)

    def _viewpoints(self, room_id: str, start: str) -> list[str]:
        """Greedy set cover: nodes whose `search_radius` discs cover the room's nodes."""
        nodes = self._room_locs[room_id]
        others = [n for n in nodes if n != start]
        r = self.params.search_radius
        if r <= 0 or not others:
            return others
        xy = np.array([self.position(n)[:2] for n in nodes])
        d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)
        covers = d2 <= (r + 1e-9) ** 2
        uncovered = ~covers[nodes.index(start)] if start in nodes else np.ones(len(nodes), bool)
        chosen: list[str] = []
        while uncovered.any():
            gain = (covers & uncovered[None, :]).sum(axis=1)
            k = int(np.argmax(gain))
            chosen.append(nodes[k])
            uncovered &= ~covers[k]
        return [n for n in chosen if n != start]

    # -- updates ------------------------------------------------------------------
    def add_object(self, obj_id: str, label: str, position: Sequence[float], **attrs: Any) -> str:
        """Add (or move) an observed object node, joined to its nearest location node."""
        node = obj_id if obj_id.startswith("obj:") else f"obj:{obj_id}"
        p = np.asarray(list(position) + [0.0] * (3 - len(position)), dtype=float)[:3]
        room = self.room_of(p)
        parent = self.nearest_location(p, room)
        if node in self.graph:
            self.graph.remove_node(node)
            if node in self._nav:
                self._nav.remove_node(node)
        offset = float(np.linalg.norm(self.position(parent)[:2] - p[:2]))
        self.graph.add_node(
            node,
            layer="object",
            label=label,
            position=tuple(float(x) for x in p),
            room=room,
            parent=parent,
            offset=offset,
            **attrs,
        )
        self.graph.add_edge(parent, node, kind="parent")
        self._nav.add_edge(node, parent, weight=offset)
        return node

    # -- serialisation ------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict (`seek.dsg/v1`) that `from_dict` restores exactly."""
        nodes = []
        for n, d in self.graph.nodes(data=True):
            item = {"id": n, **{k: _jsonable(v) for k, v in d.items()}}
            nodes.append(item)
        edges = [
            {"u": u, "v": v, **{k: _jsonable(x) for k, x in d.items()}}
            for u, v, d in self.graph.edges(data=True)
        ]
        return {"schema": DSG_SCHEMA, "params": asdict(self.params), "nodes": nodes, "edges": edges}

    @classmethod
    def from_dict(cls, data: dict[str, Any], should_stop: StopFn | None = None) -> SceneGraph:
        """The graph of a `to_dict` document. `should_stop`: checked every
        `STOP_CHECK_ITEMS` nodes and edges and while the indexes are built; True raises
        `PlanningStopped`."""
        if data.get("schema") != DSG_SCHEMA:
            raise ValueError(f"not a {DSG_SCHEMA} document (schema={data.get('schema')!r})")
        g = nx.Graph()
        what = "restoring the scene graph"
        for item in checked(data["nodes"], should_stop, what):
            attrs = {k: v for k, v in item.items() if k != "id"}
            if "position" in attrs:
                attrs["position"] = tuple(attrs["position"])
            g.add_node(item["id"], **attrs)
        for e in checked(data["edges"], should_stop, what):
            g.add_edge(e["u"], e["v"], **{k: v for k, v in e.items() if k not in ("u", "v")})
        return cls(g, DsgParams(**data.get("params", {})), should_stop)

    def check_layers(self) -> list[str]:
        """Violations of the DSG layer rules (empty when the graph is well formed)."""
        problems: list[str] = []
        for u, v in self.graph.edges():
            du, dv = LAYER_RANK[self.layer(u)], LAYER_RANK[self.layer(v)]
            if abs(du - dv) > 1:
                problems.append(f"edge {u} - {v} skips a layer")
        for n in self.graph.nodes():
            rank = LAYER_RANK[self.layer(n)]
            parents = [m for m in self.graph.neighbors(n) if LAYER_RANK[self.layer(m)] == rank + 1]
            if len(parents) > 1:
                problems.append(f"node {n} has {len(parents)} parents")
            if not parents and self.layer(n) != "building":
                problems.append(f"node {n} has no parent")
        return problems


# -- helpers ---------------------------------------------------------------------


def _jsonable(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def _add_locations(
    g: nx.Graph, room_id: str, footprint: Polygon, z: float, params: DsgParams
) -> None:
    """Grid-sample the room's free area; join 8-neighbours whose segment stays inside."""
    s = params.spacing
    free = footprint.buffer(-params.wall_margin) if params.wall_margin > 0 else footprint
    if free.is_empty or free.area < 1e-6:
        free = footprint
    pfree = prep(free)
    minx, miny, maxx, maxy = free.bounds
    # Centre the grid on the free area's bounding box so narrow rooms get a centred row.
    nx_ = max(1, int(math.floor((maxx - minx) / s)) + 1)
    ny_ = max(1, int(math.floor((maxy - miny) / s)) + 1)
    ox = minx + ((maxx - minx) - (nx_ - 1) * s) / 2
    oy = miny + ((maxy - miny) - (ny_ - 1) * s) / 2
    cells: dict[tuple[int, int], str] = {}
    for i in range(nx_):
        for j in range(ny_):
            x, y = ox + i * s, oy + j * s
            if pfree.covers(Point(x, y)):
                cells[(i, j)] = f"loc:{room_id}:{len(cells)}"
                _add_loc(g, cells[(i, j)], room_id, (x, y, z))
    if not cells:
        rp = free.representative_point()
        name = f"loc:{room_id}:0"
        cells[(0, 0)] = name
        _add_loc(g, name, room_id, (rp.x, rp.y, z))
        return
    room_poly = prep(footprint)
    for (i, j), u in cells.items():
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            v = cells.get((i + di, j + dj))
            if v is None:
                continue
            pu, pv = g.nodes[u]["position"], g.nodes[v]["position"]
            if room_poly.covers(LineString([pu[:2], pv[:2]])):
                g.add_edge(u, v, kind="traverse", weight=math.dist(pu, pv))
    # Concave rooms can leave grid islands; join each island to the rest by its closest pair.
    locs = list(cells.values())
    comps = list(nx.connected_components(g.subgraph(locs)))
    if len(comps) > 1:
        main = max(comps, key=len)
        for comp in comps:
            if comp is main:
                continue
            best = min(
                ((u, v) for u in comp for v in main),
                key=lambda e: math.dist(g.nodes[e[0]]["position"], g.nodes[e[1]]["position"]),
            )
            g.add_edge(
                *best,
                kind="traverse",
                weight=math.dist(g.nodes[best[0]]["position"], g.nodes[best[1]]["position"]),
            )
            main = main | comp


def _add_loc(g: nx.Graph, name: str, room_id: str, p: tuple[float, float, float]) -> None:
    g.add_node(name, layer="location", label="location", position=p, room=room_id)
    g.add_edge(room_node(room_id), name, kind="parent")


def _room_loc_nodes(g: nx.Graph, room_id: str) -> list[str]:
    return [n for n in g.neighbors(room_node(room_id)) if g.nodes[n].get("layer") == "location"]


def _nearest_in_room(g: nx.Graph, room_id: str, xy: Iterable[float]) -> str:
    p = np.asarray(list(xy), dtype=float)[:2]
    nodes = _room_loc_nodes(g, room_id)
    return min(nodes, key=lambda n: float(np.linalg.norm(np.array(g.nodes[n]["position"][:2]) - p)))


def _anchor_of(g: nx.Graph, room_id: str, footprint: Polygon) -> str:
    rn = g.nodes[room_node(room_id)]
    if "anchor" in rn:
        return str(rn["anchor"])
    c = footprint.centroid
    a = _nearest_in_room(g, room_id, (c.x, c.y))
    rn["anchor"] = a
    return a


def _finite_or_large(d: np.ndarray) -> np.ndarray:
    """Unreachable pairs cost more than any reachable one (they are crossed via other rooms)."""
    finite = d[np.isfinite(d)]
    big = (float(finite.max()) if finite.size else 1.0) * 10.0 + 1.0
    return np.where(np.isfinite(d), d, big)


def _nearest_neighbour_order(d: np.ndarray) -> list[int]:
    n = d.shape[0]
    order = [0]
    left = set(range(1, n))
    while left:
        cur = order[-1]
        nxt = min(left, key=lambda j: d[cur, j])
        order.append(nxt)
        left.remove(nxt)
    return order


def _two_opt_open(order: list[int], d: np.ndarray, rounds: int) -> list[int]:
    """2-opt for an open path with a fixed start: reverse segments while it shortens."""
    best = list(order)
    n = len(best)
    for _ in range(rounds):
        improved = False
        for i in range(1, n - 1):
            for k in range(i + 1, n):
                a, b = best[i - 1], best[i]
                c = best[k]
                e = best[k + 1] if k + 1 < n else None
                before = d[a, b] + (d[c, e] if e is not None else 0.0)
                after = d[a, c] + (d[b, e] if e is not None else 0.0)
                if after + 1e-9 < before:
                    best[i : k + 1] = reversed(best[i : k + 1])
                    improved = True
        if not improved:
            break
    return best
