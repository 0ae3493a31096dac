"""One simulated mission, assembled: site -> DSG + pybullet world + SimRobot + executor.

`run_sim_mission(...)` is what `seek sim run`, `seek bench sim` and the server's mission
runner call: it builds the scene graph and the world, puts the robot at the start room's
anchor, wires planner, prior, controller and executor together, runs the mission and
closes the world. Ground truth (the site's objects) is passed to the executor only to
judge success and compute SPL; the planner and the controller never see it.

The target is resolved (`mission.vocabulary`) against the simulated detector's class list
(`sim.camera.detector_vocabulary`: the site's object labels): the prior is built for the
resolved class's RSN name and a detection counts when its label is of that class.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from mission.belief import PriorFn, RoomBelief, prior_belief
from mission.controller import ControllerParams
from mission.executor import (
    EventFn,
    GroundTruth,
    MissionExecutor,
    MissionParams,
    MissionTrace,
    StepRecord,
)
from mission.planners import PlannerContext, PlanningProblem, make_planner, oracle_goal
from mission.robot import Pose2D
from mission.scene_graph import DsgParams, PlanningStopped, SceneGraph
from mission.site import Site
from mission.target_belief import SensorModel
from mission.vocabulary import TargetResolution, TargetResolver
from sim.camera import CameraParams, detector_vocabulary
from sim.robot import MotionParams, SimRobot
from sim.world import SimWorld, WorldParams

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimSettings:
    """Everything about the simulated robot and its sensing (defaults documented per class)."""

    world: WorldParams = field(default_factory=WorldParams)
    motion: MotionParams = field(default_factory=MotionParams)
    camera: CameraParams = field(default_factory=CameraParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    mission: MissionParams = field(default_factory=MissionParams)
    dsg: DsgParams = field(default_factory=DsgParams)


def sensor_model_of(camera: CameraParams, world: WorldParams) -> SensorModel:
    """The mission's expectation of the camera: the same range, FOV and noise parameters."""
    return SensorModel(
        fov_deg=camera.fov_deg,
        min_range_m=camera.min_range_m,
        max_range_m=camera.max_range_m,
        p_detect_max=camera.p_detect_max,
        range_half_m=camera.range_half_m,
        range_width_m=camera.range_width_m,
        sigma0_m=camera.sigma0_m,
        sigma_per_m=camera.sigma_per_m,
        camera_height=world.camera_height,
    )


def start_pose(graph: SceneGraph, room: str) -> Pose2D:
    """The robot's start pose: the room's anchor node, facing +x."""
    p = graph.position(graph.anchor(room))
    return Pose2D(float(p[0]), float(p[1]), 0.0, float(p[2]))


def _stop_check(should_stop: Callable[[], bool] | None, what: str) -> None:
    if should_stop is not None and should_stop():
        raise PlanningStopped(f"stopped while {what}")


def run_sim_mission(
    site: Site,
    target: str,
    prior_fn: PriorFn,
    *,
    start_room: str | None = None,
    method: str = "seek",
    seed: int = 0,
    gui: bool = False,
    settings: SimSettings | None = None,
    planner_context: PlannerContext | None = None,
    graph: SceneGraph | None = None,
    on_event: EventFn | None = None,
    on_step: Callable[[StepRecord], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    emit_lifecycle: bool = True,
    on_world: Callable[[SimWorld, SimRobot], None] | None = None,
    initial_belief: RoomBelief | None = None,
    resolution: TargetResolution | None = None,
    resolver: TargetResolver | None = None,
    target_class: str | None = None,
) -> MissionTrace:
    """Run one mission in a fresh pybullet world of `site` and return its trace.

    `start_room` defaults to the site's first room; `method` is a `mission.planners`
    name; `seed` seeds the camera noise (and the Random planner). With `pace` in
    `settings.motion` the mission runs at that multiple of real time (None: flat out).
    `on_world` is called with the world and robot before the mission starts (e.g. to grab
    camera images for the console). `initial_belief` replaces the prior built from
    `prior_fn` (the server passes the site's memory, `storage.memory.next_prior`).

    The target: `resolution` when given (the server resolves at request time), else
    `resolver` resolves `target` (with `target_class` naming the class of an ambiguous
    text; `mission.vocabulary.AmbiguousTarget` otherwise) over the detector's class list;
    with neither, the target is its own class (string match, as before resolvers).
    """
    s = settings or SimSettings()
    graph = graph or SceneGraph.from_site(site, s.dsg, should_stop)
    rooms = graph.room_ids()
    room = start_room or rooms[0]
    if room not in rooms:
        raise ValueError(f"unknown start room {room!r}; rooms: {', '.join(rooms)}")
    if resolution is None:
        if resolver is not None:
            vocab = detector_vocabulary((o.label for o in site.objects), s.camera)
            resolution = resolver.with_detector(vocab).require(target, target_class)
        else:
            resolution = TargetResolution.literal(target)
    prior_target = resolution.prior_class
    stop = planner_context.should_stop if planner_context is not None else None
    problem = PlanningProblem.from_graph(graph, prior_target, stop or should_stop)
    belief = initial_belief or prior_belief(prior_target, problem.rooms, problem.labels, prior_fn)
    gt = GroundTruth(tuple((o.id, o.label, tuple(o.position)) for o in site.objects))
    ctx = planner_context or PlannerContext(seed=seed)
    if method == "oracle" and ctx.oracle_goal is None:
        objs = [(i, resolution.cls, p) for i, lbl, p in gt.objects if resolution.is_match(lbl)]
        best = oracle_goal(graph, objs, resolution.cls, graph.anchor(room))
        if best is not None:
            ctx = PlannerContext(
                seed=ctx.seed,
                semantic_distance=ctx.semantic_distance,
                oracle_goal=(best[0], best[1]),
                mdp=ctx.mdp,
            )
    planner = make_planner(method, ctx)
    world = SimWorld.from_site(site, s.world, gui=gui, should_stop=should_stop)
    try:
        _stop_check(should_stop, "placing the robot")
        robot = SimRobot(world, start_pose(graph, room), s.motion, s.camera, seed=seed)
        _stop_check(should_stop, "starting the camera")
        if on_world is not None:
            on_world(world, robot)
        _stop_check(should_stop, "starting the executor")
        executor = MissionExecutor(
            graph,
            world.passages,
            planner,
            robot,
            belief,
            params=s.mission,
            controller_params=s.controller,
            sensor=sensor_model_of(s.camera, s.world),
            ground_truth=gt,
            on_event=on_event,
            on_step=on_step,
            should_stop=should_stop,
            emit_lifecycle=emit_lifecycle,
            target=resolution,
        )
        trace = executor.run()
        trace.query = target
        return trace
    finally:
        world.close()


def trace_summary(trace: MissionTrace) -> dict[str, Any]:
    """A compact JSON-safe summary of a trace (what `seek sim run --json` prints)."""
    r = trace.result
    assert r is not None
    return {
        "target": trace.query or trace.target,
        "method": trace.planner,
        "start_room": trace.start_room,
        **r.payload(),
        "actions": trace.actions,
        "controller": [tr.to_dict() for tr in trace.transitions],
        "candidates": trace.steps[-1].candidates if trace.steps else [],
        "poses": len(trace.poses),
        "final_pose": (
            dict(zip(("t", "x", "y", "z", "yaw", "room"), trace.poses[-1], strict=True))
            if trace.poses
            else None
        ),
    }
