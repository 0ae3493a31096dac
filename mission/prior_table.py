"""Priors as data: a table of (object, room label) -> (p, p_visible) with an RSN fallback.

ARCHITECTURE.md, Contract 3: a prior FILE is JSON lines
`{"object": "...", "room": "<room label>", "p": 0.3, "p_visible": 0.8}`; `p_visible` may be
left out (then 1.0). Object and room are matched after normalising case, `_`/`-` and
spacing. A user with their own statistics can plan with them, and any planner can be
compared independently of the RSN. A pair the table lacks falls back to another prior (the
RSN in the product) and is counted, so a run can say how much of it came from the file.

Pure: text or rows in, a `PriorFn` out; reading the file is the caller's business.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from mission.belief import PriorFn


class PriorTableError(ValueError):
    """A prior table that cannot be used; the message names the line and the field."""


def normalize_key(text: str) -> str:
    """Case, `_`/`-` and spacing do not change which object or room label a row names."""
    return " ".join(text.replace("_", " ").replace("-", " ").lower().split())


def _probability(value: Any, where: str, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PriorTableError(f"{where}: {name} must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x) or not 0.0 <= x <= 1.0:
        raise PriorTableError(f"{where}: {name} must lie in [0, 1], got {value!r}")
    return x


@dataclass(frozen=True)
class PriorTable:
    """Rows keyed by normalised (object, room label)."""

    rows: Mapping[tuple[str, str], tuple[float, float]]
    source: str = "table"

    def __len__(self) -> int:
        return len(self.rows)

    def get(self, obj: str, room_label: str) -> tuple[float, float] | None:
        return self.rows.get((normalize_key(obj), normalize_key(room_label)))

    def objects(self) -> set[str]:
        return {o for o, _ in self.rows}


def table_from_rows(rows: Iterable[Mapping[str, Any]], source: str = "table") -> PriorTable:
    """A table from row mappings (an uploaded list, or parsed lines); errors name the row."""
    out: dict[tuple[str, str], tuple[float, float]] = {}
    for n, row in enumerate(rows, start=1):
        where = f"{source}: row {n}"
        if not isinstance(row, Mapping):
            raise PriorTableError(f"{where}: a row must be a JSON object")
        obj, room = row.get("object"), row.get("room")
        for name, v in (("object", obj), ("room", room)):
            if not isinstance(v, str) or not v.strip():
                raise PriorTableError(f"{where}: {name} must be a non-empty string")
        extra = set(row) - {"object", "room", "p", "p_visible"}
        if extra:
            raise PriorTableError(f"{where}: unknown field(s) {', '.join(sorted(extra))}")
        if "p" not in row:
            raise PriorTableError(f"{where}: p is missing")
        p = _probability(row["p"], where, "p")
        q = _probability(row.get("p_visible", 1.0), where, "p_visible")
        key = (normalize_key(str(obj)), normalize_key(str(room)))
        if key in out:
            raise PriorTableError(f"{where}: duplicate pair ({obj!r}, {room!r})")
        out[key] = (p, q)
    if not out:
        raise PriorTableError(f"{source}: the prior table has no rows")
    return PriorTable(out, source)


def parse_prior_lines(text: str, source: str = "prior file") -> PriorTable:
    """Parse Contract-3 JSON lines; an error names the line number and what is wrong."""
    rows: list[Mapping[str, Any]] = []
    lines: list[int] = []
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
        except json.JSONDecodeError as exc:
            raise PriorTableError(f"{source}: line {n}: not valid JSON ({exc.msg})") from None
        rows.append(d)
        lines.append(n)
    try:
        return table_from_rows(rows, source)
    except PriorTableError as exc:
        # report the file's line numbers, not the row index
        msg = str(exc)
        for i, n in enumerate(lines, start=1):
            tag = f"{source}: row {i}:"
            if msg.startswith(tag):
                raise PriorTableError(f"{source}: line {n}:{msg[len(tag) :]}") from None
        raise


@dataclass
class TablePrior:
    """A `PriorFn` reading the table first, `fallback` for the pairs it lacks (counted).

    `fallback=None` makes a missing pair an error (`KeyError` naming it).
    """

    table: PriorTable
    fallback: PriorFn | None = None
    hits: set[tuple[str, str]] = field(default_factory=set)
    misses: set[tuple[str, str]] = field(default_factory=set)

    def __call__(self, obj: str, room_label: str) -> tuple[float, float]:
        got = self.table.get(obj, room_label)
        key = (normalize_key(obj), normalize_key(room_label))
        if got is not None:
            self.hits.add(key)
            return got
        if self.fallback is None:
            raise KeyError(f"{self.table.source} has no row for ({obj!r}, {room_label!r})")
        self.misses.add(key)
        return self.fallback(obj, room_label)

    def report(self) -> dict[str, Any]:
        """How many distinct pairs came from the table and how many fell back."""
        return {
            "source": self.table.source,
            "rows": len(self.table),
            "pairs_from_table": len(self.hits),
            "pairs_fallback": len(self.misses),
            "fallback_examples": [list(k) for k in sorted(self.misses)[:20]],
        }


__all__ = [
    "PriorTable",
    "PriorTableError",
    "TablePrior",
    "normalize_key",
    "parse_prior_lines",
    "table_from_rows",
]
