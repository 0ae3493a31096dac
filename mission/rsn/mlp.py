"""The RSN's MLP: object embedding -> 27 room-type probabilities + P(seen on entry).

Three hidden layers (section V.B). Inference is plain numpy (`MlpWeights.forward`), so the
loaded network needs no torch graph and stays fast; training uses torch, imported inside
`train_mlp`, full-batch Adam, seeded and deterministic on one machine.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

HIDDEN: tuple[int, int, int] = (256, 128, 64)


@dataclass(frozen=True)
class TrainParams:
    """Training hyper-parameters; the defaults produced the shipped checkpoint."""

    hidden: tuple[int, ...] = HIDDEN
    epochs: int = 1500
    lr: float = 2e-3
    weight_decay: float = 1e-4
    dropout: float = 0.1
    noise_std: float = 0.02
    visible_weight: float = 1.0
    seed: int = 0


@dataclass(frozen=True)
class MlpWeights:
    """Dense layers `(W, b)` with W of shape (in, out); ReLU between, sigmoid at the end."""

    layers: tuple[tuple[np.ndarray, np.ndarray], ...] = field(default_factory=tuple)

    @property
    def n_params(self) -> int:
        return int(sum(w.size + b.size for w, b in self.layers))

    @property
    def in_dim(self) -> int:
        return int(self.layers[0][0].shape[0])

    @property
    def out_dim(self) -> int:
        return int(self.layers[-1][0].shape[1])

    def forward(self, x: np.ndarray) -> np.ndarray:
        """x: (n, in_dim) embeddings -> (n, out_dim) probabilities in [0, 1]."""
        h = np.asarray(x, dtype=np.float32)
        for k, (w, b) in enumerate(self.layers):
            h = h @ w + b
            if k < len(self.layers) - 1:
                h = np.maximum(h, 0.0)
        return (1.0 / (1.0 + np.exp(-np.clip(h, -60.0, 60.0)))).astype(np.float32)


Monitor = Callable[[int, MlpWeights], None]


def train_mlp(
    x: np.ndarray,
    y: np.ndarray,
    params: TrainParams = TrainParams(),
    monitor: Monitor | None = None,
    monitor_every: int = 100,
) -> MlpWeights:
    """Fit the MLP to targets `y` (n, out) in [0, 1] with MSE loss; seeded, deterministic.

    `monitor(epoch, weights)` is called every `monitor_every` epochs and after the last
    (how `seek rsn train` reads the validation curve to choose the number of epochs); it
    does not change the training.

    Runs on one thread: on these small matrices more threads only add overhead (13x slower
    with two threads on a busy 2-core machine), and one thread keeps results bit-identical.
    """
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _train(x, y, params, monitor, monitor_every)
    finally:
        torch.set_num_threads(threads)


def _weights(net: object) -> MlpWeights:
    import torch

    assert isinstance(net, torch.nn.Sequential)
    return MlpWeights(
        layers=tuple(
            (m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
            for m in net
            if isinstance(m, torch.nn.Linear)
        )
    )


def _train(
    x: np.ndarray,
    y: np.ndarray,
    params: TrainParams,
    monitor: Monitor | None = None,
    monitor_every: int = 100,
) -> MlpWeights:
    import torch

    torch.manual_seed(params.seed)
    gen = torch.Generator().manual_seed(params.seed)
    xt = torch.as_tensor(np.asarray(x, dtype=np.float32))
    yt = torch.as_tensor(np.asarray(y, dtype=np.float32))
    dims = [xt.shape[1], *params.hidden, yt.shape[1]]
    mods: list[torch.nn.Module] = []
    for k in range(len(dims) - 1):
        mods.append(torch.nn.Linear(dims[k], dims[k + 1]))
        if k < len(dims) - 2:
            mods.append(torch.nn.ReLU())
            if params.dropout > 0:
                mods.append(torch.nn.Dropout(params.dropout))
    net = torch.nn.Sequential(*mods)
    # Squared error per output; p_visible (the last column) can weigh more than one room type.
    w_out = torch.ones(yt.shape[1])
    w_out[-1] = params.visible_weight
    w_out = w_out * (yt.shape[1] / w_out.sum())
    opt = torch.optim.Adam(net.parameters(), lr=params.lr, weight_decay=params.weight_decay)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(params.seed)
        net.train()
        for epoch in range(1, params.epochs + 1):
            xin = xt
            if params.noise_std > 0:
                noise = torch.randn(xt.shape, generator=gen) * params.noise_std
                xin = torch.nn.functional.normalize(xt + noise, dim=1)
            opt.zero_grad()
            loss = (((torch.sigmoid(net(xin)) - yt) ** 2) * w_out).mean()
            loss.backward()
            opt.step()
            if monitor is not None and (epoch % monitor_every == 0 or epoch == params.epochs):
                monitor(epoch, _weights(net))
    net.eval()
    return _weights(net)
