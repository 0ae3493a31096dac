"""Target belief b_k: candidate instances of the target, each with existence and position.

The local controller's belief over the target object (paper, section IV.C, "b_k"): every
candidate is a possible instance of the target class seen by the detector, with

- existence as log-odds l = log P(exists) / P(not exists), fused frame by frame with the
  likelihood ratio of what the detector reported (a detection and its confidence score, or
  no detection while the candidate should have been visible);
- position as a Gaussian (mean, diagonal covariance) fused with a Kalman update whose
  measurement noise grows with range, as in the semantic observation model of Atanasov
  et al. (2016) that the camera simulates.

Belief sets of the paper: a candidate is in B^inspect (status "confirmed") when
P(exists) >= `confirm_p`, its position standard deviation is below `max_std_m` and it was
detected in at least `min_hits` frames; it is
"rejected" when P(exists) <= `reject_p`; otherwise it is in B^search ("candidate").
Membership follows the current belief: a confirmed candidate whose probability falls below
`confirm_p` (misses while the robot inspects it) is a candidate again, below `reject_p`
rejected; it is not confirmed for good (issue 16: a trash can confirmed from three far-away
confusions stayed "found" after its P fell to 0.12 at close range).

Per frame and candidate, with p_d the expected detection probability from the robot's pose,
p_tp / p_fa the ratio of true to false detections of the target class at a given
detectability, and p_fa' = p_fa p_d / p_detect_max the false-alarm rate at that range
(a look-alike is as hard to see far away as the real thing):

- detected with confidence s:  l += ln(p_tp / p_fa) + k (s - s0)
- missed although in view:     l += ln((1 - p_d) / (1 - p_fa'))

The k (s - s0) term is the log ratio of the score densities of true and false detections
(true detections score high, confusions low). Everything here is pure and immutable.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

from mission.planners import normalize_label
from mission.robot import Detection, Pose2D, wrap_angle
from mission.vocabulary import canonical

CandidateStatus = Literal["candidate", "confirmed", "rejected"]
Vec3 = tuple[float, float, float]


def logit(p: float) -> float:
    p = min(max(p, 1e-9), 1.0 - 1e-9)
    return math.log(p / (1.0 - p))


def sigmoid(x: float) -> float:
    if x >= 0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


@dataclass(frozen=True)
class SensorModel:
    """What the mission assumes about the robot's detector (expected detection probability
    and measurement noise); the defaults match `sim.camera.CameraParams`.

    p_detect(r) = p_detect_max / (1 + exp((r - range_half_m) / range_width_m)) inside the
    field of view and range, 0 outside; sigma(r) = sigma0_m + sigma_per_m * r.
    """

    fov_deg: float = 180.0
    min_range_m: float = 0.2
    max_range_m: float = 8.0
    p_detect_max: float = 0.95
    range_half_m: float = 5.0
    range_width_m: float = 1.0
    sigma0_m: float = 0.05
    sigma_per_m: float = 0.04
    camera_height: float = 0.5

    def range_of(self, pose: Pose2D, position: Sequence[float]) -> float:
        return math.hypot(position[0] - pose.x, position[1] - pose.y)

    def in_view(self, pose: Pose2D, position: Sequence[float]) -> bool:
        r = self.range_of(pose, position)
        if not (self.min_range_m <= r <= self.max_range_m):
            return False
        return abs(pose.bearing_to(position[0], position[1])) <= math.radians(self.fov_deg) / 2

    def p_detect(self, pose: Pose2D, position: Sequence[float]) -> float:
        """Expected detection probability of an object at `position` seen from `pose`."""
        if not self.in_view(pose, position):
            return 0.0
        r = self.range_of(pose, position)
        return self.p_detect_max / (1.0 + math.exp((r - self.range_half_m) / self.range_width_m))

    def sigma(self, r: float) -> float:
        return self.sigma0_m + self.sigma_per_m * r


@dataclass(frozen=True)
class BeliefParams:
    """Fusion and decision thresholds of the target belief.

    - `prior_p` 0.3: existence probability of a candidate before its first detection.
    - `p_true` 0.9, `p_false_alarm` 0.15: per-frame probability that a real instance /
      something else (a confusable class) is reported as the target at close range.
    - `score_gain` 8, `score_neutral` 0.6: the confidence term k (s - s0).
    - `gate_m` 1.0: a detection farther than max(gate, 3 sigma) from every candidate starts
      a new one; so does one more than `gate_m` above or below it (an object on another
      storey: floors are 2.8 m high by default, the camera's z noise is under 0.2 m).
    - `confirm_p` 0.9, `max_std_m` 0.3, `min_hits` 3: B^inspect (never on one frame);
      `reject_p` 0.1: rejected; a rejected
      candidate reopens when its probability climbs back above `reopen_p` 0.5.
    - `min_p_detect` 0.05: a frame with a lower expected detection probability is no
      evidence of absence.
    """

    prior_p: float = 0.3
    p_true: float = 0.9
    p_false_alarm: float = 0.15
    score_gain: float = 8.0
    score_neutral: float = 0.6
    gate_m: float = 1.0
    confirm_p: float = 0.9
    max_std_m: float = 0.3
    min_hits: int = 3
    reject_p: float = 0.1
    reopen_p: float = 0.5
    min_p_detect: float = 0.05
    max_log_odds: float = 12.0


@dataclass(frozen=True)
class Candidate:
    """One possible instance of the target: existence log-odds and a Gaussian position."""

    id: str
    label: str
    log_odds: float
    mean: Vec3
    var: Vec3
    status: CandidateStatus = "candidate"
    hits: int = 0
    misses: int = 0
    first_seen: float = 0.0
    last_seen: float = 0.0
    max_confidence: float = 0.0
    view_bearings: tuple[float, ...] = ()
    """World-frame directions (radians) from which it was detected, for viewpoint choice."""

    @property
    def p(self) -> float:
        return sigmoid(self.log_odds)

    @property
    def std(self) -> float:
        """Largest horizontal standard deviation of the position (m)."""
        return math.sqrt(max(self.var[0], self.var[1]))

    def to_dict(self) -> dict[str, object]:
        return {
            "id": self.id,
            "label": self.label,
            "p": self.p,
            "position": list(self.mean),
            "std": self.std,
            "status": self.status,
            "hits": self.hits,
            "misses": self.misses,
        }


PDetectFn = Callable[[Pose2D, Vec3], float]
"""Expected probability that the robot at a pose detects a candidate at a position."""


@dataclass(frozen=True)
class BeliefChange:
    """A candidate whose status changed (or that was created) in an update."""

    candidate: Candidate
    before: CandidateStatus | None


@dataclass(frozen=True)
class TargetBelief:
    """The belief over the target's candidate instances (immutable; `update` returns a new one)."""

    target: str
    candidates: tuple[Candidate, ...] = ()
    params: BeliefParams = field(default_factory=BeliefParams)
    next_id: int = 1
    sensor_max: float = 0.95
    """The sensor's best detection probability (`SensorModel.p_detect_max`)."""
    labels: frozenset[str] = frozenset()
    """Canonical keys (`mission.vocabulary.canonical`) of the detector labels that count as
    the target (`TargetResolution.match_keys`); empty: the target's own name only."""

    def get(self, cid: str) -> Candidate:
        for c in self.candidates:
            if c.id == cid:
                return c
        raise KeyError(cid)

    def by_status(self, status: CandidateStatus) -> list[Candidate]:
        return [c for c in self.candidates if c.status == status]

    def matches(self, label: str) -> bool:
        """Whether a detection's label is the target's class (by class, not by string)."""
        if self.labels:
            return canonical(label) in self.labels
        return normalize_label(label) == normalize_label(self.target)

    def _decide(self, c: Candidate) -> Candidate:
        p = self.params
        prob = c.p
        status = c.status
        if status == "confirmed":
            # B^inspect is a set of beliefs, not a latch (issue 16): a confirmed candidate
            # that the robot keeps missing up close leaves it, to B^search below
            # `confirm_p` and to rejected at `reject_p`, the thresholds that put it there.
            if prob <= p.reject_p:
                return replace(c, status="rejected")
            if prob < p.confirm_p:
                return replace(c, status="candidate")
            return c
        if status == "rejected":
            if prob >= p.reopen_p:
                status = "candidate"
            else:
                return c
        if prob >= p.confirm_p and c.std <= p.max_std_m and c.hits >= p.min_hits:
            status = "confirmed"
        elif prob <= p.reject_p:
            status = "rejected"
        return replace(c, status=status)

    def update(
        self,
        detections: Sequence[Detection],
        pose: Pose2D,
        p_detect: PDetectFn,
        sigma: Callable[[float], float],
    ) -> tuple[TargetBelief, list[BeliefChange]]:
        """Fuse one frame: detections of the target class from `pose`, and the misses.

        `p_detect(pose, position)` is the expected detection probability of each candidate
        (the caller returns 0 where it cannot see, e.g. another room); `sigma(range)` the
        measurement noise. Detections of other classes are ignored. Returns the new belief
        and the candidates that were created or changed status.
        """
        bp = self.params
        dets = [d for d in detections if self.matches(d.label)]
        cands = list(self.candidates)
        next_id = self.next_id
        changes: list[BeliefChange] = []
        hit: set[int] = set()
        hit_ratio = math.log(bp.p_true / bp.p_false_alarm)

        def miss_ratio(pd: float) -> float:
            p_fa = bp.p_false_alarm * pd / max(self.sensor_max, 1e-9)
            return math.log(1.0 - min(pd, 0.999)) - math.log(1.0 - min(p_fa, 0.999))

        # Greedy nearest association, one detection per candidate per frame.
        pairs: list[tuple[float, int, int]] = []
        for j, d in enumerate(dets):
            for i, c in enumerate(cands):
                dist = math.dist(d.position[:2], c.mean[:2])
                gate = max(bp.gate_m, 3.0 * math.sqrt(c.var[0] + c.var[1]))
                if dist <= gate and abs(d.position[2] - c.mean[2]) <= bp.gate_m:
                    pairs.append((dist, i, j))
        pairs.sort()
        used_d: set[int] = set()
        assigned: dict[int, int] = {}
        for _dist, i, j in pairs:
            if i in assigned or j in used_d:
                continue
            assigned[i] = j
            used_d.add(j)
        for i, j in assigned.items():
            c, d = cands[i], dets[j]
            dl = hit_ratio + bp.score_gain * (d.confidence - bp.score_neutral)
            s = sigma(d.range_m if d.range_m > 0 else math.dist(pose.xy, d.position[:2]))
            r_var = (s * s, s * s, (s / 2) ** 2)
            mean = tuple(
                m + v / (v + r) * (z - m)
                for m, v, r, z in zip(c.mean, c.var, r_var, d.position, strict=True)
            )
            var = tuple(v * r / (v + r) for v, r in zip(c.var, r_var, strict=True))
            bearing = math.atan2(pose.y - c.mean[1], pose.x - c.mean[0])
            nc = replace(
                c,
                log_odds=_clip(c.log_odds + dl, bp.max_log_odds),
                mean=(float(mean[0]), float(mean[1]), float(mean[2])),
                var=(float(var[0]), float(var[1]), float(var[2])),
                hits=c.hits + 1,
                last_seen=d.t,
                max_confidence=max(c.max_confidence, d.confidence),
                view_bearings=(*c.view_bearings, bearing)[-16:],
            )
            cands[i] = nc
            hit.add(i)
        for i, c in enumerate(cands):
            if i in hit:
                continue
            pd = p_detect(pose, c.mean)
            if pd < bp.min_p_detect:
                continue
            dl = miss_ratio(pd)
            cands[i] = replace(
                c, log_odds=_clip(c.log_odds + dl, bp.max_log_odds), misses=c.misses + 1
            )
        for j, d in enumerate(dets):
            if j in used_d:
                continue
            l0 = logit(bp.prior_p)
            dl = hit_ratio + bp.score_gain * (d.confidence - bp.score_neutral)
            s = sigma(d.range_m if d.range_m > 0 else math.dist(pose.xy, d.position[:2]))
            bearing = math.atan2(pose.y - d.position[1], pose.x - d.position[0])
            c = Candidate(
                id=f"cand-{next_id}",
                label=self.target,
                log_odds=_clip(l0 + dl, bp.max_log_odds),
                mean=(float(d.position[0]), float(d.position[1]), float(d.position[2])),
                var=(s * s, s * s, (s / 2) ** 2),
                hits=1,
                first_seen=d.t,
                last_seen=d.t,
                max_confidence=d.confidence,
                view_bearings=(bearing,),
            )
            next_id += 1
            cands.append(c)
            changes.append(BeliefChange(self._decide(c), None))
        created = {ch.candidate.id for ch in changes}
        for i, c in enumerate(cands):
            decided = self._decide(c)
            if decided.status != c.status and c.id not in created:
                changes.append(BeliefChange(decided, c.status))
            cands[i] = decided
        # Created candidates may have been decided at once; keep the change list consistent.
        changes = [
            BeliefChange(next(c for c in cands if c.id == ch.candidate.id), ch.before)
            for ch in changes
        ]
        return replace(self, candidates=tuple(cands), next_id=next_id), changes

    def reject(self, cid: str) -> TargetBelief:
        """Mark a candidate rejected (e.g. it stayed uncertain after every viewpoint)."""
        lo = logit(self.params.reject_p) - 0.1
        cands = tuple(
            replace(c, status="rejected", log_odds=min(c.log_odds, lo)) if c.id == cid else c
            for c in self.candidates
        )
        return replace(self, candidates=cands)

    def to_dict(self) -> dict[str, object]:
        return {"target": self.target, "candidates": [c.to_dict() for c in self.candidates]}


def _clip(x: float, bound: float) -> float:
    return max(-bound, min(bound, x))


def angular_novelty(bearing: float, seen: Sequence[float]) -> float:
    """Smallest angle (radians, 0..pi) between `bearing` and any of the seen bearings."""
    if not seen:
        return math.pi
    return min(abs(wrap_angle(bearing - b)) for b in seen)
