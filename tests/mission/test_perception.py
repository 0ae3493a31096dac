"""The two perception models of the episode simulator."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission.perception import (
    Geometric,
    GeometricParams,
    GroundTruthObject,
    RevealOnEntry,
    detection_probability,
    effective_range,
    make_perception,
)


def obj(i: str, label: str, x: float, y: float, size: float = 0.3) -> GroundTruthObject:
    return GroundTruthObject(i, label, "r", (x, y, 0.5), (size, size, size))


def test_reveal_on_entry_sees_everything_in_the_room() -> None:
    objs = [obj("a", "coffee mug", 9.0, 9.0, 0.05), obj("b", "sofa", 0.0, 0.0, 2.0)]
    seen = RevealOnEntry().look(
        np.zeros(3), None, False, "coffee mug", objs, np.random.default_rng(0)
    )
    assert {s.object_id for s in seen} == {"a", "b"}
    assert not any(s.false_positive for s in seen)


def test_detection_falls_with_distance_and_grows_with_size() -> None:
    p = GeometricParams()
    assert detection_probability(p, 0.5, (0.1, 0.1, 0.1), in_view=False) == 1.0  # close range
    big = [detection_probability(p, d, (0.6, 0.6, 0.6), True) for d in (2, 3, 4, 5)]
    assert big == sorted(big, reverse=True) and big[0] > 0
    assert detection_probability(p, 4.0, (0.1, 0.1, 0.1), True) == 0.0  # small: only close up
    assert detection_probability(p, 2.0, (0.1, 0.1, 0.1), True) > 0.0
    assert detection_probability(p, 3.0, (0.6, 0.6, 0.6), False) == 0.0  # out of view
    assert detection_probability(p, 7.0, (2.0, 2.0, 2.0), True) == 0.0  # beyond sensor range
    assert effective_range(p, (0.1, 0.1, 0.1)) < effective_range(p, (0.5, 0.5, 0.5))


@given(st.floats(0, 20), st.floats(0.01, 3))
def test_detection_probability_is_a_probability(d: float, s: float) -> None:
    v = detection_probability(GeometricParams(), d, (s, s, s), True)
    assert 0.0 <= v <= 1.0


def test_field_of_view() -> None:
    model = Geometric(GeometricParams(p_max=1.0))
    ahead = obj("ahead", "printer", 3.0, 0.0, 1.0)
    behind = obj("behind", "printer", -3.0, 0.0, 1.0)
    rng = np.random.default_rng(1)
    hits = {"ahead": 0, "behind": 0}
    for _ in range(200):
        for s in model.look(
            np.zeros(3), np.array([1.0, 0.0, 0.0]), False, "printer", [ahead, behind], rng
        ):
            hits[s.object_id] += 1
    assert hits["behind"] == 0
    assert 0.3 * 200 < hits["ahead"] < 0.7 * 200  # p = 1 - 3/6 = 0.5


def test_search_sees_everything_within_search_range() -> None:
    model = Geometric()
    mug_behind = obj("m", "coffee mug", -1.8, 0.0, 0.09)
    rng = np.random.default_rng(0)
    seen = model.look(np.zeros(3), np.array([1.0, 0.0, 0.0]), True, "coffee mug", [mug_behind], rng)
    assert [s.object_id for s in seen] == ["m"]
    walking = model.look(
        np.zeros(3), np.array([1.0, 0.0, 0.0]), False, "coffee mug", [mug_behind], rng
    )
    assert walking == []


def test_false_positives_from_look_alikes() -> None:
    can = obj("can", "trash can", 0.5, 0.0, 0.5)
    rng = np.random.default_rng(0)
    noisy = Geometric(GeometricParams(false_positive_rate=1.0))
    [s] = noisy.look(np.zeros(3), None, False, "fire extinguisher", [can], rng)
    assert s.reported_label == "fire extinguisher" and s.false_positive
    clean = Geometric()
    [s] = clean.look(np.zeros(3), None, False, "fire extinguisher", [can], rng)
    assert s.reported_label == "trash can" and not s.false_positive
    # a class not confusable with the target is never misreported
    [s] = noisy.look(np.zeros(3), None, False, "laptop", [can], rng)
    assert not s.false_positive


def test_params_validated_and_factory() -> None:
    with pytest.raises(ValueError, match="sensor_range"):
        GeometricParams(sensor_range=0)
    with pytest.raises(ValueError, match="false_positive_rate"):
        GeometricParams(false_positive_rate=1.5)
    assert make_perception("reveal-on-entry").name == "reveal-on-entry"
    assert make_perception("geometric").name == "geometric"
    with pytest.raises(ValueError, match="unknown perception"):
        make_perception("x-ray")
