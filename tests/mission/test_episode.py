"""The room-level episode simulator on hand-made sites and the demo office."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mission.actions import GlobalAction, Move, Search
from mission.episode import EpisodeError, EpisodeParams, EpisodeWorld, planner_context, run_episode
from mission.generate import GeneratorParams, generate_site, table_prior
from mission.perception import Geometric, GeometricParams, RevealOnEntry
from mission.planners import Plan, PlanningProblem, SearchState, make_planner
from mission.site import Site, site_from_dict
from storage.files import load_site_named
from tests.support import three_room_dict


@dataclass
class Scripted:
    """A planner that plays a fixed list of actions, then repeats the last."""

    actions: list[GlobalAction]
    name: str = "scripted"
    states: list[SearchState] = field(default_factory=list)

    def plan(self, problem: PlanningProblem, state: SearchState) -> Plan:
        self.states.append(state)
        i = min(len(self.states) - 1, len(self.actions) - 1)
        return Plan(self.actions[i])


def flat_prior(obj: str, room: str) -> tuple[float, float]:
    return (0.5, 0.8)


@pytest.fixture(scope="module")
def demo_world() -> EpisodeWorld:
    return EpisodeWorld(load_site_named("demo"))


def test_move_through_rooms_reveals_and_succeeds(three_room_site: Site) -> None:
    w = EpisodeWorld(three_room_site)
    planner = Scripted([Move("r-kitchen")])
    res = run_episode(w, "r-office", "fire extinguisher", planner, flat_prior, RevealOnEntry())
    assert res.success and res.reason == "found"
    assert res.rooms_visited == ["r-office", "r-hall", "r-kitchen"]
    assert res.moves == 1
    g = w.graph
    d = g.distance(g.anchor("r-office"), w.object_node["fe-1"])
    assert res.shortest_path_length == pytest.approx(d - 1.0)
    assert res.path_length == pytest.approx(res.shortest_path_length)
    assert res.spl == 1.0
    assert res.path[0] == g.anchor("r-office")
    assert res.found_object == "fe-1"


def test_start_room_holds_target_costs_only_the_approach(three_room_site: Site) -> None:
    w = EpisodeWorld(three_room_site)
    res = run_episode(
        w,
        "r-kitchen",
        "Fire Extinguisher",
        Scripted([Search("r-kitchen")]),
        flat_prior,
        RevealOnEntry(),
    )
    assert res.success and res.moves == 0 and res.spl == 1.0
    assert res.rooms_visited == ["r-kitchen"]


def test_detour_lowers_spl_and_belief_is_updated(three_room_site: Site) -> None:
    w = EpisodeWorld(three_room_site)
    # Search the hall first (not the target room), then go to the kitchen.
    planner = Scripted([Move("r-hall"), Search("r-hall"), Move("r-kitchen")])
    res = run_episode(w, "r-office", "fire extinguisher", planner, flat_prior, RevealOnEntry())
    assert res.success and res.moves == 3
    assert res.path_length > res.shortest_path_length
    assert 0 < res.spl < 1
    # belief after step 1 (entered hall without seeing) and 2 (searched it)
    b1, b2 = res.steps[0].belief, res.steps[1].belief
    assert b1["r-hall"] < 0.5
    assert b2["r-hall"] < b1["r-hall"]
    assert res.steps[-1].belief["r-kitchen"] == 1.0
    # the planner saw the updated state (receding horizon)
    assert planner.states[1].room == "r-hall" and "r-hall" in planner.states[2].searched
    assert [s.action["kind"] for s in res.steps] == ["move", "search", "move"]


def test_action_budget_failure(three_room_site: Site) -> None:
    w = EpisodeWorld(three_room_site)
    res = run_episode(
        w,
        "r-office",
        "fire extinguisher",
        Scripted([Search("r-office")]),
        flat_prior,
        RevealOnEntry(),
        EpisodeParams(max_actions=3),
    )
    assert not res.success and res.spl == 0.0
    assert res.reason in ("action budget", "stuck")
    res2 = run_episode(
        w,
        "r-office",
        "fire extinguisher",
        Scripted([Move("r-hall"), Move("r-office")]),
        flat_prior,
        RevealOnEntry(),
        EpisodeParams(max_actions=50, distance_budget_factor=0.05),
    )
    assert not res2.success and res2.reason == "distance budget"


def test_bad_episode_inputs(three_room_site: Site) -> None:
    w = EpisodeWorld(three_room_site)
    with pytest.raises(EpisodeError, match="unknown start room"):
        run_episode(
            w, "r-nope", "coffee mug", Scripted([Search("r-x")]), flat_prior, RevealOnEntry()
        )
    with pytest.raises(EpisodeError, match="no instance"):
        run_episode(w, "r-hall", "unicorn", Scripted([Search("r-x")]), flat_prior, RevealOnEntry())


@pytest.mark.parametrize("perception", [RevealOnEntry(), Geometric()])
def test_oracle_scores_exactly_one(demo_world: EpisodeWorld, perception: object) -> None:
    for target in ("fire extinguisher", "coffee mug", "hard hat", "printer", "exit sign"):
        for start in ("r-lab", "r-office-103", "r-wc-men", "r-corridor-102"):
            ctx = planner_context(demo_world, start, target, seed=0)
            res = run_episode(
                demo_world,
                start,
                target,
                make_planner("oracle", ctx),
                table_prior(),
                perception,
                seed=3,
            )  # type: ignore[arg-type]
            assert res.success and res.spl == 1.0, (target, start, res)


def test_every_planner_finishes_on_the_demo(demo_world: EpisodeWorld) -> None:
    for method in ("seek", "room_coverage", "random"):
        ctx = planner_context(demo_world, "r-lab", "coffee mug", seed=1)
        res = run_episode(
            demo_world,
            "r-lab",
            "coffee mug",
            make_planner(method, ctx),
            table_prior(p_visible=1.0),
            RevealOnEntry(),
            seed=1,
        )
        assert res.success, method
        assert 0 < res.spl <= 1
        assert len(res.steps) == res.moves
        assert all(s.plan_ms >= 0 for s in res.steps)


def test_geometric_search_finds_what_moving_misses() -> None:
    d = three_room_dict()
    d["objects"] = [
        {
            "id": "mug",
            "label": "coffee mug",
            "room": "r-kitchen",
            "position": [0.4, 3.6, 0.8],
            "size": [0.09, 0.09, 0.1],
        }
    ]
    w = EpisodeWorld(site_from_dict(d))
    model = Geometric(GeometricParams(p_max=0.0))  # only close range and search see
    moving = run_episode(
        w,
        "r-hall",
        "coffee mug",
        Scripted([Move("r-kitchen")]),
        flat_prior,
        model,
        EpisodeParams(max_actions=4),
    )
    assert not moving.success
    searching = run_episode(
        w,
        "r-hall",
        "coffee mug",
        Scripted([Move("r-kitchen"), Search("r-kitchen")]),
        flat_prior,
        model,
    )
    assert searching.success and searching.moves == 2


def test_geometric_is_seeded(demo_world: EpisodeWorld) -> None:
    runs = []
    for _ in range(2):
        ctx = planner_context(demo_world, "r-lab", "coffee mug", seed=4)
        runs.append(
            run_episode(
                demo_world,
                "r-lab",
                "coffee mug",
                make_planner("seek", ctx),
                table_prior(),
                Geometric(),
                seed=4,
            )
        )
    assert runs[0].path == runs[1].path and runs[0].spl == runs[1].spl


def test_false_positive_is_visited_and_rejected() -> None:
    d = three_room_dict()
    d["objects"].append(
        {
            "id": "can",
            "label": "trash can",
            "room": "r-hall",
            "position": [8.0, 1.5, 0.3],
            "size": [0.35, 0.35, 0.6],
        }
    )
    w = EpisodeWorld(site_from_dict(d))
    clean = run_episode(
        w,
        "r-office",
        "fire extinguisher",
        Scripted([Move("r-kitchen"), Search("r-kitchen")]),
        flat_prior,
        Geometric(GeometricParams(p_max=1.0)),
        seed=0,
    )
    noisy = run_episode(
        w,
        "r-office",
        "fire extinguisher",
        Scripted([Move("r-kitchen"), Search("r-kitchen")]),
        flat_prior,
        Geometric(GeometricParams(p_max=1.0, false_positive_rate=1.0)),
        seed=0,
    )
    assert clean.success and noisy.success
    assert noisy.found_object == "fe-1"
    assert noisy.steps[0].sightings == ["can"]  # the look-alike interrupted the move
    assert clean.steps[0].sightings == []
    assert noisy.path_length >= noisy.shortest_path_length
    assert "r-hall" in noisy.rooms_visited


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["house", "office"]),
    n=st.integers(5, 12),
    seed=st.integers(0, 1000),
    pick=st.integers(0, 10_000),
    geometric=st.booleans(),
)
def test_accounting_invariants_on_generated_buildings(
    kind: str, n: int, seed: int, pick: int, geometric: bool
) -> None:
    """Every method: p >= l (no path shorter than the reference); the Oracle: p == l."""
    site = generate_site(GeneratorParams(kind=kind, n_rooms=n, seed=seed))  # type: ignore[arg-type]
    w = EpisodeWorld(site)
    labels = sorted({o.label for o in site.objects})
    target = labels[pick % len(labels)]
    starts = [
        r.id
        for r in site.rooms
        if not any(o.room == r.id and o.label == target for o in site.objects)
    ]
    if not starts:
        return
    start = starts[pick % len(starts)]
    perception = Geometric() if geometric else RevealOnEntry()
    for method in ("seek", "room_coverage", "random", "oracle"):
        ctx = planner_context(w, start, target, seed=pick)
        res = run_episode(
            w, start, target, make_planner(method, ctx), table_prior(), perception, seed=pick
        )  # type: ignore[arg-type]
        assert res.success, (method, res.reason)
        assert res.path_length >= res.shortest_path_length - 1e-9, method
        assert res.rooms_visited[0] == start
        if method == "oracle":
            assert res.spl == 1.0
