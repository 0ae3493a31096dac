"""Scene geometry: site -> layout, meshes, colours, policy arrows (no browser)."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from console.scene import (
    RAMP_STEPS,
    LabelItem,
    LabelPlacement,
    ScreenCamera,
    belief_color,
    declutter,
    dsg_objects,
    fit_camera,
    fov_mesh,
    label_box,
    layout_from_site,
    merge_meshes,
    object_at_ray,
    path_points,
    policy_geometry,
    prism_mesh,
    ring_points,
    room_at_ray,
    room_label_texts,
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


def _lab(rgb: tuple[int, int, int]) -> np.ndarray:
    """sRGB -> CIELAB (D65), for colour differences as people see them."""
    c = np.asarray(rgb, float) / 255.0
    c = np.where(c > 0.04045, ((c + 0.055) / 1.055) ** 2.4, c / 12.92)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = m @ c / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 216 / 24389, np.cbrt(xyz), (24389 / 27 * xyz + 16) / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


@given(st.floats(0, 1), st.floats(0, 1))
def test_belief_color_lightness_rises_with_p(p, q):
    lo, hi = sorted((p, q))
    assert _lab(belief_color(hi))[0] >= _lab(belief_color(lo))[0] - 1e-9


def test_ramp_steps_are_visibly_different():
    # Every step of 0.1 differs from the next by a clearly visible colour difference
    # (CIE76 delta E > 10; 2.3 is a just-noticeable difference), so 0.25 vs 0.35 are apart.
    for a, b in zip(RAMP_STEPS, RAMP_STEPS[1:], strict=False):
        assert np.linalg.norm(_lab(a) - _lab(b)) > 10
    assert np.linalg.norm(_lab(belief_color(0.25)) - _lab(belief_color(0.35))) > 10
    assert belief_color(0.27) != belief_color(0.33)


def test_belief_color_ends_and_unknown():
    assert belief_color(0.0) != belief_color(1.0)
    assert belief_color(None) == belief_color(float("nan"))
    assert belief_color(2.0) == belief_color(1.0)


def _inside_rooms(layout, pts) -> bool:
    """Every segment of the polyline lies inside the union of the rooms (no wall crossed)."""
    from shapely.geometry import LineString
    from shapely.ops import unary_union

    floor = unary_union([Polygon(r.polygon) for r in layout.rooms.values()]).buffer(0.05)
    return all(
        floor.contains(LineString([a[:2], b[:2]])) for a, b in zip(pts, pts[1:], strict=False)
    )


def test_policy_runs_door_to_door_with_the_route_bold():
    layout = layout_from_site(three_room_dict())
    actions = {
        "r-office": PolicyAction("move", "r-hall"),
        "r-hall": PolicyAction("move", "r-kitchen"),
        "r-kitchen": PolicyAction("search", "r-kitchen"),
        "r-unknown": PolicyAction("move", "r-hall"),
    }
    # The robot in the office; the route goes through the hall to the kitchen.
    drawing = policy_geometry(layout, actions, ["r-hall", "r-kitchen"], "r-office", (12.0, 3.0))
    pts = [tuple(seg[0]) for seg in drawing.route] + [tuple(drawing.route[-1][1])]
    assert pts[0][:2] == pytest.approx((12.0, 3.0))  # from the robot
    assert (10.0, 2.0) in [p[:2] for p in pts] and (6.0, 2.0) in [p[:2] for p in pts]  # doors
    assert pts[-1][:2] == pytest.approx(layout.rooms["r-kitchen"].centroid)
    assert _inside_rooms(layout, pts)
    assert drawing.search == ["r-kitchen"]
    # Rooms on the route get no second arrow; off the route, a move points to its door.
    assert len(drawing.moves) == 0
    drawing = policy_geometry(layout, actions, ["r-kitchen"], "r-kitchen", None)
    (start, end), *_ = drawing.moves
    assert start[0] > end[0] and 10.0 <= end[0] < 12.0 and abs(end[1] - 2.0) < 1e-6


def test_paths_in_the_demo_office_never_cross_a_wall():
    layout = layout_from_site(json.loads(DEMO.read_text()))
    rooms = list(layout.rooms)
    for a, b in [(rooms[0], rooms[-1]), ("r-office-116", "r-reception"), ("r-wc-men", "r-lab")]:
        pts = path_points(layout, [a, b], 1.0)
        assert len(pts) >= 3 and _inside_rooms(layout, pts), (a, b)


def _top_camera(layout, w=1000, h=700):
    pos, target = fit_camera(layout.bounds, 0.0, math.radians(50), w, h)
    return ScreenCamera.looking_at(pos, target, math.radians(50), w, h)


@pytest.mark.parametrize("size", [(1000, 900), (624, 700), (400, 300), (1600, 500)])
def test_fit_camera_shows_every_corner(size):
    layout = layout_from_site(json.loads(DEMO.read_text()))
    w, h = size
    cam = _top_camera(layout, w, h)
    x0, y0, x1, y1 = layout.bounds
    for corner in [(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (0.0, 1.1)]:
        u, v = cam.project(corner)
        assert 0 <= u <= w and 0 <= v <= h, (size, corner, (u, v))
    # and uses the canvas: the building is not a speck in the middle
    us = [cam.project((x, y, 0.0))[0] for x in (x0, x1) for y in (y0, y1)]
    vs = [cam.project((x, y, 0.0))[1] for x in (x0, x1) for y in (y0, y1)]
    assert max(us) - min(us) > 0.6 * w or max(vs) - min(vs) > 0.6 * h


def test_screen_camera_projects_like_a_pinhole():
    cam = ScreenCamera.looking_at((0.0, -10.0, 0.0), (0.0, 0.0, 0.0), math.radians(90), 800, 600)
    assert cam.project((0.0, 0.0, 0.0)) == pytest.approx((400.0, 300.0))
    u, v = cam.project((1.0, 0.0, 1.0))  # right and up of the centre
    assert u > 400 and v < 300
    assert cam.project((0.0, -20.0, 0.0)) is None  # behind


_DEMO_CAMERA: list[ScreenCamera] = []


@settings(deadline=None, max_examples=60)
@given(st.lists(st.tuples(st.floats(0, 40), st.floats(0, 20)), min_size=1, max_size=30))
def test_declutter_never_overlaps_and_keeps_out_of_the_robot(points):
    if not _DEMO_CAMERA:
        _DEMO_CAMERA.append(_top_camera(layout_from_site(json.loads(DEMO.read_text()))))
    cam = _DEMO_CAMERA[0]
    items = [
        LabelItem(f"l{i}", (x, y, 0.3), room_label_texts(f"Room {i} long name", 0.5), float(i))
        for i, (x, y) in enumerate(points)
    ]
    robot = cam.project((points[0][0], points[0][1], 0.5))
    avoid = [(robot[0], robot[1], 20.0)]
    placed = declutter(items, cam, avoid)
    boxes = [p.box for p in placed.values() if p.text is not None]
    for i, a in enumerate(boxes):
        assert not (a[0] < robot[0] < a[2] and a[1] < robot[1] < a[3])
        for b in boxes[i + 1 :]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3])
    # Alone on screen and away from the robot, a label shows in full.
    lone = declutter([items[0]], cam, [])
    assert lone["l0"].text == items[0].texts[0]


def test_label_box_grows_with_text_and_lines():
    one = label_box((100, 100), "Kitchen", 0.7, "center-center")
    two = label_box((100, 100), "Kitchen\n0.54", 0.7, "center-center")
    long = label_box((100, 100), "Battery Charging Room", 0.7, "center-center")
    assert two[3] - two[1] > one[3] - one[1] and long[2] - long[0] > one[2] - one[0]
    above = label_box((100, 100), "Kitchen", 0.7, "bottom-center")
    assert above[3] <= 100 + 4 and above[1] < one[1]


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


def test_declutter_keeps_a_label_where_it_was_while_it_fits():
    cam = ScreenCamera.looking_at((0.0, 0.0, 20.0), (0.0, 0.0, 0.0), math.radians(60), 800, 600)
    item = LabelItem("k", (0.0, 0.0, 0.0), ("Kitchen\n0.54", "Kitchen"), 1.0)
    first = declutter([item], cam)
    assert first["k"].anchor == "center-center" and first["k"].text == "Kitchen\n0.54"
    moved = {"k": LabelPlacement("Kitchen\n0.54", "top-center")}
    again = declutter([item], cam, [], previous=moved)
    assert again["k"].anchor == "top-center"  # still fits there: no jump back
    # Shortened before, it grows back to the full text as soon as that fits.
    short = {"k": LabelPlacement("Kitchen", "center-center")}
    assert declutter([item], cam, [], previous=short)["k"].text == "Kitchen\n0.54"


def test_click_tip_shows_a_hidden_label_in_full_and_then_goes(monkeypatch):
    """A click on a room shows its full label before every other one (they make way), the
    robot stays uncovered, and the tip goes after TIP_SECONDS."""
    import viser

    import console.scene as scene_mod
    from console.scene import SceneView, building_meshes
    from tests.console.conftest import free_port

    monkeypatch.setattr(scene_mod, "TIP_SECONDS", 0.3)
    layout = layout_from_site(json.loads(DEMO.read_text()))
    assert building_meshes(layout) is building_meshes(layout)  # built once per layout
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        view = SceneView(server.scene, server.atomic)
        view.build(layout, [])
        view.relayout(_top_camera(layout, 640, 420))  # small canvas: some labels hidden
        hidden = [k for k, pl in view.placements.items() if pl.text is None]
        assert hidden, "nothing hidden at this size: the test would show nothing"
        key = hidden[0]
        full = view._label_items[key].texts[0]
        view.show_tip(key)
        tip = view.placements["tip"]
        assert tip.text == full and view.tip_of == key
        boxes = [pl.box for pl in view.placements.values() if pl.box is not None]
        assert all(not _boxes_overlap(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])
        deadline = time.monotonic() + 5
        while "tip" in view.placements and time.monotonic() < deadline:
            time.sleep(0.05)
        assert "tip" not in view.placements and view.tip_of is None
        assert view.placements[key].text is None  # hidden again, as before the click
    finally:
        server.stop()


def _boxes_overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def test_merge_meshes_keeps_every_triangle_in_place():
    a = prism_mesh([(0, 0), (1, 0), (1, 1), (0, 1)], 0.0, 0.1)
    b = prism_mesh([(5, 5), (6, 5), (6, 7)], 1.0, 0.2)
    v, f = merge_meshes([a, b])
    assert len(v) == len(a[0]) + len(b[0]) and len(f) == len(a[1]) + len(b[1])
    assert np.allclose(v[f[: len(a[1])]], a[0][a[1]])  # the same triangles, same corners
    assert np.allclose(v[f[len(a[1]) :]], b[0][b[1]])


def test_click_ray_finds_the_room_and_the_object_it_hits():
    """Rooms of one colour and all object cubes are single meshes in the page, so a click
    is resolved to a room / object from the click's ray."""
    layout = layout_from_site(json.loads(DEMO.read_text()))
    cam_pos = np.array([20.0, -15.0, 25.0])
    for rid, room in layout.rooms.items():
        # A ray from a camera far away through a point inside the room's slab top.
        inside = Polygon(room.polygon).representative_point()
        target = np.array([inside.x, inside.y, room.z + 0.12])
        d = tuple(target - cam_pos)
        assert room_at_ray(layout, set(layout.rooms), tuple(cam_pos), d) == rid
        others = set(layout.rooms) - {rid}
        assert room_at_ray(layout, others, tuple(cam_pos), d) is None
    objects = [("a", (1.0, 1.0, 0.2)), ("b", (1.0, 1.0, 2.0)), ("c", (4.0, 1.0, 0.2))]
    down = (0.0, 0.0, -1.0)
    assert object_at_ray(objects, (1.0, 1.1, 10.0), down) == "b"  # the nearer of a, b
    assert object_at_ray(objects, (4.0, 1.0, 10.0), down) == "c"
    assert object_at_ray(objects, (2.5, 1.0, 10.0), down) is None


def test_room_meshes_one_per_colour_and_only_changed_ones_resent():
    import viser

    from console.scene import SceneView
    from tests.console.conftest import free_port

    layout = layout_from_site(json.loads(DEMO.read_text()))
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        view = SceneView(server.scene, server.atomic, flush=server.flush)
        view.build(layout, [("o1", "chair", (1.0, 1.0, 0.0))])
        assert len(view.room_meshes()) == 1  # all grey
        rooms = sorted(layout.rooms)
        belief = {r: (0.05 if k % 2 else 0.95) for k, r in enumerate(rooms)}
        view.draw_belief(belief)
        meshes = view.room_meshes()
        assert len(meshes) == 2
        assert sorted(r for rs in meshes.values() for r in rs) == rooms
        for name, rs in meshes.items():
            assert {belief_color(belief[r]) for r in rs} == {
                tuple(int(name[-6:][i : i + 2], 16) for i in (0, 2, 4))
            }
        before = {c: (h, h.vertices) for c, (h, _) in view._room_meshes.items()}
        view.draw_belief(belief)  # unchanged: no mesh re-sent
        assert {c: (h, h.vertices) for c, (h, _) in view._room_meshes.items()} == before
        view.draw_belief(dict(belief, **{rooms[1]: 0.95}))  # one room moved: both re-sent
        after = {c: h.vertices for c, (h, _) in view._room_meshes.items()}
        assert after.keys() == before.keys()
        assert all(after[c] is not before[c][1] for c in after)
        assert view.room_colors()[rooms[1]] == belief_color(0.95)
    finally:
        server.stop()
