"""Naive-Bayes posterior per room (section V.B), on top of `mission.belief`.

The root of the model is the prior P(y_G in room) (from the MLP, or the posterior an
earlier deployment left); the evidence per room is binary "seen / not seen" with the
detection probability of the look that produced it. Rooms are independent, so exact
inference is one Bayes rule per room: `mission.belief.miss_update` for a miss and
certainty for a sighting. This module adds the evidence record and the carry-over of a
stored posterior into the next deployment's prior; the update rules are `mission.belief`'s.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from mission.belief import (
    PriorFn,
    RoomBelief,
    prior_belief,
    update_entered,
    update_searched,
    update_seen,
)

EvidenceKind = Literal["entered", "searched", "seen"]


@dataclass(frozen=True)
class Evidence:
    """One observation of one room: entered without a sighting, searched without, or seen."""

    room: str
    kind: EvidenceKind
    p_detect: float = 0.9


def apply_evidence(belief: RoomBelief, evidence: Iterable[Evidence]) -> RoomBelief:
    """Exact naive-Bayes posterior after the evidence, in order."""
    b = belief
    for e in evidence:
        if e.kind == "entered":
            b = update_entered(b, e.room)
        elif e.kind == "searched":
            b = update_searched(b, e.room, e.p_detect)
        elif e.kind == "seen":
            b = update_seen(b, e.room)
        else:  # pragma: no cover - Literal guards this
            raise ValueError(f"unknown evidence kind {e.kind!r}")
    return b


def carry_over(
    rsn_prior: RoomBelief, stored: Mapping[str, float], weight: float = 1.0
) -> RoomBelief:
    """Next deployment's prior: the stored posterior where a room has one, else the RSN's.

    `weight` in [0, 1] blends the two (1 = trust the stored posterior fully, the paper's
    P(y_G)_{k+1} = P(y_G | z_{k+1})_k); rooms without a stored value keep the RSN prior.
    """
    if not 0.0 <= weight <= 1.0:
        raise ValueError(f"weight must lie in [0, 1], got {weight!r}")
    b = rsn_prior
    for room, p_old in stored.items():
        if room in b.rooms:
            b = b.with_p(room, weight * float(p_old) + (1.0 - weight) * b.prob(room))
    return b


def posterior(
    target: str,
    rooms: Sequence[str],
    labels: Sequence[str],
    prior_fn: PriorFn,
    evidence: Iterable[Evidence] = (),
    stored: Mapping[str, float] | None = None,
) -> RoomBelief:
    """Prior from `prior_fn` (the RSN), optionally the stored posterior, then the evidence."""
    b = prior_belief(target, rooms, labels, prior_fn)
    if stored:
        b = carry_over(b, stored)
    return apply_evidence(b, evidence)
