"""Mission executor: receding-horizon loop, events, per-step records, cancel, budget."""

from __future__ import annotations

import math
import subprocess
import sys
from typing import Any

import pytest

from mission.belief import prior_belief
from mission.executor import (
    CANCELLED_TEXT,
    GroundTruth,
    MissionExecutor,
    MissionParams,
    StepRecord,
)
from mission.passages import passages
from mission.planners import PlannerContext, PlanningProblem, make_planner
from mission.progress import coverage_tour_length
from mission.robot import Pose2D
from mission.scene_graph import SceneGraph
from mission.vocabulary import TargetResolution
from tests.mission.fake_robot import FakeObject, FakeRobot

TARGET = "fire extinguisher"
PRIOR = {"kitchen": 0.8, "corridor 2.01": 0.02, "office": 0.1}


def prior_fn(obj: str, room_label: str) -> tuple[float, float]:
    return PRIOR.get(room_label.lower(), 0.1), 0.7


def _setup(site, objects, method: str = "seek", start_room: str = "r-office", seed: int = 0, **kw):
    graph = SceneGraph.from_site(site)
    problem = PlanningProblem.from_graph(graph, TARGET)
    belief = prior_belief(TARGET, problem.rooms, problem.labels, prior_fn)
    p = graph.position(graph.anchor(start_room))
    robot = FakeRobot(
        Pose2D(float(p[0]), float(p[1]), math.pi),
        objects,
        room_of=lambda x, y: graph.room_of((x, y, 0.0)),
        seed=seed,
    )
    events: list[tuple[str, dict[str, Any]]] = []
    steps: list[StepRecord] = []
    gt = GroundTruth(tuple((o.id, o.label, o.position) for o in objects if o.reported_as is None))
    ex = MissionExecutor(
        graph,
        passages(site),
        make_planner(method, PlannerContext(seed=seed)),
        robot,
        belief,
        ground_truth=gt,
        on_event=lambda t, pl: events.append((t, pl)),
        on_step=steps.append,
        **kw,
    )
    return ex, robot, events, steps


FE = FakeObject("fe-1", TARGET, (5.6, 0.3, 0.4))


def test_mission_succeeds_with_events_and_steps(three_room_site) -> None:
    ex, robot, events, steps = _setup(three_room_site, [FE])
    trace = ex.run()
    r = trace.result
    assert r is not None and r.status == "succeeded" and r.success
    assert math.hypot(robot.pose().x - 5.6, robot.pose().y - 0.3) <= 1.0
    assert r.path_length == pytest.approx(robot.odometer)
    assert r.shortest_path_length is not None and 0 < r.spl <= 1.0
    assert r.rooms_visited[0] == "r-office" and r.rooms_visited[-1] == "r-kitchen"
    types = [t for t, _ in events]
    assert types[0] == "state" and events[0][1]["status"] == "running"
    assert types[-2:] == ["result", "state"] and events[-1][1]["status"] == "succeeded"
    for needed in ("pose", "policy", "belief", "controller", "detection"):
        assert needed in types
    # Poses at >= 10 Hz of mission time.
    ts = [pl["t"] for t, pl in events if t == "pose"]
    assert max(b - a for a, b in zip(ts, ts[1:], strict=False)) <= 0.1 + 1e-9
    # The controller's switches show in the stream and the trace.
    ctl_states = [pl["state"] for t, pl in events if t == "controller"]
    assert "search" in ctl_states and "inspect" in ctl_states
    assert [tr.target for tr in trace.transitions] == ctl_states
    # One on_step per global step, the last one with the confirmed object and evidence.
    assert len(steps) == len(trace.steps) == r.steps >= 1
    assert steps[-1].confirmed and steps[-1].evidence.get("r-kitchen") == "seen"
    assert steps[-1].belief.prob("r-kitchen") == 1.0
    assert [s.index for s in steps] == list(range(len(steps)))


def test_policy_event_has_seek_values_and_route(three_room_site) -> None:
    ex, _robot, events, _steps = _setup(three_room_site, [FE])
    ex.run()
    pol = next(pl for t, pl in events if t == "policy")
    assert set(pol["actions"]) == {"r-kitchen", "r-hall", "r-office"}
    assert pol["values"] and pol["route"]
    assert pol["route"][-1] == "r-kitchen"


def test_receding_horizon_replans_after_each_action(three_room_site) -> None:
    # No target anywhere: the robot keeps planning until the step budget runs out.
    ex, _robot, events, steps = _setup(three_room_site, [], params=MissionParams(max_steps=5))
    trace = ex.run()
    assert trace.result.status == "failed" and trace.result.outcome == "step_budget"
    assert (
        trace.result.reason
        == f"no {TARGET} found after 5 planning steps, the most a mission may take"
    )
    assert trace.result.spl is None  # no instance: SPL undefined
    assert len(steps) == 5 == sum(1 for t, _ in events if t == "policy")
    # Evidence lowers the belief of the rooms searched.
    assert steps[-1].belief.prob("r-kitchen") < PRIOR["kitchen"]
    # Progress after the start and after every step: rooms searched grow, the belief
    # share left in unsearched rooms is 1 at the start and falls as rooms are searched.
    progress = [pl for t, pl in events if t == "progress"]
    assert len(progress) == 1 + len(steps)
    assert progress[0]["mass_left"] == 1.0 and progress[0]["rooms_searched"] == []
    assert all(pl["rooms_total"] == 3 and pl["max_distance_m"] == ex.budget_m for pl in progress)
    counts = [len(pl["rooms_searched"]) for pl in progress]
    assert counts == sorted(counts) and counts[-1] >= 1
    for pl, step in zip(progress[1:], steps, strict=True):
        assert pl["distance_m"] == step.distance
        b = step.belief
        left = sum(b.prob(r) for r in b.rooms if r not in pl["rooms_searched"])
        assert pl["mass_left"] == pytest.approx(min(1.0, left / sum(PRIOR.values())))
    masses = [pl["mass_left"] for pl in progress]
    assert 0.0 <= masses[-1] < 1.0


def test_false_positive_rejected_updates_room_belief(three_room_site) -> None:
    bin_ = FakeObject(
        "bin", "trash can", (8.0, 2.6, 0.3), reported_as=TARGET, p=0.3, confidence=0.5
    )
    ex, _robot, events, steps = _setup(three_room_site, [bin_, FE], seed=3)
    trace = ex.run()
    assert trace.result.success
    rejected_steps = [s for s in steps if s.outcome == "rejected"]
    assert rejected_steps, "the look-alike should have been investigated and rejected"
    s = rejected_steps[0]
    assert s.evidence.get("r-hall") == "rejected"
    before = steps[steps.index(s) - 1].belief if steps.index(s) > 0 else ex.initial_belief
    assert s.belief.prob("r-hall") < before.prob("r-hall")
    statuses = [pl["status"] for t, pl in events if t == "detection"]
    assert "rejected" in statuses and "confirmed" in statuses


def test_a_lookalike_confirmed_from_afar_is_rejected_on_inspection(three_room_site) -> None:
    """Issue 16: a trash can reported as the target from more than 1.5 m away only is
    confirmed, then missed during its inspection: the mission rejects it and goes on to the
    real extinguisher (before the fix: false_positive at the trash can, ~5 m)."""
    bin_ = FakeObject("bin", "trash can", (6.4, 2.6, 0.3), reported_as=TARGET, p=0.9, min_range=1.5)
    for seed in range(4):
        ex, robot, events, steps = _setup(three_room_site, [bin_, FE], seed=seed)
        r = ex.run().result
        assert r is not None and r.outcome == "found" and r.success, seed
        assert math.hypot(robot.pose().x - 5.6, robot.pose().y - 0.3) <= 1.0
        assert steps[0].outcome == "rejected"
        assert steps[0].evidence.get("r-hall") == "rejected"
        assert "inspection" in steps[0].reason
        bin_events = [
            pl["status"] for t, pl in events if t == "detection" and pl["object_id"] == "cand-1"
        ]
        assert "confirmed" in bin_events and bin_events[-1] == "rejected", bin_events


def test_cancel_is_cooperative(three_room_site) -> None:
    n = {"ticks": 0}

    def stop() -> bool:
        return n["ticks"] > 30

    ex, _robot, events, _steps = _setup(three_room_site, [FE], should_stop=stop)

    def count(t: str, pl: dict[str, Any]) -> None:
        if t == "pose":
            n["ticks"] += 1
        events.append((t, pl))

    ex._emit = count
    trace = ex.run()
    assert trace.result.status == "cancelled"
    assert events[-1] == ("state", {"status": "cancelled", "reason": CANCELLED_TEXT})
    assert trace.result.outcome == "cancelled"
    assert n["ticks"] <= 33


def test_lifecycle_events_can_be_left_to_the_host(three_room_site) -> None:
    ex, _robot, events, _steps = _setup(three_room_site, [FE], emit_lifecycle=False)
    ex.run()
    assert not any(t in ("state", "result") for t, _ in events)


def test_room_coverage_baseline_also_succeeds(three_room_site) -> None:
    ex, _robot, _events, _steps = _setup(three_room_site, [FE], method="room_coverage")
    trace = ex.run()
    assert trace.result.success
    assert trace.actions[0]["kind"] == "search"  # coverage starts by searching where it is


def test_executor_does_not_import_pybullet() -> None:
    code = "import sys, mission.executor, mission.controller; print('pybullet' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ---- issue 14: detection by class, exhaustion, the default budget ------------------------

AED_RESOLVED = TargetResolution(
    query="AED",  # what the operator typed
    cls="defibrillator",
    prior_class="AED defibrillator",  # the RSN's name for the class
    matches=("wall defibrillator",),  # the site's (the detector's) label
    confidence=1.0,
    method="alias",
    known=True,
)


def _setup_resolved(site, objects, resolution, **kw):
    graph = SceneGraph.from_site(site)
    problem = PlanningProblem.from_graph(graph, resolution.prior_class)
    belief = prior_belief(resolution.prior_class, problem.rooms, problem.labels, prior_fn)
    p = graph.position(graph.anchor("r-office"))
    robot = FakeRobot(
        Pose2D(float(p[0]), float(p[1]), math.pi),
        objects,
        room_of=lambda x, y: graph.room_of((x, y, 0.0)),
    )
    events: list[tuple[str, dict[str, Any]]] = []
    gt = GroundTruth(tuple((o.id, o.label, o.position) for o in objects if o.reported_as is None))
    ex = MissionExecutor(
        graph,
        passages(site),
        make_planner("seek", PlannerContext()),
        robot,
        belief,
        ground_truth=gt,
        on_event=lambda t, pl: events.append((t, pl)),
        target=resolution,
        **kw,
    )
    return ex, events


def test_detection_counts_by_class_when_typed_rsn_and_site_labels_differ(three_room_site):
    aed = FakeObject("aed-1", "Wall Defibrillator", (5.6, 0.3, 0.4))
    ex, events = _setup_resolved(three_room_site, [aed], AED_RESOLVED)
    r = ex.run().result
    assert r is not None and r.success and r.status == "succeeded", r.reason
    assert "found the defibrillator" in r.reason
    assert r.target_resolved is not None and r.target_resolved["query"] == "AED"
    assert r.shortest_path_length is not None and r.path_length >= r.shortest_path_length
    assert any(t == "detection" for t, _ in events)


def test_the_typed_string_alone_never_matches_the_sites_label(three_room_site):
    aed = FakeObject("aed-1", "Wall Defibrillator", (5.6, 0.3, 0.4))
    ex, _events = _setup_resolved(three_room_site, [aed], TargetResolution.literal("AED"))
    r = ex.run().result
    assert r is not None and not r.success
    assert (r.status, r.outcome) == ("not_found", "exhausted")


def test_exhausted_ends_at_once_and_the_budget_scales_with_the_site(three_room_site):
    ex, events = _setup_resolved(three_room_site, [], AED_RESOLVED)
    r = ex.run().result
    assert r is not None and (r.status, r.outcome) == ("not_found", "exhausted")
    progress = [pl for t, pl in events if t == "progress"]
    assert progress[-1]["rooms_searched"] == ["r-hall", "r-kitchen", "r-office"]
    assert progress[-1]["mass_left"] == 0.0
    costs = SceneGraph.from_site(three_room_site).room_costs()
    tour = coverage_tour_length(costs, "r-office")
    assert r.max_distance_m == pytest.approx(MissionParams().budget_factor * tour)
    assert progress[-1]["max_distance_m"] == r.max_distance_m
    assert r.path_length <= r.max_distance_m
    # the mission stopped at the last search: no step after every room was searched
    searches = [a for a in ex.trace.actions if a["kind"] == "search"]
    assert ex.trace.actions[-1]["kind"] == "search" and len(searches) >= 3


def test_a_fixed_budget_still_fails_at_the_budget(three_room_site):
    ex, _ = _setup_resolved(
        three_room_site, [], AED_RESOLVED, params=MissionParams(max_distance_m=3.0)
    )
    r = ex.run().result
    assert r is not None and r.outcome == "distance_budget" and r.max_distance_m == 3.0


def _collapsed(site, method: str, **kw):
    """An absent target whose prior is below the planners' floor (1e-3) in every room."""
    graph = SceneGraph.from_site(site)
    problem = PlanningProblem.from_graph(graph, "unicorn")
    belief = prior_belief("unicorn", problem.rooms, problem.labels, lambda o, r: (5e-4, 0.7))
    p = graph.position(graph.anchor("r-office"))
    robot = FakeRobot(
        Pose2D(float(p[0]), float(p[1]), math.pi),
        [],
        room_of=lambda x, y: graph.room_of((x, y, 0.0)),
    )
    return MissionExecutor(
        graph, passages(site), make_planner(method, PlannerContext()), robot, belief, **kw
    )


@pytest.mark.parametrize("method", ["seek", "seek_paper", "seek_bs"])
def test_a_collapsed_belief_is_covered_room_by_room(three_room_site, method: str) -> None:
    """Why `MissionParams.cover_below_p` exists. The room belief is right (naive Bayes,
    tests/mission/test_belief.py), but the planners clip every probability to their floor
    (`MdpParams.p_floor`, `BeliefSearchParams.p_floor`): once every room is at or below
    it, a searched room and an unsearched one are the same number, and searching the room
    the robot stands in (or the first one it goes to) again is the cheapest action, again
    and again. With the cover the
    mission searches each room once, nearest first, and ends `exhausted`."""
    ex = _collapsed(three_room_site, method, params=MissionParams(max_steps=12))
    r = ex.run().result
    assert r is not None and (r.status, r.outcome) == ("not_found", "exhausted"), r.reason
    searches = [a["room"] for a in ex.trace.actions if a["kind"] == "search"]
    assert sorted(searches) == ["r-hall", "r-kitchen", "r-office"]
    stuck = _collapsed(
        three_room_site, method, params=MissionParams(max_steps=12, cover_below_p=None)
    )
    s = stuck.run().result
    # If this starts to fail, the planners no longer collapse and the cover may go.
    assert s is not None and s.outcome in ("step_budget", "distance_budget"), (
        s.reason if s else None
    )
    again = [a["room"] for a in stuck.trace.actions if a["kind"] == "search"]
    assert len(set(again)) == 1 and len(again) >= 3, again  # one room, searched over and over
