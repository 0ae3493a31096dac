"""RSN v2 model: object embedding -> P(object in a room of type r, building of type b).

Three candidates, one of which ships (chosen on the validation split by `seek rsn train`;
`mission.rsn.training_v2`):

- `mean`: the training mean of every output (what any model has to beat).
- `knn`: the similarity-weighted mean, in logit space, of the k nearest training objects'
  values. Averaging logits rather than probabilities keeps a rare object's neighbours'
  rarity (two objects at 0.01 and 0.3 average to 0.06, not 0.16).
- `shrink`: the k-NN's answer shrunk toward the training mean (`Shrinkage`):
  p = a(s) p_knn + (1 - a(s)) p_mean in probability space, or the same blend of logits,
  where s is the object's highest cosine similarity to any training object and a(s) falls
  from `weight` to 0 as s falls to `floor` (constant `weight` without a floor). This is the
  explicit prevalence term of the k-NN: an object unlike anything known gets the average
  prevalence rather than a confident neighbour's. Its k, temperature, weight, floor and
  space are chosen together on the validation folds (`training_v2.choose_shrinkage`).
- `mlp`: three dense layers with an explicit prevalence term:
  logit p(o, b, r) = prevalence(o) + shape(o)[b, r]; `prevalence` is its own output,
  trained toward the object's mean logit over all (b, r) as well as through the presence
  loss, so an unseen object inherits how common its kind is separately from where it is.

Every candidate's presence logits are divided by a temperature fitted on the validation
split (temperature scaling, one scalar; `p_visible` is not rescaled). Outputs are
`N_BUILDING * N_ROOMS` presence probabilities (building-major, `presence.
PRESENCE_BUILDING_TYPES` x `EXTENDED_ROOM_TYPES`) then `p_visible`. Inference is numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from mission.rsn.mlp import MlpWeights
from mission.rsn.presence import N_BUILDING, N_ROOMS

ModelKind = Literal["mlp", "knn", "mean", "shrink"]
BlendSpace = Literal["probability", "logit"]
N_PRESENCE = N_BUILDING * N_ROOMS
LOGIT_EPS = 0.005  # targets are clipped to [eps, 1 - eps] before taking logits
# An embedding this close to a training object's is that object (float16 storage noise).
SAME_OBJECT_COSINE = 0.999


def logit(p: np.ndarray) -> np.ndarray:
    q = np.clip(np.asarray(p, dtype=np.float32), LOGIT_EPS, 1.0 - LOGIT_EPS)
    return np.log(q / (1.0 - q)).astype(np.float32)


def sigmoid(z: np.ndarray) -> np.ndarray:
    return (1.0 / (1.0 + np.exp(-np.clip(z, -60.0, 60.0)))).astype(np.float32)


def _dense(layers: tuple[tuple[np.ndarray, np.ndarray], ...], x: np.ndarray) -> np.ndarray:
    h = np.asarray(x, dtype=np.float32)
    for k, (w, b) in enumerate(layers):
        h = h @ w + b
        if k < len(layers) - 1:
            h = np.maximum(h, 0.0)
    return h


def mlp_logits(mlp: MlpWeights, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(presence logits (n, N_PRESENCE), p_visible logits (n,)) of the prevalence MLP.

    The last layer has 1 + N_PRESENCE + 1 outputs: prevalence, shape, p_visible.
    """
    out = _dense(mlp.layers, x)
    return out[:, :1] + out[:, 1 : 1 + N_PRESENCE], out[:, 1 + N_PRESENCE]


@dataclass(frozen=True)
class Shrinkage:
    """How far a `shrink` model trusts its k-NN: a(s) = weight * ramp(s), where s is the
    query's highest cosine similarity to a training object and ramp(s) = clip((s - floor)
    / (1 - floor), 0, 1), or 1 when `floor` is None. a = 1: the k-NN; a = 0: the mean."""

    weight: float = 1.0
    floor: float | None = None
    space: BlendSpace = "probability"

    def __post_init__(self) -> None:
        if not 0.0 <= self.weight <= 1.0:
            raise ValueError(f"shrinkage weight {self.weight} is outside [0, 1]")
        if self.floor is not None and not -1.0 <= self.floor < 1.0:
            raise ValueError(f"shrinkage floor {self.floor} is outside [-1, 1)")
        if self.space not in ("probability", "logit"):
            raise ValueError(f"shrinkage space {self.space!r}: probability or logit")

    def trust(self, max_similarity: np.ndarray) -> np.ndarray:
        """(n,) blend weight a(s) in [0, 1] of the k-NN for each query."""
        s = np.asarray(max_similarity, dtype=np.float32)
        if self.floor is None:
            return np.full(s.shape, self.weight, dtype=np.float32)
        ramp = np.clip((s - self.floor) / (1.0 - self.floor), 0.0, 1.0)
        return (self.weight * ramp).astype(np.float32)

    def blend(
        self,
        knn: np.ndarray,
        mean: np.ndarray,
        max_similarity: np.ndarray,
        logits: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """(n, o) blend of the k-NN's probabilities `knn` (n, o) with the mean (o,) or
        (n, o). `logits` = (logit(knn), logit(mean)) when the caller has them (a grid
        search reuses them across weights)."""
        a = self.trust(max_similarity)[:, None]
        if self.space == "probability":
            return np.clip(a * knn + (1.0 - a) * mean, 0.0, 1.0).astype(np.float32)
        zk, zm = logits if logits is not None else (logit(knn), logit(mean))
        return sigmoid(a * zk + (1.0 - a) * zm)

    def as_dict(self) -> dict[str, float | str | None]:
        return {"weight": self.weight, "floor": self.floor, "space": self.space}


@dataclass(frozen=True)
class PriorModel:
    """The shipped predictor; `predict(emb)` -> (n, N_PRESENCE + 1) probabilities."""

    kind: ModelKind
    train_embeddings: np.ndarray  # (n_train, dim), unit rows
    train_targets: np.ndarray  # (n_train, N_PRESENCE + 1), probabilities
    k: int = 5
    temperature: float = 1.0
    mlp: MlpWeights | None = None
    shrink: Shrinkage | None = None  # kind "shrink" only
    _train_logits: np.ndarray = field(init=False, repr=False, compare=False)
    _mean: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind == "shrink" and self.shrink is None:
            raise ValueError("a 'shrink' model needs its Shrinkage")
        object.__setattr__(self, "_train_logits", logit(self.train_targets))
        object.__setattr__(self, "_mean", self.train_targets.mean(axis=0).astype(np.float32))

    def raw_logits(self, emb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Uncalibrated (presence logits, p_visible logits) for unit embeddings (n, dim).
        For `shrink`, the k-NN's (the blend with the mean comes after the temperature)."""
        x = np.asarray(emb, dtype=np.float32)
        if self.kind == "mean":
            n = x.shape[0]
            return (
                np.repeat(logit(self._mean[None, :N_PRESENCE]), n, axis=0),
                np.repeat(logit(self._mean[None, N_PRESENCE:]), n, axis=0)[:, 0],
            )
        if self.kind in ("knn", "shrink"):
            sims = x @ self.train_embeddings.T
            k = min(self.k, sims.shape[1])
            idx = np.argpartition(-sims, k - 1, axis=1)[:, :k]
            w = np.maximum(np.take_along_axis(sims, idx, axis=1), 0.0) + 1e-6
            w = w / w.sum(axis=1, keepdims=True)
            z = np.einsum("nk,nko->no", w, self._train_logits[idx])
            return z[:, :N_PRESENCE], z[:, N_PRESENCE]
        assert self.mlp is not None
        return mlp_logits(self.mlp, x)

    def predict(self, emb: np.ndarray) -> np.ndarray:
        """Probabilities. The k-NN, its shrunk form and the MLP answer a training object
        (the same embedding) from that object's own values: the data written for it, not
        an average that includes its neighbours, a blend with the mean nor a fit that
        smooths it. The models are for objects they never saw (which is all the
        validation split can score: a validation object is never in the part its model
        was fitted on)."""
        if self.kind == "mean":
            return np.repeat(self._mean[None, :], np.asarray(emb).shape[0], axis=0)
        zp, zv = self.raw_logits(emb)
        out = np.concatenate([sigmoid(zp / self.temperature), sigmoid(zv)[:, None]], axis=1)
        sims = np.asarray(emb, dtype=np.float32) @ self.train_embeddings.T
        best = sims.argmax(axis=1)
        top = sims[np.arange(len(best)), best]
        if self.kind == "shrink":
            assert self.shrink is not None
            out = self.shrink.blend(out, self._mean, top)
        own = top >= SAME_OBJECT_COSINE
        out[own] = self.train_targets[best[own]]
        return out

    @property
    def n_params(self) -> int:
        return self.mlp.n_params if (self.kind == "mlp" and self.mlp is not None) else 0


def fit_temperature(
    zp: np.ndarray, y: np.ndarray, grid: tuple[float, ...] = tuple(np.geomspace(0.5, 3.0, 26))
) -> float:
    """The temperature in `grid` with the lowest MSE (Brier against the presence values)."""
    scores = {float(t): float(np.mean((sigmoid(zp / t) - y) ** 2)) for t in grid}
    return min(scores, key=lambda t: (scores[t], abs(t - 1.0)))


def train_prevalence_mlp(
    x: np.ndarray,
    y: np.ndarray,
    hidden: tuple[int, ...] = (256, 128),
    epochs: int = 600,
    lr: float = 2e-3,
    weight_decay: float = 1e-4,
    prevalence_weight: float = 0.1,
    noise_std: float = 0.02,
    seed: int = 0,
    monitor: object = None,
    monitor_every: int = 50,
) -> MlpWeights:
    """Full-batch Adam on soft binary cross-entropy (presence and p_visible) plus the
    prevalence head's squared error to the object's mean presence logit. One torch thread,
    seeded: same inputs, same weights. `monitor(epoch, weights)` as in `mlp.train_mlp`."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(seed)
        gen = torch.Generator().manual_seed(seed)
        xt = torch.as_tensor(np.asarray(x, dtype=np.float32))
        yt = torch.as_tensor(np.asarray(y, dtype=np.float32))
        yp, yv = yt[:, :N_PRESENCE], yt[:, N_PRESENCE]
        prev_target = torch.as_tensor(logit(y[:, :N_PRESENCE]).mean(axis=1))
        dims = [xt.shape[1], *hidden, 1 + N_PRESENCE + 1]
        mods: list[torch.nn.Module] = []
        for k in range(len(dims) - 1):
            mods.append(torch.nn.Linear(dims[k], dims[k + 1]))
            if k < len(dims) - 2:
                mods.append(torch.nn.ReLU())
        net = torch.nn.Sequential(*mods)
        opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=weight_decay)
        bce = torch.nn.functional.binary_cross_entropy_with_logits

        def weights() -> MlpWeights:
            return MlpWeights(
                tuple(
                    (m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
                    for m in net
                    if isinstance(m, torch.nn.Linear)
                )
            )

        for epoch in range(1, epochs + 1):
            xin = xt
            if noise_std > 0:
                noise = torch.randn(xt.shape, generator=gen) * noise_std
                xin = torch.nn.functional.normalize(xt + noise, dim=1)
            out = net(xin)
            prev = out[:, 0]
            zp = prev[:, None] + out[:, 1 : 1 + N_PRESENCE]
            loss = (
                bce(zp, yp)
                + bce(out[:, -1], yv) / N_BUILDING
                + prevalence_weight * ((prev - prev_target) ** 2).mean()
            )
            opt.zero_grad()
            loss.backward()
            opt.step()
            if monitor is not None and (epoch % monitor_every == 0 or epoch == epochs):
                monitor(epoch, weights())  # type: ignore[operator]
        return weights()
    finally:
        torch.set_num_threads(threads)
