"""Room belief: the naive-Bayes updates keep probabilities honest."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.actions import Move, Search
from mission.belief import (
    RoomBelief,
    miss_update,
    prior_belief,
    update_entered,
    update_false_alarm,
    update_searched,
    update_seen,
)
from mission.planners import SearchState, advance_state

prob = st.floats(0.0, 1.0, allow_nan=False)
rooms = ("a", "b", "c")


def belief_strategy() -> st.SearchStrategy[RoomBelief]:
    return st.builds(
        lambda p, v: RoomBelief("mug", rooms, tuple(p), tuple(v)),
        st.lists(prob, min_size=3, max_size=3),
        st.lists(prob, min_size=3, max_size=3),
    )


def test_prior_from_table() -> None:
    table = {"kitchen": (0.8, 0.3), "office": (0.4, 0.2)}
    b = prior_belief("mug", ["k", "o"], ["kitchen", "office"], lambda o, r: table[r])
    assert b.as_dict() == {"k": 0.8, "o": 0.4}
    assert b.visible("o") == 0.2


def test_prior_clips_out_of_range() -> None:
    b = prior_belief("mug", ["k"], ["kitchen"], lambda o, r: (1.3, -0.2))
    assert b.p == (1.0,) and b.p_visible == (0.0,)


def test_bayes_rule_by_hand() -> None:
    # p = 0.5, d = 0.8: p' = 0.5*0.2 / (0.5*0.2 + 0.5) = 1/6
    assert miss_update(0.5, 0.8) == pytest.approx(1 / 6)
    assert miss_update(0.5, 1.0) == 0.0
    assert miss_update(1.0, 0.5) == 1.0


def test_unknown_room_raises() -> None:
    b = RoomBelief("mug", rooms, (0.1, 0.2, 0.3), (0.5, 0.5, 0.5))
    with pytest.raises(KeyError, match="zzz"):
        update_seen(b, "zzz")


@given(belief_strategy(), st.sampled_from(rooms), prob)
def test_negative_evidence_never_raises(b: RoomBelief, room: str, d: float) -> None:
    for after in (update_entered(b, room), update_searched(b, room, d)):
        for r in rooms:
            assert 0.0 <= after.prob(r) <= 1.0
            assert after.prob(r) <= b.prob(r) + 1e-12
            if r != room:
                assert after.prob(r) == b.prob(r)


@given(belief_strategy(), st.sampled_from(rooms))
def test_sighting_makes_the_room_certain(b: RoomBelief, room: str) -> None:
    after = update_seen(b, room)
    assert after.prob(room) == 1.0
    assert all(after.prob(r) == b.prob(r) for r in rooms if r != room)


@given(prob, prob, prob)
def test_better_detector_more_informative_miss(p: float, d1: float, d2: float) -> None:
    lo, hi = sorted((d1, d2))
    assert miss_update(p, hi) <= miss_update(p, lo) + 1e-12


@st.composite
def _mission(draw: st.DrawFn) -> tuple[RoomBelief, list[tuple[str, int, float]], float]:
    n = draw(st.integers(2, 6))
    names = tuple(f"r{i}" for i in range(n))
    prior = draw(st.lists(st.floats(1e-6, 1.0), min_size=n, max_size=n))
    vis = draw(st.lists(st.floats(0.0, 0.999), min_size=n, max_size=n))
    ops = draw(
        st.lists(
            st.tuples(
                st.sampled_from(["move", "search", "reject"]),
                st.integers(0, n - 1),
                st.floats(0.0, 0.999),
            ),
            max_size=40,
        )
    )
    p_detect = draw(st.floats(0.0, 0.999))
    return RoomBelief("mug", names, tuple(prior), tuple(vis)), ops, p_detect


@settings(deadline=None)
@given(_mission())
def test_any_mission_without_a_sighting_is_naive_bayes(case) -> None:
    """After any sequence of moves, searches and rejected look-alikes without a sighting
    (through `advance_state`, as the executor and the episode simulator learn), every room
    is exactly the naive-Bayes posterior of its own looks: odds = prior odds x prod(1 - d)
    over one entry look (p_visible, first entry only; the start room is not entered),
    every search (p_detect) and every rejection (its d). So a room nobody looked at keeps
    its prior, no room is raised by a miss, and none reaches 0 while its prior and every d
    are below 1: a belief that "collapses" below the planners' floor does so because the
    looks say so, not through the update (the collapse is the planners' clip; see
    tests/mission/test_executor.py::test_a_collapsed_belief_is_covered_room_by_room)."""
    b0, ops, p_detect = case
    state = SearchState(room=b0.rooms[0], belief=b0)
    factor = {r: 1.0 for r in b0.rooms}
    entered = {b0.rooms[0]}
    for kind, i, d in ops:
        room = b0.rooms[i]
        walked = [room] if room != state.room else []
        for r in walked:
            if r not in entered:
                factor[r] *= 1.0 - b0.visible(r)
                entered.add(r)
        if kind == "reject":
            state = advance_state(state, Move(room), walked, p_detect)
            b = update_false_alarm(state.belief, room, d)
            state = SearchState(state.room, b, state.visited, state.searched)
            factor[room] *= 1.0 - d
        elif kind == "search":
            state = advance_state(state, Search(room), walked, p_detect)
            factor[room] *= 1.0 - p_detect
        else:
            state = advance_state(state, Move(room), walked, p_detect)
    for r in b0.rooms:
        p, q = state.belief.prob(r), b0.prob(r)
        assert 0.0 <= p <= q + 1e-12
        if factor[r] == 1.0:
            assert p == q  # never looked at: the prior, whatever it is
            continue
        expect = 1.0 if q == 1.0 else q * factor[r] / (q * factor[r] + (1.0 - q))
        assert p == pytest.approx(expect, rel=1e-9, abs=1e-300)
        assert p > 0.0
