"""Compact source tables of the RSN object data, and their expansion to JSON lines.

The object data (`mission/rsn/data/objects/<category>.jsonl`) holds, per object and
building type, one presence probability for each of the 51 extended room types: far too
many numbers to write or review one by one. They are written instead as short source
tables (`mission/rsn/data/sources/<category>.txt`) that `mission/rsn/data/build_objects.py`
expands with `expand_source` below; a test checks that the JSON lines are exactly the
expansion of the sources.

Source format, one block per object::

    fire extinguisher; extinguisher, fire extinguisher cabinet | .75 | < safety equipment
      all: _ .03, @circ .45, kitchen .35, garage .3
      home: * .3, kitchen .15
      industrial: * 1.4, @ind .85

- Header: name; aliases (optional, comma separated) | p_visible | optional "< genus" (the
  object is a kind of the genus: a test checks kind <= genus everywhere).
- `all:` the values for every building type. `_ p` is the floor for every room type not
  listed; `@group p` sets every room of a group (`ROOM_GROUPS`); `room p` one room. Later
  entries override earlier ones.
- `<building type>:` an override of `all` for that building type. `* f` first multiplies
  every value of `all` by f (clipped to 0.97); the entries after it set values directly.
  `home` and `office` are always written; `industrial`, `hospital`, `school`, `retail` only
  when the block has a line for them (they differ from `office`).

A value is "the fraction of rooms of that type, in a typical building of that kind, that
hold at least one such object". For a room type a building kind rarely has (a ward in a
home) the value is what such a room would hold, so every dict has every type.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Final

from mission.rsn.room_types import EXTENDED_ROOM_TYPES

BUILDING_TYPES: Final[tuple[str, ...]] = (
    "home",
    "office",
    "industrial",
    "hospital",
    "school",
    "retail",
)
ALWAYS_WRITTEN: Final[tuple[str, ...]] = ("home", "office")
MAX_SCALED: Final[float] = 0.97
DEFAULT_FLOOR: Final[float] = 0.01

ROOM_GROUPS: Final[dict[str, tuple[str, ...]]] = {
    "bath": ("bathroom", "restroom"),
    "bed": ("bedroom", "child's room"),
    "living": ("living room", "family room", "television room"),
    "social": ("living room", "family room", "television room", "lounge", "game room"),
    "store": ("closet", "storage room"),
    "tech": ("utility room", "mechanical room", "electrical room", "server room"),
    "circ": ("hallway", "lobby", "staircase", "elevator"),
    "work": ("office", "copy room"),
    "meet": ("conference room", "classroom", "auditorium"),
    "cook": ("kitchen", "break room", "pantry"),
    "eat": ("dining room", "break room", "kitchen"),
    "out": ("yard", "porch", "balcony"),
    "med": ("ward", "examination room", "operating room"),
    "ind": ("warehouse", "loading dock", "production hall", "workshop"),
    "wait": ("waiting room", "lobby", "lounge"),
    "sport": ("gym", "locker room", "spa"),
}


class SourceError(ValueError):
    """A source table that does not parse, naming the file, line and what is wrong."""


@dataclass(frozen=True)
class ObjectSource:
    name: str
    aliases: tuple[str, ...]
    p_visible: float
    genus: str | None
    category: str
    base: tuple[tuple[str, float], ...] = ()
    overrides: dict[str, tuple[float | None, tuple[tuple[str, float], ...]]] = field(
        default_factory=dict
    )


def _value(text: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError as e:
        raise SourceError(f"{where}: {text!r} is not a number") from e
    if not 0.0 <= v <= 1.0 and not where.endswith("*"):
        raise SourceError(f"{where}: {v} is outside [0, 1]")
    return v


def _entries(text: str, where: str) -> tuple[float | None, tuple[tuple[str, float], ...]]:
    scale: float | None = None
    out: list[tuple[str, float]] = []
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        key, _, num = part.rpartition(" ")
        key = key.strip()
        if not key:
            raise SourceError(f"{where}: entry {part!r} needs a room and a value")
        if key == "*":
            scale = _value(num, where + " *")
            continue
        if key != "_" and not key.startswith("@") and key not in EXTENDED_ROOM_TYPES:
            raise SourceError(f"{where}: unknown room type {key!r}")
        if key.startswith("@") and key[1:] not in ROOM_GROUPS:
            raise SourceError(f"{where}: unknown room group {key!r}")
        if key != "_" and not key.startswith("@") and any(k == key for k, _ in out):
            raise SourceError(f"{where}: {key!r} is given twice on one line")
        out.append((key, _value(num, where)))
    return scale, tuple(out)


def parse_source(text: str, category: str, filename: str = "<source>") -> list[ObjectSource]:
    """All object blocks of one category's source table."""
    objects: list[ObjectSource] = []
    current: dict[str, Any] | None = None

    def flush() -> None:
        if current is not None:
            if not current["base"]:
                raise SourceError(f"{filename}: {current['name']!r} has no 'all:' line")
            objects.append(ObjectSource(**current))

    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].rstrip()
        if not line.strip():
            continue
        where = f"{filename}:{n}"
        if not raw[0].isspace():
            flush()
            parts = [p.strip() for p in line.split("|")]
            if len(parts) not in (2, 3):
                raise SourceError(f"{where}: header needs 'name; aliases | p_visible [| < genus]'")
            name, _, aliases = parts[0].partition(";")
            genus = None
            if len(parts) == 3:
                if not parts[2].startswith("<"):
                    raise SourceError(f"{where}: the third field must be '< genus'")
                genus = parts[2][1:].strip()
            current = {
                "name": name.strip(),
                "aliases": tuple(a.strip() for a in aliases.split(",") if a.strip()),
                "p_visible": _value(parts[1], where),
                "genus": genus,
                "category": category,
                "base": (),
                "overrides": {},
            }
            continue
        if current is None:
            raise SourceError(f"{where}: an indented line before any object header")
        key, sep, rest = line.strip().partition(":")
        if not sep:
            raise SourceError(f"{where}: expected 'all:' or '<building type>:'")
        key = key.strip()
        if key == "all":
            scale, entries = _entries(rest, where)
            if scale is not None:
                raise SourceError(f"{where}: '*' is only for building-type lines")
            current["base"] = current["base"] + entries
        elif key in BUILDING_TYPES:
            scale, entries = _entries(rest, where)
            prev_scale, prev = current["overrides"].get(key, (None, ()))
            current["overrides"][key] = (scale if scale is not None else prev_scale, prev + entries)
        else:
            raise SourceError(f"{where}: unknown line key {key!r}")
    flush()
    return objects


def _apply(values: dict[str, float], entries: tuple[tuple[str, float], ...]) -> None:
    for key, v in entries:
        if key == "_":
            continue
        rooms = ROOM_GROUPS[key[1:]] if key.startswith("@") else (key,)
        for r in rooms:
            values[r] = v


def expand(obj: ObjectSource) -> dict[str, Any]:
    """One object as its JSON-lines record (all room types in every written building type)."""
    floor = DEFAULT_FLOOR
    for key, v in obj.base:
        if key == "_":
            floor = v
    base = dict.fromkeys(EXTENDED_ROOM_TYPES, floor)
    _apply(base, obj.base)
    presence: dict[str, dict[str, float]] = {}
    for b in BUILDING_TYPES:
        if b not in obj.overrides and b not in ALWAYS_WRITTEN:
            continue
        scale, entries = obj.overrides.get(b, (None, ()))
        vals = dict(base)
        if scale is not None:
            # scaling up never pushes a value past MAX_SCALED (nor lowers one already above)
            vals = {
                r: min(v * scale, max(v, MAX_SCALED)) if scale > 1 else v * scale
                for r, v in vals.items()
            }
        for key, v in entries:
            if key == "_":
                vals = {r: v for r in vals}
        _apply(vals, entries)
        presence[b] = {r: round(vals[r], 4) for r in EXTENDED_ROOM_TYPES}
    rec: dict[str, Any] = {
        "object": obj.name,
        "category": obj.category,
        "aliases": list(obj.aliases),
        "p_visible": obj.p_visible,
        "presence": presence,
    }
    if obj.genus:
        rec["genus"] = obj.genus
    return rec


def expand_source(text: str, category: str, filename: str = "<source>") -> str:
    """A category's source table as the text of its JSON-lines file."""
    objs = parse_source(text, category, filename)
    lines = [json.dumps(expand(o), ensure_ascii=False) for o in objs]
    return "\n".join(lines) + "\n"
