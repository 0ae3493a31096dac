"""Dynamic Scene Graph: layers, sampling, paths, costs, queries and serialisation."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.scene_graph import DsgParams, SceneGraph
from mission.site import Site, site_from_dict
from tests.support import three_room_dict


@pytest.fixture
def graph(three_room_site: Site) -> SceneGraph:
    return SceneGraph.from_site(three_room_site)


def test_layer_rules_hold(graph: SceneGraph) -> None:
    assert graph.check_layers() == []
    layers = {graph.layer(n) for n in graph.graph}
    assert layers == {"building", "floor", "room", "location"}


def test_layer_rules_detect_violations(graph: SceneGraph) -> None:
    loc = graph.locations("r-kitchen")[0]
    graph.graph.add_edge("building", loc, kind="parent")
    assert any("skips a layer" in p for p in graph.check_layers())


def test_every_room_has_locations_inside_it(graph: SceneGraph, three_room_site: Site) -> None:
    for room in three_room_site.rooms:
        locs = graph.locations(room.id)
        assert len(locs) >= 1
        fp = room.footprint()
        for n in locs:
            x, y, _ = graph.position(n)
            assert fp.contains(__import__("shapely.geometry").geometry.Point(x, y))


def test_spacing_controls_density(three_room_site: Site) -> None:
    coarse = SceneGraph.from_site(three_room_site, DsgParams(spacing=2.0))
    fine = SceneGraph.from_site(three_room_site, DsgParams(spacing=0.5))
    assert len(fine.locations("r-kitchen")) > 3 * len(coarse.locations("r-kitchen"))


def test_tiny_room_still_gets_one_location() -> None:
    d = three_room_dict()
    d["rooms"].append(
        {
            "id": "r-closet",
            "label": "closet",
            "polygon": [[14, 0], [14.4, 0], [14.4, 0.4], [14, 0.4]],
        }
    )
    d["connections"].append({"rooms": ["r-office", "r-closet"]})
    g = SceneGraph.from_site(site_from_dict(d))
    assert len(g.locations("r-closet")) == 1
    assert g.distance(g.anchor("r-kitchen"), g.anchor("r-closet")) < math.inf


def test_edge_weights_are_euclidean(graph: SceneGraph) -> None:
    for u, v, d in graph.graph.edges(data=True):
        if d.get("kind") == "traverse" and "door" not in d and not d.get("fixed"):
            assert d["weight"] == pytest.approx(
                float(np.linalg.norm(graph.position(u) - graph.position(v)))
            )


def test_path_crosses_the_door(graph: SceneGraph) -> None:
    path = graph.shortest_path(graph.anchor("r-kitchen"), graph.anchor("r-office"))
    rooms = [graph.room_of_node(n) for n in path]
    assert rooms[0] == "r-kitchen" and rooms[-1] == "r-office"
    assert "r-hall" in rooms
    # Straight-line distance between anchors is a lower bound.
    straight = float(np.linalg.norm(graph.position(path[0]) - graph.position(path[-1])))
    assert graph.path_length(path) >= straight - 1e-9


def test_astar_matches_dijkstra(graph: SceneGraph) -> None:
    a, b = graph.locations("r-kitchen")[0], graph.locations("r-office")[-1]
    ref = nx.dijkstra_path_length(graph._nav, a, b, weight="weight")
    assert graph.distance(a, b) == pytest.approx(ref)


def test_fixed_length_connection_overrides_geometry() -> None:
    d = three_room_dict()
    d["connections"][1] = {"rooms": ["r-hall", "r-office"], "length": 42.0}
    g = SceneGraph.from_site(site_from_dict(d))
    costs = g.room_costs()
    i, j = costs.index("r-hall"), costs.index("r-office")
    assert costs.travel[i, j] == pytest.approx(42.0)


def test_room_costs_table(graph: SceneGraph) -> None:
    c = graph.room_costs()
    assert c.travel.shape == (3, 3)
    assert np.allclose(c.travel, c.travel.T)
    assert np.all(np.diag(c.travel) == 0)
    i, j, k = (c.index(r) for r in ("r-kitchen", "r-hall", "r-office"))
    assert c.travel[i, k] <= c.travel[i, j] + c.travel[j, k] + 1e-9
    assert np.all(c.search > 0)


def test_search_tour_covers_the_room(graph: SceneGraph) -> None:
    tour = graph.search_tour("r-kitchen")
    assert tour[0] == graph.anchor("r-kitchen")
    for u, v in zip(tour, tour[1:], strict=False):
        assert graph._nav.has_edge(u, v)
    # Every location node is within search_radius of a node the tour passes.
    r = graph.params.search_radius
    stops = np.array([graph.position(n) for n in tour])
    for n in graph.locations("r-kitchen"):
        assert np.min(np.linalg.norm(stops - graph.position(n), axis=1)) <= r + 1e-9
    # Sparser than visiting every node of the 1 m grid, but still a real walk.
    n = len(graph.locations("r-kitchen"))
    assert 0 < graph.path_length(tour) < (n - 1) * graph.params.spacing


def test_search_radius_zero_visits_every_node(three_room_site: Site) -> None:
    g = SceneGraph.from_site(three_room_site, DsgParams(search_radius=0.0))
    tour = g.search_tour("r-kitchen")
    assert set(tour) == set(g.locations("r-kitchen"))
    n = len(g.locations("r-kitchen"))
    assert g.path_length(tour) <= 1.5 * (n - 1) * g.params.spacing


def test_room_of_pose(graph: SceneGraph) -> None:
    assert graph.room_of((1.0, 1.0, 0.0)) == "r-kitchen"
    assert graph.room_of((8.0, 2.0, 0.0)) == "r-hall"
    assert graph.room_of((30.0, 2.0, 0.0)) == "r-office"  # outside: nearest room


def test_add_object_at_nearest_location(graph: SceneGraph) -> None:
    node = graph.add_object("fe-1", "fire extinguisher", (5.6, 0.3, 0.4), confidence=0.9)
    assert graph.layer(node) == "object"
    assert graph.room_of_node(node) == "r-kitchen"
    parent = graph.parent(node)
    assert parent == graph.nearest_location((5.6, 0.3, 0.4), "r-kitchen")
    assert graph.check_layers() == []
    assert (
        graph.distance(graph.anchor("r-office"), node)
        > graph.distance(graph.anchor("r-office"), parent) - 1e-9
    )


def test_json_round_trip(graph: SceneGraph) -> None:
    import json

    graph.add_object("mug-1", "coffee mug", (12.0, 3.0, 0.8))
    d = json.loads(json.dumps(graph.to_dict()))
    g2 = SceneGraph.from_dict(d)
    assert sorted(g2.graph.nodes) == sorted(graph.graph.nodes)
    assert g2.graph.number_of_edges() == graph.graph.number_of_edges()
    assert np.allclose(g2.room_costs().travel, graph.room_costs().travel)
    assert g2.objects() == ["obj:mug-1"]


def test_from_dict_refuses_other_documents() -> None:
    with pytest.raises(ValueError, match="seek.dsg/v1"):
        SceneGraph.from_dict({"schema": "nope", "nodes": [], "edges": []})


@settings(max_examples=30, deadline=None)
@given(
    w=st.floats(1.0, 12.0),
    h=st.floats(1.0, 12.0),
    spacing=st.sampled_from([0.5, 1.0, 1.5]),
)
def test_sampling_geometry_invariants(w: float, h: float, spacing: float) -> None:
    """Any rectangle: nodes inside, within one room connected, spacing respected."""
    site = site_from_dict(
        {
            "schema": "seek.site/v1",
            "name": "box",
            "rooms": [{"id": "a", "label": "hall", "polygon": [[0, 0], [w, 0], [w, h], [0, h]]}],
        }
    )
    g = SceneGraph.from_site(site, DsgParams(spacing=spacing))
    locs = g.locations("a")
    assert locs
    assert nx.is_connected(g._nav.subgraph(locs))
    for n in locs:
        x, y, _ = g.position(n)
        assert 0.0 <= x <= w and 0.0 <= y <= h


def test_room_of_uses_the_storey_not_the_nearest_elevation() -> None:
    """An object 2.6 m up on floor 1 (3 m storeys) is on floor 1, not floor 2."""
    d = {
        "schema": "seek.site/v1",
        "name": "two floors",
        "floors": [
            {"id": "F1", "elevation": 0.0, "height": 3.0},
            {"id": "F2", "elevation": 3.0, "height": 3.0},
        ],
        "rooms": [
            {
                "id": "a",
                "label": "hall",
                "floor": "F1",
                "polygon": [[0, 0], [4, 0], [4, 4], [0, 4]],
            },
            {"id": "b", "label": "lab", "floor": "F2", "polygon": [[0, 0], [4, 0], [4, 4], [0, 4]]},
        ],
        "connections": [{"rooms": ["a", "b"], "length": 6.0}],
    }
    g = SceneGraph.from_site(site_from_dict(d))
    assert g.room_of((1.0, 1.0, 2.6)) == "a"
    assert g.room_of((1.0, 1.0, 3.2)) == "b"
    assert g.room_of((1.0, 1.0, 9.0)) == "b"
    assert g.room_of((1.0, 1.0, -1.0)) == "a"
