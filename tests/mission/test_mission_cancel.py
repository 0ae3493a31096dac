"""A mission cancelled while its planner solves on a big site stops the planner within 100 ms
(issue 15): the cancel flag reaches `seek`, `seek_paper` and `seek_bs` as the server wires it.

The server's chain (checked by reading it): the worker's heartbeat reads the database's
cancel flag and calls `MissionRunner.stop` (server/worker.py), which sets the mission's stop
event; `MissionContext.should_stop` reads it (server/runner.py); the mission body passes
it as `PlannerContext.should_stop` and as the executor's `should_stop`
(server/mission_body.py -> sim.session.run_sim_mission -> make_planner / MissionExecutor).
Here the same two hooks get the same flag, on the pure-Python robot, and the flag is set
from another thread while the first plan runs, as the heartbeat thread sets it.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import pytest

from mission.belief import prior_belief
from mission.executor import MissionExecutor
from mission.passages import passages
from mission.planners import PlannerContext, make_planner
from mission.robot import Pose2D
from mission.scene_graph import SceneGraph
from mission.site import Site, site_from_dict
from tests.mission.fake_robot import FakeObject, FakeRobot

TARGET = "fire extinguisher"
SIDE = 32  # 1,024 rooms


def grid_site(nx: int, ny: int, size: float = 2.0) -> Site:
    """nx x ny box rooms of `size` metres, each joined to its four neighbours: a big site
    whose scene graph and cost table build in seconds (one location node per room)."""
    rooms, conns = [], []
    for i in range(nx):
        for j in range(ny):
            rid = f"r{i}-{j}"
            label = "kitchen" if (i * 7 + j * 3) % 5 == 0 else "office"
            c = [i * size + size / 2, j * size + size / 2, 1.4]
            rooms.append(
                {"id": rid, "label": label, "floor": "F1", "center": c, "size": [size, size, 2.8]}
            )
            if i + 1 < nx:
                conns.append(
                    {
                        "rooms": [rid, f"r{i + 1}-{j}"],
                        "position": [(i + 1) * size, c[1]],
                        "width": 0.9,
                    }
                )
            if j + 1 < ny:
                conns.append(
                    {
                        "rooms": [rid, f"r{i}-{j + 1}"],
                        "position": [c[0], (j + 1) * size],
                        "width": 0.9,
                    }
                )
    far = [nx * size - 1.0, ny * size - 1.0, 0.4]
    objects = [
        {
            "id": "fe-1",
            "label": TARGET,
            "room": f"r{nx - 1}-{ny - 1}",
            "position": far,
            "size": [0.2, 0.2, 0.6],
        }
    ]
    return site_from_dict(
        {
            "schema": "seek.site/v1",
            "name": "grid",
            "floors": [{"id": "F1", "elevation": 0.0, "height": 2.8}],
            "rooms": rooms,
            "connections": conns,
            "objects": objects,
        }
    )


def prior_fn(obj: str, room_label: str) -> tuple[float, float]:
    return (0.4 if room_label == "kitchen" else 0.05), 0.6


@pytest.fixture(scope="module")
def big() -> tuple[Site, SceneGraph]:
    site = grid_site(SIDE, SIDE)
    graph = SceneGraph.from_site(site)
    graph.room_costs()  # cached on the graph, as the mission body's problem build does
    return site, graph


def _cancel_once(site: Site, graph: SceneGraph, method: str) -> tuple[bool, float]:
    """One mission whose first solve is cancelled 10 ms in: (was the flag set before the
    planner answered, CPU ms of the mission thread from the flag to the planner's answer)."""
    flag = threading.Event()
    planning = threading.Event()
    mission_thread = threading.get_ident()
    clock = time.pthread_getcpuclockid(mission_thread)

    def planner_stop() -> bool:  # the planner's view of the flag; marks that it is solving
        planning.set()
        return flag.is_set()

    set_at: dict[str, float] = {}

    def cancel_soon() -> None:  # the worker's heartbeat thread, 10 ms into the first solve
        planning.wait(30.0)
        time.sleep(0.01)
        set_at["cpu"] = time.clock_gettime(clock)
        set_at["wall"] = time.perf_counter()
        flag.set()

    answered: list[dict[str, float]] = []

    def on_event(kind: str, payload: dict[str, Any]) -> None:
        if kind == "policy" and not answered:  # emitted as soon as `plan` returns
            answered.append({"cpu": time.thread_time(), "wall": time.perf_counter()})

    # the server leaves `plan_deadline_ms` at the planner default: the exact solve of seek and
    # seek_paper; seek_bs's 150 ms is lifted here so that the cancel, not the deadline, ends it
    deadline = 60_000.0 if method == "seek_bs" else None
    ctx = PlannerContext(should_stop=planner_stop, plan_deadline_ms=deadline)
    rooms = graph.room_ids()
    belief = prior_belief(TARGET, rooms, graph.room_labels(), prior_fn)
    start = rooms[0]
    p = graph.position(graph.anchor(start))
    robot = FakeRobot(
        Pose2D(float(p[0]), float(p[1]), math.pi),
        [FakeObject("fe-1", TARGET, tuple(site.objects[0].position))],  # type: ignore[arg-type]
        room_of=lambda x, y: graph.room_of((x, y, 0.0)),
    )
    ex = MissionExecutor(
        graph,
        passages(site),
        make_planner(method, ctx),
        robot,
        belief,
        on_event=on_event,
        should_stop=flag.is_set,
    )
    th = threading.Thread(target=cancel_soon)
    th.start()
    trace = ex.run()
    th.join()
    assert "cpu" in set_at, "the flag was never set"
    assert answered, "the planner never answered"
    assert trace.result is not None and trace.result.status == "cancelled"
    in_solve = set_at["wall"] <= answered[0]["wall"]
    if in_solve:
        # one plan, then the cancel ended the mission (when the flag came only after the
        # first answer, the robot may have acted and replanned: the caller retries that)
        assert len(trace.actions) == 1
    # CPU time of the mission thread from the flag to the planner's answer: load-independent
    # (the wall time under a loaded machine is `seek bench perf`'s cancel_* figure)
    cpu_ms = (answered[0]["cpu"] - set_at["cpu"]) * 1000.0
    return in_solve, cpu_ms


@pytest.mark.slow
@pytest.mark.parametrize("method", ["seek", "seek_paper", "seek_bs"])
def test_a_cancelled_mission_stops_its_planner_within_100_ms(
    big: tuple[Site, SceneGraph], method: str
) -> None:
    site, graph = big
    # On a loaded machine the cancelling thread may run only after the solve ended on its
    # own (seek_paper solves this site in ~35 ms); that attempt measures nothing, so retry.
    for _attempt in range(5):
        in_solve, cpu_ms = _cancel_once(site, graph, method)
        if in_solve:
            break
    else:
        pytest.fail(f"{method}: in 5 attempts the flag was never set before the planner answered")
    assert 0.0 <= cpu_ms < 100.0, f"{method}: {cpu_ms:.1f} ms of CPU after the cancel"
