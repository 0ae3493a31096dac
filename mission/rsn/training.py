"""Training and evaluation of the RSN (Appendix C), pure apart from torch inside `train_mlp`.

`fit` encodes the training objects, trains the MLP and builds both label mappers;
`evaluate` gives the held-out mean squared error of the 28 outputs; `label_mapping_report`
compares the two label mappers on `EVAL_LABELS` x held-out objects.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mission.rsn.dataset import ObjectRecord, normalize_object
from mission.rsn.encoder import TextEncoder
from mission.rsn.labels import (
    EVAL_LABELS,
    LabelMapper,
    LearnedLabelMapper,
    MapperName,
    SimilarityLabelMapper,
    exact_prototype_weights,
    normalize_label,
    prototype_phrases,
    train_label_head,
)
from mission.rsn.mlp import MlpWeights, TrainParams, train_mlp
from mission.rsn.network import RelationalSemanticNetwork
from mission.rsn.room_types import N_ROOM_TYPES, ROOM_TYPE_INDEX


def targets(records: Sequence[ObjectRecord]) -> np.ndarray:
    """(n, 28): the 27 room-type probabilities then p_visible."""
    return np.asarray([[*r.p_room, r.p_visible] for r in records], dtype=np.float32)


def encode_objects(encoder: TextEncoder, records: Sequence[ObjectRecord]) -> np.ndarray:
    return encoder.encode([normalize_object(r.name) for r in records])


@dataclass(frozen=True)
class FitResult:
    mlp: MlpWeights
    train_objects: tuple[str, ...]
    train_embeddings: np.ndarray
    prototypes: np.ndarray
    prototype_type: np.ndarray
    label_head: LearnedLabelMapper
    params: TrainParams

    def mapper(self, name: MapperName) -> LabelMapper:
        if name == "learned":
            return self.label_head
        return SimilarityLabelMapper(self.prototypes, self.prototype_type)

    def network(self, encoder: TextEncoder, mapper: MapperName) -> RelationalSemanticNetwork:
        return RelationalSemanticNetwork(
            encoder, self.mlp, self.mapper(mapper), self.train_objects, self.train_embeddings
        )


def fit(
    encoder: TextEncoder, train: Sequence[ObjectRecord], params: TrainParams = TrainParams()
) -> FitResult:
    x = encode_objects(encoder, train)
    mlp = train_mlp(x, targets(train), params)
    phrases, ptype = prototype_phrases()
    protos = encoder.encode([normalize_label(p) for p in phrases])
    return FitResult(
        mlp=mlp,
        train_objects=tuple(r.name for r in train),
        train_embeddings=x,
        prototypes=protos,
        prototype_type=ptype,
        label_head=train_label_head(protos, ptype),
        params=params,
    )


def mse(pred: np.ndarray, truth: np.ndarray) -> float:
    return float(np.mean((np.asarray(pred) - np.asarray(truth)) ** 2))


@dataclass(frozen=True)
class EvalRow:
    """One line of the Appendix C table."""

    model: str
    encoder_params: int
    mlp_params: int
    mse: float
    mse_rooms: float
    mse_visible: float

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def evaluate(
    name: str, encoder: TextEncoder, mlp: MlpWeights, heldout: Sequence[ObjectRecord]
) -> EvalRow:
    pred = mlp.forward(encode_objects(encoder, heldout))
    y = targets(heldout)
    return EvalRow(
        model=name,
        encoder_params=encoder.n_params,
        mlp_params=mlp.n_params,
        mse=mse(pred, y),
        mse_rooms=mse(pred[:, :N_ROOM_TYPES], y[:, :N_ROOM_TYPES]),
        mse_visible=mse(pred[:, N_ROOM_TYPES], y[:, N_ROOM_TYPES]),
    )


def mean_baseline(train: Sequence[ObjectRecord], heldout: Sequence[ObjectRecord]) -> EvalRow:
    """Predict the training mean for every held-out object: what the MLP has to beat."""
    mu = targets(train).mean(axis=0, keepdims=True)
    y = targets(heldout)
    pred = np.repeat(mu, len(heldout), axis=0)
    return EvalRow(
        model="training mean (baseline)",
        encoder_params=0,
        mlp_params=0,
        mse=mse(pred, y),
        mse_rooms=mse(pred[:, :N_ROOM_TYPES], y[:, :N_ROOM_TYPES]),
        mse_visible=mse(pred[:, N_ROOM_TYPES], y[:, N_ROOM_TYPES]),
    )


def knn_baseline(
    encoder: TextEncoder,
    train: Sequence[ObjectRecord],
    heldout: Sequence[ObjectRecord],
    k: int = 3,
) -> EvalRow:
    """Similarity-weighted mean of the k nearest training objects (no MLP): a strong baseline."""
    x, xh = encode_objects(encoder, train), encode_objects(encoder, heldout)
    y, yh = targets(train), targets(heldout)
    sims = xh @ x.T
    idx = np.argsort(-sims, axis=1)[:, :k]
    w = np.maximum(np.take_along_axis(sims, idx, axis=1), 0.0) + 1e-6
    pred = (y[idx] * w[..., None]).sum(axis=1) / w.sum(axis=1, keepdims=True)
    return EvalRow(
        model=f"{k}-NN on {encoder.name} embeddings (no MLP)",
        encoder_params=encoder.n_params,
        mlp_params=0,
        mse=mse(pred, yh),
        mse_rooms=mse(pred[:, :N_ROOM_TYPES], yh[:, :N_ROOM_TYPES]),
        mse_visible=mse(pred[:, N_ROOM_TYPES], yh[:, N_ROOM_TYPES]),
    )


@dataclass(frozen=True)
class LabelMappingRow:
    mapper: str
    top1_accuracy: float
    mse_mapping_only: float
    mse_end_to_end: float
    wrong: tuple[tuple[str, str], ...] = field(default_factory=tuple)

    def as_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["wrong"] = [list(w) for w in self.wrong]
        return d


def label_mapping_report(
    encoder: TextEncoder,
    fitted: FitResult,
    heldout: Sequence[ObjectRecord],
    labels: Sequence[tuple[str, tuple[str, ...]]] = EVAL_LABELS,
) -> list[LabelMappingRow]:
    """Both mappers on the held-out labels.

    top-1 accuracy: the heaviest type is one a person accepts. mse_mapping_only: with the
    true per-type probabilities of the held-out objects, P(obj in label) from the mapper's
    weights vs the primary type's true value (isolates the mapping). mse_end_to_end: the
    same with the MLP's per-type predictions (what the planner gets).
    """
    from mission.rsn.room_types import ROOM_TYPES

    emb = encoder.encode([normalize_label(lbl) for lbl, _ in labels])
    y = targets(heldout)[:, :N_ROOM_TYPES]  # (n_obj, 27)
    pred_types = fitted.mlp.forward(encode_objects(encoder, heldout))[:, :N_ROOM_TYPES]
    gold = np.asarray([ROOM_TYPE_INDEX[acc[0]] for _, acc in labels])
    truth = y[:, gold]  # (n_obj, n_labels)
    rows: list[LabelMappingRow] = []
    for name in ("similarity", "learned"):
        w = fitted.mapper(name).weights(emb)  # type: ignore[arg-type]
        norm = [normalize_label(lbl) for lbl, _ in labels]
        for i, row in exact_prototype_weights(norm).items():
            w[i] = row
        top = w.argmax(axis=1)
        ok = [ROOM_TYPES[t] in acc for t, (_, acc) in zip(top, labels, strict=True)]
        wrong = tuple(
            (lbl, ROOM_TYPES[t])
            for t, (lbl, _), good in zip(top, labels, ok, strict=True)
            if not good
        )
        rows.append(
            LabelMappingRow(
                mapper=name,
                top1_accuracy=float(np.mean(ok)),
                mse_mapping_only=mse(y @ w.T, truth),
                mse_end_to_end=mse(pred_types @ w.T, truth),
                wrong=wrong,
            )
        )
    return rows
