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
        raise SiteError([SiteIssue("error", str(p), f"{size} bytes is over the {MAX_FILE_BYTES} limit")])
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise SiteError([SiteIssue("error", str(p), f"not UTF-8 text: {exc}")]) from exc
    return parse_site_text(text)
