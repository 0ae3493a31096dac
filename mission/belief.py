"""Room belief: P(y_G in room) for every room, and its naive-Bayes updates (paper, V.B).

Each room is an independent Bernoulli variable "this room holds at least one instance of
the target class" (the paper's naive-Bayes assumption of conditional independence of
observations per room). The prior for each room comes from an injected `PriorFn`
`(object label, room label) -> (p_room, p_visible)`: the RSN in production, a table in
tests and benchmarks. Evidence is a binary "seen / not seen" per room:

- entering a room without seeing the target: detection probability `p_visible` (the
  RSN's probability of seeing the object without a careful search);
- searching a room without seeing it: detection probability `p_detect`;
- seeing it: the room becomes certain (p = 1).

For a miss with detection probability d, Bayes' rule gives
    p' = p (1 - d) / (p (1 - d) + (1 - p)),
which never exceeds p; the other rooms are untouched (independence). Everything is pure.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

PriorFn = Callable[[str, str], tuple[float, float]]


def _clip01(x: float) -> float:
    if not math.isfinite(x):
        raise ValueError(f"probability must be finite, got {x!r}")
    return min(1.0, max(0.0, float(x)))


@dataclass(frozen=True)
class RoomBelief:
    """P(y_G in room) and P(seen on entry | in room) for each room, in room order."""

    target: str
    rooms: tuple[str, ...]
    p: tuple[float, ...]
    p_visible: tuple[float, ...]

    def __post_init__(self) -> None:
        if not (len(self.rooms) == len(self.p) == len(self.p_visible)):
            raise ValueError("rooms, p and p_visible must have the same length")
        for x in (*self.p, *self.p_visible):
            if not (0.0 <= x <= 1.0):
                raise ValueError(f"probabilities must lie in [0, 1], got {x!r}")

    def index(self, room: str) -> int:
        try:
            return self.rooms.index(room)
        except ValueError:
            raise KeyError(f"unknown room {room!r}") from None

    def prob(self, room: str) -> float:
        return self.p[self.index(room)]

    def visible(self, room: str) -> float:
        return self.p_visible[self.index(room)]

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.rooms, self.p, strict=True))

    def with_p(self, room: str, value: float) -> RoomBelief:
        i = self.index(room)
        p = list(self.p)
        p[i] = _clip01(value)
        return replace(self, p=tuple(p))


def prior_belief(
    target: str, rooms: Sequence[str], labels: Sequence[str], prior_fn: PriorFn
) -> RoomBelief:
    """The prior belief of every room from its label (RSN or a table)."""
    if len(rooms) != len(labels):
        raise ValueError("rooms and labels must have the same length")
    ps, vs = [], []
    for label in labels:
        p, v = prior_fn(target, label)
        ps.append(_clip01(p))
        vs.append(_clip01(v))
    return RoomBelief(target, tuple(rooms), tuple(ps), tuple(vs))


def miss_update(p: float, d: float) -> float:
    """Posterior that a room holds the target after a look with detection prob d missed it."""
    p, d = _clip01(p), _clip01(d)
    num = p * (1.0 - d)
    den = num + (1.0 - p)
    return 0.0 if den <= 0.0 else num / den


def update_entered(b: RoomBelief, room: str) -> RoomBelief:
    """The robot entered (or passed through) `room` and did not see the target."""
    return b.with_p(room, miss_update(b.prob(room), b.visible(room)))


def update_searched(b: RoomBelief, room: str, p_detect: float) -> RoomBelief:
    """The robot searched `room` carefully (detection probability p_detect) without a sighting."""
    return b.with_p(room, miss_update(b.prob(room), p_detect))


def update_seen(b: RoomBelief, room: str) -> RoomBelief:
    """The robot saw (and confirmed) the target in `room`: that room is certain."""
    return b.with_p(room, 1.0)


def update_false_alarm(b: RoomBelief, room: str, p_detect: float) -> RoomBelief:
    """A candidate in `room` was rejected after a closer look: a miss at p_detect."""
    return update_searched(b, room, p_detect)
