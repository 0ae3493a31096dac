"""The MLP: numpy inference, seeded torch training."""

from __future__ import annotations

import numpy as np

from mission.rsn.dataset import ObjectRecord
from mission.rsn.encoder import CharTrigramEncoder
from mission.rsn.mlp import MlpWeights, TrainParams, train_mlp
from mission.rsn.training import FitResult, evaluate, mean_baseline, targets


def test_forward_shape_and_range() -> None:
    rng = np.random.default_rng(0)
    layers = tuple(
        (rng.normal(size=(a, b)).astype(np.float32) * 3, rng.normal(size=b).astype(np.float32))
        for a, b in [(8, 5), (5, 4), (4, 3), (3, 28)]
    )
    m = MlpWeights(layers)
    out = m.forward(rng.normal(size=(6, 8)) * 100)
    assert out.shape == (6, 28)
    assert np.all((out >= 0) & (out <= 1))
    assert m.n_params == sum(w.size + b.size for w, b in layers)


def test_three_hidden_layers(trigram_fit: FitResult) -> None:
    assert len(trigram_fit.mlp.layers) == 4
    assert trigram_fit.mlp.out_dim == 28


def test_training_is_seeded(train_records: list[ObjectRecord]) -> None:
    enc = CharTrigramEncoder(64)
    recs = train_records[:30]
    x, y = enc.encode([r.name for r in recs]), targets(recs)
    p = TrainParams(hidden=(16, 16, 16), epochs=30, seed=7)
    a, b = train_mlp(x, y, p), train_mlp(x, y, p)
    for (wa, ba), (wb, bb) in zip(a.layers, b.layers, strict=True):
        assert np.array_equal(wa, wb) and np.array_equal(ba, bb)
    c = train_mlp(x, y, TrainParams(hidden=(16, 16, 16), epochs=30, seed=8))
    assert not np.array_equal(a.layers[0][0], c.layers[0][0])


def test_mlp_fits_training_set_better_than_mean(
    trigram_fit: FitResult, train_records: list[ObjectRecord]
) -> None:
    enc = CharTrigramEncoder()
    fitted = evaluate("tri", enc, trigram_fit.mlp, train_records)
    base = mean_baseline(train_records, train_records)
    assert fitted.mse < 0.7 * base.mse
