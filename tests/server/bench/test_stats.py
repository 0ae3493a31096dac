"""Bootstrap intervals and paired differences behave as a reviewer expects."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from server.bench.stats import by_episode, mean_ci, paired


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=2, max_size=40))
def test_interval_contains_the_mean_and_lies_in_the_range(xs: list[float]) -> None:
    ci = mean_ci(xs, n_boot=300)
    assert ci.lo <= ci.mean <= ci.hi
    assert min(xs) - 1e-12 <= ci.lo and ci.hi <= max(xs) + 1e-12


def test_interval_shrinks_with_more_data_and_covers_the_truth() -> None:
    rng = np.random.default_rng(1)
    small = mean_ci(rng.normal(0.5, 0.2, 20).tolist())
    large = mean_ci(rng.normal(0.5, 0.2, 2000).tolist())
    assert (large.hi - large.lo) < (small.hi - small.lo) / 5
    assert large.lo < 0.5 < large.hi
    # seeded: the same report regenerates identically
    assert mean_ci([0.1, 0.5, 0.9], seed=3) == mean_ci([0.1, 0.5, 0.9], seed=3)


def _rows(method: str, values: list[float], seed: int = 0) -> list[dict[str, object]]:
    return [{"method": method, "id": f"e{i}", "seed": seed, "spl": v} for i, v in enumerate(values)]


def test_paired_difference_sees_a_shift_the_spread_hides() -> None:
    rng = np.random.default_rng(0)
    hard = rng.uniform(0, 1, 60)  # episode difficulty dominates the spread
    a = (hard * 0.9 + 0.05).tolist()
    b = (hard * 0.9).tolist()
    t = by_episode(_rows("a", a) + _rows("b", b))
    pr = paired(t, "a", "b")
    assert pr is not None
    assert pr.diff.mean == pytest.approx(0.05)
    assert pr.verdict == "ahead" and pr.wins == 60 and pr.losses == 0
    assert paired(t, "b", "a").verdict == "behind"  # type: ignore[union-attr]
    # unpaired, the two means' intervals overlap: pairing is what resolves the difference
    ca, cb = mean_ci(a), mean_ci(b)
    assert ca.lo < cb.hi


def test_paired_uses_only_shared_episodes_and_keys_by_seed() -> None:
    rows = _rows("a", [1.0, 0.0], seed=0) + _rows("a", [0.5], seed=1) + _rows("b", [0.0], seed=1)
    t = by_episode(rows)
    pr = paired(t, "a", "b")
    assert pr is not None and pr.diff.n == 1 and pr.diff.mean == pytest.approx(0.5)
    tie = paired(by_episode(_rows("a", [0.3, 0.4]) + _rows("b", [0.3, 0.4])), "a", "b")
    assert tie is not None and tie.verdict == "level" and tie.ties == 2
    assert paired(t, "a", "nobody") is None


def test_a_positive_mean_with_an_interval_spanning_zero_is_level() -> None:
    """The verdict follows the interval, not the sign of the mean."""
    rng = np.random.default_rng(7)
    noise = rng.normal(0.0, 0.3, 40)
    a = (0.5 + noise).tolist()
    b = (0.5 + noise - rng.normal(0.02, 0.3, 40)).tolist()
    pr = paired(by_episode(_rows("a", a) + _rows("b", b)), "a", "b")
    assert pr is not None and pr.diff.lo < 0 < pr.diff.hi
    assert pr.verdict == "level"
