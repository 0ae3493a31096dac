"""Room belief: the naive-Bayes updates keep probabilities honest."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission.belief import (
    RoomBelief,
    miss_update,
    prior_belief,
    update_entered,
    update_searched,
    update_seen,
)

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
