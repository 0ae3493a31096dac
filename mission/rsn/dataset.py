"""The distilled data set: per object, P(in a room of each type) and P(seen on entry).

One JSON object per line:
`{"object": "fire extinguisher", "rooms": {"<room type>": p, ... all 27}, "p_visible": q}`.
This module parses and validates that text (pure); reading the shipped files is
`storage.rsn_store`. The same validation checks every answer `seek rsn distill` receives.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from mission.rsn.room_types import N_ROOM_TYPES, ROOM_TYPES

MAX_OBJECT_CHARS = 200


class DatasetError(ValueError):
    """A record of the data set (or an LLM answer) is malformed; the message says where."""


@dataclass(frozen=True)
class ObjectRecord:
    """One object: `p_room[i]` is P(object in a room of type ROOM_TYPES[i])."""

    name: str
    p_room: tuple[float, ...]
    p_visible: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "object": self.name,
            "rooms": {t: round(p, 4) for t, p in zip(ROOM_TYPES, self.p_room, strict=True)},
            "p_visible": round(self.p_visible, 4),
        }


def normalize_object(name: str) -> str:
    """Canonical form used to compare object names: lower case, single spaces."""
    return " ".join(name.replace("_", " ").lower().split())


def _prob(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DatasetError(f"{where}: expected a number in [0, 1], got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0.0 or v > 1.0:
        raise DatasetError(f"{where}: {v!r} is outside [0, 1]")
    return v


def record_from_dict(obj: Any, where: str = "record") -> ObjectRecord:
    """Validate one record (shape, all 27 room types, values in [0, 1])."""
    if not isinstance(obj, dict):
        raise DatasetError(f"{where}: expected a JSON object, got {type(obj).__name__}")
    name = obj.get("object")
    if not isinstance(name, str) or not name.strip():
        raise DatasetError(f"{where}: 'object' must be a non-empty string")
    if len(name) > MAX_OBJECT_CHARS:
        raise DatasetError(f"{where}: 'object' is longer than {MAX_OBJECT_CHARS} characters")
    rooms = obj.get("rooms")
    if not isinstance(rooms, dict):
        raise DatasetError(f"{where} ({name}): 'rooms' must be an object of room type -> p")
    missing = [t for t in ROOM_TYPES if t not in rooms]
    extra = [k for k in rooms if k not in ROOM_TYPES]
    if missing or extra:
        raise DatasetError(
            f"{where} ({name}): room types missing {missing} unknown {extra}"
            f" (need exactly the {N_ROOM_TYPES} types)"
        )
    p_room = tuple(_prob(rooms[t], f"{where} ({name}) rooms[{t!r}]") for t in ROOM_TYPES)
    p_visible = _prob(obj.get("p_visible"), f"{where} ({name}) p_visible")
    return ObjectRecord(name=name.strip(), p_room=p_room, p_visible=p_visible)


def parse_jsonl(text: str, source: str = "<text>") -> list[ObjectRecord]:
    """Parse a JSON-lines data set; raises `DatasetError` naming the line at fault."""
    out: list[ObjectRecord] = []
    seen: set[str] = set()
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{source}:{n}"
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{where}: not JSON: {exc}") from exc
        rec = record_from_dict(obj, where)
        key = normalize_object(rec.name)
        if key in seen:
            raise DatasetError(f"{where}: duplicate object {rec.name!r}")
        seen.add(key)
        out.append(rec)
    return out


def to_jsonl(records: Iterable[ObjectRecord]) -> str:
    return "".join(json.dumps(r.to_dict()) + "\n" for r in records)
