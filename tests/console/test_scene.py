"""Scene geometry: site -> layout, meshes, colours, policy arrows (no browser)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from console.scene import (
    belief_color,
    dsg_objects,
    fov_mesh,
    layout_from_site,
    policy_geometry,
    prism_mesh,
    ring_points,
    route_points,
    site_doc,
    walls_mesh,
    yaw_wxyz,
)
from console.state import PolicyAction
from tests.support import three_room_dict

DEMO = Path(__file__).resolve().parents[2] / "storage" / "sites" / "demo-office.json"


def test_layout_has_every_room_with_its_label_and_box_rooms():
    layout = layout_from_site(three_room_dict())
    assert list(layout.rooms) == ["r-kitchen", "r-hall", "r-office"]
    hall = layout.rooms["r-hall"]
    assert hall.label == "Corridor 2.01"
    assert Polygon(hall.polygon).area == pytest.approx(8.0)
    assert hall.centroid == pytest.approx((8.0, 2.0))
    assert layout.bounds == pytest.approx((0.0, 0.0, 14.0, 4.0))


def test_site_doc_unwraps_the_server_answer():
    doc = three_room_dict()
    assert site_doc({"id": 1, "name": "x", "rooms": 3, "site": doc}) is doc
    assert site_doc(doc) is doc
    with pytest.raises(ValueError, match="rooms"):
        site_doc({"id": "s1"})


def test_doors_cut_gaps_into_walls():
    layout = layout_from_site(three_room_dict())
    assert len(layout.doors) == 2
    door = layout.doors[0]
    # No wall piece of the kitchen or the hall passes through the door point.
    for w in layout.walls:
        a, b = np.array(w.a), np.array(w.b)
        d = b - a
        t = np.clip(np.dot(np.array(door.position[:2]) - a, d) / np.dot(d, d), 0, 1)
        closest = a + t * d
        assert np.linalg.norm(closest - np.array(door.position[:2])) > 0.3
    # Without doors the same edges are whole.
    doc = three_room_dict()
    doc["connections"] = []
    closed = layout_from_site(doc)
    total = lambda ws: sum(math.dist(w.a, w.b) for w in ws)  # noqa: E731
    assert total(closed.walls) > total(layout.walls) + 1.5  # two 0.9 m doors, two sides each


def test_door_without_position_sits_between_the_rooms():
    doc = three_room_dict()
    doc["connections"][0].pop("position")
    layout = layout_from_site(doc)
    x, y, _ = layout.doors[0].position
    assert 5.5 <= x <= 6.5 and 1.0 <= y <= 3.0


def test_prism_of_concave_room_covers_exactly_its_area():
    L = [(0, 0), (4, 0), (4, 1), (1, 1), (1, 4), (0, 4)]
    v, f = prism_mesh(L, 0.0, 0.5)
    tops = [tri for tri in f if all(abs(v[i][2] - 0.5) < 1e-6 for i in tri)]
    area = 0.0
    for tri in tops:
        a, b, c = (v[i][:2] for i in tri)
        cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        assert cross > 0  # top faces wind counter-clockwise: visible from above
        area += cross / 2
        cen = Point((a[0] + b[0] + c[0]) / 3, (a[1] + b[1] + c[1]) / 3)
        assert Polygon(L).contains(cen)
    assert area == pytest.approx(Polygon(L).area)
    assert f.max() < len(v)


def test_walls_mesh_of_demo_office():
    layout = layout_from_site(json.loads(DEMO.read_text()))
    assert len(layout.rooms) >= 20
    v, f = walls_mesh(layout.walls, 1.1, 0.08)
    assert len(v) > 0 and f.max() < len(v)
    assert v[:, 2].min() == pytest.approx(0.0) and v[:, 2].max() == pytest.approx(1.1)


@given(st.floats(0, 1), st.floats(0, 1))
def test_belief_color_is_monotone_in_red_minus_blue(p, q):
    lo, hi = sorted((p, q))
    c_lo, c_hi = belief_color(lo), belief_color(hi)
    assert all(0 <= ch <= 255 for ch in c_lo + c_hi)
    assert c_hi[0] - c_hi[2] >= c_lo[0] - c_lo[2] - 1


def test_belief_color_ends_and_unknown():
    assert belief_color(0.0) != belief_color(1.0)
    assert belief_color(None) == belief_color(float("nan"))
    assert belief_color(2.0) == belief_color(1.0)


def test_policy_arrows_and_search_rings():
    layout = layout_from_site(three_room_dict())
    actions = {
        "r-office": PolicyAction("move", "r-hall"),
        "r-hall": PolicyAction("move", "r-kitchen"),
        "r-kitchen": PolicyAction("search", "r-kitchen"),
        "r-unknown": PolicyAction("move", "r-hall"),
    }
    arrows, search = policy_geometry(layout, actions)
    assert arrows.shape == (2, 2, 3)
    assert search == ["r-kitchen"]
    # The office arrow points from the office (x=12) towards the hall (x=8).
    start, end = arrows[0]
    assert start[0] > end[0] and 8.0 < end[0] < 12.0 and 8.0 < start[0] <= 12.0


def test_route_starts_in_the_robots_room():
    layout = layout_from_site(three_room_dict())
    pts = route_points(layout, ["r-hall", "r-kitchen"], "r-office")
    assert [p[:2] for p in pts] == [
        layout.rooms[r].centroid for r in ("r-office", "r-hall", "r-kitchen")
    ]
    # The route's own first room is not repeated; unknown rooms are left out.
    pts = route_points(layout, ["r-office", "r-nowhere", "r-hall"], "r-office")
    assert len(pts) == 2


def test_ring_fov_and_yaw_shapes():
    ring = ring_points((1.0, 2.0, 0.5), 0.6, n=16)
    assert ring.shape == (16, 2, 3)
    assert np.allclose(np.linalg.norm(ring[:, 0, :2] - [1.0, 2.0], axis=1), 0.6, atol=1e-5)
    v, f = fov_mesh(90.0, 3.0)
    assert np.isclose(np.degrees(np.arctan2(v[1][1], v[1][0])), -45.0)
    w, x, y, z = yaw_wxyz(math.pi / 2)
    assert (w, z) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))


def test_dsg_objects_from_node_list_and_dict():
    dsg = {
        "nodes": [
            {"id": "room:r1", "layer": "room", "position": [0, 0, 0], "label": "kitchen"},
            {
                "id": "obj:fe-1",
                "layer": "object",
                "position": [1, 2, 0.4],
                "label": "fire extinguisher",
            },
        ]
    }
    assert dsg_objects(dsg) == [("obj:fe-1", "fire extinguisher", (1.0, 2.0, 0.4))]
    as_dict = {"nodes": {"obj:a": {"layer": "object", "position": [1, 1], "label": "mug"}}}
    assert dsg_objects(as_dict) == [("obj:a", "mug", (1.0, 1.0, 0.0))]
    assert dsg_objects({}) == []


def test_rooms_sit_on_their_floors_elevation():
    doc = three_room_dict()
    doc["floors"] = [
        {"id": "F1", "elevation": 0.0, "height": 2.8},
        {"id": "F2", "elevation": 3.0, "height": 2.8},
    ]
    doc["rooms"][2]["floor"] = "F2"
    layout = layout_from_site(doc)
    assert layout.rooms["r-kitchen"].z == 0.0
    assert layout.rooms["r-office"].z == 3.0
    assert layout.room_point("r-office", 0.5)[2] == pytest.approx(3.5)
    office_walls = [w for w in layout.walls if w.z == 3.0]
    assert office_walls and all(10.0 <= w.a[0] <= 14.0 for w in office_walls)
