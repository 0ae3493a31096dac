"""Expand the object source tables (sources/*.txt) into objects/*.jsonl.

Run from the repository root: `python mission/rsn/data/build_objects.py` (or `--check` to
fail when a JSON-lines file is not the expansion of its source). The category is the
source file's stem.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mission.rsn.object_sources import SourceError, expand_source

HERE = Path(__file__).resolve().parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only compare, write nothing")
    args = ap.parse_args()
    out_dir = HERE / "objects"
    out_dir.mkdir(exist_ok=True)
    stale = []
    for src in sorted((HERE / "sources").glob("*.txt")):
        try:
            text = expand_source(src.read_text(encoding="utf-8"), src.stem, src.name)
        except SourceError as e:
            sys.stderr.write(f"error: {e}\n")
            return 2
        out = out_dir / f"{src.stem}.jsonl"
        if args.check:
            if not out.exists() or out.read_text(encoding="utf-8") != text:
                stale.append(out.name)
            continue
        out.write_text(text, encoding="utf-8")
        sys.stdout.write(f"{out.relative_to(HERE)}: {text.count(chr(10))} objects\n")
    if stale:
        sys.stderr.write(f"stale (run build_objects.py): {', '.join(stale)}\n")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
