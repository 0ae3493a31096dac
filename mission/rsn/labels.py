"""Free-text room labels -> weights over the 27 room types.

A plan says "Kitchenette 3.12", "living_room", "PPE storage" or "staricase". The RSN needs
P(object | room) for any such label, so each label is mapped to a weight vector over
`ROOM_TYPES` (non-negative, sums to one, at most `top_k` non-zero) and
P(object in room) = sum_t w_t P(object in a room of type t).

Two mappers, both over the label's text embedding (after `normalize_label`):

- `SimilarityLabelMapper`: cosine similarity to the prototype phrases of each type
  (`ROOM_TYPE_SYNONYMS`), max per type, softmax with a temperature.
- `LearnedLabelMapper`: a softmax-regression head trained on the same prototype phrases.

`EVAL_LABELS` are labels that are not prototype phrases, with the types a person would
accept. They are cut in two by a seeded hash of the label (`VALIDATION_LABELS`,
`TEST_LABELS`): `seek rsn train` chooses the mapper and the label head's L2 weight on the
validation labels only; `seek rsn eval` reports both mappers on the test labels.
"""

from __future__ import annotations

import difflib
import functools
import re
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from mission.rsn.room_types import N_ROOM_TYPES, ROOM_TYPE_INDEX, ROOM_TYPE_SYNONYMS, ROOM_TYPES

MapperName = Literal["similarity", "learned"]

_NUMBERISH = re.compile(r"^[#(]*[a-z]{0,2}\d[\w.\-/]*[)]*$")


def _vocabulary() -> frozenset[str]:
    return frozenset(w for syn in ROOM_TYPE_SYNONYMS.values() for p in syn for w in p.split())


_VOCAB = _vocabulary()


def _correct(word: str) -> str:
    """Fix a likely typo ("staricase") against the prototype words; long words only."""
    if len(word) < 6 or word in _VOCAB:
        return word
    match = difflib.get_close_matches(word, _VOCAB, n=1, cutoff=0.85)
    return match[0] if match else word


@functools.lru_cache(maxsize=8192)
def normalize_label(label: str) -> str:
    """Lower case, `_`/`-` to spaces, room numbers ("3.12", "B2", "#4") and punctuation
    dropped, typos of the prototype words fixed ("staricase" -> "staircase").

    Returns "room" when nothing is left (a label that is only a number).
    """
    text = label.lower().replace("_", " ").replace("-", " ").replace("/", " ")
    words = []
    for w in text.split():
        if _NUMBERISH.match(w):
            continue
        if w.startswith("(") and w.endswith(")") and len(w) <= 4:
            continue  # "(W)", "(M)", "(N)": wing / sex / side marks
        w = w.strip(".,;:()[]#'\"")
        if w and not w.isdigit():
            words.append(_correct(w))
    return " ".join(words) if words else "room"


def prototype_phrases() -> tuple[list[str], np.ndarray]:
    """All prototype phrases and, for each, the index of its room type."""
    phrases: list[str] = []
    idx: list[int] = []
    for t in ROOM_TYPES:
        for s in ROOM_TYPE_SYNONYMS[t]:
            phrases.append(s)
            idx.append(ROOM_TYPE_INDEX[t])
    return phrases, np.asarray(idx, dtype=np.int64)


def _top_k_softmax(scores: np.ndarray, temperature: float, top_k: int) -> np.ndarray:
    z = scores / temperature
    z = z - z.max(axis=1, keepdims=True)
    w = np.exp(z)
    if top_k < scores.shape[1]:
        keep = np.argsort(-w, axis=1, kind="stable")[:, :top_k]
        mask = np.zeros_like(w, dtype=bool)
        np.put_along_axis(mask, keep, True, axis=1)
        w = np.where(mask, w, 0.0)
    return (w / w.sum(axis=1, keepdims=True)).astype(np.float32)


class LabelMapper(Protocol):
    @property
    def name(self) -> str: ...

    def weights(self, label_embeddings: np.ndarray) -> np.ndarray:
        """(n, dim) normalised label embeddings -> (n, 27) type weights, rows sum to one."""
        ...


@dataclass(frozen=True)
class SimilarityLabelMapper:
    """Max cosine similarity to each type's prototypes, softmax over the `top_k` best types."""

    prototypes: np.ndarray  # (m, dim), normalised
    prototype_type: np.ndarray  # (m,), type index
    temperature: float = 0.05
    top_k: int = 3
    name: str = "similarity"

    def type_scores(self, label_embeddings: np.ndarray) -> np.ndarray:
        sims = label_embeddings @ self.prototypes.T  # (n, m)
        scores = np.full((sims.shape[0], N_ROOM_TYPES), -1.0, dtype=np.float32)
        for t in range(N_ROOM_TYPES):
            cols = self.prototype_type == t
            if cols.any():
                scores[:, t] = sims[:, cols].max(axis=1)
        return scores

    def weights(self, label_embeddings: np.ndarray) -> np.ndarray:
        return _top_k_softmax(self.type_scores(label_embeddings), self.temperature, self.top_k)


@dataclass(frozen=True)
class LearnedLabelMapper:
    """Softmax regression from label embedding to room type (trained on the prototypes)."""

    w: np.ndarray  # (dim, 27)
    b: np.ndarray  # (27,)
    top_k: int = 3
    temperature: float = 1.0
    name: str = "learned"

    def weights(self, label_embeddings: np.ndarray) -> np.ndarray:
        logits = label_embeddings @ self.w + self.b
        return _top_k_softmax(logits, self.temperature, self.top_k)


def exact_prototype_weights(normalized_labels: list[str]) -> dict[int, np.ndarray]:
    """Rows for labels that are exactly a prototype phrase: that type with weight one.

    Shared by both mappers (a plan that says "kitchen" means kitchen); keyed by row index.
    """
    lookup: dict[str, int] = {}
    for t in ROOM_TYPES:
        for s in ROOM_TYPE_SYNONYMS[t]:
            lookup.setdefault(normalize_label(s), ROOM_TYPE_INDEX[t])
    out: dict[int, np.ndarray] = {}
    for i, lbl in enumerate(normalized_labels):
        hit = lookup.get(lbl)
        if hit is not None:
            row = np.zeros(N_ROOM_TYPES, dtype=np.float32)
            row[hit] = 1.0
            out[i] = row
    return out


def train_label_head(
    prototypes: np.ndarray,
    prototype_type: np.ndarray,
    l2: float = 1e-3,
    steps: int = 3000,
    lr: float = 2.0,
) -> LearnedLabelMapper:
    """Full-batch gradient descent on softmax cross-entropy (deterministic, numpy only).

    The matrices are small: BLAS threads only add overhead (40x on a busy 2-core machine),
    so they are limited to one while this runs when threadpoolctl is installed.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional speed-up
        return _train_label_head(prototypes, prototype_type, l2, steps, lr)
    with threadpool_limits(limits=1, user_api="blas"):
        return _train_label_head(prototypes, prototype_type, l2, steps, lr)


def _train_label_head(
    prototypes: np.ndarray, prototype_type: np.ndarray, l2: float, steps: int, lr: float
) -> LearnedLabelMapper:
    n, d = prototypes.shape
    w = np.zeros((d, N_ROOM_TYPES), dtype=np.float64)
    b = np.zeros(N_ROOM_TYPES, dtype=np.float64)
    y = np.zeros((n, N_ROOM_TYPES))
    y[np.arange(n), prototype_type] = 1.0
    x = prototypes.astype(np.float64)
    for _ in range(steps):
        z = x @ w + b
        z -= z.max(axis=1, keepdims=True)
        p = np.exp(z)
        p /= p.sum(axis=1, keepdims=True)
        g = (p - y) / n
        w -= lr * (x.T @ g + l2 * w)
        b -= lr * g.sum(axis=0)
    return LearnedLabelMapper(w=w.astype(np.float32), b=b.astype(np.float32))


# Held-out labels: plan-style names, typos and numbers, with every type a person would
# accept (the first is the primary one). None of them is a prototype phrase (a test checks
# that); the demo office's labels are prototypes and are tested separately.
EVAL_LABELS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Kitchenette 3.12", ("kitchen",)),
    ("living_room", ("living room",)),
    ("staricase", ("staircase",)),
    ("WC", ("bathroom",)),
    ("Boardroom", ("conference room",)),
    ("Canteen", ("dining room", "kitchen")),
    ("Mech. room B2", ("utility room",)),
    ("Bedroom 2", ("bedroom",)),
    ("Master bath", ("bathroom",)),
    ("Entrance hall", ("lobby", "hallway")),
    ("Fitness center", ("gym",)),
    ("Plant room", ("utility room",)),
    ("Janitor closet", ("closet", "utility room")),
    ("Loading dock", ("garage",)),
    ("Workshop", ("garage", "utility room")),
    ("Den", ("family room", "television room", "living room")),
    ("Patio", ("porch", "yard", "balcony")),
    ("Sauna", ("spa",)),
    ("Cafeteria", ("dining room", "kitchen")),
    ("Study", ("office", "library")),
    ("Hallway 1.03", ("hallway",)),
    ("Lecture hall", ("classroom",)),
    ("Parking", ("garage",)),
    ("Pantry", ("kitchen", "closet")),
    ("Laundry", ("laundry room",)),
    ("Media room", ("television room",)),
    ("Playroom", ("game room", "family room")),
    ("Garden", ("yard",)),
    ("Terrace", ("balcony", "porch")),
    ("Open office 3.20", ("office",)),
    ("Staff lounge", ("lounge",)),
    ("Toilets", ("bathroom",)),
    ("IT room", ("utility room", "office")),
    ("Comms room", ("utility room",)),
    ("Elevator lobby", ("lobby",)),
    ("Mud room", ("hallway", "closet", "laundry room")),
    ("Gents", ("bathroom",)),
    ("Locker room", ("gym", "closet", "bathroom")),
    ("Bike store", ("garage", "closet")),
    ("Hot desk area", ("office",)),
    ("Training suite", ("classroom",)),
    ("Dining_area", ("dining room",)),
    ("Tea point", ("kitchen", "lounge")),
    ("Cleaner's cupboard", ("closet", "utility room")),
    ("Control room", ("utility room", "office")),
    ("bedrm 3", ("bedroom",)),
    ("Games room 1", ("game room",)),
    ("Shower 2.04", ("bathroom", "spa")),
)


def _label_part(label: str) -> bool:
    from mission.rsn.splits import SPLIT_SEED, in_validation

    return in_validation(f"label:{label}", SPLIT_SEED, 0.5)


# Validation labels choose the mapper and its L2 weight; test labels are for reporting only.
VALIDATION_LABELS: tuple[tuple[str, tuple[str, ...]], ...] = tuple(
    x for x in EVAL_LABELS if _label_part(x[0])
)
TEST_LABELS: tuple[tuple[str, tuple[str, ...]], ...] = tuple(
    x for x in EVAL_LABELS if not _label_part(x[0])
)
