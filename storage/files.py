"""Site files on disk: the file-reading side of `mission.site` (which is pure)."""

from __future__ import annotations

import os
from pathlib import Path

from mission.site import MAX_FILE_BYTES, Site, SiteError, SiteIssue, parse_site_text


def load_site(path: str | os.PathLike[str]) -> Site:
    """Read and validate a site file; raises `SiteError` naming the file and every problem."""
    p = Path(path)
    if not p.is_file():
        raise SiteError([SiteIssue("error", str(p), "no such file")])
    size = p.stat().st_size
    if size > MAX_FILE_BYTES:
        raise SiteError(
            [SiteIssue("error", str(p), f"{size} bytes is over the {MAX_FILE_BYTES} limit")]
        )
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise SiteError([SiteIssue("error", str(p), f"not UTF-8 text: {exc}")]) from exc
    return parse_site_text(text)


SITES_DIR = Path(__file__).resolve().parent / "sites"
"""Site files shipped with the package (the demo office)."""

_SHIPPED_ALIASES = {"demo": "demo-office", "demo-office": "demo-office"}


def shipped_site_path(name: str) -> Path:
    """Path of a shipped site file by name ("demo" or "demo-office")."""
    stem = _SHIPPED_ALIASES.get(name)
    if stem is None:
        raise KeyError(name)
    return SITES_DIR / f"{stem}.json"


def resolve_site(name_or_path: str | os.PathLike[str]) -> Path:
    """Turn "demo" / "demo-office" into the shipped demo office file, else a file path.

    A name of a shipped site wins over a file of the same name in the working directory
    only when no such file exists. Raises `SiteError` when neither matches.
    """
    text = os.fspath(name_or_path)
    p = Path(text)
    if p.is_file():
        return p
    if text in _SHIPPED_ALIASES:
        return shipped_site_path(text)
    known = ", ".join(sorted(_SHIPPED_ALIASES))
    raise SiteError(
        [SiteIssue("error", text, f"no such file and not a shipped site name ({known})")]
    )


def load_site_named(name_or_path: str | os.PathLike[str]) -> Site:
    """`load_site(resolve_site(name_or_path))`: load "demo" or any site file."""
    return load_site(resolve_site(name_or_path))
