"""Terminal output of the `seek` commands: results on stdout, progress and logs on stderr.

Every command prints what it produced (a table, JSON, a token) on stdout through `out`,
and everything about the work (spinners, progress bars, warnings, errors) on stderr
through `err`, so `seek ... --json > result.json` gets clean JSON and a pipe never sees a
spinner. `spinner(text)` shows a rich spinner on stderr while slow work runs (loading the
RSN's text model takes 5-10 s on a CPU); rich draws nothing when stderr is not a terminal.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from typing import Any

from rich.console import Console
from rich.table import Table

# A pipe or a file gets 120 columns (rich's default of 80 wraps every table).
out = Console(soft_wrap=True, width=None if sys.stdout.isatty() else 120)
err = Console(stderr=True, soft_wrap=True)

RSN_LOAD_TEXT = "loading the RSN text model (5-10 s on a CPU) ..."


@contextlib.contextmanager
def spinner(text: str) -> Iterator[Any]:
    """A spinner on stderr for the duration of the block; yields the status to update."""
    with err.status(text) as status:
        yield status


def load_rsn(checkpoint: Any = None) -> Any:
    """`storage.rsn_store.load_rsn` behind a spinner (the model load is the slow part)."""
    from storage.rsn_store import load_rsn as _load

    with spinner(RSN_LOAD_TEXT):
        return _load(checkpoint) if checkpoint is not None else _load()


def table(title: str | None, columns: list[str], rows: list[list[str]]) -> Table:
    """A listing with a header row (every listing of the CLI has one)."""
    t = Table(title=title, header_style="bold", title_justify="left")
    for c in columns:
        t.add_column(c)
    for r in rows:
        t.add_row(*r)
    return t
