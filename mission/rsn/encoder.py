"""Text encoders: the first network of the RSN, object name -> unit-length embedding.

`TextEncoder` is the interface any encoder implements (all-MiniLM-L6-v2 through
sentence-transformers in `storage.rsn_store`; bge-small or a CLIP text tower plug in the
same way). `CharTrigramEncoder` is a pure, pretrained-free encoder (hashed character
trigrams): it is the "no semantic knowledge" row of the Appendix C comparison and lets the
pure core be tested without model weights.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class TextEncoder(Protocol):
    """Maps texts to L2-normalised float32 embeddings of shape (len(texts), dim)."""

    @property
    def name(self) -> str: ...

    @property
    def dim(self) -> int: ...

    @property
    def n_params(self) -> int:
        """Number of parameters of the encoder (0 for a parameter-free encoder)."""
        ...

    def encode(self, texts: Sequence[str]) -> np.ndarray: ...


def l2_normalize(x: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(x, axis=-1, keepdims=True)
    return (x / np.maximum(norm, 1e-12)).astype(np.float32)


class CharTrigramEncoder:
    """Hashed bag of character trigrams (with word boundaries); no learned parameters."""

    def __init__(self, dim: int = 384) -> None:
        self._dim = dim

    @property
    def name(self) -> str:
        return f"char-trigram-{self._dim}"

    @property
    def dim(self) -> int:
        return self._dim

    @property
    def n_params(self) -> int:
        return 0

    def _bucket(self, gram: str) -> int:
        h = hashlib.blake2b(gram.encode("utf-8"), digest_size=8).digest()
        return int.from_bytes(h, "little") % self._dim

    def encode(self, texts: Sequence[str]) -> np.ndarray:
        out = np.zeros((len(texts), self._dim), dtype=np.float32)
        for i, text in enumerate(texts):
            for word in text.lower().split():
                w = f"#{word}#"
                for j in range(len(w) - 2):
                    out[i, self._bucket(w[j : j + 3])] += 1.0
        return l2_normalize(out)
