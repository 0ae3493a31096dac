"""The controller on a two-storey site in pybullet: a candidate belongs to its own floor.

Issue 16: on the generated 500-room office the robot saw the real extinguisher of a
ground-floor kitchen from the stairs (P 0.47), came out upstairs (a portal is atomic), and
rejected it there: frames taken on floor 2 at the same (x, y) counted as misses, and the
viewpoints were on floor 2, under which the extinguisher could not be seen. The same
happened on floors 3/4 (P 0.98 at 1.4 m, rejected from floor 4); the mission went on to
floor 6 and inspected a look-alike there.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest

from mission.actions import Move
from mission.controller import LocalController
from mission.scene_graph import SceneGraph
from mission.site import site_from_dict
from mission.target_belief import Candidate, TargetBelief, logit
from sim.camera import CameraParams
from sim.robot import SimRobot
from sim.session import sensor_model_of, start_pose
from sim.world import SimWorld, WorldParams

TARGET = "fire extinguisher"
EXTINGUISHER = (6.0, 2.0, 1.2)  # on the ground floor, under the upper room


def two_storeys(upper_elevation: float = 3.0) -> dict[str, Any]:
    """An 8 x 4 m room on each of two floors, joined by stairs; one extinguisher downstairs."""
    return {
        "schema": "seek.site/v1",
        "name": "two storeys",
        "floors": [
            {"id": "F0", "elevation": 0.0, "height": 2.8},
            {"id": "F1", "elevation": upper_elevation, "height": 2.8},
        ],
        "rooms": [
            {
                "id": "r-lower",
                "label": "kitchen",
                "floor": "F0",
                "polygon": [[0, 0], [8, 0], [8, 4], [0, 4]],
            },
            {
                "id": "r-upper",
                "label": "office",
                "floor": "F1",
                "polygon": [[0, 0], [8, 0], [8, 4], [0, 4]],
            },
        ],  # fmt: skip
        "connections": [{"rooms": ["r-lower", "r-upper"], "length": 8.0, "kind": "stairs"}],
        "objects": [
            {
                "id": "fe",
                "label": TARGET,
                "room": "r-lower",
                "position": list(EXTINGUISHER),
                "size": [0.2, 0.2, 0.6],
            },
        ],  # fmt: skip
    }


@pytest.fixture
def setup() -> Iterator[tuple[SceneGraph, SimWorld, LocalController]]:
    site = site_from_dict(two_storeys())
    graph = SceneGraph.from_site(site)
    world = SimWorld.from_site(site, WorldParams(robot_model="box"))
    sensor = sensor_model_of(CameraParams(confusions=()), WorldParams())
    ctl = LocalController(graph, world.passages, TARGET, sensor=sensor)
    yield graph, world, ctl
    world.close()


def _belief_with_a_candidate_below(p: float) -> TargetBelief:
    """A candidate at the extinguisher's estimate (as from one frame seen on the stairs)."""
    c = Candidate(
        id="cand-1",
        label=TARGET,
        log_odds=logit(p),
        mean=(EXTINGUISHER[0] - 0.15, EXTINGUISHER[1] + 0.1, EXTINGUISHER[2]),
        var=(0.09, 0.09, 0.02),
        hits=1,
        max_confidence=0.6,
    )
    return TargetBelief(TARGET, candidates=(c,), next_id=2, labels=frozenset())


def test_a_candidate_is_in_the_room_of_its_own_storey(setup) -> None:
    graph, _world, ctl = setup
    assert ctl.room_of_position(EXTINGUISHER) == "r-lower"
    assert ctl.room_of_position((EXTINGUISHER[0], EXTINGUISHER[1], 3.0 + 1.2)) == "r-upper"
    assert ctl.floor_z("r-upper") == 3.0 and ctl.floor_z("r-lower") == 0.0
    # A box on the upper floor (centre 0.2 m up) whose estimate the z noise put 0.1 m under
    # the slab, and a smoke detector under the lower ceiling (2.6 m, estimated 2.7 m).
    assert ctl.room_of_position((2.0, 2.0, 3.0 - 0.1)) == "r-upper"
    assert ctl.room_of_position((2.0, 2.0, 2.7)) == "r-lower"


def test_a_candidate_downstairs_is_searched_and_found_downstairs(setup) -> None:
    """Upstairs, straight above the candidate, the robot must not count misses against it;
    it goes down the stairs, views it from its own floor, confirms and inspects it. Before
    the fix the candidate was rejected from upstairs (status "rejected")."""
    graph, world, ctl = setup
    robot = SimRobot(world, start_pose(graph, "r-upper"), camera=CameraParams(confusions=()))
    assert robot.pose().z == 3.0
    out, belief = ctl.execute(Move("r-upper"), robot, _belief_with_a_candidate_below(0.47))
    assert out.status == "found", (out.status, out.reason, belief.to_dict())
    pose = robot.pose()
    assert pose.z == pytest.approx(0.0)
    assert math.hypot(pose.x - EXTINGUISHER[0], pose.y - EXTINGUISHER[1]) <= 1.0
    c = belief.get("cand-1")
    assert c.status == "confirmed" and c.p > 0.9


def test_frames_from_another_storey_are_no_evidence_of_absence(setup) -> None:
    """Upstairs, a weak candidate downstairs (below the search trigger) keeps its P: the
    robot cannot see it through the slab. Before the fix the first frame upstairs was a
    miss (P 0.2 -> 0.08, rejected)."""
    graph, world, ctl = setup
    robot = SimRobot(world, start_pose(graph, "r-upper"), camera=CameraParams(confusions=()))
    assert not robot.camera.visibility(robot.pose())  # the slab hides the extinguisher
    out, belief = ctl.execute(Move("r-upper"), robot, _belief_with_a_candidate_below(0.2))
    assert out.status == "completed", out.reason
    c = belief.get("cand-1")
    assert c.status == "candidate" and c.misses == 0 and c.p == pytest.approx(0.2)


def test_a_detection_on_another_storey_starts_its_own_candidate() -> None:
    """Two extinguishers stacked at the same (x, y): seen upstairs, the upper one must not be
    fused into the candidate of the lower one (in the 500-room office a fire alarm pull
    station on floor 4 was fused into the floor-3 extinguisher's candidate, 3 m below, and
    dragged its z). Before the fix the upper detections landed in cand-1 (one candidate)."""
    d = two_storeys()
    upper = (EXTINGUISHER[0], EXTINGUISHER[1], 3.0 + EXTINGUISHER[2])
    d["objects"].append(
        {"id": "fe-up", "label": TARGET, "room": "r-upper", "position": list(upper),
         "size": [0.2, 0.2, 0.6]}
    )  # fmt: skip
    site = site_from_dict(d)
    graph = SceneGraph.from_site(site)
    world = SimWorld.from_site(site, WorldParams(robot_model="box"))
    try:
        sensor = sensor_model_of(CameraParams(confusions=()), WorldParams())
        ctl = LocalController(graph, world.passages, TARGET, sensor=sensor)
        robot = SimRobot(world, start_pose(graph, "r-upper"), camera=CameraParams(confusions=()))
        out, belief = ctl.execute(Move("r-upper"), robot, _belief_with_a_candidate_below(0.2))
        assert out.status == "found", out.reason
        below = belief.get("cand-1")
        assert below.hits == 1 and below.mean[2] == pytest.approx(EXTINGUISHER[2])
        assert out.confirmed is not None and out.confirmed.id != "cand-1"
        assert abs(out.confirmed.mean[2] - upper[2]) < 0.3
        assert robot.pose().z == pytest.approx(3.0)
    finally:
        world.close()
