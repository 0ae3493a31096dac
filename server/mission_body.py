"""The server's mission on the simulated robot: site -> RSN prior -> `sim.session.run_sim_mission`.

`make_sim_mission_body(store, settings)` returns the `MissionBody` the runner executes in a
worker thread. It loads the mission's site revision, gets the RSN (`ServerState.rsn`, loaded
once per process), and runs the pybullet mission at the configured pace with the executor's
callbacks wired to the runner: every Contract-4 event goes to the event bus, every global
step becomes one `Store.record_step` transaction (the step, posterior evidence, objects the
robot confirmed, detections and the step's events), and `should_stop` is the cancel flag.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any, Literal

from server.runner import MissionContext
from server.settings import Settings

log = logging.getLogger(__name__)


def step_record(
    step: Any,
    target: str,
    prior: Any,
    p_detect: float,
    room_of: Callable[[list[float]], str],
    p_reject: float | None = None,
) -> Any:
    """An executor `StepRecord` as a `storage.repo.StepRecord` (what one transaction writes).

    Evidence kinds: entered / searched / seen as in `storage.memory.step_evidence`; a
    rejected candidate counts as a missed look at its room with detection probability
    `p_reject` (the executor's `p_detect_rejection`; `p_detect` when None).
    """
    from storage.models import DetectionCreate
    from storage.repo import ObjectSighting, PosteriorEvidence, StepRecord

    evidence = []
    for room, kind in step.evidence.items():
        if room not in prior.rooms:
            continue
        k: Literal["entered", "searched", "seen"]
        if kind in ("rejected", "searched"):
            k = "searched"
        elif kind == "entered":
            k = "entered"
        elif kind == "seen":
            k = "seen"
        else:
            continue
        d = p_detect
        if kind == "rejected" and p_reject is not None:
            d = p_reject
        evidence.append(
            PosteriorEvidence(
                target,
                room,
                k,
                prior.prob(room),
                prior.visible(room),
                d if k == "searched" else None,
            )
        )
    objects = []
    detections = []
    for c, status in [(c, "confirmed") for c in step.confirmed] + [
        (c, "rejected") for c in step.rejected
    ]:
        pos = [float(v) for v in c["position"]]
        room = room_of(pos)
        conf = min(1.0, max(0.0, float(c.get("p", 0.0))))
        if status == "confirmed":
            xyz = (pos[0], pos[1], pos[2])
            objects.append(ObjectSighting(str(c["id"]), str(c["label"]), room, xyz, conf))
        detections.append(
            DetectionCreate(
                label=str(c["label"]),
                confidence=conf,
                x=pos[0],
                y=pos[1],
                z=pos[2],
                room_id=room,
                status=status,
                object_id=str(c["id"]),
                t=float(step.t),
            )
        )
    return StepRecord(
        step=int(step.index),
        action=dict(step.action),
        room_id=step.room,
        evidence=tuple(evidence),
        objects=tuple(objects),
        detections=tuple(detections),
    )


def make_sim_mission_body(  # noqa: ANN201
    store: Any,
    settings: Settings,
    rsn: Callable[[], Any] | None = None,
    dsg: Any = None,
):
    """The runner's `MissionBody` for `robot: "sim"` missions; `dsg` a `server.dsg_cache.
    DsgCache` (the revision's scene graph is then read from its snapshot, not rebuilt)."""

    def load_rsn() -> Any:
        if rsn is not None:
            return rsn()
        from storage.rsn_store import load_rsn as _load

        return _load()

    def body(ctx: MissionContext) -> dict[str, Any]:
        from dataclasses import replace

        from server.runner import MissionCancelled

        def stop_check() -> None:
            if ctx.should_stop():
                raise MissionCancelled()

        from mission.scene_graph import DsgParams, SceneGraph
        from mission.site import site_from_dict
        from sim.robot import MotionParams
        from sim.session import SimSettings, run_sim_mission

        m = ctx.mission
        req = m.get("request") or {}
        rev_no = req.get("revision")
        stop_check()
        rev = store.get_revision(m["site_id"], rev_no)
        if rev is None:
            raise RuntimeError(f"site {m['site_id']} revision {rev_no} is gone")
        site = site_from_dict(rev.site_json)
        stop_check()
        from mission.vocabulary import TargetResolution

        stored = req.get("target_resolved")
        resolution = (
            TargetResolution.from_dict(stored)
            if isinstance(stored, dict)
            else TargetResolution.literal(str(m["target"]))
        )
        # the site's memory is kept per class ("AED" and "defibrillator" share it); the prior
        # is asked about the class under the RSN's own name for it
        target = resolution.cls
        network = load_rsn()
        from server.priors import prior_from_request

        # the request's prior (a name or an uploaded table); missing pairs use the RSN
        # the site's building type selects the RSN's prior (unknown: the stated mix)
        rsn_prior = (
            network.prior_factory(site.building_type)
            if hasattr(network, "prior_factory")
            else network.prior_fn
        )
        request_prior = prior_from_request(req.get("prior"), rsn_prior, "geometric").fn

        def prior_fn(_obj: str, room_label: str) -> tuple[float, float]:
            return request_prior(resolution.prior_class, room_label)  # type: ignore[no-any-return]

        start = req.get("start") or {}
        start_room = m.get("start_room")
        s = SimSettings()
        # Every long phase of the start polls the stop flag (restoring or building the graph,
        # the room costs, the world build, the first solve), so a cancel lands within a
        # heartbeat and a few ms on the largest site allowed.
        stop_check()
        if dsg is not None and s.dsg == DsgParams():  # snapshots use the default params
            graph = dsg.graph(int(m["site_id"]), int(rev.number), ctx.should_stop)
        else:
            graph = SceneGraph.from_site(site, s.dsg, ctx.should_stop)
        stop_check()
        if start_room is None and "pose" in start:
            pose = start["pose"]
            start_room = graph.room_of((float(pose["x"]), float(pose["y"]), 0.0))
        pace = ctx.pace if ctx.pace > 0 else None
        s = replace(s, motion=replace(s.motion or MotionParams(), pace=pace))
        from mission.belief import prior_belief

        def start_prior_fn(obj: str, room_label: str) -> tuple[float, float]:
            stop_check()  # the first call per label asks the RSN: ~1 ms each
            return prior_fn(obj, room_label)

        prior = prior_belief(target, graph.room_ids(), graph.room_labels(), start_prior_fn)
        stop_check()
        # The mission starts from what the site remembers (the belief route shows the same);
        # evidence rows take their RSN prior from `prior` for rooms never seen before.
        from storage.memory import next_prior

        start_belief = next_prior(
            store, int(m["site_id"]), target, graph.room_ids(), graph.room_labels(),
            start_prior_fn,
        )  # fmt: skip
        stop_check()
        p_detect = s.mission.p_detect_search
        p_reject = getattr(s.mission, "p_detect_rejection", None)

        def room_of(pos: list[float]) -> str:
            return graph.room_of((pos[0], pos[1], pos[2]))

        def on_step(step: Any) -> None:
            if ctx.on_plan_seconds is not None:
                ctx.on_plan_seconds(float(step.plan_ms) / 1000.0)
            ctx.on_step(step_record(step, target, prior, p_detect, room_of, p_reject))

        from mission.planners import PlannerContext

        seed = int(req.get("seed") or 0)
        context = PlannerContext(
            seed=seed, semantic_distance=network.semantic_distance, should_stop=ctx.should_stop
        )
        from sim.camera_image import CameraFeed, ImageParams

        # The operator's camera image (a `camera` event at settings.camera_fps): the first
        # frame always, the next ones while someone streams the mission (`ctx.watched`).
        # Rendering them was 40% of a worker's CPU with 32 missions nobody watched (py-spy);
        # the images feed nothing of the mission (perception has its own camera model).
        feeds: list[CameraFeed] = []
        image_params = ImageParams(fps=settings.camera_fps)

        def on_world(world: Any, robot: Any) -> None:
            feeds.append(CameraFeed(world, robot.pose, robot.recent_detections, image_params))

        def on_event(type_: str, payload: dict[str, Any]) -> None:
            ctx.publish(type_, payload)  # the pose first: an image never delays it
            if type_ != "pose" or not feeds:
                return
            feed = feeds[-1]
            if feed.frames and not ctx.watched():
                return
            frame = feed.maybe_frame()
            if frame is not None:
                ctx.publish("camera", frame)

        trace = run_sim_mission(
            site,
            target,
            prior_fn,
            start_room=start_room,
            method=str(m.get("method") or "seek"),
            seed=seed,
            settings=s,
            planner_context=context,
            graph=graph,
            on_event=on_event,
            on_world=on_world,
            on_step=on_step,
            should_stop=ctx.should_stop,
            emit_lifecycle=False,
            initial_belief=start_belief,
            resolution=resolution,
        )
        result = trace.result
        if result is None:
            raise RuntimeError("the executor returned no result")
        # A cancelled run returns normally too; the runner sees its stop flag and records
        # `cancelled` with this (partial) result.
        return result.payload()

    return body
