"""ProcTHOR house JSON -> seek.site/v1, on the 20 shipped houses and hand-made cases."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point

from mission.importers.procthor import ProcthorError, object_class, room_label, site_from_procthor
from mission.scene_graph import SceneGraph
from mission.site import check_site

HOUSES = Path(__file__).resolve().parents[4] / "shared" / "data" / "procthor_houses"
if not HOUSES.is_dir():  # the checkout is /work/main, the data /work/shared
    HOUSES = Path("/work/shared/data/procthor_houses")
FILES = sorted(HOUSES.glob("house_*.json"))


def _count(objs: list[dict]) -> int:
    return sum(1 + _count(o.get("children", [])) for o in objs)


@pytest.fixture(scope="module")
def house0() -> dict:
    return json.loads((HOUSES / "house_0.json").read_text())


@pytest.mark.skipif(not FILES, reason="shared ProcTHOR houses not present")
@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_every_shipped_house_imports(path: Path) -> None:
    house = json.loads(path.read_text())
    site = site_from_procthor(house, path.stem)
    assert check_site(site) == []
    assert len(site.rooms) == len(house["rooms"])
    assert {r.label for r in site.rooms} == {"Bedroom", "Bathroom", "Kitchen", "Living Room"}
    assert len(site.objects) == _count(house["objects"])  # children included
    interior = [d for d in house["doors"] if d["room0"] != d["room1"]]
    assert sum(c.kind == "door" for c in site.connections) == len(interior)
    for c in site.connections:
        assert c.position is not None
        for rid in c.rooms:
            assert site.room(rid).footprint().exterior.distance(Point(c.position)) < 0.05
    for o in site.objects:
        assert site.room(o.room).footprint().buffer(0.05).covers(Point(o.position[:2]))
    g = SceneGraph.from_site(site)
    assert np.isfinite(g.room_costs().travel).all()  # every room reachable


def test_frame_and_door_position(house0: dict) -> None:
    site = site_from_procthor(house0, "h0")
    bed = next(o for o in site.objects if o.id.startswith("Dresser|"))
    src = next(o for o in house0["objects"] if o["id"] == bed.id)
    # site (x, y, z) = THOR (x, z, y)
    assert bed.position == pytest.approx(
        (src["position"]["x"], src["position"]["z"], src["position"]["y"]), abs=1e-3
    )
    door = next(c for c in site.connections if set(c.rooms) == {"room|4", "room|5"})
    d = house0["doors"][0]
    assert door.width == pytest.approx(
        d["holePolygon"][1]["x"] - d["holePolygon"][0]["x"], abs=1e-3
    )
    # the wall runs from (2.055, 0) to (2.055, 6.164); the door centre is 4.37 m along it
    assert door.position == pytest.approx((2.055, 4.3712), abs=1e-3)
    # the door to the outside is skipped; the open wall joins rooms 6 and 7
    assert not any(c.rooms[0] == c.rooms[1] for c in site.connections)
    assert any(
        c.kind == "opening" and set(c.rooms) == {"room|6", "room|7"} for c in site.connections
    )
    assert site.floors[0].height > 2.0


@pytest.mark.parametrize(
    ("object_id", "label"),
    [
        ("Bed|4|2", "bed"),
        ("CellPhone|4|7", "cell phone"),
        ("Houseplant_7|4|2|0", "house plant"),
        ("Wall_Decor_Photo_3V|7|4", "wall decor photo"),
        ("RoboTHOR_chair_mella|7|1", "chair"),
        ("RoboTHORbedkritter|4|6", "bed"),
        ("RoboTHORsidetablefornbro|7|2", "side table"),
        ("CountertopIslandx|6|1", "countertop"),
        ("TVStand|7|0", "tv stand"),
        ("TV_Stand_201|7|0", "tv stand"),
        ("bin|4|4", "trash can"),
        ("Sink_20|5|1|0", "sink"),
        ("Fridge|6|0", "refrigerator"),
        ("BasketBall|4|9", "basketball"),
    ],
)
def test_object_class(object_id: str, label: str) -> None:
    assert object_class(object_id) == label


def test_room_label() -> None:
    assert room_label("LivingRoom") == "Living Room"
    assert room_label("Bedroom") == "Bedroom"


def test_bad_houses_name_the_field(house0: dict) -> None:
    with pytest.raises(ProcthorError, match="top level"):
        site_from_procthor([], "x")
    with pytest.raises(ProcthorError, match="rooms"):
        site_from_procthor({"rooms": []}, "x")
    bad = copy.deepcopy(house0)
    bad["rooms"][1]["floorPolygon"] = bad["rooms"][1]["floorPolygon"][:2]
    with pytest.raises(ProcthorError, match=r"rooms\[1\] \(id 'room\|5'\)\.floorPolygon"):
        site_from_procthor(bad, "x")
    bad = copy.deepcopy(house0)
    bad["doors"][0]["room1"] = "room|99"
    with pytest.raises(ProcthorError, match=r"doors\[0\].*room\|99"):
        site_from_procthor(bad, "x")
    bad = copy.deepcopy(house0)
    bad["objects"][0]["children"][0]["position"] = {"x": "a", "z": 1}
    with pytest.raises(ProcthorError, match=r"children\[0\].*position"):
        site_from_procthor(bad, "x")
    # a house whose rooms cannot all be reached is refused with the site's own error
    bad = copy.deepcopy(house0)
    bad["doors"] = []
    bad["walls"] = [w for w in bad["walls"] if not w.get("empty")]
    with pytest.raises(ProcthorError, match="not reachable"):
        site_from_procthor(bad, "x")


def test_procthor_houses_are_homes(house0: dict) -> None:
    site = site_from_procthor(house0, "h0")
    assert site.building_type == "home" and site.building_kind() == "home"
