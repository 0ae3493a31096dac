"""Spark-DSG (Hydra) scene graphs to and from sites: round trips through real files, and
graphs built the way Hydra builds them (labelspaces, bounding boxes, places, no metadata)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import spark_dsg
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.generate import GeneratorParams, generate_site
from mission.importers.hydra import (
    HydraGraphError,
    site_from_spark_dsg,
    spark_dsg_from_site,
)
from mission.site import Site, site_from_dict
from storage.files import load_site_named
from storage.scene_graph_files import (
    SceneGraphFileError,
    load_spark_dsg,
    save_spark_dsg,
)


@pytest.mark.parametrize("suffix", [".json", ".sparkdsg"])
@pytest.mark.parametrize("which", ["demo", "generated-2-floors"])
def test_round_trip_keeps_the_site(which: str, suffix: str, tmp_path: Path) -> None:
    if which == "demo":
        site = load_site_named("demo")
    else:
        site = generate_site(GeneratorParams(kind="house", n_rooms=16, floors=2, seed=4))
    path = tmp_path / f"g{suffix}"
    save_spark_dsg(spark_dsg_from_site(site), path)
    back = site_from_spark_dsg(load_spark_dsg(path))
    assert back.to_dict() == site.to_dict()  # rooms, labels, connectivity, objects, floors


def test_export_has_hydras_layers_and_parents() -> None:
    site = load_site_named("demo")
    g = spark_dsg_from_site(site)
    rooms = g.get_layer(spark_dsg.DsgLayers.ROOMS)
    assert rooms.num_nodes() == len(site.rooms)
    assert g.get_layer(spark_dsg.DsgLayers.OBJECTS).num_nodes() == len(site.objects)
    assert g.get_layer(spark_dsg.DsgLayers.BUILDINGS).num_nodes() == 1
    names = g.get_labelspace(4, 0).labels_to_names
    for n in rooms.nodes:
        assert names[n.attributes.semantic_label] == n.attributes.name
        assert n.has_parent() and spark_dsg.NodeSymbol(n.get_parent()).category == "B"
        assert all(spark_dsg.NodeSymbol(c).category == "p" for c in n.children())
    pairs = {frozenset(c.rooms) for c in site.connections}
    assert rooms.num_edges() == len(pairs)
    for o in g.get_layer(spark_dsg.DsgLayers.OBJECTS).nodes:
        assert spark_dsg.NodeSymbol(o.get_parent()).category == "p"
    places = g.get_layer(spark_dsg.DsgLayers.PLACES)
    assert places.num_edges() > places.num_nodes() / 2
    assert all(e.info.weighted and e.info.weight > 0 for e in places.edges)
    # Spark-DSG's own tools read it: its networkx conversion sees every node and edge
    from spark_dsg.networkx import graph_to_networkx

    nx_graph = graph_to_networkx(g)
    assert (
        nx_graph.number_of_nodes()
        == g.num_nodes()
        == 1 + len(site.rooms) + len(site.objects) + places.num_nodes()
    )
    assert nx_graph.number_of_edges() == g.num_edges()


def _hydra_like() -> object:
    """Two rooms and a corridor as Hydra writes them: labels through a labelspace, room
    bounding boxes, places joined by edges across rooms, objects under places, no seek
    metadata and no room-room edges."""
    g = spark_dsg.DynamicSceneGraph()
    g.set_labelspace(spark_dsg.Labelspace({0: "kitchen", 1: "hallway", 2: "office"}), 4)
    g.set_labelspace(spark_dsg.Labelspace({7: "refrigerator", 9: "fire extinguisher"}), 2)
    rooms = [((2.0, 2.0), (4.0, 4.0), 0), ((6.0, 2.0), (4.0, 4.0), 1), ((10.0, 2.0), (4.0, 4.0), 2)]
    places = []
    for k, ((cx, cy), (sx, sy), sem) in enumerate(rooms):
        a = spark_dsg.RoomNodeAttributes()
        a.semantic_label = sem
        a.position = np.array([cx, cy, 0.0])
        a.bounding_box = spark_dsg.BoundingBox(
            np.array([sx, sy, 2.5], dtype=np.float32), np.array([cx, cy, 1.25], dtype=np.float32)
        )
        g.add_node(4, spark_dsg.NodeSymbol("R", k), a)
        for j, dx in enumerate((-1.0, 1.0)):
            p = spark_dsg.PlaceNodeAttributes()
            p.position = np.array([cx + dx, cy, 0.0])
            sym = spark_dsg.NodeSymbol("p", 2 * k + j)
            g.add_node(3, sym, p)
            g.insert_edge(spark_dsg.NodeSymbol("R", k), sym)
            places.append(sym)
    for u, v in zip(places, places[1:], strict=False):
        g.insert_edge(u, v)
    for k, (sem, place, pos) in enumerate(
        [(7, places[0], (1.0, 2.5, 0.9)), (9, places[3], (7.0, 1.0, 0.5))]
    ):
        o = spark_dsg.ObjectNodeAttributes()
        o.semantic_label = sem
        o.position = np.array(pos)
        g.add_node(2, spark_dsg.NodeSymbol("O", k), o)
        g.insert_edge(place, spark_dsg.NodeSymbol("O", k))
    return g


def test_imports_a_graph_as_hydra_writes_it(tmp_path: Path) -> None:
    path = tmp_path / "hydra.json"
    save_spark_dsg(_hydra_like(), path)
    site = site_from_spark_dsg(load_spark_dsg(path), "lab")
    assert site.name == "lab"
    assert [(r.id, r.label, r.floor) for r in site.rooms] == [
        ("R0", "kitchen", "F1"),
        ("R1", "hallway", "F1"),
        ("R2", "office", "F1"),
    ]
    assert site.room("R1").footprint().bounds == pytest.approx((4.0, 0.0, 8.0, 4.0))
    # joined where place edges cross rooms, at the edge's middle
    assert [(c.rooms, c.position) for c in site.connections] == [
        (("R0", "R1"), (4.0, 2.0)),
        (("R1", "R2"), (8.0, 2.0)),
    ]
    assert [(o.label, o.room) for o in site.objects] == [
        ("refrigerator", "R0"),
        ("fire extinguisher", "R1"),
    ]


def test_graph_without_rooms_is_refused() -> None:
    g = spark_dsg.DynamicSceneGraph()
    g.add_node(3, spark_dsg.NodeSymbol("p", 0), spark_dsg.PlaceNodeAttributes())
    with pytest.raises(HydraGraphError, match=r"no rooms .*1 places"):
        site_from_spark_dsg(g, "x")


def test_unconnected_rooms_are_named() -> None:
    g = _hydra_like()
    for e in list(g.get_layer(3).edges):
        g.remove_edge(e.source, e.target)
    with pytest.raises(HydraGraphError, match=r"not reachable .*R1"):
        site_from_spark_dsg(g, "x")


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(SceneGraphFileError, match="no such file"):
        load_spark_dsg(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"nodes": 3}')
    with pytest.raises(SceneGraphFileError, match="not a Spark-DSG scene graph"):
        load_spark_dsg(bad)


def test_box_rooms_round_trip(tmp_path: Path) -> None:
    doc = {
        "schema": "seek.site/v1",
        "name": "boxes",
        "rooms": [
            {"id": "a", "label": "Lab", "center": [1.0, 1.0, 1.5], "size": [2.0, 2.0, 3.0]},
            {"id": "b", "label": "Lab", "center": [3.0, 1.0, 1.5], "size": [2.0, 2.0, 3.0]},
        ],
        "connections": [{"rooms": ["a", "b"], "length": 2.0}],
    }
    site: Site = site_from_dict(doc)
    path = tmp_path / "b.sparkdsg"
    save_spark_dsg(spark_dsg_from_site(site), path)
    assert site_from_spark_dsg(load_spark_dsg(path)).to_dict() == site.to_dict()


@settings(max_examples=6, deadline=None)
@given(
    kind=st.sampled_from(["house", "office"]),
    floors=st.integers(1, 2),
    seed=st.integers(0, 10_000),
)
def test_any_generated_building_round_trips(kind: str, floors: int, seed: int) -> None:
    site = generate_site(GeneratorParams(kind=kind, n_rooms=8 * floors, floors=floors, seed=seed))  # type: ignore[arg-type]
    g = spark_dsg.DynamicSceneGraph.from_binary(spark_dsg_from_site(site).to_binary())
    assert site_from_spark_dsg(g).to_dict() == site.to_dict()


def test_an_imported_ifc_building_round_trips(tmp_path: Path) -> None:
    from mission.importers.ifc import site_from_ifc
    from server.bench.bim_model import BimWriteParams, write_bim_model
    from tests.mission.importers.conftest import two_storey_doc

    model = write_bim_model(site_from_dict(two_storey_doc()), BimWriteParams(unit="foot"))
    site = site_from_ifc(model, "from ifc").site
    path = tmp_path / "bim.sparkdsg"
    save_spark_dsg(spark_dsg_from_site(site), path)
    assert site_from_spark_dsg(load_spark_dsg(path)).to_dict() == site.to_dict()
