"""Training and evaluation of the RSN (Appendix C), pure apart from torch inside `train_mlp`.

`choose_and_fit` is what `seek rsn train` runs: it carves the validation split out of the
training objects (`mission.rsn.splits`), chooses the learning rate, the number of epochs,
the label head's L2 weight and the label mapper on that split only, then refits the MLP on
all training objects with the chosen values. It never sees the held-out set. `fit` trains
with given parameters; `evaluate` gives the held-out mean squared error of the 28 outputs;
`label_mapping_report` compares the label mappers on labels x objects.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from mission.rsn.dataset import ObjectRecord, normalize_object
from mission.rsn.encoder import TextEncoder
from mission.rsn.labels import (
    TEST_LABELS,
    VALIDATION_LABELS,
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
from mission.rsn.room_types import N_ROOM_TYPES, ROOM_TYPE_INDEX, ROOM_TYPES
from mission.rsn.splits import SPLIT_SEED, VALIDATION_FRACTION, Split, split_validation

Labels = Sequence[tuple[str, tuple[str, ...]]]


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
    mapper_name: MapperName = "learned"

    def mapper(self, name: MapperName) -> LabelMapper:
        if name == "learned":
            return self.label_head
        return SimilarityLabelMapper(self.prototypes, self.prototype_type)

    def network(self, encoder: TextEncoder, mapper: MapperName) -> RelationalSemanticNetwork:
        return RelationalSemanticNetwork(
            encoder, self.mlp, self.mapper(mapper), self.train_objects, self.train_embeddings
        )


def fit(
    encoder: TextEncoder,
    train: Sequence[ObjectRecord],
    params: TrainParams = TrainParams(),
    label_l2: float = 1e-3,
) -> FitResult:
    """Train with the given parameters (no choice made here)."""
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
        label_head=train_label_head(protos, ptype, l2=label_l2),
        params=params,
    )


@dataclass(frozen=True)
class ChoiceGrid:
    """The candidates `seek rsn train` chooses among (on the validation split)."""

    learning_rates: tuple[float, ...] = (1e-3, 2e-3, 4e-3)
    max_epochs: int = 2500
    epoch_step: int = 100
    label_l2: tuple[float, ...] = (1e-4, 1e-3, 1e-2)
    split_seed: int = SPLIT_SEED
    validation_fraction: float = VALIDATION_FRACTION


@dataclass(frozen=True)
class Choices:
    """What was chosen, the score of every candidate, and on which data."""

    lr: float
    epochs: int
    label_l2: float
    mapper: MapperName
    validation_mse: float
    mlp_curve: dict[str, list[tuple[int, float]]]
    mapper_scores: dict[str, float]
    chosen_on: str

    def as_dict(self) -> dict[str, Any]:
        return {
            "lr": self.lr,
            "epochs": self.epochs,
            "label_l2": self.label_l2,
            "mapper": self.mapper,
            "validation_mse": self.validation_mse,
            "mlp_curve": {k: [list(p) for p in v] for k, v in self.mlp_curve.items()},
            "mapper_scores": self.mapper_scores,
            "chosen_on": self.chosen_on,
        }


def choose_and_fit(
    encoder: TextEncoder,
    train: Sequence[ObjectRecord],
    grid: ChoiceGrid = ChoiceGrid(),
    params: TrainParams = TrainParams(),
    validation_labels: Labels = VALIDATION_LABELS,
    on_phase: Callable[[str], None] | None = None,
) -> tuple[FitResult, Choices, Split]:
    """Every choice on the validation split, then the refit on all training objects.

    1. Split the training objects (`split_validation`, seeded, by object).
    2. For each learning rate, train on the fit part up to `max_epochs` and read the
       validation MSE every `epoch_step` epochs; keep the (rate, epochs) with the lowest.
    3. Label mapper: the similarity mapper and the learned head at each L2 weight, scored by
       end-to-end MSE on `validation_labels` x validation objects (with the MLP of step 2).
    4. Refit the MLP on fit + validation objects with the chosen rate and epochs (the
       validation objects are training data too; only the choices are made on them).
    """
    split = split_validation(train, grid.split_seed, grid.validation_fraction)
    say = on_phase or (lambda _m: None)
    x_fit, y_fit = encode_objects(encoder, split.fit), targets(split.fit)
    x_val, y_val = encode_objects(encoder, split.validation), targets(split.validation)
    curves: dict[str, list[tuple[int, float]]] = {}
    best: tuple[float, float, int, MlpWeights] | None = None
    for lr in grid.learning_rates:
        say(f"validation curve, learning rate {lr:g} ({len(split.fit)} objects)")
        curve: list[tuple[int, float]] = []
        snap: dict[str, Any] = {}

        def watch(
            epoch: int,
            w: MlpWeights,
            curve: list[tuple[int, float]] = curve,
            snap: dict[str, Any] = snap,
        ) -> None:
            score = mse(w.forward(x_val), y_val)
            curve.append((epoch, score))
            if "score" not in snap or score < snap["score"]:
                snap.update(score=score, epoch=epoch, w=w)

        train_mlp(
            x_fit,
            y_fit,
            replace(params, lr=lr, epochs=grid.max_epochs),
            monitor=watch,
            monitor_every=grid.epoch_step,
        )
        curves[f"{lr:g}"] = curve
        if best is None or snap["score"] < best[0]:
            best = (float(snap["score"]), lr, int(snap["epoch"]), snap["w"])
    assert best is not None
    val_mse, lr, epochs, mlp_fit = best
    say("label mapper on the validation labels")
    phrases, ptype = prototype_phrases()
    protos = encoder.encode([normalize_label(p) for p in phrases])
    heads = {l2: train_label_head(protos, ptype, l2=l2) for l2 in grid.label_l2}
    candidates: dict[str, LabelMapper] = {"similarity": SimilarityLabelMapper(protos, ptype)}
    candidates.update({f"learned l2={l2:g}": h for l2, h in heads.items()})
    scores = {
        name: row.mse_end_to_end
        for name, row in mapping_rows(
            encoder, mlp_fit, split.validation, candidates, validation_labels
        ).items()
    }
    chosen = min(scores, key=lambda k: (scores[k], k))
    l2 = (
        float(chosen.split("=", 1)[1])
        if chosen.startswith("learned")
        else grid.label_l2[len(grid.label_l2) // 2]
    )
    mapper: MapperName = "learned" if chosen.startswith("learned") else "similarity"
    say(f"refit on all {len(train)} training objects ({epochs} epochs, learning rate {lr:g})")
    final_params = replace(params, lr=lr, epochs=epochs)
    x_all = encode_objects(encoder, train)
    mlp = train_mlp(x_all, targets(train), final_params)
    fitted = FitResult(
        mlp=mlp,
        train_objects=tuple(r.name for r in train),
        train_embeddings=x_all,
        prototypes=protos,
        prototype_type=ptype,
        label_head=heads.get(l2) or train_label_head(protos, ptype, l2=l2),
        params=final_params,
        mapper_name=mapper,
    )
    choices = Choices(
        lr=lr,
        epochs=epochs,
        label_l2=l2,
        mapper=mapper,
        validation_mse=val_mse,
        mlp_curve=curves,
        mapper_scores=scores,
        chosen_on=f"{split.describe()}; {len(validation_labels)} validation room labels",
    )
    return fitted, choices, split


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


def choose_knn_k(
    encoder: TextEncoder,
    train: Sequence[ObjectRecord],
    ks: Sequence[int] = (1, 3, 5, 10),
    split_seed: int = SPLIT_SEED,
    fraction: float = VALIDATION_FRACTION,
) -> int:
    """The k of the k-NN baseline with the lowest MSE on the validation split."""
    split = split_validation(train, split_seed, fraction)
    scores = {k: knn_baseline(encoder, split.fit, split.validation, k=k).mse for k in ks}
    return min(scores, key=lambda k: (scores[k], k))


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


def mapping_rows(
    encoder: TextEncoder,
    mlp: MlpWeights,
    objects: Sequence[ObjectRecord],
    mappers: Mapping[str, LabelMapper],
    labels: Labels,
) -> dict[str, LabelMappingRow]:
    """Each mapper on `labels` x `objects`.

    top-1 accuracy: the heaviest type is one a person accepts. mse_mapping_only: with the
    true per-type probabilities of the objects, P(obj in label) from the mapper's weights
    vs the primary type's true value (isolates the mapping). mse_end_to_end: the same with
    the MLP's per-type predictions (what the planner gets).
    """
    emb = encoder.encode([normalize_label(lbl) for lbl, _ in labels])
    y = targets(objects)[:, :N_ROOM_TYPES]  # (n_obj, 27)
    pred_types = mlp.forward(encode_objects(encoder, objects))[:, :N_ROOM_TYPES]
    gold = np.asarray([ROOM_TYPE_INDEX[acc[0]] for _, acc in labels])
    truth = y[:, gold]  # (n_obj, n_labels)
    norm = [normalize_label(lbl) for lbl, _ in labels]
    exact = exact_prototype_weights(norm)
    out: dict[str, LabelMappingRow] = {}
    for name, mapper in mappers.items():
        w = mapper.weights(emb)
        for i, row in exact.items():
            w[i] = row
        top = w.argmax(axis=1)
        ok = [ROOM_TYPES[t] in acc for t, (_, acc) in zip(top, labels, strict=True)]
        wrong = tuple(
            (lbl, ROOM_TYPES[t])
            for t, (lbl, _), good in zip(top, labels, ok, strict=True)
            if not good
        )
        out[name] = LabelMappingRow(
            mapper=name,
            top1_accuracy=float(np.mean(ok)),
            mse_mapping_only=mse(y @ w.T, truth),
            mse_end_to_end=mse(pred_types @ w.T, truth),
            wrong=wrong,
        )
    return out


def label_mapping_report(
    encoder: TextEncoder,
    fitted: FitResult,
    objects: Sequence[ObjectRecord],
    labels: Labels = TEST_LABELS,
) -> list[LabelMappingRow]:
    """Both mappers of a fitted RSN on `labels` (default: the test labels) x `objects`."""
    mappers: dict[str, LabelMapper] = {
        "similarity": fitted.mapper("similarity"),
        "learned": fitted.mapper("learned"),
    }
    rows = mapping_rows(encoder, fitted.mlp, objects, mappers, labels)
    return [rows["similarity"], rows["learned"]]
