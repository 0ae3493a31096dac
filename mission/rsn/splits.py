"""Train / validation / held-out splits of the RSN data, and the near-duplicate rule.

- **Validation** is carved out of the training file, by object: an object is in the
  validation part when a seeded hash of its normalised name falls below `fraction`. The
  rule depends on the name alone, so adding objects never moves another one between the
  parts, and the same seed always gives the same split. Every choice `seek rsn train` makes
  (epochs, learning rate, the label head's L2 weight, the label mapper, calibration) is
  made on this part; the model is fitted on the rest.
- **Validation by category** (the v2 default, `category_folds`): whole categories dealt into
  folds, each fold's categories validated by a model fitted on the others (minus
  near-duplicates, which stay in the fit part), as the v2 held-out set is built.
- **Held-out** is a separate file, frozen (its SHA-256 is `HELDOUT_SHA256`; a test checks
  the file against it) and scored only by `seek rsn eval`, never by `seek rsn train`.
- **Near-duplicates**: no held-out object may have a training object (train or validation
  part) at cosine similarity >= `NEAR_DUPLICATE_COSINE` under all-MiniLM-L6-v2; such
  objects belong to training. The bound is 0.7, stricter than the 0.8 the issue names: at
  0.8 only "wine bottle" / "wine glass" (0.833) is caught, while "emergency shower" /
  "shower" (0.791), "desk lamp" / "floor lamp" (0.750) and "kettlebell" / "dumbbell"
  (0.746) are near-duplicates by any reading.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from mission.rsn.dataset import ObjectRecord, normalize_object

VALIDATION_FRACTION: Final[float] = 0.2
SPLIT_SEED: Final[int] = 0
NEAR_DUPLICATE_COSINE: Final[float] = 0.7
# The v2 data (~760 objects, names and aliases compared): 0.7 would call 73 of the 90
# leisure/tools objects near-duplicates (skateboard ~ whiteboard 0.75, sports ball ~ cotton
# swabs 0.72): short names are all close under MiniLM at that scale. 0.8 is the issue's
# bound (wine bottle / wine glass 0.833 is still caught).
NEAR_DUPLICATE_COSINE_V2: Final[float] = 0.8
# SHA-256 of mission/rsn/data/heldout.jsonl as frozen for this release. Changing the
# held-out set is a new release of the evaluation: update this only together with the file,
# and say so in the commit.
HELDOUT_SHA256: Final[str] = "76f0b2352250a2b5f380099fda7bb5140c1224515b58557c625fdb48952312f7"


def in_validation(name: str, seed: int = SPLIT_SEED, fraction: float = VALIDATION_FRACTION) -> bool:
    """Whether the object `name` falls in the validation part (seeded hash of the name)."""
    if not 0.0 <= fraction < 1.0:
        raise ValueError(f"validation fraction must lie in [0, 1), got {fraction!r}")
    digest = hashlib.blake2b(f"{seed}:{normalize_object(name)}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") / 2.0**64 < fraction


@dataclass(frozen=True)
class Split:
    """The training file cut in two: `fit` (the model learns from it) and `validation`."""

    fit: tuple[ObjectRecord, ...]
    validation: tuple[ObjectRecord, ...]
    seed: int
    fraction: float

    def describe(self) -> str:
        return (
            f"validation split: {len(self.validation)} of {len(self.fit) + len(self.validation)}"
            f" training objects (seed {self.seed}, fraction {self.fraction})"
        )


def split_validation(
    records: Sequence[ObjectRecord],
    seed: int = SPLIT_SEED,
    fraction: float = VALIDATION_FRACTION,
) -> Split:
    """Seeded split of the training records by object; both parts non-empty."""
    val = tuple(r for r in records if in_validation(r.name, seed, fraction))
    fit = tuple(r for r in records if not in_validation(r.name, seed, fraction))
    if not fit or (fraction > 0 and not val):
        raise ValueError(
            f"validation split of {len(records)} objects at fraction {fraction} leaves "
            f"{len(fit)} to fit and {len(val)} to validate; need both"
        )
    return Split(fit=fit, validation=val, seed=seed, fraction=fraction)


def category_folds(
    counts: Mapping[str, int],
    n_folds: int,
    seed: int = SPLIT_SEED,
    exclude: Sequence[str] = (),
) -> tuple[tuple[str, ...], ...]:
    """Whole categories dealt into `n_folds` validation folds of similar size.

    The held-out set of the v2 data is whole categories nobody trained on; a validation
    split that chooses models for it should hold out whole categories too. Categories
    (minus `exclude`) are taken in the order of a seeded hash of their name and each goes
    to the fold with the fewest objects so far (the lowest index on a tie). Depends only on
    the category names, their sizes and the seed.
    """
    cats = [c for c in counts if c not in set(exclude) and counts[c] > 0]
    if n_folds < 1 or len(cats) < n_folds:
        raise ValueError(
            f"{len(cats)} categories cannot make {n_folds} validation folds of whole categories"
        )

    def key(c: str) -> bytes:
        return hashlib.blake2b(f"{seed}:category:{c}".encode(), digest_size=8).digest()

    folds: list[list[str]] = [[] for _ in range(n_folds)]
    size = [0] * n_folds
    for c in sorted(cats, key=key):
        i = min(range(n_folds), key=lambda j: (size[j], j))
        folds[i].append(c)
        size[i] += counts[c]
    return tuple(tuple(sorted(f)) for f in folds)


@dataclass(frozen=True)
class NearDuplicate:
    heldout: str
    train: str
    cosine: float


def near_duplicates(
    heldout_names: Sequence[str],
    heldout_emb: np.ndarray,
    train_names: Sequence[str],
    train_emb: np.ndarray,
    threshold: float = NEAR_DUPLICATE_COSINE,
) -> list[NearDuplicate]:
    """Held-out objects whose closest training object is at cosine >= `threshold`.

    Embeddings are L2-normalised rows. Sorted by similarity, highest first.
    """
    if len(heldout_names) == 0 or len(train_names) == 0:
        return []
    sims = np.asarray(heldout_emb, dtype=np.float32) @ np.asarray(train_emb, dtype=np.float32).T
    best = sims.argmax(axis=1)
    out = [
        NearDuplicate(heldout_names[i], train_names[int(j)], float(sims[i, j]))
        for i, j in enumerate(best)
        if sims[i, j] >= threshold
    ]
    return sorted(out, key=lambda d: -d.cosine)
