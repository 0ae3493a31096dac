"""A mission's start polls its stop flag (issue 16): restoring and building the scene graph,
its room-cost table (Dijkstra in chunks) and the SPL reference path all call `should_stop`
every few thousand items and raise `PlanningStopped` when it says so, and checking changes
nothing they compute.

On a generated office (a dev building of the generator, seed 0) of 60 rooms; the timing on
the largest site allowed is measured by `seek bench cancel`, not here.
"""

from __future__ import annotations

import math
from typing import Any

import networkx as nx
import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from mission.generate import GeneratorParams, generate_site
from mission.passages import passages
from mission.scene_graph import (
    STOP_CHECK_ITEMS,
    STOP_CHECK_SOURCES,
    PlanningStopped,
    SceneGraph,
    checked,
)
from mission.shortest import shortest_path_bound
from mission.site import Site
from tests.support import StopAt


@pytest.fixture(scope="module")
def office() -> Site:
    return generate_site(GeneratorParams(kind="office", n_rooms=60, floors=2, seed=0))


@pytest.fixture(scope="module")
def doc(office: Site) -> dict[str, Any]:
    return SceneGraph.from_site(office).to_dict()


def test_checked_polls_every_n_items_and_stops() -> None:
    stop = StopAt()
    assert list(checked(range(10), stop, "x", every=3)) == list(range(10))
    assert stop.calls == 4  # before items 0, 3, 6, 9
    with pytest.raises(PlanningStopped, match="stopped while counting"):
        list(checked(range(10), StopAt(at=2), "counting", every=3))
    assert list(checked(range(3), None, "x")) == [0, 1, 2]


def test_restoring_a_graph_polls_often_and_restores_the_same_graph(doc: dict[str, Any]) -> None:
    stop = StopAt()
    g = SceneGraph.from_dict(doc, stop)
    items = len(doc["nodes"]) + len(doc["edges"])
    # nodes and edges of the document, then the edges and the navigation copy of the index
    assert stop.calls >= 2 * items / STOP_CHECK_ITEMS
    plain = SceneGraph.from_dict(doc)
    # the navigation graph is the one `edge_subgraph(...).copy()` made, in the same order
    old = plain.graph.edge_subgraph(
        [(u, v) for u, v, d in plain.graph.edges(data=True) if d.get("kind") == "traverse"]
    ).copy()
    for n in plain._loc_ids:
        old.add_node(n)
    assert list(g._nav.nodes(data=True)) == list(old.nodes(data=True))
    assert list(g._nav.edges(data=True)) == list(old.edges(data=True))
    assert list(plain._nav.adj.items()) == list(old.adj.items())
    a, b = g.room_costs(), plain.room_costs()
    assert np.array_equal(a.travel, b.travel) and np.array_equal(a.search, b.search)


@pytest.mark.parametrize("at", [1, 2, 5, 9])
def test_a_stop_while_restoring_raises(doc: dict[str, Any], at: int) -> None:
    with pytest.raises(PlanningStopped):
        SceneGraph.from_dict(doc, StopAt(at=at))


def test_building_a_graph_polls_per_room_and_stops(office: Site) -> None:
    stop = StopAt()
    g = SceneGraph.from_site(office, should_stop=stop)
    assert stop.calls >= len(office.rooms)
    assert nx.utils.graphs_equal(g.graph, SceneGraph.from_site(office).graph)
    for at in (1, len(office.rooms) // 2, stop.calls):
        with pytest.raises(PlanningStopped):
            SceneGraph.from_site(office, should_stop=StopAt(at=at))


def test_room_costs_run_dijkstra_in_chunks_with_checks(doc: dict[str, Any]) -> None:
    g = SceneGraph.from_dict(doc)
    stop = StopAt()
    costs = g.room_costs(stop)
    rooms = g.room_ids()
    chunks = math.ceil(len(rooms) / STOP_CHECK_SOURCES)
    assert chunks >= 2  # the site is big enough to be cut
    assert stop.calls >= chunks + len(rooms)  # every chunk, every room's tour
    # the same table as one scipy call over every anchor
    idx = g._loc_index
    anchors = [idx[g.anchor(r)] for r in rooms]
    from scipy.sparse import csr_matrix

    rows, cols, vals = [], [], []
    for u, v, d in g._nav.edges(data=True):
        if u in idx and v in idx:
            rows += [idx[u], idx[v]]
            cols += [idx[v], idx[u]]
            vals += [d["weight"], d["weight"]]
    n = len(g._loc_ids)
    mat = csr_matrix((np.maximum(np.asarray(vals, dtype=float), 1e-9), (rows, cols)), (n, n))
    one_call = dijkstra(mat, directed=False, indices=anchors)[:, anchors]
    assert np.array_equal(costs.travel, one_call)
    # a stop between two chunks: nothing cached, the next call computes it all
    fresh = SceneGraph.from_dict(doc)
    edges_checks = math.ceil(fresh._nav.number_of_edges() / STOP_CHECK_ITEMS)
    with pytest.raises(PlanningStopped):
        fresh.room_costs(StopAt(at=edges_checks + 2))  # the second chunk's check
    assert fresh._costs is None
    assert np.array_equal(fresh.room_costs().travel, costs.travel)


def test_the_spl_reference_path_polls_and_stops(office: Site, doc: dict[str, Any]) -> None:
    g = SceneGraph.from_dict(doc)
    items = passages(office)
    start_room = g.room_ids()[0]
    start = tuple(g.position(g.anchor(start_room)))
    goals = [o.position for o in office.objects[:5]]
    stop = StopAt()
    got = shortest_path_bound(g, items, start, start_room, goals, 1.0, stop)
    assert got == shortest_path_bound(g, items, start, start_room, goals, 1.0)
    assert stop.calls >= g.graph.number_of_edges() / STOP_CHECK_ITEMS
    for at in (1, stop.calls):
        with pytest.raises(PlanningStopped):
            shortest_path_bound(g, items, start, start_room, goals, 1.0, StopAt(at=at))
