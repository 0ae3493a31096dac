"""SPL and Brier score on hand-made cases and their invariants."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission.metrics import brier_score, mean_spl, spl


def test_spl_hand_cases() -> None:
    assert spl(True, 10.0, 10.0) == 1.0
    assert spl(True, 10.0, 20.0) == 0.5
    assert spl(True, 10.0, 40.0) == 0.25
    assert spl(False, 10.0, 10.0) == 0.0
    # a path shorter than the reference (e.g. rounding) is capped at 1
    assert spl(True, 10.0, 8.0) == 1.0
    # already at the goal
    assert spl(True, 0.0, 0.0) == 1.0
    assert spl(True, 0.0, 3.0) == 0.0


def test_mean_spl_matches_paper_formula() -> None:
    runs = [(True, 4.0, 8.0), (True, 5.0, 5.0), (False, 3.0, 30.0)]
    assert mean_spl(runs) == pytest.approx((0.5 + 1.0 + 0.0) / 3)
    assert math.isnan(mean_spl([]))


@pytest.mark.parametrize("bad", [-1.0, math.inf, math.nan])
def test_spl_rejects_bad_lengths(bad: float) -> None:
    with pytest.raises(ValueError, match="path length"):
        spl(True, bad, 1.0)
    with pytest.raises(ValueError, match="path length"):
        spl(True, 1.0, bad)


@given(
    st.booleans(),
    st.floats(min_value=0, max_value=1e6),
    st.floats(min_value=0, max_value=1e6),
)
def test_spl_in_unit_interval(success: bool, l: float, p: float) -> None:  # noqa: E741
    v = spl(success, l, p)
    assert 0.0 <= v <= 1.0
    if not success:
        assert v == 0.0


@given(st.floats(min_value=0.1, max_value=1e4), st.floats(min_value=0.0, max_value=1e4))
def test_spl_decreases_with_detour(l: float, extra: float) -> None:  # noqa: E741
    assert spl(True, l, l + extra) <= spl(True, l, l) == 1.0


def test_brier_hand_cases() -> None:
    assert brier_score([1.0, 0.0], [1, 0]) == 0.0
    assert brier_score([0.0, 1.0], [1, 0]) == 1.0
    assert brier_score([0.5, 0.5, 0.5], [1, 0, 0]) == pytest.approx(0.25)
    assert brier_score([0.8, 0.1], [True, False]) == pytest.approx((0.04 + 0.01) / 2)


def test_brier_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="2 values"):
        brier_score([0.1, 0.2], [1])
    with pytest.raises(ValueError, match="at least one"):
        brier_score([], [])
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        brier_score([1.5], [1])
