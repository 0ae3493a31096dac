"""World building: walls along room outlines with door openings, objects, robot motion."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.passages import passages
from mission.robot import Pose2D, Waypoint
from mission.site import site_from_dict
from sim.robot import MotionParams, SimRobot
from sim.world import SimWorld, WorldParams, class_colour, wall_pieces
from tests.support import three_room_dict


def test_walls_follow_outlines_with_openings(three_room_site) -> None:
    walls = wall_pieces(three_room_site)
    # Perimeter of each room, minus one 0.9 m opening per door side (the hall has two).
    per_room: dict[str, float] = {}
    for w in walls:
        per_room[w.room] = per_room.get(w.room, 0.0) + w.length
    assert per_room["r-kitchen"] == pytest.approx(20.0 - 0.9)
    assert per_room["r-hall"] == pytest.approx(12.0 - 1.8)  # box-only room gets walls too
    assert per_room["r-office"] == pytest.approx(16.0 - 0.9)
    # No wall piece covers the door point (6, 2).
    for w in walls:
        if abs(w.x0 - 6.0) < 1e-9 and abs(w.x1 - 6.0) < 1e-9:
            lo, hi = sorted((w.y0, w.y1))
            assert not (lo < 2.0 < hi)


def test_world_has_a_body_per_wall_and_object(three_room_world: SimWorld) -> None:
    w = three_room_world
    assert len(w.wall_bodies) == len(w.walls) > 0
    assert {o.id for o in w.object_bodies.values()} == {"fe-1", "mug-1"}
    assert w.robot_body >= 0
    assert w.room_of(1.0, 1.0) == "r-kitchen"
    assert w.room_of(8.0, 2.0) == "r-hall"
    assert w.room_of(50.0, 2.0) is None


def test_each_world_has_its_own_client(three_room_site) -> None:
    a = SimWorld.from_site(three_room_site, WorldParams(robot_model="box"))
    b = SimWorld.from_site(three_room_site, WorldParams(robot_model="box"))
    try:
        assert a.client._client != b.client._client
        b.close()
        # Closing one world leaves the other usable.
        assert not a.robot_collides(Pose2D(2.0, 2.0))
    finally:
        a.close()
        b.close()


def test_robot_passes_the_door_and_is_stopped_by_walls(three_room_world: SimWorld) -> None:
    robot = SimRobot(three_room_world, Pose2D(1.0, 2.0, 0.0))
    res = robot.follow_path([Waypoint(12.0, 2.0)])
    assert res.status == "reached"
    assert res.distance == pytest.approx(11.0, abs=0.1)
    res = robot.follow_path([Waypoint(12.0, -2.0)])
    assert res.status == "blocked"
    # Stopped by the wall at y = 0 (half thickness 0.05 + radius 0.25).
    assert robot.pose().y == pytest.approx(0.3, abs=0.11)


def test_wall_without_door_blocks_motion(make_world, two_rooms) -> None:
    world = make_world(two_rooms(), robot_model="box")
    robot = SimRobot(world, Pose2D(3.0, 1.0, 0.0))
    res = robot.follow_path([Waypoint(9.0, 1.0)])  # straight through the wall at x = 6
    assert res.status == "blocked"
    assert robot.pose().x < 6.0
    res = robot.follow_path([Waypoint(5.5, 3.2), Waypoint(6.5, 3.2), Waypoint(9.0, 1.0)])
    assert res.status == "reached"


def test_speed_and_turn_rate_limits(three_room_world: SimWorld) -> None:
    m = MotionParams(speed_mps=0.5, turn_rate_dps=45.0)
    robot = SimRobot(three_room_world, Pose2D(1.0, 1.0, 0.0), motion=m)
    res = robot.follow_path([Waypoint(1.0, 3.0)])  # needs a 90 degree turn first
    assert res.status == "reached"
    # 2 s of turning (90 deg at 45 deg/s, minus the tolerance cone) + 4 s of walking.
    assert res.duration >= 2.0 / 0.5 + (90 - 30) / 45.0 - 0.2
    res = robot.follow_path([], final_yaw=math.pi)
    assert res.duration == pytest.approx((math.pi / 2) / math.radians(45.0), abs=0.11)
    assert robot.pose().yaw == pytest.approx(
        math.pi, abs=1e-3
    ) or robot.pose().yaw == pytest.approx(-math.pi, abs=1e-3)


def test_on_tick_runs_at_10_hz_and_can_interrupt(three_room_world: SimWorld) -> None:
    robot = SimRobot(three_room_world, Pose2D(1.0, 2.0, 0.0))
    times: list[float] = []

    def tick(p: Pose2D) -> bool:
        times.append(p.t)
        return p.t < 1.0

    res = robot.follow_path([Waypoint(5.0, 2.0)], on_tick=tick)
    assert res.status == "interrupted"
    assert max(b - a for a, b in zip(times, times[1:], strict=False)) <= 0.1 + 1e-9
    assert robot.pose().x == pytest.approx(2.0, abs=0.15)


def test_portal_segments_skip_wall_checks(two_rooms) -> None:
    d = two_rooms()
    d["rooms"][1]["polygon"] = [[20, 0], [26, 0], [26, 4], [20, 4]]
    d["connections"] = [{"rooms": ["r-a", "r-b"], "length": 15.0, "kind": "stairs"}]
    site = site_from_dict(d)
    assert passages(site)[0].portal
    world = SimWorld.from_site(site, WorldParams(robot_model="box"))
    try:
        robot = SimRobot(world, Pose2D(3.0, 2.0, 0.0))
        assert robot.follow_path([Waypoint(23.0, 2.0)]).status == "blocked"
        assert robot.follow_path([Waypoint(23.0, 2.0, portal=True)]).status == "reached"
    finally:
        world.close()


@pytest.mark.parametrize("model", ["a1", "r2d2"])
def test_pybullet_data_robot_models_load(model: str) -> None:
    world = SimWorld.from_site(site_from_dict(three_room_dict()), WorldParams(robot_model=model))
    try:
        assert world.robot_visual >= 0
        robot = SimRobot(world, Pose2D(1.0, 2.0, 0.0))
        assert robot.follow_path([Waypoint(3.0, 2.0)]).status == "reached"
    finally:
        world.close()


def test_rgb_image_has_the_requested_shape(three_room_world: SimWorld) -> None:
    robot = SimRobot(three_room_world, Pose2D(3.0, 1.0, -0.3))
    img = robot.rgb_image(64, 48)
    assert img.shape == (48, 64, 3)
    assert img.dtype.name == "uint8"
    assert img.std() > 0  # something was drawn


def test_class_colours_are_stable() -> None:
    assert class_colour("Fire Extinguisher") == class_colour("fire extinguisher")
    assert class_colour("widget") == class_colour("widget")
    assert all(0.0 <= c <= 1.0 for c in class_colour("something else"))


@settings(max_examples=40, deadline=None)
@given(
    w1=st.floats(2.0, 8.0),
    w2=st.floats(2.0, 8.0),
    h=st.floats(2.0, 6.0),
    frac=st.floats(0.2, 0.8),
    width=st.floats(0.6, 1.5),
)
def test_door_is_cut_from_both_rooms_walls(
    w1: float, w2: float, h: float, frac: float, width: float
) -> None:
    y = h * frac
    if y - width / 2 < 0.05 or y + width / 2 > h - 0.05:
        return  # the door would not fit on the shared wall
    d = {
        "schema": "seek.site/v1",
        "name": "two",
        "rooms": [
            {"id": "a", "label": "a", "polygon": [[0, 0], [w1, 0], [w1, h], [0, h]]},
            {"id": "b", "label": "b", "polygon": [[w1, 0], [w1 + w2, 0], [w1 + w2, h], [w1, h]]},
        ],
        "connections": [{"rooms": ["a", "b"], "position": [w1, y], "width": width}],
    }
    walls = wall_pieces(site_from_dict(d))
    total = sum(w.length for w in walls)
    assert total == pytest.approx(2 * (w1 + h) + 2 * (w2 + h) - 2 * width, abs=1e-6)
    for w in walls:
        if abs(w.x0 - w1) < 1e-9 and abs(w.x1 - w1) < 1e-9:
            lo, hi = sorted((w.y0, w.y1))
            assert hi <= y - width / 2 + 1e-9 or lo >= y + width / 2 - 1e-9


_WORLD: list[SimWorld] = []


@pytest.fixture(scope="module", autouse=True)
def _close_shared_world():
    yield
    for w in _WORLD:
        w.close()
    _WORLD.clear()


def _shared_world() -> SimWorld:
    if not _WORLD:
        _WORLD.append(
            SimWorld.from_site(site_from_dict(three_room_dict()), WorldParams(robot_model="box"))
        )
    return _WORLD[0]


@settings(max_examples=25, deadline=None)
@given(pts=st.lists(st.tuples(st.floats(-2.0, 16.0), st.floats(-2.0, 6.0)), min_size=1, max_size=4))
def test_robot_never_ends_inside_a_wall(pts: list[tuple[float, float]]) -> None:
    world = _shared_world()
    robot = SimRobot(world, Pose2D(1.0, 2.0, 0.0), MotionParams(blocked_after_s=0.3))
    for x, y in pts:
        res = robot.follow_path([Waypoint(x, y)])
        assert res.status in ("reached", "blocked")
        assert not world.robot_collides(robot.pose())
        assert world.room_of(robot.pose().x, robot.pose().y) is not None


def test_sim_robot_implements_the_robot_protocol(three_room_world: SimWorld) -> None:
    from mission.robot import Robot

    robot = SimRobot(three_room_world, Pose2D(1.0, 2.0, 0.0))
    assert isinstance(robot, Robot)
    assert robot.tick_s == pytest.approx(0.1)
    robot.stop()  # stopping a robot at rest is harmless
    assert robot.follow_path([Waypoint(2.0, 2.0)]).status == "reached"  # stop() is not sticky


def test_door_between_rooms_a_wall_apart_opens_both_walls() -> None:
    """BIM outlines stop at each wall's inner face: two rooms 0.2 m apart, a door between."""
    d = {
        "schema": "seek.site/v1",
        "name": "gap",
        "rooms": [
            {"id": "a", "label": "A", "polygon": [[0, 0], [4, 0], [4, 3], [0, 3]]},
            {"id": "b", "label": "B", "polygon": [[4.2, 0], [8, 0], [8, 3], [4.2, 3]]},
        ],
        "connections": [{"rooms": ["a", "b"], "position": [4.1, 1.5], "width": 0.9}],
    }
    walls = wall_pieces(site_from_dict(d))
    for room, x in (("a", 4.0), ("b", 4.2)):
        on_line = sorted(
            (min(w.y0, w.y1), max(w.y0, w.y1))
            for w in walls
            if w.room == room and abs(w.x0 - x) < 1e-9 and abs(w.x1 - x) < 1e-9
        )
        assert on_line == [pytest.approx((0.0, 1.05)), pytest.approx((1.95, 3.0))], room
