"""The RSN's v2 data as arrays: per object, presence over (building type, room type).

Records come from `mission/rsn/data/objects/<category>.jsonl` (format: that folder's
README and `mission.rsn.object_sources`): for each building type and each of the
`EXTENDED_ROOM_TYPES`, the fraction of rooms of that type that hold at least one such
object, and `p_visible`. `home` and `office` are always written; a building type an object
does not list is taken as its `office` values (the data README's rule). The "unknown"
building type is `mission.building_type.UNKNOWN_MIX` over the six written types, applied
by the model at prediction time, not here.

Splits of the v2 data (decided before any model was trained on it):
- **held-out** = whole categories (`HELDOUT_CATEGORIES`), minus any object whose name or
  alias is within cosine `NEAR_DUPLICATE_COSINE` of a training object's name or alias
  (those move to training); the list is frozen in `data/splits_v2.json`.
- **validation** = a seeded hash of the name (`mission.rsn.splits.in_validation`) over the
  remaining (training) objects.
Pure: parsing and array building only.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from mission.rsn.dataset import DatasetError, normalize_object
from mission.rsn.room_types import EXTENDED_ROOM_TYPES

PRESENCE_BUILDING_TYPES: Final[tuple[str, ...]] = (
    "home",
    "office",
    "industrial",
    "hospital",
    "school",
    "retail",
)
N_BUILDING: Final[int] = len(PRESENCE_BUILDING_TYPES)
N_ROOMS: Final[int] = len(EXTENDED_ROOM_TYPES)
REQUIRED_BUILDING_TYPES: Final[tuple[str, ...]] = ("home", "office")
FALLBACK_BUILDING_TYPE: Final[str] = "office"
# Whole categories held out (new kinds of objects, not near-duplicates of training ones).
HELDOUT_CATEGORIES: Final[tuple[str, ...]] = ("leisure", "school", "tools")


@dataclass(frozen=True)
class PresenceRecord:
    name: str
    category: str
    aliases: tuple[str, ...]
    p_visible: float
    presence: np.ndarray  # (N_BUILDING, N_ROOMS); unlisted building types = office
    listed: tuple[str, ...]  # building types written in the data
    genus: str | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return (self.name, *self.aliases)


def _prob(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise DatasetError(f"{where}: expected a number in [0, 1], got {v!r}")
    f = float(v)
    if not math.isfinite(f) or not 0.0 <= f <= 1.0:
        raise DatasetError(f"{where}: {f!r} is outside [0, 1]")
    return f


def presence_record(obj: Any, where: str = "record") -> PresenceRecord:
    """Validate one v2 line: name, category, aliases, p_visible, presence per building."""
    if not isinstance(obj, dict):
        raise DatasetError(f"{where}: expected a JSON object")
    name = obj.get("object")
    if not isinstance(name, str) or not name.strip():
        raise DatasetError(f"{where}: 'object' must be a non-empty string")
    cat = obj.get("category")
    if not isinstance(cat, str) or not cat:
        raise DatasetError(f"{where} ({name}): 'category' must be a non-empty string")
    aliases = obj.get("aliases", [])
    if not isinstance(aliases, list) or not all(isinstance(a, str) for a in aliases):
        raise DatasetError(f"{where} ({name}): 'aliases' must be a list of strings")
    pres = obj.get("presence")
    if not isinstance(pres, dict):
        raise DatasetError(f"{where} ({name}): 'presence' must be an object")
    missing = [b for b in REQUIRED_BUILDING_TYPES if b not in pres]
    unknown = [b for b in pres if b not in PRESENCE_BUILDING_TYPES]
    if missing or unknown:
        raise DatasetError(f"{where} ({name}): building types missing {missing} unknown {unknown}")
    rows: dict[str, list[float]] = {}
    for b, rooms in pres.items():
        if not isinstance(rooms, dict):
            raise DatasetError(f"{where} ({name}) presence[{b!r}] must be an object")
        lack = [r for r in EXTENDED_ROOM_TYPES if r not in rooms]
        extra = [r for r in rooms if r not in EXTENDED_ROOM_TYPES]
        if lack or extra:
            raise DatasetError(
                f"{where} ({name}) presence[{b!r}]: room types missing {lack[:5]} unknown"
                f" {extra[:5]}"
            )
        rows[b] = [_prob(rooms[r], f"{where} ({name}) {b}/{r}") for r in EXTENDED_ROOM_TYPES]
    mat = np.asarray(
        [rows.get(b, rows[FALLBACK_BUILDING_TYPE]) for b in PRESENCE_BUILDING_TYPES],
        dtype=np.float32,
    )
    genus = obj.get("genus")
    return PresenceRecord(
        name=name.strip(),
        category=cat,
        aliases=tuple(a.strip() for a in aliases if a.strip()),
        p_visible=_prob(obj.get("p_visible"), f"{where} ({name}) p_visible"),
        presence=mat,
        listed=tuple(b for b in PRESENCE_BUILDING_TYPES if b in pres),
        genus=genus if isinstance(genus, str) else None,
    )


def parse_presence_jsonl(text: str, source: str = "<text>") -> list[PresenceRecord]:
    out = []
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{source}:{n}: not JSON: {exc}") from exc
        out.append(presence_record(obj, f"{source}:{n}"))
    return out


def check_unique(records: Iterable[PresenceRecord]) -> None:
    seen: dict[str, str] = {}
    for r in records:
        for n in r.names:
            key = normalize_object(n)
            if key in seen and seen[key] != r.name:
                raise DatasetError(f"name {n!r} of {r.name!r} is also {seen[key]!r}")
            seen[key] = r.name


def targets_v2(records: Sequence[PresenceRecord]) -> np.ndarray:
    """(n, N_BUILDING * N_ROOMS + 1): presence flattened building-major, then p_visible."""
    return np.asarray(
        [[*r.presence.reshape(-1), r.p_visible] for r in records], dtype=np.float32
    ).reshape(len(records), N_BUILDING * N_ROOMS + 1)


@dataclass(frozen=True)
class SplitV2:
    train: tuple[PresenceRecord, ...]
    heldout: tuple[PresenceRecord, ...]
    moved: tuple[tuple[str, str, float], ...]  # (held-out name, training name, cosine)


def split_heldout(
    records: Sequence[PresenceRecord],
    name_embeddings: dict[str, np.ndarray],
    threshold: float,
    heldout_categories: Sequence[str] = HELDOUT_CATEGORIES,
) -> SplitV2:
    """Held-out = objects of `heldout_categories`, except near-duplicates of training.

    `name_embeddings` maps each normalised name and alias to its unit embedding. An
    object is a near-duplicate when any of its names is within cosine `threshold` of any
    name of a training object; it then moves to training. Moving one can make another a
    near-duplicate, so this repeats until nothing moves.
    """
    held = [r for r in records if r.category in heldout_categories]
    train = [r for r in records if r.category not in heldout_categories]
    moved: list[tuple[str, str, float]] = []

    def mat(rs: Sequence[PresenceRecord]) -> tuple[np.ndarray, list[str]]:
        owners = [r.name for r in rs for _ in r.names]
        vecs = [name_embeddings[normalize_object(n)] for r in rs for n in r.names]
        return (np.stack(vecs) if vecs else np.zeros((0, 1), np.float32)), owners

    while held:
        tm, towners = mat(train)
        found = []
        for r in held:
            hv = np.stack([name_embeddings[normalize_object(n)] for n in r.names])
            sims = hv @ tm.T
            j = int(np.unravel_index(int(sims.argmax()), sims.shape)[1])
            best = float(sims.max())
            if best >= threshold:
                found.append((r, towners[j], best))
        if not found:
            break
        for r, other, cos in found:
            held.remove(r)
            train.append(r)
            moved.append((r.name, other, round(cos, 4)))
    return SplitV2(train=tuple(train), heldout=tuple(held), moved=tuple(moved))
