"""Training and evaluation of the RSN v2 (`mission.rsn.prior_model`); pure apart from torch.

`choose_and_fit_v2` is what `seek rsn train` runs on the v2 data: it cuts validation folds
out of the training objects (`GridV2.validation`: by default whole categories per fold,
as the held-out set is whole new categories; or one seeded split by object), then, on the
validation objects only (pooled over the folds, each predicted by a model fitted on the
rest), chooses k for the k-NN, the shrinkage of a k-NN toward the training mean (its k,
temperature, weight, similarity floor and blend space together: `choose_shrinkage`), the
MLP's number of epochs (validation curve), each candidate's temperature, and which of
mean / k-NN / shrunk k-NN / MLP ships (the lowest validation MSE; a tie goes to the
simpler, in that order). It then refits the chosen kind on all
training objects; the temperature stays the one fitted on validation.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from mission.rsn.dataset import normalize_object
from mission.rsn.encoder import TextEncoder
from mission.rsn.metrics import expected_brier
from mission.rsn.mlp import MlpWeights
from mission.rsn.presence import HELDOUT_CATEGORIES, PresenceRecord, split_heldout, targets_v2
from mission.rsn.prior_model import (
    N_PRESENCE,
    SAME_OBJECT_COSINE,
    BlendSpace,
    ModelKind,
    PriorModel,
    Shrinkage,
    fit_temperature,
    logit,
    sigmoid,
    train_prevalence_mlp,
)
from mission.rsn.splits import (
    NEAR_DUPLICATE_COSINE_V2,
    SPLIT_SEED,
    VALIDATION_FRACTION,
    category_folds,
    in_validation,
)


def encode_records(encoder: TextEncoder, records: Sequence[PresenceRecord]) -> np.ndarray:
    return encoder.encode([normalize_object(r.name) for r in records])


def mse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean((np.asarray(a) - np.asarray(b)) ** 2))


ValidationKind = Literal["categories", "objects"]


@dataclass(frozen=True)
class GridV2:
    ks: tuple[int, ...] = (1, 3, 5, 10, 20)
    max_epochs: int = 800
    epoch_step: int = 100
    lr: float = 2e-3
    lrs: tuple[float, ...] = ()  # learning rates tried, chosen on validation; () = (lr,)
    hidden: tuple[int, ...] = (256, 128)
    kinds: tuple[ModelKind, ...] = ("mean", "knn", "shrink", "mlp")
    # the shrunk k-NN's grid (with `ks` and `temperatures`): a(s) = weight * ramp(s)
    shrink_weights: tuple[float, ...] = tuple(round(0.1 * i, 1) for i in range(11))
    shrink_floors: tuple[float | None, ...] = (None, 0.0, 0.2, 0.4, 0.6)
    shrink_spaces: tuple[BlendSpace, ...] = ("probability", "logit")
    temperatures: tuple[float, ...] = tuple(float(t) for t in np.geomspace(0.5, 3.0, 26))
    split_seed: int = SPLIT_SEED
    validation_fraction: float = VALIDATION_FRACTION  # validation "objects" only
    # "categories": whole categories held out per fold, as the held-out set is built
    # (`mission.rsn.splits.category_folds`; near-duplicates of the fit part stay in it);
    # "objects": one seeded split by object name (what chose the first v2 checkpoint).
    validation: ValidationKind = "categories"
    folds: int = 5
    near_duplicate_cosine: float = NEAR_DUPLICATE_COSINE_V2
    # never validation categories: their training members are, by construction, the
    # near-duplicates of other training objects left over from the held-out split
    exclude_categories: tuple[str, ...] = HELDOUT_CATEGORIES


@dataclass(frozen=True)
class Fold:
    """One validation fold: indices into the training records."""

    fit: np.ndarray
    val: np.ndarray
    categories: tuple[str, ...] = ()
    moved: tuple[tuple[str, str, float], ...] = ()  # near-duplicates kept in the fit part

    def as_dict(self) -> dict[str, Any]:
        return {
            "categories": list(self.categories),
            "fit_objects": int(len(self.fit)),
            "validation_objects": int(len(self.val)),
            "near_duplicates_kept_in_fit": len(self.moved),
        }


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
    folds: tuple[dict[str, Any], ...] = ()
    lr: float = 2e-3  # the MLP's learning rate (chosen when `GridV2.lrs` has several)
    mlp_curves: dict[str, list[tuple[int, float]]] = field(default_factory=dict)  # per rate
    # the shrunk k-NN's choice: k, temperature, weight, floor, space, validation MSE
    shrink: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["mlp_curve"] = [list(p) for p in self.mlp_curve]
        d["validation_objects"] = list(self.validation_objects)
        d["folds"] = [dict(f) for f in self.folds]
        d["mlp_curves"] = {k: [list(p) for p in v] for k, v in self.mlp_curves.items()}
        d["shrink"] = dict(self.shrink)
        return d


@dataclass(frozen=True)
class FitV2:
    model: PriorModel
    train_objects: tuple[str, ...]
    choices: ChoicesV2
    extra: dict[str, Any] = field(default_factory=dict)


def validation_folds(
    encoder: TextEncoder, train: Sequence[PresenceRecord], grid: GridV2
) -> list[Fold]:
    """The folds `choose_and_fit_v2` validates on (see `GridV2.validation`)."""
    if grid.validation == "objects":
        is_val = np.asarray(
            [in_validation(r.name, grid.split_seed, grid.validation_fraction) for r in train]
        )
        return [Fold(fit=np.flatnonzero(~is_val), val=np.flatnonzero(is_val))]
    if grid.validation != "categories":
        raise ValueError(f"validation {grid.validation!r}: choose 'categories' or 'objects'")
    counts: dict[str, int] = {}
    for r in train:
        counts[r.category] = counts.get(r.category, 0) + 1
    groups = category_folds(counts, grid.folds, grid.split_seed, grid.exclude_categories)
    names = sorted({normalize_object(n) for r in train for n in r.names})
    emb = dict(zip(names, encoder.encode(names), strict=True))
    index = {r.name: i for i, r in enumerate(train)}
    folds = []
    for cats in groups:
        sp = split_heldout(train, emb, grid.near_duplicate_cosine, cats)
        val = np.asarray(sorted(index[r.name] for r in sp.heldout), dtype=np.int64)
        fit = np.asarray(sorted(index[r.name] for r in sp.train), dtype=np.int64)
        folds.append(Fold(fit=fit, val=val, categories=cats, moved=sp.moved))
    return folds


def _with_temperature(model: PriorModel, t: float) -> PriorModel:
    return PriorModel(
        model.kind,
        model.train_embeddings,
        model.train_targets,
        model.k,
        t,
        model.mlp,
        model.shrink,
    )


@dataclass(frozen=True)
class ShrinkChoice:
    k: int
    temperature: float
    shrinkage: Shrinkage
    score: float  # pooled validation MSE of all outputs

    def as_dict(self) -> dict[str, Any]:
        return {
            "k": self.k,
            "temperature": self.temperature,
            "score": self.score,
            **self.shrinkage.as_dict(),
        }


def choose_shrinkage(
    parts: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], grid: GridV2
) -> ShrinkChoice:
    """The shrunk k-NN with the lowest pooled validation MSE over `grid`'s ks x
    temperatures x weights x floors x spaces. `parts` = per fold (fit embeddings, fit
    targets, validation embeddings, validation targets); each fold's validation objects are
    predicted by the k-NN and the mean of its fit part only. A training object is never
    scored (its own values would answer it), so the blend is chosen for unseen objects.
    A tie goes to the first in grid order (deterministic)."""
    y = np.concatenate([p[3] for p in parts])
    means = np.concatenate(
        [np.repeat(p[1].mean(axis=0, keepdims=True), len(p[3]), axis=0) for p in parts]
    ).astype(np.float32)
    z_means = logit(means)
    sims = [p[2] @ p[0].T for p in parts]
    top = np.concatenate([m.max(axis=1) for m in sims])
    # as `PriorModel.predict`: a validation object with a fit object's very embedding is
    # answered by that object's values, whatever the blend
    own = top >= SAME_OBJECT_COSINE
    own_values = np.concatenate([p[1][m.argmax(axis=1)] for p, m in zip(parts, sims, strict=True)])
    best: ShrinkChoice | None = None
    for k in grid.ks:
        z = [PriorModel("knn", xf, yf, k=k).raw_logits(xv) for xf, yf, xv, _ in parts]
        zp = np.concatenate([a for a, _ in z])
        pv = sigmoid(np.concatenate([b for _, b in z]))[:, None]
        for t in grid.temperatures:
            knn = np.concatenate([sigmoid(zp / t), pv], axis=1)
            zs = (logit(knn), z_means)
            for space in grid.shrink_spaces:
                for floor in grid.shrink_floors:
                    for w in grid.shrink_weights:
                        sh = Shrinkage(weight=w, floor=floor, space=space)
                        pred = sh.blend(knn, means, top, zs)
                        pred[own] = own_values[own]
                        score = mse(pred, y)
                        if best is None or score < best.score:
                            best = ShrinkChoice(k, t, sh, score)
    assert best is not None
    return best


def _pooled_mse(
    models: Sequence[PriorModel], xs: Sequence[np.ndarray], ys: Sequence[np.ndarray]
) -> tuple[float, float]:
    """(temperature, MSE of all outputs) over the validation objects of every fold: one
    temperature fitted on the pooled presence logits, each fold predicted by its model."""
    y = np.concatenate(list(ys))
    if models[0].kind == "mean":
        return 1.0, mse(np.concatenate([m.predict(x) for m, x in zip(models, xs, strict=True)]), y)
    zp = np.concatenate([m.raw_logits(x)[0] for m, x in zip(models, xs, strict=True)])
    t = fit_temperature(zp, y[:, :N_PRESENCE])
    pred = [_with_temperature(m, t).predict(x) for m, x in zip(models, xs, strict=True)]
    return t, mse(np.concatenate(pred), y)


def choose_and_fit_v2(
    encoder: TextEncoder,
    train: Sequence[PresenceRecord],
    grid: GridV2 = GridV2(),
    seed: int = 0,
    on_phase: Callable[[str], None] | None = None,
) -> FitV2:
    say = on_phase or (lambda _m: None)
    folds = validation_folds(encoder, train, grid)
    if any(len(f.val) == 0 or len(f.fit) == 0 for f in folds):
        raise ValueError(f"validation split of {len(train)} objects leaves an empty part")
    say(f"encoding {len(train)} training objects")
    x_all = encode_records(encoder, train)
    y_all = targets_v2(train)
    parts = [(x_all[f.fit], y_all[f.fit], x_all[f.val], y_all[f.val]) for f in folds]
    x_vals, y_vals = [p[2] for p in parts], [p[3] for p in parts]
    scores: dict[str, float] = {}
    temps: dict[str, float] = {}
    curve: list[tuple[int, float]] = []
    snap: dict[str, Any] = {}
    best_k, best_epochs = grid.ks[0], grid.max_epochs
    if "mean" in grid.kinds:
        temps["mean"], scores["mean"] = _pooled_mse(
            [PriorModel("mean", xf, yf) for xf, yf, _, _ in parts], x_vals, y_vals
        )
    if "knn" in grid.kinds:
        say("k-NN: k on the validation split")
        knn_scores = {}
        for k in grid.ks:
            ms = [PriorModel("knn", xf, yf, k=k) for xf, yf, _, _ in parts]
            t, s = _pooled_mse(ms, x_vals, y_vals)
            knn_scores[k] = (s, t)
        best_k = min(knn_scores, key=lambda k: (knn_scores[k][0], k))
        scores["knn"], temps["knn"] = knn_scores[best_k]
        for k, (s, t) in knn_scores.items():
            scores[f"knn k={k}"] = s
            temps[f"knn k={k}"] = t
    shrink: ShrinkChoice | None = None
    if "shrink" in grid.kinds:
        say("shrunk k-NN: k, temperature and blend with the mean on the validation split")
        shrink = choose_shrinkage(parts, grid)
        scores["shrink"], temps["shrink"] = shrink.score, shrink.temperature
    best_lr = grid.lr
    curves: dict[str, list[tuple[int, float]]] = {}
    if "mlp" in grid.kinds:
        # per learning rate and fold, the MLP's weights at every `epoch_step`; each
        # (rate, epochs) scored pooled over the folds
        for lr in grid.lrs or (grid.lr,):
            at: list[dict[int, MlpWeights]] = []
            for i, (xf, yf, _, _) in enumerate(parts):
                say(
                    f"MLP, learning rate {lr:g}: validation curve to {grid.max_epochs} epochs "
                    f"(fold {i + 1} of {len(parts)}, {len(xf)} objects)"
                )
                got: dict[int, MlpWeights] = {}

                def watch(epoch: int, w: MlpWeights, got: dict[int, MlpWeights] = got) -> None:
                    got[epoch] = w

                train_prevalence_mlp(
                    xf,
                    yf,
                    grid.hidden,
                    grid.max_epochs,
                    lr,
                    seed=seed,
                    monitor=watch,
                    monitor_every=grid.epoch_step,
                )
                at.append(got)
            this: list[tuple[int, float]] = []
            for epoch in sorted(at[0]):
                ms = [
                    PriorModel("mlp", xf, yf, mlp=a[epoch])
                    for a, (xf, yf, _, _) in zip(at, parts, strict=True)
                ]
                t, s = _pooled_mse(ms, x_vals, y_vals)
                this.append((epoch, s))
                if "s" not in snap or s < snap["s"]:
                    snap.update(s=s, t=t, epoch=epoch, w=at[0][epoch], lr=lr)
            curves[f"{lr:g}"] = this
        scores["mlp"], temps["mlp"], best_epochs = snap["s"], snap["t"], snap["epoch"]
        best_lr = snap["lr"]
        curve = curves[f"{best_lr:g}"]
    kinds = [k for k in ("mean", "knn", "shrink", "mlp") if k in scores]
    # The simpler kind wins ties: mean, then k-NN, then the shrunk k-NN, then the MLP.
    kind: ModelKind = min(kinds, key=lambda k: (scores[k], kinds.index(k)))  # type: ignore[assignment]
    say(f"refit '{kind}' on all {len(train)} training objects")
    mlp = None
    if kind == "mlp":
        mlp = train_prevalence_mlp(x_all, y_all, grid.hidden, best_epochs, best_lr, seed=seed)
    if kind == "shrink":
        assert shrink is not None
        model = PriorModel(
            kind,
            x_all,
            y_all,
            k=shrink.k,
            temperature=shrink.temperature,
            shrink=shrink.shrinkage,
        )
    else:
        model = PriorModel(kind, x_all, y_all, k=best_k, temperature=temps[kind], mlp=mlp)
    n_val = sum(len(f.val) for f in folds)
    if grid.validation == "objects":
        chosen_on = (
            f"validation split: {n_val} of {len(train)} training objects "
            f"(seed {grid.split_seed}, fraction {grid.validation_fraction})"
        )
    else:
        chosen_on = (
            f"validation by category: {len(folds)} folds of whole categories, "
            f"{n_val} of {len(train)} training objects validated (split seed "
            f"{grid.split_seed}; near-duplicates at cosine >= {grid.near_duplicate_cosine} "
            f"kept in the fit part; never {', '.join(grid.exclude_categories)})"
        )
    choices = ChoicesV2(
        kind=kind,
        k=best_k,
        epochs=best_epochs,
        temperature=temps[kind],
        scores=scores,
        temperatures=temps,
        mlp_curve=curve,
        lr=best_lr,
        mlp_curves=curves,
        shrink=shrink.as_dict() if shrink is not None else {},
        validation_objects=tuple(train[int(i)].name for f in folds for i in f.val),
        chosen_on=chosen_on,
        folds=tuple(f.as_dict() for f in folds) if grid.validation == "categories" else (),
    )
    extra: dict[str, Any] = {}
    if "w" in snap:
        # The MLP of the validation curve (first fold's fit part), for reports of a kind
        # not shipped.
        xf, yf = parts[0][0], parts[0][1]
        extra["mlp_fit_part"] = PriorModel("mlp", xf, yf, temperature=temps["mlp"], mlp=snap["w"])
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
