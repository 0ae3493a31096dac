"""Memory across deployments, measured (paper Fig. 6): Brier score and SPL over consecutive runs.

The robot is sent for the same target (coffee mugs) `runs` times in a row on one site,
cycling through start rooms. Each run is a room-level episode (`mission.episode`) with the
chosen perception model; every global step it makes is written to the store with
`Store.record_step` (posterior evidence, the object found), exactly as the mission server
does, and the next run's prior is `storage.memory.next_prior` on that store (the RSN prior
carried over to the stored posterior and object nodes). With memory off every run starts
from the RSN prior alone (the store is still written, never read).

Per run we report the Brier score of the prior the run started from against the true
placement (room holds at least one instance: 1, else 0; mean over rooms,
`mission.metrics.brier_score`) and the run's SPL; `brier_final` is the prior a 13th run
would start from.

The episode simulator builds its initial belief from a `PriorFn` keyed by room label; to
hand it a per-room belief the study runs it on a copy of the site whose room labels are the
room ids (the SEEK planner reads only the belief and the cost table, never the labels).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, cast

from mission.actions import Move, Search, action_from_dict
from mission.belief import PriorFn, RoomBelief, prior_belief
from mission.episode import EpisodeParams, EpisodeResult, EpisodeWorld, run_episode
from mission.metrics import brier_score
from mission.perception import GeometricParams, Perception, make_perception
from mission.planners import PLANNERS, PlannerContext, SearchState, normalize_label
from mission.site import Site
from storage.memory import MemoryParams, next_prior, step_evidence
from storage.models import MissionCreate
from storage.repo import ObjectSighting, StepRecord, Store

log = logging.getLogger(__name__)

DEFAULT_START_ROOMS = ("r-reception", "r-lab", "r-office-104")


@dataclass(frozen=True)
class MemoryStudyParams:
    """The study's set-up (defaults: the paper's 12 coffee-mug runs from three start rooms)."""

    target: str = "coffee mug"
    runs: int = 12
    start_rooms: tuple[str, ...] = DEFAULT_START_ROOMS
    perception: str = "geometric"
    method: str = "seek"
    seed: int = 0
    memory: bool = True
    episode: EpisodeParams = field(default_factory=EpisodeParams)
    geometric: GeometricParams = field(default_factory=GeometricParams)
    memory_params: MemoryParams = field(default_factory=MemoryParams)


@dataclass(frozen=True)
class RunRecord:
    run: int
    start_room: str
    brier: float
    """Brier score of the prior this run started from."""
    success: bool
    spl: float
    path_length: float
    shortest_path_length: float
    found_object: str | None
    found_room: str | None
    rooms_visited: list[str]
    moves: int
    prior: dict[str, float]


@dataclass(frozen=True)
class StudyResult:
    site: str
    params: dict[str, Any]
    truth: dict[str, int]
    runs: list[RunRecord]
    brier_final: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "site": self.site,
            "params": self.params,
            "truth": self.truth,
            "runs": [asdict(r) for r in self.runs],
            "brier_final": self.brier_final,
        }


def _id_labelled(site: Site) -> Site:
    rooms = [r.model_copy(update={"label": r.id}) for r in site.rooms]
    return site.model_copy(update={"rooms": rooms})


def truth_of(site: Site, target: str) -> dict[str, int]:
    want = normalize_label(target)
    holding = {o.room for o in site.objects if normalize_label(o.label) == want}
    return {r.id: int(r.id in holding) for r in site.rooms}


def _records(
    world: EpisodeWorld,
    result: EpisodeResult,
    start_room: str,
    rsn: RoomBelief,
    p_detect: float,
) -> list[StepRecord]:
    """The store records of an episode's global steps (the mission server's `on_step`)."""
    records: list[StepRecord] = []
    visited = {start_room}
    room = start_room
    found = result.found_object
    found_room = world.room_of_object(found) if found else None
    found_recorded = False
    target = normalize_label(rsn.target)
    for i, st in enumerate(result.steps):
        action = action_from_dict(st.action)
        seen_in = None
        false_alarm = None
        if st.sightings:
            if found is not None and found in st.sightings:
                seen_in = found_room
            else:
                false_alarm = world.room_of_object(st.sightings[0])
            if isinstance(action, Search):
                action = Move(action.room)  # an interrupted search is not a search
        before = SearchState(room=room, belief=rsn, visited=frozenset(visited))
        visited |= set(st.rooms_entered)
        room = st.rooms_entered[-1] if st.rooms_entered else room
        after = SearchState(room=room, belief=rsn, visited=frozenset(visited))
        evidence = step_evidence(before, after, action, p_detect, rsn, seen_in, false_alarm)
        objects = []
        if seen_in is not None and found is not None:
            objects.append(_sighting(world, found))
            found_recorded = True
        # Every other true instance seen in the step becomes an object node as well (no
        # posterior evidence: the episode's belief used only the first sighting).
        for oid in st.sightings:
            if oid != found and _label(world, oid) == target:
                objects.append(_sighting(world, oid))
        records.append(
            StepRecord(step=i, action=st.action, room_id=room, evidence=evidence, objects=objects)
        )
    if found is not None and found_room is not None and not found_recorded:
        # Seen from where the robot stood (before any step) or on the final approach.
        evidence = step_evidence(
            SearchState(room=room, belief=rsn, visited=frozenset(visited)),
            SearchState(room=room, belief=rsn, visited=frozenset(visited)),
            Move(room),
            p_detect,
            rsn,
            seen_in=found_room,
        )
        records.append(
            StepRecord(
                step=len(records),
                action={"kind": "move", "room": room},
                room_id=room,
                evidence=evidence,
                objects=[_sighting(world, found)],
            )
        )
    return records


def _label(world: EpisodeWorld, object_id: str) -> str:
    return next(o.label for o in world.objects if o.id == object_id)


def _sighting(world: EpisodeWorld, object_id: str) -> ObjectSighting:
    o = next(x for x in world.objects if x.id == object_id)
    return ObjectSighting(object_id, o.label, world.room_of_object(object_id), o.position, 1.0)


def run_memory_study(
    site: Site,
    store: Store,
    prior_fn: PriorFn,
    params: MemoryStudyParams = MemoryStudyParams(),
    progress: Callable[[int, int], None] | None = None,
) -> StudyResult:
    """Run the study on a store (a fresh one for a clean study); see the module docstring."""
    room_ids = [r.id for r in site.rooms]
    unknown = [r for r in params.start_rooms if r not in room_ids]
    if unknown:
        raise ValueError(f"unknown start room(s) {', '.join(unknown)} in site {site.name!r}")
    if not params.start_rooms:
        raise ValueError("at least one start room is needed")
    truth = truth_of(site, params.target)
    if not any(truth.values()):
        raise ValueError(f"site {site.name!r} has no {params.target!r} to find")
    labels = [r.label for r in site.rooms]
    rsn = prior_belief(params.target, room_ids, labels, prior_fn)
    site_row = store.get_site_by_name(site.name) or store.create_site(
        site.name, site.model_dump(mode="json", by_alias=True, exclude_none=True)
    )
    world = EpisodeWorld(_id_labelled(site))
    perception = cast(Perception, make_perception(params.perception, params.geometric))
    outcome = [truth[r] for r in room_ids]

    def current_prior() -> RoomBelief:
        if not params.memory:
            return rsn
        return next_prior(
            store, site_row.id, params.target, room_ids, labels, prior_fn, params.memory_params
        )

    runs: list[RunRecord] = []
    for k in range(params.runs):
        start = params.start_rooms[k % len(params.start_rooms)]
        b = current_prior()
        brier = brier_score(list(b.p), outcome)

        def by_room(_obj: str, room_id: str, b: RoomBelief = b) -> tuple[float, float]:
            return b.prob(room_id), b.visible(room_id)

        planner = PLANNERS[params.method](
            PlannerContext(
                seed=params.seed + k,
                arrival="reveal" if params.perception == "reveal-on-entry" else "search",
            )
        )
        result = run_episode(
            world,
            start,
            params.target,
            planner,
            by_room,
            perception,
            params.episode,
            seed=params.seed + k,
        )
        mission, _ = store.create_mission(
            MissionCreate(
                site_id=site_row.id,
                query=f"find the nearest {params.target}",
                target=params.target,
                method=params.method,
                start_room=start,
            )
        )
        store.set_status(mission.id, "running")
        for rec in _records(world, result, start, rsn, params.episode.p_detect):
            store.record_step(mission.id, rec)
        store.set_result(
            mission.id,
            {
                "success": result.success,
                "path_length": result.path_length,
                "shortest_path_length": result.shortest_path_length,
                "spl": result.spl,
                "rooms_visited": result.rooms_visited,
                "reason": result.reason,
            },
            status="succeeded" if result.success else "failed",
        )
        found_room = world.room_of_object(result.found_object) if result.found_object else None
        runs.append(
            RunRecord(
                run=k + 1,
                start_room=start,
                brier=brier,
                success=result.success,
                spl=result.spl,
                path_length=result.path_length,
                shortest_path_length=result.shortest_path_length,
                found_object=result.found_object,
                found_room=found_room,
                rooms_visited=result.rooms_visited,
                moves=result.moves,
                prior=b.as_dict(),
            )
        )
        log.info("run %d from %s: brier %.4f spl %.3f", k + 1, start, brier, result.spl)
        if progress is not None:
            progress(k + 1, params.runs)
    final = brier_score(list(current_prior().p), outcome)
    p = asdict(params)
    return StudyResult(site=site.name, params=p, truth=truth, runs=runs, brier_final=final)


def markdown_table(on: StudyResult, off: StudyResult | None = None) -> str:
    """Per-run table: start room, Brier of the prior, SPL (memory on, and off if given)."""
    head = "| run | start room | Brier (memory) | SPL (memory) |"
    rule = "|---:|---|---:|---:|"
    if off is not None:
        head += " Brier (no memory) | SPL (no memory) |"
        rule += "---:|---:|"
    lines = [head, rule]
    for i, r in enumerate(on.runs):
        row = f"| {r.run} | {r.start_room} | {r.brier:.4f} | {r.spl:.3f} |"
        if off is not None:
            o = off.runs[i]
            row += f" {o.brier:.4f} | {o.spl:.3f} |"
        lines.append(row)
    lines.append("")
    lines.append(f"Brier of the prior after the last run (memory): {on.brier_final:.4f}")

    def mean(xs: Sequence[float]) -> float:
        return sum(xs) / len(xs) if xs else float("nan")

    for label, res in (("memory", on), ("no memory", off)):
        if res is None:
            continue
        spl = [r.spl for r in res.runs]
        lines.append(f"Mean SPL over all runs ({label}): {mean(spl):.3f}")
    lines.append("")
    lines.append(
        "| start room | SPL first run (memory) | SPL last run (memory) | SPL (no memory) |"
    )
    lines.append("|---|---:|---:|---:|")
    for start in dict.fromkeys(r.start_room for r in on.runs):
        mine = [r.spl for r in on.runs if r.start_room == start]
        base = [r.spl for r in off.runs if r.start_room == start] if off is not None else []
        base_txt = f"{mean(base):.3f}" if base else "-"
        lines.append(f"| {start} | {mine[0]:.3f} | {mine[-1]:.3f} | {base_txt} |")
    return "\n".join(lines) + "\n"


def plot(on: StudyResult, off: StudyResult | None, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    xs = [r.run for r in on.runs]
    ax1.plot(xs, [r.brier for r in on.runs], "o-", label="memory on")
    ax2.plot(xs, [r.spl for r in on.runs], "o-", label="memory on")
    if off is not None:
        ax1.plot(xs, [r.brier for r in off.runs], "s--", alpha=0.7, label="memory off")
        ax2.plot(xs, [r.spl for r in off.runs], "s--", alpha=0.7, label="memory off")
    ax1.set(xlabel="run", ylabel="Brier score of the prior", title="RSN room prediction")
    ax2.set(xlabel="run", ylabel="SPL", title=f"finding a {on.params['target']}", ylim=(0, 1.05))
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend()
        ax.set_xticks(xs)
    fig.suptitle(
        f"{on.site}: {len(xs)} consecutive runs from {len(on.params['start_rooms'])} start rooms"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_outputs(
    on: StudyResult,
    off: StudyResult | None,
    out: Path,
    provenance: dict[str, Any] | None = None,
) -> list[Path]:
    """memory.json (every run; `provenance` says which prior / checkpoint), memory.md, .png."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "memory.json", out / "memory.md", out / "memory.png"]
    doc = {
        "provenance": provenance or {},
        "memory": on.to_dict(),
        "no_memory": off.to_dict() if off is not None else None,
    }
    paths[0].write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    paths[1].write_text(markdown_table(on, off), encoding="utf-8")
    plot(on, off, paths[2])
    return paths
