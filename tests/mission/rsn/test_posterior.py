"""Naive-Bayes posterior per room: the invariants of section V.B (hypothesis)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.belief import RoomBelief
from mission.rsn.posterior import Evidence, apply_evidence, carry_over, posterior

ROOMS = ("a", "b", "c", "d")
prob = st.floats(min_value=0.0, max_value=1.0, allow_nan=False)
beliefs = st.builds(
    lambda p, v: RoomBelief("mug", ROOMS, tuple(p), tuple(v)),
    st.lists(prob, min_size=4, max_size=4),
    st.lists(prob, min_size=4, max_size=4),
)
evidence = st.builds(
    Evidence, st.sampled_from(ROOMS), st.sampled_from(["entered", "searched", "seen"]), prob
)


@settings(deadline=None)
@given(beliefs, st.lists(evidence, max_size=12))
def test_probabilities_stay_in_unit_interval(b: RoomBelief, ev: list[Evidence]) -> None:
    out = apply_evidence(b, ev)
    assert all(0.0 <= p <= 1.0 for p in out.p)


@settings(deadline=None)
@given(beliefs, st.lists(evidence.filter(lambda e: e.kind != "seen"), max_size=12))
def test_negative_evidence_never_raises(b: RoomBelief, ev: list[Evidence]) -> None:
    out = apply_evidence(b, ev)
    for before, after in zip(b.p, out.p, strict=True):
        assert after <= before + 1e-12


@settings(deadline=None)
@given(
    beliefs,
    st.lists(evidence.filter(lambda e: e.kind != "seen"), max_size=6),
    st.sampled_from(ROOMS),
)
def test_sighting_makes_room_certain(b: RoomBelief, ev: list[Evidence], room: str) -> None:
    out = apply_evidence(b, [*ev, Evidence(room, "seen")])
    assert out.prob(room) == 1.0


@settings(deadline=None)
@given(beliefs, st.sampled_from(ROOMS), prob)
def test_other_rooms_untouched(b: RoomBelief, room: str, d: float) -> None:
    out = apply_evidence(b, [Evidence(room, "searched", d)])
    for r in ROOMS:
        if r != room:
            assert out.prob(r) == b.prob(r)


def test_exact_bayes_value() -> None:
    b = RoomBelief("mug", ("k",), (0.5,), (0.2,))
    out = apply_evidence(b, [Evidence("k", "searched", 0.8)])
    # 0.5 * 0.2 / (0.5 * 0.2 + 0.5)
    assert out.prob("k") == pytest.approx(0.1 / 0.6)
    out = apply_evidence(b, [Evidence("k", "entered")])
    assert out.prob("k") == pytest.approx(0.4 / 0.9)


@settings(deadline=None)
@given(beliefs, st.dictionaries(st.sampled_from(ROOMS), prob), prob)
def test_carry_over_blends_stored_posterior(
    b: RoomBelief, stored: dict[str, float], w: float
) -> None:
    out = carry_over(b, stored, w)
    for r in ROOMS:
        expect = w * stored[r] + (1 - w) * b.prob(r) if r in stored else b.prob(r)
        assert out.prob(r) == pytest.approx(expect)


def test_carry_over_rejects_bad_weight() -> None:
    b = RoomBelief("mug", ("k",), (0.5,), (0.2,))
    with pytest.raises(ValueError, match="weight"):
        carry_over(b, {"k": 1.0}, 1.5)


def test_posterior_from_prior_fn() -> None:
    table = {"kitchen": (0.9, 0.3), "hall": (0.2, 0.6)}
    out = posterior(
        "mug",
        ("r1", "r2"),
        ("kitchen", "hall"),
        lambda obj, lbl: table[lbl],
        evidence=[Evidence("r1", "searched", 0.9)],
        stored={"r2": 0.05},
    )
    assert out.prob("r2") == pytest.approx(0.05)
    assert out.prob("r1") == pytest.approx(0.9 * 0.1 / (0.9 * 0.1 + 0.1))
