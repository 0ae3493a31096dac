"""The room prior by name or file: `--prior rsn|table|uniform|FILE` and a mission's `prior`.

One place for every command and the server, so the same spec means the same prior
everywhere (ARCHITECTURE.md, Contract 3):

- `rsn`: the trained RSN (loaded from the package data);
- `table`: the generator's own placement table (`mission.generate.table_prior`), an upper
  reference on generated buildings;
- `uniform`: p = 0.5 in every room;
- anything else: a path to a JSON-lines table (`mission.prior_table`); pairs it lacks fall
  back to the RSN, which is loaded only when a pair is missing, and are counted.

Under reveal-on-entry perception entering a room shows everything in it, so the table and
uniform priors use p_visible = 1 there; the RSN keeps its learned p_visible.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mission.belief import PriorFn
from mission.prior_table import PriorTableError, TablePrior, parse_prior_lines, table_from_rows

PRIOR_NAMES = ("rsn", "table", "uniform")
MAX_PRIOR_FILE_BYTES = 50 * 1024 * 1024


@dataclass
class ResolvedPrior:
    """A prior function and, for a table, the table wrapper that counts fallbacks."""

    name: str
    fn: PriorFn
    table: TablePrior | None = None
    rsn: Any = None

    def report(self) -> dict[str, Any] | None:
        return self.table.report() if self.table is not None else None


def _default_rsn() -> Any:
    from storage.rsn_store import load_rsn

    return load_rsn()


def _lazy_rsn_prior(load_rsn: Callable[[], Any]) -> PriorFn:
    cache: dict[str, Any] = {}

    def fn(obj: str, room_label: str) -> tuple[float, float]:
        if "rsn" not in cache:
            cache["rsn"] = load_rsn()
        return cache["rsn"].prior_fn(obj, room_label)  # type: ignore[no-any-return]

    return fn


def uniform_prior(perception: str | None) -> PriorFn:
    q = 1.0 if perception == "reveal-on-entry" else 0.5
    return lambda obj, room: (0.5, q)


def read_prior_file(path: Path) -> TablePrior:
    """Parse a prior file; `PriorTableError` names the file and line of any problem."""
    if not path.is_file():
        raise PriorTableError(
            f"--prior {path}: not one of {', '.join(PRIOR_NAMES)} and no such file"
        )
    if path.stat().st_size > MAX_PRIOR_FILE_BYTES:
        raise PriorTableError(f"{path}: larger than {MAX_PRIOR_FILE_BYTES // 2**20} MB")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise PriorTableError(f"{path}: not UTF-8 text ({exc.reason})") from None
    return TablePrior(parse_prior_lines(text, str(path)))


def resolve_prior(
    spec: str,
    perception: str | None = None,
    load_rsn: Callable[[], Any] | None = None,
) -> ResolvedPrior:
    """The prior a `--prior` value names; `PriorTableError` for a bad name or file."""
    loader = load_rsn or _default_rsn
    if spec == "rsn":
        rsn = loader()
        return ResolvedPrior("rsn", rsn.prior_fn, rsn=rsn)
    if spec == "table":
        from mission.generate import table_prior

        return ResolvedPrior("table", table_prior(1.0 if perception == "reveal-on-entry" else None))
    if spec == "uniform":
        return ResolvedPrior("uniform", uniform_prior(perception))
    table = read_prior_file(Path(spec))
    table.fallback = _lazy_rsn_prior(loader)
    return ResolvedPrior(f"file:{Path(spec).name}", table, table=table)


def prior_from_request(
    prior: str | Sequence[Mapping[str, Any]] | None,
    rsn_prior: PriorFn,
    perception: str | None = None,
) -> ResolvedPrior:
    """A mission request's `prior`: a name (rsn, table, uniform) or an uploaded table.

    Files are not read on the server's behalf (a request must not name server paths).
    """
    if prior is None or prior == "rsn":
        return ResolvedPrior("rsn", rsn_prior)
    if isinstance(prior, str):
        if prior in PRIOR_NAMES:
            return resolve_prior(prior, perception)
        raise PriorTableError(f"prior must be one of {', '.join(PRIOR_NAMES)} or a table")
    table = TablePrior(table_from_rows(prior, "prior"), fallback=rsn_prior)
    return ResolvedPrior("table:uploaded", table, table=table)


__all__ = [
    "PRIOR_NAMES",
    "ResolvedPrior",
    "prior_from_request",
    "read_prior_file",
    "resolve_prior",
    "uniform_prior",
]
