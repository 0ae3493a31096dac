"""Site memory: next mission's prior from stored posterior and object nodes, step evidence,
JSON export/import."""

from __future__ import annotations

import json
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.actions import Move, Search
from mission.belief import RoomBelief, prior_belief
from mission.planners import SearchState, advance_state
from mission.rsn.posterior import Evidence, apply_evidence
from mission.site import SiteError
from storage.memory import (
    MEMORY_SCHEMA,
    MemoryParams,
    export_memory,
    import_memory,
    next_prior,
    step_evidence,
)
from storage.repo import ConflictError, ObjectSighting, StepRecord, Store
from tests.support import running_mission

ROOMS = ("r-kitchen", "r-hall", "r-office")
LABELS = ("kitchen", "Corridor 2.01", "office")
TABLE = {"kitchen": (0.7, 0.3), "corridor 2.01": (0.1, 0.3), "office": (0.3, 0.3)}


def table_prior(_obj: str, label: str) -> tuple[float, float]:
    return TABLE[label.lower()]


def _prior(store: Store, site_id: int, target: str = "coffee mug") -> RoomBelief:
    return next_prior(store, site_id, target, ROOMS, LABELS, table_prior)


def test_a_fresh_site_starts_from_the_rsn_prior(store: Store, three_room_json: dict) -> None:
    site = store.create_site("hq", three_room_json)
    b = _prior(store, site.id)
    assert b == prior_belief("coffee mug", ROOMS, LABELS, table_prior)


def test_a_failed_search_lowers_and_a_sighting_raises_the_next_prior(
    store: Store, three_room_json: dict
) -> None:
    site = store.create_site("hq", three_room_json)
    rsn = prior_belief("coffee mug", ROOMS, LABELS, table_prior)
    mid = running_mission(store, site.id)
    s0 = SearchState(room="r-kitchen", belief=rsn)
    # Step 0: search the kitchen, nothing there.
    s1 = advance_state(s0, Search("r-kitchen"), [], 0.9)
    ev0 = step_evidence(s0, s1, Search("r-kitchen"), 0.9, rsn)
    store.record_step(mid, StepRecord(step=0, evidence=ev0))
    # Step 1: walk through the hall into the office and see the mug there.
    s2 = advance_state(s1, Move("r-office"), ["r-hall", "r-office"], 0.9, seen_in="r-office")
    ev1 = step_evidence(s1, s2, Move("r-office"), 0.9, rsn, seen_in="r-office")
    assert [(e.room_id, e.kind) for e in ev1] == [("r-hall", "entered"), ("r-office", "seen")]
    store.record_step(
        mid,
        StepRecord(
            step=1,
            evidence=ev1,
            objects=[ObjectSighting("mug-1", "coffee mug", "r-office", (12, 3, 0.8), 0.95)],
        ),
    )
    nxt = _prior(store, site.id)
    assert nxt.prob("r-kitchen") == pytest.approx(s1.belief.prob("r-kitchen"))
    assert nxt.prob("r-kitchen") < rsn.prob("r-kitchen")
    assert nxt.prob("r-hall") < rsn.prob("r-hall")
    assert nxt.prob("r-office") > 0.9 > rsn.prob("r-office")
    # weight 0: memory off, the RSN prior comes back for the stored rooms.
    off = next_prior(
        store, site.id, "coffee mug", ROOMS, LABELS, table_prior, MemoryParams(weight=0.0)
    )
    assert off.prob("r-kitchen") == rsn.prob("r-kitchen")


def test_an_object_seen_on_another_mission_is_remembered_until_newer_evidence(
    store: Store, three_room_json: dict
) -> None:
    site = store.create_site("hq", three_room_json)
    mid = running_mission(store, site.id, target="fire extinguisher")
    store.record_step(
        mid,
        StepRecord(
            step=0, objects=[ObjectSighting("mug-9", "Coffee Mug", "r-hall", (8, 2, 1), 0.8)]
        ),
    )
    b = _prior(store, site.id)
    assert b.prob("r-hall") == pytest.approx(0.98 * 0.8)
    assert b.prob("r-kitchen") == 0.7
    # A later mug mission searches the hall without finding it: that newer evidence wins.
    rsn = prior_belief("coffee mug", ROOMS, LABELS, table_prior)
    mid2 = running_mission(store, site.id)
    s0 = SearchState(room="r-hall", belief=b)
    s1 = advance_state(s0, Search("r-hall"), [], 0.9)
    store.record_step(
        mid2, StepRecord(step=0, evidence=step_evidence(s0, s1, Search("r-hall"), 0.9, rsn))
    )
    assert _prior(store, site.id).prob("r-hall") < 0.1


def test_the_planner_goes_to_the_remembered_room_first(store: Store, three_room_json: dict) -> None:
    from mission.planners import PLANNERS, PlannerContext, PlanningProblem
    from mission.scene_graph import SceneGraph
    from mission.site import site_from_dict

    graph = SceneGraph.from_site(site_from_dict(three_room_json))
    problem = PlanningProblem.from_graph(graph, "coffee mug")
    planner = PLANNERS["seek"](PlannerContext(seed=0))
    site = store.create_site("hq", three_room_json)
    start = SearchState(room="r-hall", belief=_prior(store, site.id), node=graph.anchor("r-hall"))
    assert planner.plan(problem, start).action.room != "r-office"
    mid = running_mission(store, site.id, target="sink")
    store.record_step(
        mid,
        StepRecord(
            step=0, objects=[ObjectSighting("mug-2", "coffee mug", "r-office", (12, 3, 1), 1.0)]
        ),
    )
    remembered = SearchState(
        room="r-hall", belief=_prior(store, site.id), node=graph.anchor("r-hall")
    )
    assert planner.plan(problem, remembered).action.room == "r-office"


@settings(max_examples=60, deadline=None)
@given(
    entered=st.lists(st.sampled_from(ROOMS), max_size=4),
    search=st.booleans(),
    seen=st.sampled_from((None, *ROOMS)),
    visited=st.sets(st.sampled_from(ROOMS), max_size=2),
)
def test_step_evidence_reproduces_advance_state(
    entered: list[str], search: bool, seen: str | None, visited: set[str]
) -> None:
    rsn = prior_belief("coffee mug", ROOMS, LABELS, table_prior)
    before = SearchState(room="r-hall", belief=rsn, visited=frozenset(visited))
    final = entered[-1] if entered else "r-hall"
    action = Search(final) if search else Move(final)
    after = advance_state(before, action, entered, 0.8, seen_in=seen)
    evidence = step_evidence(before, after, action, 0.8, rsn, seen_in=seen)
    replay = apply_evidence(
        before.belief, [Evidence(e.room_id, e.kind, e.p_detect or 0.0) for e in evidence]
    )
    assert replay.p == pytest.approx(after.belief.p)


def _remember_something(store: Store, site_id: int) -> None:
    rsn = prior_belief("coffee mug", ROOMS, LABELS, table_prior)
    mid = running_mission(store, site_id)
    s0 = SearchState(room="r-kitchen", belief=rsn)
    s1 = advance_state(s0, Search("r-kitchen"), [], 0.9)
    store.record_step(
        mid,
        StepRecord(
            step=0,
            evidence=step_evidence(s0, s1, Search("r-kitchen"), 0.9, rsn),
            objects=[
                ObjectSighting("fe-1", "fire extinguisher", "r-kitchen", (5.6, 0.3, 0.4), 0.9)
            ],
        ),
    )


def test_export_import_round_trip(
    store: Store, three_room_json: dict, three_room_site: Any, tmp_path: Any
) -> None:
    from mission.scene_graph import SceneGraph

    dsg = SceneGraph.from_site(three_room_site).to_dict()
    site = store.create_site("hq", three_room_json, dsg=dsg)
    store.add_revision(site.id, {**three_room_json, "name": "renovated"})
    _remember_something(store, site.id)
    doc = export_memory(store, site.id)
    assert doc["schema"] == MEMORY_SCHEMA and len(doc["revisions"]) == 2
    assert doc["revisions"][0]["dsg"]["nodes"] and doc["revisions"][1]["dsg"] is None
    text = json.dumps(doc)  # JSON-safe

    summary = import_memory(store, json.loads(text), name="hq-copy")
    assert summary.created and summary.revisions_added == 2
    assert summary.posterior_rows == 1 and summary.objects == 1
    copy = store.get_site(summary.site_id)
    assert copy is not None and copy.current_revision == 2
    assert _prior(store, copy.id) == _prior(store, site.id)
    assert [o.object_id for o in store.list_objects(copy.id)] == ["fe-1"]
    again = export_memory(store, copy.id)
    for key in ("revisions", "posterior", "objects"):
        assert again[key] == doc[key]

    with pytest.raises(ConflictError, match="hq-copy"):
        import_memory(store, doc, name="hq-copy")


def test_import_replace_keeps_missions_and_swaps_memory(
    store: Store, three_room_json: dict
) -> None:
    site = store.create_site("hq", three_room_json)
    _remember_something(store, site.id)
    doc = export_memory(store, site.id)
    other = store.create_site("robot-b", three_room_json)
    mid = running_mission(store, other.id)
    summary = import_memory(store, doc, name="robot-b", replace=True)
    assert not summary.created and summary.revisions_added == 0
    assert store.get_mission(mid) is not None
    assert store.get_posterior(other.id, "coffee mug")["r-kitchen"].n_searched == 1
    changed = json.loads(json.dumps(doc))
    changed["revisions"][-1]["site_json"]["name"] = "changed plan"
    assert import_memory(store, changed, name="robot-b", replace=True).revisions_added == 1
    assert store.get_site(other.id).current_revision == 2  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d.update(schema="seek.site/v1"), "not a seek.memory/v1"),
        (lambda d: d["posterior"][0].update(p=1.5), "posterior.0.p"),
        (lambda d: d["posterior"][0].update(room_id="r-attic"), "r-attic"),
        (lambda d: d["objects"][0].update(revision=7), "no revision 7"),
        (lambda d: d["revisions"][0].update(number=3), "numbered"),
        (lambda d: d.update(posterior=d["posterior"] * 2), "duplicate"),
        (lambda d: d.pop("revisions"), "revisions"),
    ],
)
def test_bad_memory_documents_are_refused_whole(
    store: Store, three_room_json: dict, mutate: Any, match: str
) -> None:
    site = store.create_site("hq", three_room_json)
    _remember_something(store, site.id)
    doc = export_memory(store, site.id)
    mutate(doc)
    with pytest.raises(ValueError, match=match):
        import_memory(store, doc, name="new")
    assert store.get_site_by_name("new") is None


def test_bad_site_file_inside_a_memory_document(store: Store, three_room_json: dict) -> None:
    site = store.create_site("hq", three_room_json)
    doc = export_memory(store, site.id)
    doc["revisions"][0]["site_json"]["connections"] = [{"rooms": ["r-kitchen", "r-void"]}]
    with pytest.raises(SiteError, match="r-void"):
        import_memory(store, doc, name="new")
    assert [s.name for s in store.list_sites()] == ["hq"]


def test_remembered_graph_has_the_observed_objects(store: Store, three_room_json: dict) -> None:
    from storage.memory import remembered_graph

    site = store.create_site("hq", three_room_json)
    _remember_something(store, site.id)
    g = remembered_graph(store, site.id)
    assert g.objects() == ["obj:fe-1"]
    attrs = g.graph.nodes["obj:fe-1"]
    assert attrs["label"] == "fire extinguisher" and attrs["confidence"] == 0.9
    assert attrs["room"] == "r-kitchen" and attrs["times_seen"] == 1
    assert g.room_of_node("obj:fe-1") == "r-kitchen"
