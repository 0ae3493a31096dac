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
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal, Protocol

import numpy as np

from mission.rsn.encoder import TextEncoder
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


# ---- Plan labels onto the extended room types (issue 13 point 3, issue 18 point 2) --------
# `canonical_label` reads a plan's own words: IFC escapes decoded, accents folded, room
# numbers and codes dropped, German/French/Spanish/Dutch room words translated and plan
# abbreviations expanded ("CONF RM 2.14" -> "conference room", "K\X2\00FC\X0\che" ->
# "kitchen"). `PlanLabelMapper` then scores each of the 51 `EXTENDED_ROOM_TYPES`: the
# label's best cosine similarity to the type's prototype phrases, plus `phrase_bonus` times
# the share of the label's words that a prototype phrase of the type covers (1 for an exact
# prototype), so "small meeting room north" goes to conference room. Which variant ships
# (with or without canonicalisation, which bonus) is chosen on the validation labels only
# (`choose_plan_mapper`); `label_accuracy` reports top-1 / top-3 on any label set.

_APOSTROPHES = str.maketrans({"\u2019": "'", "\u2018": "'", "`": "'", "\u00b4": "'"})
_SEPARATORS = re.compile(r"[_\-/\\,;:()\[\]{}#+&|*\"<>=~]+")
_CODE = re.compile(r"^(?:[a-z]{0,3}\d[\w.']*|\d+[a-z]{0,2}|[ivx]+|[a-z])$")
_KEEP_SHORT = frozenset({"wc", "rr", "or", "lr", "dr", "br", "fr", "ba", "el", "cl", "it", "tv"})


def _fold(text: str) -> str:
    import unicodedata

    decomposed = unicodedata.normalize("NFKD", text.casefold())
    return "".join(ch for ch in decomposed if not unicodedata.combining(ch))


def _phrase_table() -> tuple[tuple[str, str], ...]:
    from mission.rsn.room_types import FOREIGN_ROOM_WORDS

    multi = [(k, v) for k, v in FOREIGN_ROOM_WORDS.items() if " " in k]
    return tuple(sorted(multi, key=lambda kv: -len(kv[0])))


_FOREIGN_PHRASES = _phrase_table()


def _extended_vocabulary() -> frozenset[str]:
    from mission.rsn.room_types import (
        EXTENDED_ROOM_TYPE_SYNONYMS,
        FOREIGN_ROOM_WORDS,
        PLAN_ABBREVIATIONS,
    )

    words = {w for syn in EXTENDED_ROOM_TYPE_SYNONYMS.values() for p in syn for w in p.split()}
    words |= {w for v in PLAN_ABBREVIATIONS.values() for w in v.split()}
    words |= {w for v in FOREIGN_ROOM_WORDS.values() for w in v.split()}
    words |= {w for k in FOREIGN_ROOM_WORDS for w in k.split()}
    return frozenset(w.replace("'", "") for w in words)


_EXT_VOCAB = _extended_vocabulary()


def _correct_extended(word: str) -> str:
    if len(word) < 5 or word in _EXT_VOCAB:
        return word
    match = difflib.get_close_matches(word, _EXT_VOCAB, n=1, cutoff=0.84)
    return match[0] if match else word


@functools.lru_cache(maxsize=8192)
def canonical_label(label: str) -> str:
    """A plan's room label as plain English plan words (see the section comment).

    Returns "room" when nothing is left (a label that is only a number or a code).
    """
    from mission.ifc_text import decode_ifc_text
    from mission.rsn.room_types import FOREIGN_ROOM_WORDS, PLAN_ABBREVIATIONS

    text = _fold(decode_ifc_text(label)).translate(_APOSTROPHES)
    text = _SEPARATORS.sub(" ", text)
    tokens = [w.replace(".", "") if not any(ch.isdigit() for ch in w) else w for w in text.split()]
    # phrases first: "salle a manger" holds a one-letter word that is not a wing mark
    joined = " " + " ".join(w.strip(".'") for w in tokens) + " "
    for phrase, english in _FOREIGN_PHRASES:
        joined = joined.replace(f" {phrase} ", f" {english} ")
    kept = [
        w
        for w in joined.split()
        if not (_CODE.match(w) and w not in _KEEP_SHORT and w not in PLAN_ABBREVIATIONS)
    ]
    words: list[str] = []
    for w in kept:
        if w in PLAN_ABBREVIATIONS:
            words.extend(PLAN_ABBREVIATIONS[w].split())
        elif w in FOREIGN_ROOM_WORDS:
            words.extend(FOREIGN_ROOM_WORDS[w].split())
        else:
            words.append(_correct_extended(w.replace("'", "")) if "'" not in w else w)
    # a translated or corrected word may itself be a plan word ("buro" -> "office")
    out = [
        FOREIGN_ROOM_WORDS.get(w, w) if " " not in FOREIGN_ROOM_WORDS.get(w, w) else w
        for w in words
    ]
    return " ".join(out) if out else "room"


def extended_prototypes() -> tuple[list[str], np.ndarray]:
    """The extended prototype phrases (canonicalised) and the index of each one's type."""
    from mission.rsn.room_types import EXTENDED_ROOM_TYPE_INDEX, EXTENDED_ROOM_TYPE_SYNONYMS

    phrases: list[str] = []
    idx: list[int] = []
    for t, syn in EXTENDED_ROOM_TYPE_SYNONYMS.items():
        for s in syn:
            phrases.append(canonical_label(s))
            idx.append(EXTENDED_ROOM_TYPE_INDEX[t])
    return phrases, np.asarray(idx, dtype=np.int64)


@dataclass(frozen=True)
class PlanLabelMapper:
    """Plan label -> scores and weights over `EXTENDED_ROOM_TYPES` (see the section comment).

    `canonicalize=False` is the plain variant (only `normalize_label`, no translation or
    abbreviations), kept as the baseline of the validation comparison.
    """

    phrases: tuple[str, ...]
    prototypes: np.ndarray  # (m, dim) embeddings of `phrases`, normalised
    prototype_type: np.ndarray  # (m,)
    canonicalize: bool = True
    phrase_bonus: float = 0.5
    temperature: float = 0.05
    top_k: int = 3

    @property
    def name(self) -> str:
        form = "canonical" if self.canonicalize else "plain"
        return f"plan-{form}-bonus{self.phrase_bonus:g}"

    @property
    def describe(self) -> str:
        return f"{self.name} (temperature {self.temperature:g}, top {self.top_k})"

    def prepare(self, labels: Sequence[str]) -> list[str]:
        return [canonical_label(x) if self.canonicalize else normalize_label(x) for x in labels]

    def scores(self, labels: Sequence[str], encoder: TextEncoder) -> np.ndarray:
        """(n, 51) scores, higher is more likely; argsort gives the ranking."""
        from mission.rsn.room_types import N_EXTENDED_ROOM_TYPES

        texts = self.prepare(labels)
        emb = encoder.encode(texts) if texts else np.zeros((0, self.prototypes.shape[1]))
        sims = emb @ self.prototypes.T
        out = np.full((len(texts), N_EXTENDED_ROOM_TYPES), -1.0, dtype=np.float32)
        for t in range(N_EXTENDED_ROOM_TYPES):
            cols = self.prototype_type == t
            if cols.any():
                out[:, t] = sims[:, cols].max(axis=1)
        if self.phrase_bonus:
            for i, text in enumerate(texts):
                words = text.split()
                padded = f" {text} "
                for phrase, t in zip(self.phrases, self.prototype_type, strict=True):
                    if f" {phrase} " in padded:
                        cover = len(phrase.split()) / max(len(words), 1)
                        out[i, t] = max(out[i, t], float(sims[i].max()) + self.phrase_bonus * cover)
        return out

    def weights(self, labels: Sequence[str], encoder: TextEncoder) -> np.ndarray:
        """(n, 51) type weights: softmax of the scores over the `top_k` best, rows sum to 1."""
        return _top_k_softmax(self.scores(labels, encoder), self.temperature, self.top_k)

    def matterport_weights(self, labels: Sequence[str], encoder: TextEncoder) -> np.ndarray:
        """(n, 27) weights over the Matterport types, through `MATTERPORT_FALLBACK`, for a
        model that predicts the 27 types only (the current checkpoint)."""
        return extended_to_matterport(self.weights(labels, encoder))


def extended_to_matterport(weights: np.ndarray) -> np.ndarray:
    """(n, 51) extended-type weights -> (n, 27) Matterport-type weights (rows keep their sum)."""
    from mission.rsn.room_types import EXTENDED_ROOM_TYPES, matterport_weights

    proj = np.zeros((len(EXTENDED_ROOM_TYPES), N_ROOM_TYPES), dtype=np.float32)
    for i, t in enumerate(EXTENDED_ROOM_TYPES):
        for m, w in matterport_weights(t).items():
            proj[i, ROOM_TYPE_INDEX[m]] += w
    return np.asarray(weights, dtype=np.float32) @ proj


def build_plan_mapper(
    encoder: TextEncoder,
    canonicalize: bool = True,
    phrase_bonus: float = 0.5,
    temperature: float = 0.05,
) -> PlanLabelMapper:
    """A `PlanLabelMapper` with the extended prototypes embedded by `encoder`."""
    phrases, idx = extended_prototypes()
    if not canonicalize:
        from mission.rsn.room_types import EXTENDED_ROOM_TYPE_SYNONYMS

        phrases = [normalize_label(s) for syn in EXTENDED_ROOM_TYPE_SYNONYMS.values() for s in syn]
    return PlanLabelMapper(
        phrases=tuple(phrases),
        prototypes=encoder.encode(phrases),
        prototype_type=idx,
        canonicalize=canonicalize,
        phrase_bonus=phrase_bonus,
        temperature=temperature,
    )


@dataclass(frozen=True)
class RoomLabel:
    """One real-world room label with the type it is meant as."""

    label: str
    type: str
    source: str


class LabelSetError(ValueError):
    """A room-label file that does not parse, naming the line."""


def parse_room_labels(text: str, where: str = "labels") -> list[RoomLabel]:
    """JSON lines `{"label", "type", "source"}`; the type must be an extended room type."""
    import json

    from mission.rsn.room_types import EXTENDED_ROOM_TYPE_INDEX

    out: list[RoomLabel] = []
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
        except json.JSONDecodeError as e:
            raise LabelSetError(f"{where}:{n}: not JSON ({e.msg})") from e
        if not isinstance(d, dict) or set(d) != {"label", "type", "source"}:
            raise LabelSetError(f"{where}:{n}: need exactly the keys label, type, source")
        if not all(isinstance(d[k], str) and d[k].strip() for k in d):
            raise LabelSetError(f"{where}:{n}: label, type and source must be non-empty text")
        if d["type"] not in EXTENDED_ROOM_TYPE_INDEX:
            raise LabelSetError(f"{where}:{n}: unknown room type {d['type']!r}")
        out.append(RoomLabel(d["label"], d["type"], d["source"]))
    return out


@dataclass(frozen=True)
class LabelAccuracy:
    """Top-1 / top-3 accuracy of a mapper on a label set, with the misses (label, got, want)."""

    mapper: str
    n: int
    top1: float
    top3: float
    misses: tuple[tuple[str, str, str], ...]


def label_accuracy(
    mapper: PlanLabelMapper, labels: Sequence[RoomLabel], encoder: TextEncoder
) -> LabelAccuracy:
    """Share of labels whose intended type is the mapper's first / among its first three."""
    from mission.rsn.room_types import EXTENDED_ROOM_TYPE_INDEX, EXTENDED_ROOM_TYPES

    if not labels:
        raise ValueError("no labels to score")
    scores = mapper.scores([x.label for x in labels], encoder)
    order = np.argsort(-scores, axis=1, kind="stable")[:, :3]
    gold = np.asarray([EXTENDED_ROOM_TYPE_INDEX[x.type] for x in labels])
    hit1 = order[:, 0] == gold
    hit3 = (order == gold[:, None]).any(axis=1)
    misses = tuple(
        (x.label, EXTENDED_ROOM_TYPES[int(o[0])], x.type)
        for x, o, h in zip(labels, order, hit1, strict=True)
        if not h
    )
    return LabelAccuracy(mapper.name, len(labels), float(hit1.mean()), float(hit3.mean()), misses)


# The variants compared on the validation labels (nothing else is tried).
PLAN_MAPPER_GRID: tuple[tuple[bool, float], ...] = (
    (False, 0.0),
    (True, 0.0),
    (True, 0.25),
    (True, 0.5),
    (True, 1.0),
)


def choose_plan_mapper(
    validation: Sequence[RoomLabel], encoder: TextEncoder
) -> tuple[PlanLabelMapper, list[LabelAccuracy]]:
    """The grid variant with the best validation top-1 (ties: top-3, then the earlier, simpler
    one), and every variant's validation accuracy."""
    results: list[tuple[PlanLabelMapper, LabelAccuracy]] = []
    for canon, bonus in PLAN_MAPPER_GRID:
        m = build_plan_mapper(encoder, canonicalize=canon, phrase_bonus=bonus)
        results.append((m, label_accuracy(m, validation, encoder)))
    best = max(range(len(results)), key=lambda i: (results[i][1].top1, results[i][1].top3, -i))
    chosen = results[best][0]
    temperature = choose_temperature(chosen, validation, encoder)
    return replace(chosen, temperature=temperature), [r for _, r in results]


PLAN_TEMPERATURES: tuple[float, ...] = (0.02, 0.05, 0.1, 0.2, 0.5)


def choose_temperature(
    mapper: PlanLabelMapper, validation: Sequence[RoomLabel], encoder: TextEncoder
) -> float:
    """The softmax temperature of `PLAN_TEMPERATURES` with the highest mean log weight of
    the intended type on the validation labels (weights are what a prior mixes, so they
    should be calibrated, not only ranked; a type outside the top 3 counts as weight 1e-4)."""
    from mission.rsn.room_types import EXTENDED_ROOM_TYPE_INDEX

    scores = mapper.scores([x.label for x in validation], encoder)
    gold = np.asarray([EXTENDED_ROOM_TYPE_INDEX[x.type] for x in validation])
    best_t, best_ll = PLAN_TEMPERATURES[0], -np.inf
    for t in PLAN_TEMPERATURES:
        w = _top_k_softmax(scores, t, mapper.top_k)[np.arange(len(gold)), gold]
        ll = float(np.log(np.maximum(w, 1e-4)).mean())
        if ll > best_ll:
            best_t, best_ll = t, ll
    return best_t


@dataclass(frozen=True)
class RoomLabelReport:
    """The room-label table of `seek rsn eval`: every variant on validation, the chosen one
    on validation and test."""

    chosen: str
    validation: tuple[LabelAccuracy, ...]
    test: LabelAccuracy

    def rows(self) -> list[dict[str, object]]:
        out: list[dict[str, object]] = [
            {"split": "validation", "mapper": a.mapper, "n": a.n, "top1": a.top1, "top3": a.top3}
            for a in self.validation
        ]
        t = self.test
        out.append({"split": "test", "mapper": t.mapper, "n": t.n, "top1": t.top1, "top3": t.top3})
        return out


def room_label_report(
    encoder: TextEncoder, validation: Sequence[RoomLabel], test: Sequence[RoomLabel]
) -> RoomLabelReport:
    """Choose the plan mapper on `validation`, then score it once on `test`."""
    mapper, val = choose_plan_mapper(validation, encoder)
    return RoomLabelReport(mapper.describe, tuple(val), label_accuracy(mapper, test, encoder))
