"""The SPL reference of the robot executor: a lower bound of any drive (issue 14)."""

from __future__ import annotations

import math

import pytest

from mission.passages import passages
from mission.scene_graph import SceneGraph
from mission.shortest import goal_rooms, shortest_path_bound
from mission.site import check_site, site_from_dict
from tests.support import two_room_dict


def _two_rooms(door: list[float] | None, length: float | None = None) -> dict:
    conn: dict = {"rooms": ["r-a", "r-b"], "width": 1.0}
    if door is not None:
        conn["position"] = door
    if length is not None:
        conn["length"] = length
    return two_room_dict(connection=conn)


def _bound(d: dict, start: tuple, start_room: str, goal: tuple, radius: float = 1.0):
    site = site_from_dict(d)
    g = SceneGraph.from_site(site)
    return shortest_path_bound(g, passages(site), start, start_room, [goal], radius), g


def test_inside_a_room_the_bound_is_the_straight_line_less_the_radius() -> None:
    b, _ = _bound(_two_rooms([6.0, 2.0]), (1.0, 1.0, 0.0), "r-a", (4.0, 3.5, 0.5))
    assert b == pytest.approx(math.hypot(3.0, 2.5) - 1.0)


def test_the_grid_distance_is_no_lower_bound_but_the_bound_is_below_it() -> None:
    """The scene graph's 8-connected grid zigzags; the straight line does not."""
    b, g = _bound(_two_rooms([6.0, 2.0]), (0.5, 0.5, 0.0), "r-a", (5.5, 2.7, 0.5), radius=0.0)
    a = g.nearest_location((0.5, 0.5, 0.0), "r-a")
    z = g.nearest_location((5.5, 2.7, 0.0), "r-a")
    assert b is not None and b < g.distance(a, z) - 0.05
    assert b == pytest.approx(math.hypot(5.0, 2.2))


def test_a_door_is_crossed_through_its_point() -> None:
    b, _ = _bound(_two_rooms([6.0, 3.2]), (9.0, 1.0, 0.0), "r-b", (3.0, 1.0, 0.5), radius=0.0)
    assert b == pytest.approx(math.hypot(3.0, 2.2) * 2)  # not the straight 6 m


def test_a_portal_costs_its_graph_edge() -> None:
    """A connection with a `length` (stairs drawn as a portal) costs that length."""
    d = _two_rooms(None, length=25.0)
    b, g = _bound(d, (3.0, 2.0, 0.0), "r-a", (9.0, 2.0, 0.5), radius=0.0)
    assert b is not None and b >= 25.0
    anchors = (g.anchor("r-a"), g.anchor("r-b"))
    pa, pb = g.position(anchors[0]), g.position(anchors[1])
    expect = math.dist(pa, (3.0, 2.0, 0.0)) + 25.0 + math.hypot(pb[0] - 9.0, pb[1] - 2.0)
    assert b == pytest.approx(expect)


def test_a_door_drawn_20_m_away_costs_the_way_by_it() -> None:
    """Issue 14's site: the door `position` 20 m from both rooms. Validation warns, the site
    loads, and the bound goes by the door as the scene graph does (the robot is charged
    the same, `sim.robot.SimRobot`), not through the wall."""
    d = _two_rooms([6.0, 24.0])
    warnings = [str(i) for i in check_site(site_from_dict(d)) if i.level == "warning"]
    assert any("door position [6.0, 24.0]" in w for w in warnings), warnings
    b, g = _bound(d, (3.0, 2.0, 0.0), "r-a", (9.0, 2.0, 0.5), radius=1.0)
    assert b is not None and b > 2 * 20.0  # there and back, as the graph's edge


def test_success_rooms_are_the_objects_own_not_the_next_through_a_wall() -> None:
    g = SceneGraph.from_site(site_from_dict(_two_rooms([6.0, 2.0])))
    assert goal_rooms(g, (5.5, 1.0, 0.5)) == ["r-a"]
    assert goal_rooms(g, (6.0, 1.0, 0.5)) == ["r-a", "r-b"]  # on the shared wall


def test_no_goal_no_bound() -> None:
    assert _bound(_two_rooms([6.0, 2.0]), (1.0, 1.0, 0.0), "r-a", (1.0, 1.0, 0.0))[0] == 0.0
    site = site_from_dict(_two_rooms([6.0, 2.0]))
    g = SceneGraph.from_site(site)
    assert shortest_path_bound(g, passages(site), (1.0, 1.0, 0.0), "r-a", [], 1.0) is None
