"""Local finite-state controller: navigation paths, switching, rejection, inspection."""

from __future__ import annotations

import math

import pytest

from mission.actions import Move, Search
from mission.controller import ControllerHooks, LocalController, Transition
from mission.passages import passages
from mission.robot import Pose2D
from mission.scene_graph import SceneGraph
from mission.target_belief import TargetBelief
from tests.mission.fake_robot import FakeObject, FakeRobot

TARGET = "fire extinguisher"


@pytest.fixture
def graph(three_room_site) -> SceneGraph:
    return SceneGraph.from_site(three_room_site)


def _controller(site, graph, log: list[Transition] | None = None, **hooks) -> LocalController:
    h = ControllerHooks(on_transition=(log.append if log is not None else lambda t: None), **hooks)
    return LocalController(graph, passages(site), TARGET, hooks=h)


def _start(graph: SceneGraph, room: str) -> Pose2D:
    p = graph.position(graph.anchor(room))
    return Pose2D(float(p[0]), float(p[1]), math.pi)


def _room_fn(graph: SceneGraph):
    return lambda x, y: graph.room_of((x, y, 0.0))


def test_waypoints_pass_through_the_doors(three_room_site, graph) -> None:
    ctl = _controller(three_room_site, graph)
    start = _start(graph, "r-office")
    nodes = graph.shortest_path(graph.anchor("r-office"), graph.anchor("r-kitchen"))
    pts = [(round(w.x, 3), round(w.y, 3)) for w in ctl.waypoints(nodes, start)]
    assert (10.0, 2.0) in pts and (6.0, 2.0) in pts
    # A waypoint half a metre on each side of each door, along the wall normal.
    assert (10.5, 2.0) in pts and (9.5, 2.0) in pts
    assert (6.5, 2.0) in pts and (5.5, 2.0) in pts


def test_move_without_detections_completes(three_room_site, graph) -> None:
    log: list[Transition] = []
    ctl = _controller(three_room_site, graph, log)
    robot = FakeRobot(_start(graph, "r-office"), room_of=_room_fn(graph))
    out, belief = ctl.execute(Move("r-hall"), robot, TargetBelief(TARGET))
    assert out.status == "completed"
    assert out.rooms_entered == ["r-hall"]
    assert graph.room_of((robot.pose().x, robot.pose().y, 0)) == "r-hall"
    assert [(t.source, t.target) for t in log] == [("idle", "navigate"), ("navigate", "idle")]
    assert out.distance == pytest.approx(robot.odometer)


def test_search_walks_the_coverage_tour(three_room_site, graph) -> None:
    ctl = _controller(three_room_site, graph)
    robot = FakeRobot(_start(graph, "r-kitchen"), room_of=_room_fn(graph))
    visited: list[tuple[float, float]] = [robot.pose().xy]
    ctl.hooks.on_tick = lambda p: visited.append((p.x, p.y))
    start = graph.nearest_location((robot.pose().x, robot.pose().y, 0.0), "r-kitchen")
    tour = graph.search_tour("r-kitchen", start=start)
    out, _ = ctl.execute(Search("r-kitchen"), robot, TargetBelief(TARGET))
    assert out.status == "completed"
    # Every stop of the DSG's coverage tour is visited, so the whole room is covered.
    for n in tour:
        x, y, _ = graph.position(n)
        assert min(math.hypot(x - a, y - b) for a, b in visited) < 0.11, n
    radius = graph.params.search_radius
    for n in graph.locations("r-kitchen"):
        x, y, _ = graph.position(n)
        assert min(math.hypot(x - a, y - b) for a, b in visited) <= radius + 0.11, n


def test_detection_switches_nav_search_inspect(three_room_site, graph) -> None:
    log: list[Transition] = []
    ctl = _controller(three_room_site, graph, log)
    fe = FakeObject("fe-1", TARGET, (5.6, 0.3, 0.4))
    robot = FakeRobot(_start(graph, "r-office"), [fe], room_of=_room_fn(graph), seed=1)
    out, belief = ctl.execute(Move("r-kitchen"), robot, TargetBelief(TARGET))
    assert out.status == "found"
    states = [t.target for t in log]
    assert states == ["navigate", "search", "inspect", "idle"]
    assert log[1].candidate == log[2].candidate == out.confirmed.id
    assert "B^search" in log[1].reason and "confirmed" in log[2].reason
    # rho_inspect: within 1.0 m of the object, facing it.
    p = robot.pose()
    assert math.hypot(p.x - 5.6, p.y - 0.3) <= 1.0
    est = belief.get(out.confirmed.id).mean
    assert abs(p.bearing_to(est[0], est[1])) < 0.01  # faces the estimate
    assert abs(p.bearing_to(5.6, 0.3)) < 0.15  # which is close to the truth
    assert belief.get(out.confirmed.id).status == "confirmed"
    # Still confirmed after the inspection views (no regression of the issue 16 fix).
    assert out.confirmed.p >= belief.params.confirm_p
    assert out.confirmed == belief.get(out.confirmed.id)


def test_false_positive_is_rejected_and_returns(three_room_site, graph) -> None:
    log: list[Transition] = []
    ctl = _controller(three_room_site, graph, log)
    # A trash can in the hall, reported as a fire extinguisher 30 % of the time, low score.
    bin_ = FakeObject(
        "bin", "trash can", (8.0, 2.6, 0.3), reported_as=TARGET, p=0.3, confidence=0.5
    )
    robot = FakeRobot(_start(graph, "r-office"), [bin_], room_of=_room_fn(graph), seed=3)
    out, belief = ctl.execute(Move("r-kitchen"), robot, TargetBelief(TARGET))
    assert out.status == "rejected"
    assert [c.status for c in out.rejected] == ["rejected"]
    assert belief.get(out.rejected[0].id).status == "rejected"
    assert [t.target for t in log] == ["navigate", "search", "navigate", "idle"]
    assert "rejected" in log[2].reason
    # The robot went to look at it from a viewpoint before giving up.
    assert math.hypot(8.0 - robot.pose().x, 2.6 - robot.pose().y) < 3.5


def _far_lookalike() -> FakeObject:
    """A trash can in the hall reported as a fire extinguisher (9 frames in 10, a high score)
    from more than 1.5 m away and never closer: confirmed from afar, not seen on inspection
    (issue 16, where three confusions at 5.5-7.6 m confirmed a kitchen's trash can)."""
    return FakeObject("bin", "trash can", (6.4, 2.6, 0.3), reported_as=TARGET, p=0.9, min_range=1.5)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_candidate_not_seen_on_inspection_is_rejected(three_room_site, graph, seed) -> None:
    log: list[Transition] = []
    statuses: list[tuple[str, str]] = []
    ctl = _controller(
        three_room_site,
        graph,
        log,
        on_candidate=lambda ch: statuses.append((ch.candidate.id, ch.candidate.status)),
    )
    robot = FakeRobot(
        _start(graph, "r-office"), [_far_lookalike()], room_of=_room_fn(graph), seed=seed
    )
    out, belief = ctl.execute(Move("r-kitchen"), robot, TargetBelief(TARGET))
    assert out.status == "rejected" and out.confirmed is None
    (c,) = out.rejected
    assert belief.get(c.id).status == "rejected" and c.p <= belief.params.reject_p
    # It was confirmed (B^inspect) and inspected up close before it was rejected.
    assert (c.id, "confirmed") in statuses
    states = [t.target for t in log]
    assert "inspect" in states and states[-2:] == ["navigate", "idle"]
    assert any("inspection" in t.reason for t in log)
    assert math.hypot(6.4 - robot.pose().x, 2.6 - robot.pose().y) < 1.5  # up close


def test_after_a_rejected_inspection_the_real_object_is_found(three_room_site, graph) -> None:
    ctl = _controller(three_room_site, graph)
    fe = FakeObject("fe-1", TARGET, (5.6, 0.3, 0.4))
    robot = FakeRobot(
        _start(graph, "r-office"), [_far_lookalike(), fe], room_of=_room_fn(graph), seed=0
    )
    out, belief = ctl.execute(Move("r-kitchen"), robot, TargetBelief(TARGET))
    assert out.status == "rejected"
    out2, belief = ctl.execute(Search("r-kitchen"), robot, belief)
    assert out2.status == "found" and out2.confirmed is not None
    assert math.dist(out2.confirmed.mean[:2], (5.6, 0.3)) < 0.3
    assert out2.confirmed.p >= belief.params.confirm_p
    assert math.hypot(robot.pose().x - 5.6, robot.pose().y - 0.3) <= 1.0


def test_a_rejected_candidate_does_not_trigger_again(three_room_site, graph) -> None:
    ctl = _controller(three_room_site, graph)
    bin_ = FakeObject(
        "bin", "trash can", (8.0, 2.6, 0.3), reported_as=TARGET, p=0.3, confidence=0.5
    )
    robot = FakeRobot(_start(graph, "r-office"), [bin_], room_of=_room_fn(graph), seed=3)
    out, belief = ctl.execute(Move("r-kitchen"), robot, TargetBelief(TARGET))
    assert out.status == "rejected"
    out2, _ = ctl.execute(Move("r-kitchen"), robot, belief)
    assert out2.status == "completed"


def test_cancel_stops_the_action(three_room_site, graph) -> None:
    ticks = []
    ctl = _controller(three_room_site, graph, should_stop=lambda: len(ticks) > 20)
    ctl.hooks.on_tick = ticks.append
    robot = FakeRobot(_start(graph, "r-office"), room_of=_room_fn(graph))
    out, _ = ctl.execute(Move("r-kitchen"), robot, TargetBelief(TARGET))
    assert out.status == "stopped"
    assert len(ticks) <= 23


def test_inspection_pose_is_free_and_near(three_room_site, graph) -> None:
    ctl = _controller(three_room_site, graph)
    goal = ctl.inspection_pose((5.6, 0.3, 0.4), Pose2D(3.0, 2.0))
    assert goal is not None
    assert math.hypot(goal[0] - 5.6, goal[1] - 0.3) <= 1.0
    from shapely.geometry import Point

    assert ctl.free_area("r-kitchen").covers(Point(goal))


def test_viewpoint_prefers_informative_nearby_poses(three_room_site, graph) -> None:
    ctl = _controller(three_room_site, graph)
    b = TargetBelief(TARGET)
    from mission.robot import Detection

    b, _ = b.update(
        [Detection(TARGET, 0.6, (3.0, 2.0, 0.4), range_m=2.5)],
        Pose2D(0.5, 2.0, 0.0),
        ctl.sensor.p_detect,
        ctl.sensor.sigma,
    )
    c = b.candidates[0]
    v = ctl.best_viewpoint(Pose2D(0.5, 2.0, 0.0), c)
    assert v is not None
    d = math.hypot(v[0] - 3.0, v[1] - 2.0)
    assert 1.0 <= d <= 3.1
    from shapely.geometry import Point

    assert ctl.free_area("r-kitchen").covers(Point(v))


def test_sight_lines_through_doors(three_room_site, graph) -> None:
    ctl = _controller(three_room_site, graph)
    # Kitchen -> hall straight through the door at (6, 2): a sight line.
    assert ctl.through_door((4.0, 2.0), (8.0, 2.1), "r-kitchen", "r-hall")
    # Kitchen corner -> hall: the line crosses the wall x = 6 away from the door.
    assert not ctl.through_door((5.0, 0.3), (7.0, 1.0), "r-kitchen", "r-hall")
    # Rooms without a door between them.
    assert not ctl.through_door((4.0, 2.0), (12.0, 2.0), "r-kitchen", "r-office")
