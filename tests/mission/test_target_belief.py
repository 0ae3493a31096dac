"""TargetBelief: log-odds existence and Gaussian position per candidate."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.robot import Detection, Pose2D
from mission.target_belief import BeliefParams, SensorModel, TargetBelief, angular_novelty

SENSOR = SensorModel()
POSE = Pose2D(0.0, 0.0, 0.0)


def _det(x: float, y: float, conf: float, label: str = "fire extinguisher") -> Detection:
    return Detection(label, conf, (x, y, 0.4), range_m=math.hypot(x, y))


def _frame(b: TargetBelief, dets: list[Detection], pose: Pose2D = POSE) -> TargetBelief:
    nb, _ = b.update(dets, pose, SENSOR.p_detect, SENSOR.sigma)
    return nb


def test_first_detection_creates_a_candidate() -> None:
    b = TargetBelief("Fire Extinguisher")
    nb, changes = b.update([_det(2.0, 0.5, 0.8)], POSE, SENSOR.p_detect, SENSOR.sigma)
    assert len(nb.candidates) == 1
    c = nb.candidates[0]
    assert c.status == "candidate" and changes[0].before is None
    assert c.p > BeliefParams().prior_p  # a confident detection raises existence
    assert c.mean[:2] == (2.0, 0.5)
    assert b.candidates == ()  # immutable


def test_other_classes_are_ignored() -> None:
    b = _frame(TargetBelief("fire extinguisher"), [_det(2.0, 0.0, 0.9, label="trash can")])
    assert b.candidates == ()


def test_repeated_confident_detections_confirm() -> None:
    b = TargetBelief("fire extinguisher")
    rng = np.random.default_rng(0)
    for _ in range(6):
        b = _frame(b, [_det(2.0 + rng.normal(0, 0.1), 0.5 + rng.normal(0, 0.1), 0.85)])
    assert len(b.candidates) == 1
    c = b.candidates[0]
    assert c.status == "confirmed"
    assert c.p > 0.9 and c.std < 0.3
    assert abs(c.mean[0] - 2.0) < 0.2


def test_misses_in_view_reject_a_weak_candidate() -> None:
    b = _frame(TargetBelief("fire extinguisher"), [_det(2.0, 0.0, 0.45)])
    for _ in range(4):
        b = _frame(b, [])  # in view at 2 m, not detected
    assert b.candidates[0].status == "rejected"


def test_a_confirmed_candidate_missed_up_close_leaves_b_inspect() -> None:
    """Issue 16: confirmation is no latch. Three detections 6 m away confirm a candidate;
    misses at 0.8 m (p_d 0.93) take it back to B^search, then to rejected, each change
    reported."""
    far = Pose2D(-4.0, 0.0, 0.0)  # the candidate at (2, 0) is 6 m ahead
    b = TargetBelief("fire extinguisher")
    for _ in range(3):
        b = _frame(b, [_det(2.0, 0.0, 0.85)], far)
    assert b.candidates[0].status == "confirmed"
    near = Pose2D(1.2, 0.0, 0.0)
    seen: list[tuple[str | None, str]] = []
    for _ in range(10):
        if b.candidates[0].status == "rejected":
            break
        b, changes = b.update([], near, SENSOR.p_detect, SENSOR.sigma)
        seen += [(ch.before, ch.candidate.status) for ch in changes]
    c = b.candidates[0]
    assert c.status == "rejected" and c.p <= BeliefParams().reject_p
    assert seen[0] == ("confirmed", "candidate")
    assert seen[-1][1] == "rejected"


def test_a_confirmed_candidate_seen_again_stays_confirmed() -> None:
    far = Pose2D(-4.0, 0.0, 0.0)
    b = TargetBelief("fire extinguisher")
    for _ in range(3):
        b = _frame(b, [_det(2.0, 0.0, 0.85)], far)
    near = Pose2D(1.2, 0.0, 0.0)
    for _ in range(4):
        b = _frame(b, [Detection("fire extinguisher", 0.9, (2.0, 0.0, 0.4), range_m=0.8)], near)
    assert b.candidates[0].status == "confirmed" and b.candidates[0].p > 0.99


def test_no_negative_evidence_out_of_view() -> None:
    b = _frame(TargetBelief("fire extinguisher"), [_det(2.0, 0.0, 0.7)])
    p0 = b.candidates[0].p
    behind = Pose2D(0.0, 0.0, math.pi)  # facing away, 180 deg FOV
    for _ in range(5):
        b = _frame(b, [], behind)
    assert b.candidates[0].p == p0


def test_distant_detections_start_separate_candidates() -> None:
    b = _frame(TargetBelief("fire extinguisher"), [_det(2.0, 0.0, 0.7), _det(2.0, 4.0, 0.7)])
    assert [c.id for c in b.candidates] == ["cand-1", "cand-2"]
    b = _frame(b, [_det(2.1, 0.1, 0.7)])
    assert b.get("cand-1").hits == 2 and b.get("cand-2").hits == 1


def test_rejected_candidate_reopens_on_strong_evidence() -> None:
    b = _frame(TargetBelief("fire extinguisher"), [_det(2.0, 0.0, 0.7)])
    b = b.reject("cand-1")
    assert b.get("cand-1").status == "rejected"
    for _ in range(3):
        b = _frame(b, [_det(2.0, 0.0, 0.95)])
    assert b.get("cand-1").status in ("candidate", "confirmed")


@settings(max_examples=80, deadline=None)
@given(
    conf=st.floats(0.01, 0.99),
    x=st.floats(0.5, 7.0),
    y=st.floats(-3.0, 3.0),
    n=st.integers(1, 6),
)
def test_variance_shrinks_and_probability_stays_valid(
    conf: float, x: float, y: float, n: int
) -> None:
    b = TargetBelief("fire extinguisher")
    prev_var = math.inf
    for _ in range(n):
        b = _frame(b, [_det(x, y, conf)])
        c = b.candidates[0]
        assert 0.0 < c.p < 1.0
        assert c.var[0] <= prev_var + 1e-12
        prev_var = c.var[0]


@settings(max_examples=50, deadline=None)
@given(c1=st.floats(0.05, 0.95), c2=st.floats(0.05, 0.95))
def test_higher_confidence_gives_higher_existence(c1: float, c2: float) -> None:
    lo, hi = sorted((c1, c2))
    b_lo = _frame(TargetBelief("x"), [_det(2.0, 0.0, lo, "x")])
    b_hi = _frame(TargetBelief("x"), [_det(2.0, 0.0, hi, "x")])
    assert b_lo.candidates[0].p <= b_hi.candidates[0].p


def test_sensor_model_falls_with_range_and_respects_fov() -> None:
    assert SENSOR.p_detect(POSE, (1.0, 0.0, 0.0)) > SENSOR.p_detect(POSE, (6.0, 0.0, 0.0)) > 0
    assert SENSOR.p_detect(POSE, (-2.0, 0.0, 0.0)) == 0.0
    assert SENSOR.p_detect(POSE, (9.0, 0.0, 0.0)) == 0.0


def test_angular_novelty() -> None:
    assert angular_novelty(0.0, []) == math.pi
    assert math.isclose(angular_novelty(0.0, [math.pi / 2, -0.1]), 0.1)
