"""The Relational Semantic Network: object name x room labels -> P(object in room).

Text encoder -> MLP -> (27 room-type probabilities, P(seen on entry)); each free-text room
label is mapped to room-type weights (`mission.rsn.labels`) and
P(object in room labelled L) = sum_t w_t(L) P(object | type t). The third network of the
paper, the naive-Bayes posterior over rooms, is `mission.belief` (see
`mission.rsn.posterior`); `prior_fn` is its `PriorFn`.

Pure: the encoder and the weights are passed in (loaded by `storage.rsn_store`).
Embeddings of labels and of recently asked objects are cached in memory.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from mission.rsn.dataset import MAX_OBJECT_CHARS, normalize_object
from mission.rsn.encoder import TextEncoder
from mission.rsn.labels import LabelMapper, exact_prototype_weights, normalize_label
from mission.rsn.mlp import MlpWeights
from mission.rsn.room_types import N_ROOM_TYPES, ROOM_TYPES

N_NEAREST = 3


class RsnInputError(ValueError):
    """An object name or room label the RSN refuses (empty, too long, not text)."""


def check_text(value: Any, what: str = "object") -> str:
    """The stripped text, or `RsnInputError` saying what is wrong with it."""
    if not isinstance(value, str):
        raise RsnInputError(f"{what} must be text, got {type(value).__name__}")
    text = value.strip()
    if not text:
        raise RsnInputError(f"{what} is empty")
    if len(text) > MAX_OBJECT_CHARS:
        raise RsnInputError(f"{what} is {len(text)} characters, over the {MAX_OBJECT_CHARS} limit")
    if not any(ch.isalpha() for ch in text) and what == "object":
        raise RsnInputError(f"{what} {text!r} has no letters")
    return text


@dataclass(frozen=True)
class RsnPrediction:
    """One answer: per input label P(room so labelled holds the object), and P(seen on entry).

    `out_of_vocabulary` is true when the object is not in the training set; `nearest` then
    lists the training objects closest in embedding space (name, cosine similarity), which
    is what the prediction leans on. `room_types` gives each label's type weights.
    """

    object: str
    rooms: dict[str, float]
    p_visible: float
    out_of_vocabulary: bool
    nearest: tuple[tuple[str, float], ...] = ()
    room_types: dict[str, dict[str, float]] = field(default_factory=dict)
    source: str = "rsn"

    def to_dict(self) -> dict[str, Any]:
        """Contract 3 line: object, rooms, p_visible, plus the explanatory extra keys."""
        return {
            "object": self.object,
            "rooms": {k: round(v, 4) for k, v in self.rooms.items()},
            "p_visible": round(self.p_visible, 4),
            "out_of_vocabulary": self.out_of_vocabulary,
            "nearest": [{"object": n, "similarity": round(s, 4)} for n, s in self.nearest],
            "room_types": {
                k: {t: round(w, 4) for t, w in v.items()} for k, v in self.room_types.items()
            },
            "source": self.source,
        }


class RoomPredictor(Protocol):
    """What the MLP RSN and the open-vocabulary (LLM) RSN both offer."""

    def predict(
        self, object_label: str, room_labels: Sequence[str], building_type: str | None = None
    ) -> RsnPrediction: ...

    def prior_fn(self, object_label: str, room_label: str) -> tuple[float, float]: ...


class KnownObjects(ABC):
    """What both networks (v1 `RelationalSemanticNetwork`, v2 `PresenceNetwork`) say about
    their training objects: whether a name is one of them, and the nearest ones to a name
    (what an out-of-vocabulary prediction leans on). Needs `train_objects`, `_train_keys`
    (their normalised names), `train_embeddings` (unit rows) and `embed`."""

    train_objects: tuple[str, ...]
    train_embeddings: np.ndarray
    _train_keys: set[str]

    @abstractmethod
    def embed(self, texts: Sequence[str]) -> np.ndarray:
        """Unit embeddings of `texts`, one row each."""

    def is_known(self, object_label: str) -> bool:
        return normalize_object(object_label) in self._train_keys

    def nearest_objects(
        self, object_label: str, k: int = N_NEAREST
    ) -> tuple[tuple[str, float], ...]:
        key = normalize_object(check_text(object_label))
        sims = self.train_embeddings @ self.embed([key])[0]
        order = np.argsort(-sims)[:k]
        return tuple((self.train_objects[i], float(sims[i])) for i in order)


class RelationalSemanticNetwork(KnownObjects):
    """Encoder + MLP + label mapper, with in-memory caches."""

    def __init__(
        self,
        encoder: TextEncoder,
        mlp: MlpWeights,
        mapper: LabelMapper,
        train_objects: Sequence[str],
        train_embeddings: np.ndarray,
        cache_size: int = 4096,
    ) -> None:
        if mlp.in_dim != encoder.dim:
            raise ValueError(f"MLP expects {mlp.in_dim}-d input, encoder gives {encoder.dim}")
        if mlp.out_dim != N_ROOM_TYPES + 1:
            raise ValueError(f"MLP must output {N_ROOM_TYPES + 1} values, has {mlp.out_dim}")
        self.encoder = encoder
        self.mlp = mlp
        self.mapper = mapper
        self.train_objects = tuple(train_objects)
        self._train_keys = {normalize_object(n) for n in self.train_objects}
        self.train_embeddings = np.asarray(train_embeddings, dtype=np.float32)
        self._cache_size = cache_size
        self._emb: OrderedDict[str, np.ndarray] = OrderedDict()
        self._types: OrderedDict[str, np.ndarray] = OrderedDict()
        self._labels: dict[str, np.ndarray] = {}

    # ---- caches -------------------------------------------------------------------------
    def _put(self, cache: OrderedDict[str, np.ndarray], key: str, value: np.ndarray) -> None:
        cache[key] = value
        cache.move_to_end(key)
        while len(cache) > self._cache_size:
            cache.popitem(last=False)

    def embed(self, texts: Sequence[str]) -> np.ndarray:
        """Embeddings of `texts` (cached by exact text)."""
        missing = [t for t in dict.fromkeys(texts) if t not in self._emb]
        if missing:
            vecs = self.encoder.encode(missing)
            for t, v in zip(missing, vecs, strict=True):
                self._put(self._emb, t, v)
        return np.stack([self._emb[t] for t in texts]) if texts else np.zeros((0, self.encoder.dim))

    def warm(self, object_labels: Sequence[str], batch_size: int = 64) -> None:
        """Embed many object names in batches (a JSON-lines batch of queries): same
        answers as one by one, several times faster. Invalid names are left for `predict`
        to report."""
        keys = []
        for o in object_labels:
            try:
                keys.append(normalize_object(check_text(o)))
            except RsnInputError:
                continue
        keys = [k for k in dict.fromkeys(keys) if k not in self._emb]
        for i in range(0, len(keys), batch_size):
            self.embed(keys[i : i + batch_size])

    def clear_label_cache(self) -> None:
        """Forget the label mappings (a benchmark of a site never seen before)."""
        self._labels.clear()

    # ---- room types ---------------------------------------------------------------------
    def type_probabilities(self, object_label: str) -> np.ndarray:
        """(28,) = P(object | each of the 27 room types) then P(seen on entry)."""
        key = normalize_object(check_text(object_label))
        hit = self._types.get(key)
        if hit is None:
            hit = self.mlp.forward(self.embed([key]))[0]
            self._put(self._types, key, hit)
        return hit

    def label_weights(self, room_labels: Sequence[str]) -> np.ndarray:
        """(n, 27) room-type weights for each label (cached per normalised label)."""
        keys = [normalize_label(check_text(lbl, "room label")) for lbl in room_labels]
        todo = [k for k in dict.fromkeys(keys) if k not in self._labels]
        if todo:
            w = self.mapper.weights(self.embed(todo))
            for i, row in exact_prototype_weights(todo).items():
                w[i] = row
            for k, row in zip(todo, w, strict=True):
                self._labels[k] = row
        if not keys:
            return np.zeros((0, N_ROOM_TYPES), dtype=np.float32)
        return np.stack([self._labels[k] for k in keys])

    def label_mapping(self, room_labels: Sequence[str]) -> dict[str, dict[str, float]]:
        """Per label, its non-zero room-type weights (what a site caches)."""
        w = self.label_weights(room_labels)
        return {
            lbl: {ROOM_TYPES[t]: float(row[t]) for t in np.argsort(-row) if row[t] > 0}
            for lbl, row in zip(room_labels, w, strict=True)
        }

    # ---- the public face (is_known, nearest_objects: KnownObjects) ---------------------
    def predict(
        self,
        object_label: str,
        room_labels: Sequence[str],
        building_type: str | None = None,
    ) -> RsnPrediction:
        """`building_type` is accepted and ignored: this 27-type model has no building types
        (the v2 `PresenceNetwork` uses it)."""
        obj = check_text(object_label)
        probs = self.type_probabilities(obj)
        w = self.label_weights(room_labels)
        p_rooms = np.clip(w @ probs[:N_ROOM_TYPES], 0.0, 1.0) if len(room_labels) else []
        oov = not self.is_known(obj)
        return RsnPrediction(
            object=obj,
            rooms={lbl: float(p) for lbl, p in zip(room_labels, p_rooms, strict=True)},
            p_visible=float(probs[N_ROOM_TYPES]),
            out_of_vocabulary=oov,
            nearest=self.nearest_objects(obj) if oov else (),
            room_types=self.label_mapping(room_labels),
        )

    def prior_fn(self, object_label: str, room_label: str) -> tuple[float, float]:
        """`mission.belief.PriorFn`: (object, room label) -> (p_room, p_visible)."""
        probs = self.type_probabilities(object_label)
        w = self.label_weights([room_label])[0]
        return float(np.clip(w @ probs[:N_ROOM_TYPES], 0.0, 1.0)), float(probs[N_ROOM_TYPES])

    def prior_factory(self, building_type: str | None = None) -> Any:
        """The `PriorFn` for a building type; this model has none, so always `prior_fn`."""
        return self.prior_fn

    def semantic_distance(self, a: str, b: str) -> float:
        """Cosine distance (1 - cos) of the two texts' embeddings, in [0, 2]."""
        ka = normalize_object(check_text(a, "text"))
        kb = normalize_label(check_text(b, "text"))
        va, vb = self.embed([ka, kb])
        return float(np.clip(1.0 - float(va @ vb), 0.0, 2.0))
