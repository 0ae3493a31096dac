"""IFC models -> seek.site/v1, on models the tests write with ifcopenshell.api.

The models are written from sites whose truth is known (`server.bench.bim_model`), in
metres, millimetres and feet, IFC4 and IFC2X3, with and without space boundaries, and with
the building placed off the origin and rotated, so the importer must convert units and
compose placements to get the site back.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from mission.generate import GeneratorParams, generate_site
from mission.importers.ifc import (
    IfcImportError,
    IfcImportParams,
    object_class,
    plan_text,
    room_label,
    site_from_ifc,
)
from mission.scene_graph import SceneGraph
from mission.site import Site, check_site
from server.bench.bim_model import BimWriteParams, write_bim_model
from storage.bim import open_ifc_model


def _world(p: Polygon | Point, params: BimWriteParams) -> Any:
    """The writer keeps the site's frame as the world frame: every coordinate in the file
    is relative to a rotated, offset building placement (and in the file's unit), so only
    an importer that composes placements and converts units gets the site's numbers back.
    """
    return p


def _reopen(model: Any, tmp_path: Path, name: str = "m.ifc") -> Any:
    """Write the model to a real file and read it back, as a user's file would be."""
    path = tmp_path / name
    model.write(str(path))
    return open_ifc_model(path)


def _match_rooms(truth: Site, got: Site, params: BimWriteParams) -> dict[str, str]:
    """Original room id -> imported room id, by where the original room's centre lands."""
    out: dict[str, str] = {}
    for r in truth.rooms:
        c = _world(r.footprint().representative_point(), params)
        f = truth.floor_of(r).id
        hits = [g.id for g in got.rooms if g.floor == f and g.footprint().contains(c)]
        assert len(hits) == 1, f"room {r.id}: {len(hits)} imported rooms at its centre"
        out[r.id] = hits[0]
    return out


CASES = [
    BimWriteParams(schema="IFC4", unit="millimetre", rotation_deg=30, offset=(120.0, -40.0, 0)),
    BimWriteParams(schema="IFC4", unit="metre", boundaries=False, rotation_deg=-90),
    BimWriteParams(schema="IFC2X3", unit="foot", rotation_deg=12.5, offset=(3.0, 4.0, 0)),
    BimWriteParams(schema="IFC2X3", unit="millimetre", boundaries=False),
    BimWriteParams(schema="IFC4", unit="millimetre", walls=True, space_body="brep"),
    BimWriteParams(schema="IFC2X3", unit="foot", walls=True, boundaries=False, rotation_deg=45),
    BimWriteParams(schema="IFC4X3", unit="metre", rotation_deg=60, offset=(-30.0, 5.0, 0.0)),
]


@pytest.mark.parametrize(
    "params",
    CASES,
    ids=lambda p: (
        f"{p.schema}-{p.unit}-{'bnd' if p.boundaries else 'pos'}"
        + ("-walls" if p.walls else "")
        + ("-brep" if p.space_body == "brep" else "")
    ),
)
def test_generated_building_round_trips(params: BimWriteParams, tmp_path: Path) -> None:
    truth = generate_site(GeneratorParams(kind="office", n_rooms=24, floors=2, seed=5))
    model = _reopen(write_bim_model(truth, params), tmp_path)
    # with boundaries, a door reach below the half wall (0.1 m) proves the doors are found
    # through IfcRelSpaceBoundary (and the openings they fill), not by their position
    reach = 0.05 if params.boundaries else IfcImportParams().door_reach
    res = site_from_ifc(model, "gen", IfcImportParams(building_type="office", door_reach=reach))
    got = res.site
    assert res.schema == params.schema
    assert res.storeys == 2 and res.spaces == len(truth.rooms)
    assert check_site(got) == []
    assert [f.elevation for f in got.floors] == pytest.approx([f.elevation for f in truth.floors])
    assert [f.height for f in got.floors] == pytest.approx([f.height for f in truth.floors])
    ids = _match_rooms(truth, got, params)
    for r in truth.rooms:
        g = got.room(ids[r.id])
        assert g.label == r.label  # the plan's words: LongName + the number in Name
        want = _world(r.footprint().buffer(-params.wall / 2, join_style="mitre"), params)
        assert g.footprint().symmetric_difference(want).area < 1e-3 * want.area
    want_pairs = sorted(
        (tuple(sorted((ids[c.rooms[0]], ids[c.rooms[1]]))), c.kind or "door")
        for c in truth.connections
    )
    got_pairs = sorted((tuple(sorted(c.rooms)), c.kind or "door") for c in got.connections)
    assert got_pairs == want_pairs
    for c in got.connections:
        if c.kind == "door":
            t = next(
                t
                for t in truth.connections
                if {ids[t.rooms[0]], ids[t.rooms[1]]} == set(c.rooms)
                and t.kind == "door"
                and t.position is not None
                and c.position is not None
                and _world(Point(t.position), params).distance(Point(c.position)) < 1e-3
            )
            assert c.width == pytest.approx(t.width)
    assert res.unreached == () and res.left_out == ()
    assert sorted(o.label for o in got.objects) == sorted(o.label for o in truth.objects)
    by_label_pos = {(o.label, o.room): o for o in truth.objects}
    assert len(by_label_pos) >= 1
    for o in got.objects:
        near = [
            t
            for t in truth.objects
            if t.label == o.label
            and ids[t.room] == o.room
            and _world(Point(t.position[:2]), params).distance(Point(o.position[:2])) < 0.06
        ]
        assert near, f"object {o.label} at {o.position} has no original in room {o.room}"
        assert o.position[2] == pytest.approx(near[0].position[2], abs=1e-3)
    assert res.building_type == "office" and res.building_type_source == "option"
    assert got.building_type == "office" and got.building_kind() == "office"
    SceneGraph.from_site(got)  # a usable DSG


def test_storeys_labels_stairs_and_objects(two_storey_site: Site, tmp_path: Path) -> None:
    model = _reopen(write_bim_model(two_storey_site, BimWriteParams(unit="millimetre")), tmp_path)
    res = site_from_ifc(model, "zwei")
    site = res.site
    assert [(f.id, f.label, f.elevation) for f in site.floors] == [
        ("F1", "Erdgeschoss", 0.0),
        ("F2", "1. Obergeschoss", 3.5),
    ]
    labels = sorted(r.label for r in site.rooms)
    assert labels == ["Büro 1.02", "Flur 0.01", "Flur 1.01", "Küche 0.02"]
    # every space Name ("0.01", ...) is distinct, so the ids are the plan's numbers
    assert sorted(r.id for r in site.rooms) == ["0.01", "0.02", "1.01", "1.02"]
    kinds = sorted((tuple(sorted(c.rooms)), c.kind) for c in site.connections)
    assert kinds == [
        (("0.01", "0.02"), "door"),
        (("0.01", "1.01"), "stairs"),
        (("1.01", "1.02"), "door"),
    ]
    labels = {o.label: o.room for o in site.objects}
    assert labels == {"fire extinguisher": "0.01", "sink": "0.02", "chair": "1.02"}
    assert res.vertical_connections == 1 and res.door_connections == 2
    assert res.building_type is None and res.building_type_source == "unknown"
    assert site.building_type is None


def test_room_ids_can_be_forced(two_storey_site: Site, tmp_path: Path) -> None:
    model = _reopen(write_bim_model(two_storey_site), tmp_path)
    got = site_from_ifc(model, "x", IfcImportParams(room_ids="globalid")).site
    assert {r.id for r in got.rooms} == {s.GlobalId for s in model.by_type("IfcSpace")}


def test_building_type_from_the_model_wins(two_storey_site: Site, tmp_path: Path) -> None:
    model = _reopen(
        write_bim_model(two_storey_site, BimWriteParams(building_type="Hospital")), tmp_path
    )
    res = site_from_ifc(model, "x", IfcImportParams(building_type="office"))
    assert (res.building_type, res.building_type_source) == ("Hospital", "model")
    assert res.site.building_type == "Hospital" and res.site.building_kind() == "hospital"
    assert any("kept that, not the building_type given ('office')" in w for w in res.warnings)


def test_doorless_spaces_joined_only_through_a_shared_boundary(
    doorless_site: Site, tmp_path: Path
) -> None:
    # wall=0: spaces drawn edge to edge, so B and C share 4 m of boundary with no wall
    model = _reopen(write_bim_model(doorless_site, BimWriteParams(wall=0.0)), tmp_path)
    res = site_from_ifc(model, "doorless", IfcImportParams(room_ids="name"))
    site = res.site
    labels = {r.id: r.label for r in site.rooms}
    # Name "101" is already in LongName "Office 101"; "STOR" keeps the plan's abbreviation
    assert set(labels.values()) == {"Office 101", "Corridor", "STOR"}
    by_label = {v: k for k, v in labels.items()}
    assert len(res.unreached) == 2
    assert res.joined_by_boundary == (by_label["STOR"],)
    assert len(res.left_out) == 1
    assert any("no door reaches it; left out" in w and "JAN CLO" in w for w in res.warnings)
    assert any("joined through a shared boundary" in w and "STOR" in w for w in res.warnings)
    opening = [c for c in site.connections if c.kind == "opening"]
    assert len(opening) == 1 and set(opening[0].rooms) == {by_label["Corridor"], by_label["STOR"]}
    assert opening[0].width == pytest.approx(4.0, abs=0.01)
    assert opening[0].position == pytest.approx((8.0, 2.0), abs=0.01)
    # the mop bucket was in the left-out closet: reported, not imported
    assert [o.label for o in site.objects] == ["toilet"]
    assert any("1 objects lie in no imported space" in w for w in res.warnings)
    assert check_site(site) == []


def test_walled_doorless_space_is_not_joined(doorless_site: Site, tmp_path: Path) -> None:
    # with 0.2 m walls B and C are 0.2 m apart: a wall, not an opening
    model = _reopen(write_bim_model(doorless_site, BimWriteParams(wall=0.2)), tmp_path)
    res = site_from_ifc(model, "walled")
    assert res.joined_by_boundary == ()
    assert len(res.left_out) == 2
    assert len(res.site.rooms) == 2


def test_model_without_spaces_is_refused(tmp_path: Path) -> None:
    import ifcopenshell.api.project
    import ifcopenshell.api.root

    f = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(f, ifc_class="IfcProject", name="P")
    ifcopenshell.api.root.create_entity(f, ifc_class="IfcBuildingStorey", name="L1")
    ifcopenshell.api.root.create_entity(f, ifc_class="IfcDoor")
    with pytest.raises(IfcImportError, match=r"no IfcSpace.*1 IfcBuildingStorey, 1 IfcDoor"):
        site_from_ifc(_reopen(f, tmp_path), "empty")


def test_spaces_without_geometry_are_refused(tmp_path: Path) -> None:
    import ifcopenshell.api.project
    import ifcopenshell.api.root

    f = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(f, ifc_class="IfcProject", name="P")
    ifcopenshell.api.root.create_entity(f, ifc_class="IfcSpace", name="101")
    with pytest.raises(IfcImportError, match="none of the model's 1 IfcSpace has a body"):
        site_from_ifc(_reopen(f, tmp_path), "flat")


def test_other_schemas_are_refused() -> None:
    class Fake:
        schema = "IFC2X2"

    with pytest.raises(IfcImportError, match="IFC2X2"):
        site_from_ifc(Fake(), "old")


@pytest.mark.parametrize("schema", ["IFC4", "IFC2X3"])
def test_elevator_joins_every_storey_it_spans(schema: str, tmp_path: Path) -> None:
    import ifcopenshell.api.root

    square = [[0, 0], [5, 0], [5, 5], [0, 5]]
    doc: dict[str, Any] = {
        "schema": "seek.site/v1",
        "name": "tower",
        "floors": [{"id": f"F{k}", "elevation": 3.0 * (k - 1), "height": 2.8} for k in (1, 2, 3)],
        "rooms": [
            {"id": f"L{k}", "label": f"Lobby {k}", "floor": f"F{k}", "polygon": square}
            for k in (1, 2, 3)
        ],
    }
    site = Site.model_validate(doc)
    params = BimWriteParams(
        schema=schema,  # type: ignore[arg-type]
        unit="millimetre",
        rotation_deg=45,
        offset=(10.0, 0.0, 0.0),
    )
    model = write_bim_model(site, params)
    lift = ifcopenshell.api.root.create_entity(model, ifc_class="IfcTransportElement")
    if schema == "IFC2X3":
        lift.OperationType = "ELEVATOR"
    else:
        lift.PredefinedType = "ELEVATOR"
    w = model.by_type("IfcBuilding")[0]
    # the shaft at world (2.5, 2.5), written in the rotated, offset building frame in mm
    a = math.radians(-45)
    lx, ly = 2.5 - 10.0, 2.5
    c, s = math.cos(a), math.sin(a)
    local = (1000 * (lx * c - ly * s), 1000 * (lx * s + ly * c))
    lift.ObjectPlacement = model.createIfcLocalPlacement(
        w.ObjectPlacement,
        model.createIfcAxis2Placement3D(model.createIfcCartesianPoint((*local, 0.0))),
    )
    from server.bench.bim_model import _Writer

    writer = _Writer.__new__(_Writer)
    writer.f, writer.body = model, model.by_type("IfcGeometricRepresentationSubContext")[0]
    lift.Representation = writer.extrusion(
        [(-800.0, -800.0), (800.0, -800.0), (800.0, 800.0), (-800.0, 800.0)], 8800.0
    )
    res = site_from_ifc(_reopen(model, tmp_path), "tower")
    pairs = sorted((tuple(sorted(c.rooms)), c.kind) for c in res.site.connections)
    assert pairs == [(("1", "2"), "elevator"), (("2", "3"), "elevator")]
    c = res.site.connections[0]
    assert c.position == pytest.approx((2.5, 2.5), abs=1e-3)


@settings(
    max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    angle=st.floats(-180, 180),
    dx=st.floats(-500, 500),
    dy=st.floats(-500, 500),
    unit=st.sampled_from(["metre", "millimetre", "foot"]),
)
def test_any_placement_and_unit_gives_the_same_plan(
    angle: float, dx: float, dy: float, unit: str, tmp_path_factory: pytest.TempPathFactory
) -> None:
    from mission.site import site_from_dict
    from tests.mission.importers.conftest import two_storey_doc

    truth = site_from_dict(two_storey_doc())
    params = BimWriteParams(unit=unit, rotation_deg=angle, offset=(dx, dy, 0.0))  # type: ignore[arg-type]
    model = _reopen(write_bim_model(truth, params), tmp_path_factory.mktemp("p"))
    got = site_from_ifc(model, "p").site
    for r in truth.rooms:
        want = _world(r.footprint().buffer(-0.1, join_style="mitre"), params)
        match = [g for g in got.rooms if g.label == r.label]
        assert len(match) == 1
        assert match[0].footprint().symmetric_difference(want).area < 1e-3 * want.area
        assert math.isclose(match[0].footprint().area, want.area, rel_tol=1e-3)


def test_labels_keep_the_plan_words() -> None:
    assert room_label("1.02", "Office") == "Office 1.02"
    assert room_label("101", "Office 101") == "Office 101"
    assert room_label("CONF RM 2", None) == "CONF RM 2"
    assert room_label("A", "Lobby") == "Lobby"  # a Name without a number adds nothing
    assert room_label(None, None) == "space"
    assert room_label("0.12", "B\\X2\\00FC\\X0\\ro") == "Büro 0.12"
    assert plan_text("Salle de r\\X2\\00E9\\X0\\union") == "Salle de réunion"
    assert plan_text("Stra\\X\\DFe") == "Straße"
    assert plan_text("  WC   H  ") == "WC H"


def test_object_classes() -> None:
    assert object_class("IfcSanitaryTerminal", "TOILETPAN") == "toilet"
    assert object_class("IfcFireSuppressionTerminal", "HOSEREEL") == "fire hose reel"
    assert object_class("IfcFireSuppressionTerminal", "Fire Extinguisher") == "Fire Extinguisher"
    assert object_class("IfcFurniture", "NOTDEFINED", "Desk:1600x800:12345") == "Desk"
    assert object_class("IfcFurniture", None, None, None) == "furniture"
    assert object_class("IfcFlowTerminal", "USERDEFINED") == "flow terminal"
    assert object_class("IfcSensor", "SMOKESENSOR") == "smoke detector"
    assert object_class("IfcElectricAppliance", "ROBOTARM") == "robotarm"


def test_plan_words_reach_the_rsn_label_mapper(two_storey_site: Site, tmp_path: Path) -> None:
    """German plan names, one escaped twice by its exporter, become the RSN's room words."""
    from mission.rsn.labels import canonical_label

    model = write_bim_model(two_storey_site)
    kitchen = next(s for s in model.by_type("IfcSpace") if s.LongName == "Küche")
    kitchen.LongName = "K\\X2\\00FC\\X0\\che"  # stored literally: the file has it escaped twice
    site = site_from_ifc(_reopen(model, tmp_path), "zwei").site
    labels = sorted(r.label for r in site.rooms)
    assert labels == ["Büro 1.02", "Flur 0.01", "Flur 1.01", "Küche 0.02"]
    assert sorted({canonical_label(x) for x in labels}) == ["hallway", "kitchen", "office"]


def _add_second_building(model: Any) -> None:
    """A second IfcBuilding on the same site with one storey and one space."""
    import ifcopenshell.api.root

    from server.bench.bim_model import _Writer

    w = _Writer.__new__(_Writer)
    w.f, w.body = model, model.by_type("IfcGeometricRepresentationSubContext")[0]
    site = model.by_type("IfcSite")[0]
    b2 = ifcopenshell.api.root.create_entity(model, ifc_class="IfcBuilding", name="Annex")
    b2.ObjectPlacement = w.placement(site.ObjectPlacement, (100.0, 0.0, 0.0))
    st = ifcopenshell.api.root.create_entity(model, ifc_class="IfcBuildingStorey", name="A0")
    st.ObjectPlacement = w.placement(b2.ObjectPlacement, (0.0, 0.0, 0.0))
    sp = ifcopenshell.api.root.create_entity(model, ifc_class="IfcSpace", name="A.01")
    sp.LongName = "Workshop"
    sp.ObjectPlacement = w.placement(st.ObjectPlacement, (0.0, 0.0, 0.0))
    sp.Representation = w.extrusion([(0.0, 0.0), (5.0, 0.0), (5.0, 5.0), (0.0, 5.0)], 3.0)
    w.aggregate(site, [b2])
    w.aggregate(b2, [st])
    w.aggregate(st, [sp])


def test_a_model_with_two_buildings_needs_a_choice(two_storey_site: Site, tmp_path: Path) -> None:
    model = write_bim_model(two_storey_site)  # metres: the annex is written in metres too
    _add_second_building(model)
    model = _reopen(model, tmp_path)
    with pytest.raises(IfcImportError, match=r"2 buildings with spaces .*'Annex'.*--building"):
        site_from_ifc(model, "x")
    main = site_from_ifc(model, "x", IfcImportParams(building="two storeys")).site
    assert len(main.rooms) == 4 and "Workshop A.01" not in {r.label for r in main.rooms}
    annex = site_from_ifc(model, "x", IfcImportParams(building="Annex")).site
    assert [(r.label, r.floor) for r in annex.rooms] == [("Workshop A.01", "F1")]
    assert annex.objects == [] and annex.connections == []
    with pytest.raises(IfcImportError, match="no IfcBuilding named 'Garage'"):
        site_from_ifc(model, "x", IfcImportParams(building="Garage"))


def test_a_storey_without_stairs_is_left_out_and_said_so(
    two_storey_site: Site, tmp_path: Path
) -> None:
    model = write_bim_model(two_storey_site)
    for e in model.by_type("IfcStair") + model.by_type("IfcStairFlight"):
        model.remove(e)
    res = site_from_ifc(_reopen(model, tmp_path), "no stairs")
    assert [f.id for f in res.site.floors] == ["F1"] and len(res.site.rooms) == 2
    assert len(res.left_out) == 2
    assert any(
        "floor F2 (1. Obergeschoss): no stair or elevator joins it" in w for w in res.warnings
    )
    assert [o.label for o in res.site.objects] == ["fire extinguisher", "sink"]


def test_spaces_with_only_a_footprint_curve(two_storey_site: Site, tmp_path: Path) -> None:
    params = BimWriteParams(space_body="footprint", unit="millimetre", rotation_deg=20)
    res = site_from_ifc(_reopen(write_bim_model(two_storey_site, params), tmp_path), "fp")
    assert len(res.site.rooms) == 4 and len(res.site.connections) == 3
    for r in two_storey_site.rooms:
        want = r.footprint().buffer(-0.1, join_style="mitre")
        got = next(g for g in res.site.rooms if g.label == r.label)
        assert got.footprint().symmetric_difference(want).area < 1e-3 * want.area
    assert [f.height for f in res.site.floors] == [2.8, 2.8]
    assert sum("outline from its FootPrint curve" in w for w in res.warnings) == 4


def test_one_sided_boundaries_are_completed_by_position(tmp_path: Path) -> None:
    """Some exporters write each door's boundary for one of its spaces only."""
    truth = generate_site(GeneratorParams(kind="office", n_rooms=14, floors=1, seed=9))
    model = write_bim_model(truth, BimWriteParams(unit="millimetre"))
    seen: set[int] = set()
    for rel in list(model.by_type("IfcRelSpaceBoundary")):
        el = rel.RelatedBuildingElement.id()
        if el in seen:
            model.remove(rel)  # keep the first side only
        seen.add(el)
    res = site_from_ifc(_reopen(model, tmp_path), "one-sided")
    assert len(res.site.connections) == len(truth.connections)
    assert res.unreached == ()


def test_small_proxies_are_objects_large_ones_building_parts(
    two_storey_site: Site, tmp_path: Path
) -> None:
    import ifcopenshell.api.root

    from server.bench.bim_model import _Writer

    model = write_bim_model(two_storey_site)
    w = _Writer.__new__(_Writer)
    w.f, w.body = model, model.by_type("IfcGeometricRepresentationSubContext")[0]
    hall = next(s for s in model.by_type("IfcSpace") if s.Name == "0.01")
    for name, (sx, sy, sz) in (
        ("Fire Extinguisher:FE-6kg:351234", (0.2, 0.2, 0.6)),
        ("Generic Model:Canopy:9", (10.0, 2.0, 0.3)),
    ):
        p = ifcopenshell.api.root.create_entity(model, ifc_class="IfcBuildingElementProxy")
        p.Name = name
        p.ObjectPlacement = w.placement(hall.ObjectPlacement, (4.0, 1.0, 0.0))
        p.Representation = w.extrusion(
            [(-sx / 2, -sy / 2), (sx / 2, -sy / 2), (sx / 2, sy / 2), (-sx / 2, sy / 2)], sz
        )
        w.contain(hall, [p])
    res = site_from_ifc(_reopen(model, tmp_path), "proxies")
    labels = sorted(o.label for o in res.site.objects if o.room == "0.01")
    assert labels == ["Fire Extinguisher", "fire extinguisher"]
    assert any("1 IfcBuildingElementProxy" in w for w in res.warnings)


def _prism_mesh(poly: Polygon, z0: float, z1: float) -> tuple[Any, Any]:
    """A closed triangle mesh of `poly` extruded from z0 to z1 (outward-facing triangles)."""
    import numpy as np
    import shapely

    poly = shapely.geometry.polygon.orient(poly, 1.0)
    tris = [
        np.asarray(t.exterior.coords)[:3]
        for t in shapely.constrained_delaunay_triangles(poly).geoms
    ]
    verts: list[tuple[float, float, float]] = []
    faces: list[tuple[int, int, int]] = []

    def tri(a: Any, b: Any, c: Any) -> None:
        k = len(verts)
        verts.extend([tuple(a), tuple(b), tuple(c)])
        faces.append((k, k + 1, k + 2))

    for t in tris:
        a, b, c = t
        if (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) < 0:
            b, c = c, b
        tri((*a, z1), (*b, z1), (*c, z1))  # top: counter-clockwise seen from above
        tri((*a, z0), (*c, z0), (*b, z0))  # bottom: clockwise
    ring = np.asarray(poly.exterior.coords)
    for p, q in zip(ring[:-1], ring[1:], strict=True):
        tri((*p, z0), (*q, z0), (*q, z1))
        tri((*p, z0), (*q, z1), (*p, z1))
    return np.asarray(verts, dtype=float), np.asarray(faces, dtype=int)


@settings(max_examples=25, deadline=None)
@given(
    boxes=st.lists(
        st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(0.5, 8), st.floats(0.5, 8)),
        min_size=1,
        max_size=4,
    )
)
def test_plan_outline_of_any_prism_is_its_polygon(boxes: list[tuple[float, ...]]) -> None:
    """The outline of an extruded (possibly concave) polygon is that polygon."""
    import shapely
    from shapely.geometry import box as rect

    from mission.importers.ifc import _outline

    shape = shapely.union_all([rect(x, y, x + w, y + h) for x, y, w, h in boxes])
    poly = max(getattr(shape, "geoms", [shape]), key=lambda g: g.area)
    poly = Polygon(poly.exterior)  # the importer keeps the exterior only
    verts, faces = _prism_mesh(poly, 0.0, 3.0)
    got = _outline(verts, faces)
    assert got is not None
    assert got.symmetric_difference(poly).area < 1e-6 * poly.area + 1e-6


def test_plan_outline_of_an_overhang_is_its_shadow() -> None:
    """Two prisms stacked with an overhang (upward triangles overlap): the general union."""
    import numpy as np
    from shapely.geometry import box as rect

    from mission.importers.ifc import _outline

    v1, f1 = _prism_mesh(rect(0, 0, 4, 4), 0.0, 1.5)
    v2, f2 = _prism_mesh(rect(2, 0, 7, 4), 1.5, 3.0)
    got = _outline(np.r_[v1, v2], np.r_[f1, f2 + len(v1)])
    assert got is not None
    assert got.symmetric_difference(rect(0, 0, 7, 4)).area < 1e-6


def test_recenter_moves_a_survey_placed_model_to_the_origin(tmp_path: Path) -> None:
    from mission.importers.ifc import _shift_doc
    from mission.site import site_from_dict
    from tests.mission.importers.conftest import two_storey_doc

    doc = two_storey_doc()
    _shift_doc(doc, (412_345.6, 5_301_234.5))  # the building in survey coordinates
    params = BimWriteParams(unit="millimetre", offset=(412_000.0, 5_301_000.0, 0.0))
    model = _reopen(write_bim_model(site_from_dict(doc), params), tmp_path)
    as_is = site_from_ifc(model, "survey").site
    assert min(x for r in as_is.rooms for x, _ in r.polygon or []) > 412_000
    res = site_from_ifc(model, "survey", IfcImportParams(recenter=True))
    assert res.shift == (-412_345.0, -5_301_234.0)
    xs = [x for r in res.site.rooms for x, _ in r.polygon or []]
    ys = [y for r in res.site.rooms for _, y in r.polygon or []]
    assert 0.0 <= min(xs) < 1.0 and 0.0 <= min(ys) < 1.0
    dx, dy = res.shift
    for a, b in zip(as_is.rooms, res.site.rooms, strict=True):
        moved = [c for x, y in a.polygon or [] for c in (x + dx, y + dy)]
        assert [c for p in b.polygon or [] for c in p] == pytest.approx(moved, abs=2e-4)
    assert len(res.site.objects) == len(as_is.objects) == 3
    for a, b in zip(as_is.objects, res.site.objects, strict=True):
        assert b.position == pytest.approx(
            (a.position[0] + dx, a.position[1] + dy, a.position[2]), abs=2e-4
        )
