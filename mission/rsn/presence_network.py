"""RSN v2: object name x room labels x building type -> P(object in room).

Encoder -> `PriorModel` (presence over building types x the 51 extended room types, plus
P(seen on entry)); each free-text room label is mapped to weights over the extended types
(`mission.rsn.labels.PlanLabelMapper`, chosen on the validation room labels); a building
type (free text, normalised by
`mission.building_type`) selects one presence row, or mixes them with `UNKNOWN_MIX` when
it is unknown. P(object in room labelled L, building b) = sum_t w_t(L) P(object | t, b).

`prior_fn` is the planners' `PriorFn` for an unknown building; `prior_factory(building)`
returns the `PriorFn` for a given building type (what a site with `building_type` uses).
Pure: the encoder and model are passed in (`storage.rsn_store` loads them).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Sequence

import numpy as np

from mission.building_type import UNKNOWN_MIX, normalize_building_type
from mission.rsn.dataset import normalize_object
from mission.rsn.encoder import TextEncoder
from mission.rsn.labels import PlanLabelMapper, normalize_label
from mission.rsn.network import KnownObjects, RsnInputError, RsnPrediction, check_text
from mission.rsn.presence import N_ROOMS, PRESENCE_BUILDING_TYPES
from mission.rsn.prior_model import N_PRESENCE, PriorModel
from mission.rsn.room_types import EXTENDED_ROOM_TYPES

PriorFn = Callable[[str, str], tuple[float, float]]


def building_weights(building_type: str | None) -> np.ndarray:
    """(N_BUILDING,) weights of the presence rows for a free-text building type."""
    kind = normalize_building_type(building_type)
    mix: dict[str, float] = dict(UNKNOWN_MIX) if kind == "unknown" else {str(kind): 1.0}
    w = np.asarray([mix.get(b, 0.0) for b in PRESENCE_BUILDING_TYPES], dtype=np.float32)
    return w / w.sum()


class _CachedEncoder:
    """The network's encoder through its embedding cache (label mappers encode labels)."""

    def __init__(self, net: PresenceNetwork) -> None:
        self._net = net

    @property
    def name(self) -> str:
        return self._net.encoder.name

    @property
    def dim(self) -> int:
        return self._net.encoder.dim

    @property
    def n_params(self) -> int:
        return self._net.encoder.n_params

    def encode(self, texts: Sequence[str]) -> np.ndarray:
        return self._net.embed(list(texts))


class PresenceNetwork(KnownObjects):
    """Encoder + `PriorModel` + extended label mapper, with in-memory caches."""

    def __init__(
        self,
        encoder: TextEncoder,
        model: PriorModel,
        mapper: PlanLabelMapper,
        train_objects: Sequence[str],
        cache_size: int = 4096,
    ) -> None:
        if model.train_embeddings.shape[1] != encoder.dim:
            raise ValueError(
                f"model expects {model.train_embeddings.shape[1]}-d input, encoder gives "
                f"{encoder.dim}"
            )
        self.encoder = encoder
        self.model = model
        self.mapper = mapper
        self.train_objects = tuple(train_objects)
        self.train_embeddings = model.train_embeddings
        self._train_keys = {normalize_object(n) for n in self.train_objects}
        self._cache_size = cache_size
        self._emb: OrderedDict[str, np.ndarray] = OrderedDict()
        self._pred: OrderedDict[str, np.ndarray] = OrderedDict()
        self._labels: dict[str, np.ndarray] = {}
        self._label_maps: dict[str, dict[str, float]] = {}
        self._label_encoder = _CachedEncoder(self)

    # ---- caches -------------------------------------------------------------------------
    def _put(self, cache: OrderedDict[str, np.ndarray], key: str, value: np.ndarray) -> None:
        cache[key] = value
        cache.move_to_end(key)
        while len(cache) > self._cache_size:
            cache.popitem(last=False)

    def embed(self, texts: Sequence[str]) -> np.ndarray:
        missing = [t for t in dict.fromkeys(texts) if t not in self._emb]
        for i in range(0, len(missing), 256):
            chunk = missing[i : i + 256]
            for t, v in zip(chunk, self.encoder.encode(chunk), strict=True):
                self._put(self._emb, t, v)
        if not texts:
            return np.zeros((0, self.encoder.dim), dtype=np.float32)
        return np.stack([self._emb[t] for t in texts])

    def warm(self, object_labels: Sequence[str], batch_size: int = 64) -> None:
        keys = []
        for o in object_labels:
            try:
                keys.append(normalize_object(check_text(o)))
            except RsnInputError:
                continue
        self.embed(list(dict.fromkeys(keys)))

    def clear_label_cache(self) -> None:
        self._labels.clear()
        self._label_maps.clear()

    # ---- model --------------------------------------------------------------------------
    def outputs(self, object_labels: Sequence[str]) -> np.ndarray:
        """(n, N_PRESENCE + 1) model outputs per object (cached per normalised name)."""
        keys = [normalize_object(check_text(o)) for o in object_labels]
        todo = [k for k in dict.fromkeys(keys) if k not in self._pred]
        if todo:
            pred = self.model.predict(self.embed(todo))
            for k, row in zip(todo, pred, strict=True):
                self._put(self._pred, k, row)
        if not keys:
            return np.zeros((0, N_PRESENCE + 1), dtype=np.float32)
        return np.stack([self._pred[k] for k in keys])

    def type_probabilities(
        self, object_label: str, building: str | None | np.ndarray = None
    ) -> np.ndarray:
        """(N_ROOMS + 1,) = P(object | each extended room type, building) then p_visible.

        `building`: a free-text building type, None (unknown), or row weights."""
        bw = building if isinstance(building, np.ndarray) else building_weights(building)
        out = self.outputs([object_label])[0]
        pres = out[:N_PRESENCE].reshape(len(PRESENCE_BUILDING_TYPES), N_ROOMS)
        return np.concatenate([bw @ pres, out[N_PRESENCE:]])

    def label_weights(self, room_labels: Sequence[str]) -> np.ndarray:
        """(n, 51) extended-type weights per label (`PlanLabelMapper`, cached per label)."""
        keys = [check_text(lbl, "room label") for lbl in room_labels]
        todo = [k for k in dict.fromkeys(keys) if k not in self._labels]
        if todo:
            w = self.mapper.weights(todo, self._label_encoder)
            for k, row in zip(todo, w, strict=True):
                self._labels[k] = row
        if not keys:
            return np.zeros((0, N_ROOMS), dtype=np.float32)
        return np.stack([self._labels[k] for k in keys])

    def label_mapping(self, room_labels: Sequence[str]) -> dict[str, dict[str, float]]:
        """Per label, its extended types with weight > 0, heaviest first (cached per label:
        every prediction reports it; callers get their own dicts)."""
        todo = [lbl for lbl in dict.fromkeys(room_labels) if lbl not in self._label_maps]
        if todo:
            for lbl, row in zip(todo, self.label_weights(todo), strict=True):
                self._label_maps[lbl] = {
                    EXTENDED_ROOM_TYPES[t]: float(row[t]) for t in np.argsort(-row) if row[t] > 0
                }
        return {lbl: dict(self._label_maps[lbl]) for lbl in room_labels}

    def predict_matrix(
        self,
        object_labels: Sequence[str],
        room_labels: Sequence[str],
        building_type: str | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Batch: ((n_obj, n_rooms) P(object in room), (n_obj,) p_visible), one pass."""
        out = self.outputs(object_labels)
        n = out.shape[0]
        pres = out[:, :N_PRESENCE].reshape(n, len(PRESENCE_BUILDING_TYPES), N_ROOMS)
        per_type = np.einsum("b,nbr->nr", building_weights(building_type), pres)
        w = self.label_weights(room_labels)
        return np.clip(per_type @ w.T, 0.0, 1.0), out[:, N_PRESENCE]

    # ---- the public face (is_known, nearest_objects: KnownObjects) ---------------------
    def predict(
        self,
        object_label: str,
        room_labels: Sequence[str],
        building_type: str | None = None,
    ) -> RsnPrediction:
        obj = check_text(object_label)
        p, v = self.predict_matrix([obj], room_labels, building_type)
        oov = not self.is_known(obj)
        return RsnPrediction(
            object=obj,
            rooms={lbl: float(x) for lbl, x in zip(room_labels, p[0], strict=True)},
            p_visible=float(v[0]),
            out_of_vocabulary=oov,
            nearest=self.nearest_objects(obj) if oov else (),
            room_types=self.label_mapping(room_labels),
        )

    def prior_factory(self, building_type: str | None = None) -> PriorFn:
        """The `mission.belief.PriorFn` for a building of this type (free text or None)."""

        bw = building_weights(building_type)

        def prior(object_label: str, room_label: str) -> tuple[float, float]:
            probs = self.type_probabilities(object_label, bw)
            w = self.label_weights([room_label])[0]
            return float(np.clip(w @ probs[:N_ROOMS], 0.0, 1.0)), float(probs[N_ROOMS])

        return prior

    def prior_fn(self, object_label: str, room_label: str) -> tuple[float, float]:
        """`PriorFn` for a building of unknown type (the `UNKNOWN_MIX`)."""
        return self.prior_factory(None)(object_label, room_label)

    def semantic_distance(self, a: str, b: str) -> float:
        ka = normalize_object(check_text(a, "text"))
        kb = normalize_label(check_text(b, "text"))  # as the v1 network (Semantic Utility)
        va, vb = self.embed([ka, kb])
        return float(np.clip(1.0 - float(va @ vb), 0.0, 2.0))
