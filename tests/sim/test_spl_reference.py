"""The robot's path and the SPL reference come from the same graph (issue 14).

"A site with a door 20 m away today gives 'path 23.7 m (shortest 49.3 m), SPL 1.000'":
the pybullet robot went through the wall (the passage is a portal) while the shortest
path went by the door on the scene graph. Now a portal costs the robot its scene-graph
length (`sim.robot.SimRobot._cross_portal`) and the reference is a lower bound of any
drive (`mission.shortest`); on every benchmark episode path >= shortest and SPL <= 1.
"""

from __future__ import annotations

from typing import Any

import pytest

from mission.episode import EpisodeWorld, planner_context, run_episode
from mission.perception import make_perception
from mission.planners import make_planner
from mission.scene_graph import SceneGraph
from mission.site import Site, check_site, site_from_dict
from server.bench.sets import dev_sites
from sim.session import run_sim_mission
from storage.files import load_site_named
from tests.support import two_room_dict


def _uniform(_obj: str, _room: str) -> tuple[float, float]:
    return (0.3, 0.5)


def _far_door_site() -> dict[str, Any]:
    return two_room_dict(
        [
            {
                "id": "fe-1",
                "label": "fire extinguisher",
                "room": "r-b",
                "position": [11.5, 0.5, 0.4],
                "size": [0.2, 0.2, 0.6],
            }
        ],
        connection={"rooms": ["r-a", "r-b"], "position": [6.0, 24.0], "width": 1.0},
        name="far door",
    )


def _check(r: Any, what: str) -> None:
    assert r.shortest_path_length is not None, what
    assert r.path_length >= r.shortest_path_length - 1e-6, (
        f"{what}: path {r.path_length:.2f} m < shortest {r.shortest_path_length:.2f} m"
    )
    assert r.spl is not None and 0.0 <= r.spl <= 1.0, what


def test_a_door_20_m_away_path_is_at_least_the_shortest() -> None:
    d = _far_door_site()
    site = site_from_dict(d)
    assert any("door position [6.0, 24.0]" in str(i) for i in check_site(site))  # warned
    graph = SceneGraph.from_site(site)
    tr = run_sim_mission(site, "fire extinguisher", _uniform, start_room="r-a", graph=graph)
    r = tr.result
    assert r is not None and r.success, r.reason if r else None
    _check(r, "far door")
    # the robot was charged the door's way on the graph (> 40 m: there and back), and the
    # reference goes the same way: neither is the 6 m through the wall
    assert r.path_length > 40.0 and r.shortest_path_length > 40.0
    assert r.spl < 1.0


def _dev_building() -> Site:
    return next(iter(dev_sites(1).values()))[1]


def test_every_episode_simulator_benchmark_episode() -> None:
    """The episode simulator walks the scene graph's edges: its path is never shorter
    than its DSG shortest path (demo office and a dev building, every start room, two
    targets, three planners, both perception models)."""
    n = 0
    for site in (load_site_named("demo"), _dev_building()):
        world = EpisodeWorld(site)
        labels = sorted({o.label for o in site.objects})[:2]
        for perception in ("geometric", "reveal-on-entry"):
            perc = make_perception(perception)
            for target in labels:
                for start in world.graph.room_ids():
                    for method in ("seek", "room_coverage", "oracle"):
                        ctx = planner_context(world, start, target, 1, None, perception)
                        res = run_episode(
                            world,
                            start,
                            target,
                            make_planner(method, ctx),
                            _uniform,
                            perc,
                            seed=1,
                            keep_trace=False,
                        )
                        _check(res, f"{site.name} {perception} {target} {start} {method}")
                        n += 1
    assert n > 300


@pytest.mark.slow
@pytest.mark.parametrize("which", ["demo", "dev"])
def test_every_pybullet_benchmark_episode(which: str) -> None:
    """The pybullet robot (room coverage, the planner that goes most directly) from every
    start room of the demo office (fire extinguisher; SEEK too from the sim study's seven
    start rooms) and of a dev building (its first object class): path >= shortest and
    SPL <= 1 on every one."""
    from server.bench.sim_study import DEFAULT_START_ROOMS

    if which == "demo":
        site, target = load_site_named("demo"), "fire extinguisher"
    else:
        site = _dev_building()
        target = sorted({o.label for o in site.objects})[0]
    graph = SceneGraph.from_site(site)
    runs = [(start, "room_coverage") for start in graph.room_ids()]
    if which == "demo":
        runs += [(start, "seek") for start in DEFAULT_START_ROOMS]
    for start, method in runs:
        tr = run_sim_mission(site, target, _uniform, start_room=start, method=method, graph=graph)
        assert tr.result is not None
        _check(tr.result, f"{site.name} {target} {start} {method}")


@pytest.mark.parametrize("interrupt", [False, True])
def test_a_portal_costs_the_robot_its_length_and_time(make_world, two_rooms, interrupt) -> None:
    """`Waypoint.length`: the odometer counts the portal's graph length and the clock the
    time it takes; interrupted inside, the robot comes out at the far end all the same."""
    from mission.robot import Pose2D, Waypoint
    from sim.robot import SimRobot

    world = make_world(two_rooms(), robot_model="box")
    robot = SimRobot(world, Pose2D(5.0, 2.0, 0.0))
    ticks = []

    def on_tick(pose: Pose2D) -> bool:
        ticks.append(pose.t)
        return not interrupt

    res = robot.follow_path([Waypoint(7.0, 2.0, 0.0, portal=True, length=30.0)], on_tick=on_tick)
    assert res.status == ("interrupted" if interrupt else "reached")
    assert (robot.pose().x, robot.pose().y) == pytest.approx((7.0, 2.0))
    assert robot.odometer == pytest.approx(30.0) and res.distance == pytest.approx(30.0)
    assert robot.pose().t >= 30.0 / robot.motion.speed_mps - 1e-9
    if not interrupt:  # poses all the way, at the control rate
        gaps = [b - a for a, b in zip(ticks, ticks[1:], strict=False)]
        assert len(ticks) >= 300 and max(gaps) <= 0.1 + 1e-9
