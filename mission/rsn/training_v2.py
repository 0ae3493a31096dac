"""Training and evaluation of the RSN v2 (`mission.rsn.prior_model`); pure apart from torch.

`choose_and_fit_v2` is what `seek rsn train` runs on the v2 data: it splits the training
objects (seeded, by object; `mission.rsn.splits.split_validation` rule), then, on the
validation part only, chooses k for the k-NN, the MLP's number of epochs (validation
curve), each candidate's temperature, and which of mean / k-NN / MLP ships (the lowest
validation MSE; the MLP ships only if it beats the simpler ones). It then refits the chosen
kind on all training objects; the temperature stays the one fitted on validation.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mission.rsn.dataset import normalize_object
from mission.rsn.encoder import TextEncoder
from mission.rsn.metrics import expected_brier
from mission.rsn.mlp import MlpWeights
from mission.rsn.presence import PresenceRecord, targets_v2
from mission.rsn.prior_model import (
    N_PRESENCE,
    ModelKind,
    PriorModel,
    fit_temperature,
    train_prevalence_mlp,
)
from mission.rsn.splits import SPLIT_SEED, VALIDATION_FRACTION, in_validation


def encode_records(encoder: TextEncoder, records: Sequence[PresenceRecord]) -> np.ndarray:
    return encoder.encode([normalize_object(r.name) for r in records])


def mse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean((np.asarray(a) - np.asarray(b)) ** 2))


@dataclass(frozen=True)
class GridV2:
    ks: tuple[int, ...] = (1, 3, 5, 10, 20)
    max_epochs: int = 800
    epoch_step: int = 100
    lr: float = 2e-3
    hidden: tuple[int, ...] = (256, 128)
    kinds: tuple[ModelKind, ...] = ("mean", "knn", "mlp")
    split_seed: int = SPLIT_SEED
    validation_fraction: float = VALIDATION_FRACTION


@dataclass(frozen=True)
class ChoicesV2:
    kind: ModelKind
    k: int
    epochs: int
    temperature: float
    scores: dict[str, float]  # validation MSE per candidate (after its temperature)
    temperatures: dict[str, float]
    mlp_curve: list[tuple[int, float]]
    validation_objects: tuple[str, ...]
    chosen_on: str

    def as_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["mlp_curve"] = [list(p) for p in self.mlp_curve]
        d["validation_objects"] = list(self.validation_objects)
        return d


@dataclass(frozen=True)
class FitV2:
    model: PriorModel
    train_objects: tuple[str, ...]
    choices: ChoicesV2
    extra: dict[str, Any] = field(default_factory=dict)


def _calibrated_mse(model: PriorModel, x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(temperature fitted on (x, y), MSE of all outputs with it)."""
    if model.kind == "mean":
        return 1.0, mse(model.predict(x), y)
    zp, _ = model.raw_logits(x)
    t = fit_temperature(zp, y[:, :N_PRESENCE])
    cal = PriorModel(model.kind, model.train_embeddings, model.train_targets, model.k, t, model.mlp)
    return t, mse(cal.predict(x), y)


def choose_and_fit_v2(
    encoder: TextEncoder,
    train: Sequence[PresenceRecord],
    grid: GridV2 = GridV2(),
    seed: int = 0,
    on_phase: Callable[[str], None] | None = None,
) -> FitV2:
    say = on_phase or (lambda _m: None)
    val = [r for r in train if in_validation(r.name, grid.split_seed, grid.validation_fraction)]
    fit = [r for r in train if not in_validation(r.name, grid.split_seed, grid.validation_fraction)]
    if not val or not fit:
        raise ValueError(f"validation split of {len(train)} objects leaves an empty part")
    say(f"encoding {len(train)} training objects")
    x_all = encode_records(encoder, train)
    y_all = targets_v2(train)
    is_val = np.asarray(
        [in_validation(r.name, grid.split_seed, grid.validation_fraction) for r in train]
    )
    x_fit, y_fit, x_val, y_val = x_all[~is_val], y_all[~is_val], x_all[is_val], y_all[is_val]
    scores: dict[str, float] = {}
    temps: dict[str, float] = {}
    curve: list[tuple[int, float]] = []
    snap: dict[str, Any] = {}
    best_k, best_epochs = grid.ks[0], grid.max_epochs
    if "mean" in grid.kinds:
        temps["mean"], scores["mean"] = _calibrated_mse(
            PriorModel("mean", x_fit, y_fit), x_val, y_val
        )
    if "knn" in grid.kinds:
        say("k-NN: k on the validation split")
        knn_scores = {}
        for k in grid.ks:
            t, s = _calibrated_mse(PriorModel("knn", x_fit, y_fit, k=k), x_val, y_val)
            knn_scores[k] = (s, t)
        best_k = min(knn_scores, key=lambda k: (knn_scores[k][0], k))
        scores["knn"], temps["knn"] = knn_scores[best_k]
        for k, (s, t) in knn_scores.items():
            scores[f"knn k={k}"] = s
            temps[f"knn k={k}"] = t
    if "mlp" in grid.kinds:
        say(f"MLP: validation curve to {grid.max_epochs} epochs ({len(fit)} objects)")

        def watch(epoch: int, w: MlpWeights) -> None:
            m = PriorModel("mlp", x_fit, y_fit, mlp=w)
            t, s = _calibrated_mse(m, x_val, y_val)
            curve.append((epoch, s))
            if "s" not in snap or s < snap["s"]:
                snap.update(s=s, t=t, epoch=epoch, w=w)

        train_prevalence_mlp(
            x_fit,
            y_fit,
            grid.hidden,
            grid.max_epochs,
            grid.lr,
            seed=seed,
            monitor=watch,
            monitor_every=grid.epoch_step,
        )
        scores["mlp"], temps["mlp"], best_epochs = snap["s"], snap["t"], snap["epoch"]
    kinds = [k for k in ("mean", "knn", "mlp") if k in scores]
    # The simpler kind wins ties: mean, then k-NN, then the MLP.
    kind: ModelKind = min(kinds, key=lambda k: (scores[k], kinds.index(k)))  # type: ignore[assignment]
    say(f"refit '{kind}' on all {len(train)} training objects")
    mlp = None
    if kind == "mlp":
        mlp = train_prevalence_mlp(x_all, y_all, grid.hidden, best_epochs, grid.lr, seed=seed)
    model = PriorModel(kind, x_all, y_all, k=best_k, temperature=temps[kind], mlp=mlp)
    choices = ChoicesV2(
        kind=kind,
        k=best_k,
        epochs=best_epochs,
        temperature=temps[kind],
        scores=scores,
        temperatures=temps,
        mlp_curve=curve,
        validation_objects=tuple(r.name for r in val),
        chosen_on=(
            f"validation split: {len(val)} of {len(train)} training objects "
            f"(seed {grid.split_seed}, fraction {grid.validation_fraction})"
        ),
    )
    extra: dict[str, Any] = {}
    if "w" in snap:
        # The MLP of the validation curve (fit part only), for reports of a kind not shipped.
        extra["mlp_fit_part"] = PriorModel(
            "mlp", x_fit, y_fit, temperature=temps["mlp"], mlp=snap["w"]
        )
    return FitV2(
        model=model, train_objects=tuple(r.name for r in train), choices=choices, extra=extra
    )


@dataclass(frozen=True)
class HeldoutRowV2:
    model: str
    mse: float
    mse_presence: float
    mse_visible: float
    brier: float  # expected Brier of the presence values (see metrics.expected_brier)

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def heldout_row(name: str, model: PriorModel, x: np.ndarray, y: np.ndarray) -> HeldoutRowV2:
    p = model.predict(x)
    return HeldoutRowV2(
        model=name,
        mse=mse(p, y),
        mse_presence=mse(p[:, :N_PRESENCE], y[:, :N_PRESENCE]),
        mse_visible=mse(p[:, N_PRESENCE], y[:, N_PRESENCE]),
        brier=expected_brier(p[:, :N_PRESENCE], y[:, :N_PRESENCE]),
    )
