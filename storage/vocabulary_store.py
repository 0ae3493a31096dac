"""The target vocabulary from disk: alias table, validation lists, and a ready resolver.

`load_resolver()` builds the `mission.vocabulary.TargetResolver` over the RSN's training
objects and the curated alias table (`storage/vocabulary/aliases.json`, with its source),
plus the `aliases` of the RSN data engineer's object files
(`mission/rsn/data/objects/*.jsonl`) when they exist. Embeddings come from the RSN's text
encoder (`storage.rsn_store.load_rsn().embed`, all-MiniLM-L6-v2, offline), so the form
embeddings are computed once per process and shared with the RSN's cache.
`resolver_for(labels)` adds a detector's class list (a site's object labels).

The vocabulary has thousands of forms (the RSN data's aliases); their embeddings ship in
`storage/vocabulary/forms-minilm.npz` (written by `python -m storage.vocabulary_store`
from the same encoder), so a process encodes only the forms added since (logged).
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mission.rsn.encoder import l2_normalize
from mission.vocabulary import AliasGroup, Embed, ResolveCase, TargetResolver

log = logging.getLogger(__name__)

ALIAS_FORMAT = "seek.aliases/v1"


def vocabulary_dir() -> Path:
    return Path(__file__).resolve().parent / "vocabulary"


def load_alias_groups(path: Path | None = None) -> list[AliasGroup]:
    """The curated alias table, then the aliases of the RSN object files (when present)."""
    p = path or vocabulary_dir() / "aliases.json"
    data = json.loads(p.read_text(encoding="utf-8"))
    if data.get("format") != ALIAS_FORMAT:
        raise ValueError(f"{p} is not a {ALIAS_FORMAT} file")
    source = str(data.get("source", ""))
    groups = [AliasGroup(tuple(str(n) for n in g), source) for g in data["groups"]]
    return groups + object_file_aliases()


def object_file_aliases(folder: Path | None = None) -> list[AliasGroup]:
    """`{"object": ..., "aliases": [...]}` lines of `mission/rsn/data/objects/*.jsonl`."""
    from storage.rsn_store import data_dir

    d = folder or data_dir() / "objects"
    out: list[AliasGroup] = []
    if not d.is_dir():
        return out
    for f in sorted(d.glob("*.jsonl")):
        for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                log.warning("%s:%d: not JSON; its aliases are skipped", f, n)
                continue
            name = row.get("object") or row.get("name") or row.get("label")
            aliases = row.get("aliases") or []
            if isinstance(name, str) and isinstance(aliases, list) and aliases:
                names = (name, *(str(a) for a in aliases if isinstance(a, str)))
                out.append(AliasGroup(names, f"{f.name}:{n}"))
    return out


def load_cases(name: str) -> list[ResolveCase]:
    """The shipped `validation` or `test` list (or a path to such a JSON-lines file)."""
    p = Path(name) if name.endswith(".jsonl") else vocabulary_dir() / f"{name}.jsonl"
    cases = []
    for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        row: dict[str, Any] = json.loads(line)
        if not isinstance(row.get("text"), str) or not isinstance(row.get("expect"), list):
            raise ValueError(f"{p}:{n}: expected {{'text': str, 'expect': [...]}}")
        cases.append(ResolveCase(row["text"], tuple(row["expect"]), str(row.get("kind", ""))))
    return cases


_lock = threading.Lock()
_base: TargetResolver | None = None
FORMS_FILE = "forms-minilm.npz"


def shipped_form_embeddings(path: Path | None = None) -> dict[str, np.ndarray]:
    """Form key -> embedding from the shipped file (empty when it is missing)."""
    p = path or vocabulary_dir() / FORMS_FILE
    if not p.is_file():
        return {}
    with np.load(p, allow_pickle=False) as z:
        keys = [str(k) for k in z["keys"]]
        vecs = l2_normalize(z["vectors"].astype(np.float32))
    return dict(zip(keys, vecs, strict=True))


def _embedder() -> Embed:
    """The RSN's encoder, loaded on the first text that needs it (exact names never do):
    short lists through the RSN's cache (queries), long ones straight to the encoder (the
    RSN's cache is smaller than the vocabulary)."""

    def embed(texts: Sequence[str]) -> np.ndarray:
        from storage.rsn_store import load_rsn

        rsn = load_rsn()
        if len(texts) <= 16:
            return np.asarray(rsn.embed(list(texts)))
        return np.asarray(rsn.encoder.encode(list(texts)))

    return embed


def load_resolver() -> TargetResolver:
    """The base resolver (RSN objects + aliases), built once per process."""
    global _base
    with _lock:
        if _base is None:
            from storage.rsn_store import default_checkpoint, load_checkpoint

            # the RSN's object names from its checkpoint: the encoder is loaded only when
            # a text needs an embedding
            objects = load_checkpoint(default_checkpoint()).train_objects
            known = shipped_form_embeddings()
            groups = load_alias_groups()
            _base = TargetResolver.build(objects, groups, _embedder(), known_vectors=known)
        return _base


def write_form_embeddings(path: Path | None = None) -> int:
    """Encode every form of the current vocabulary and write the shipped file."""
    base = load_resolver()
    base._form_matrix()  # embeds every form not in the file yet
    keys = sorted({f.key for c in base.classes for f in c.forms if f.key})
    mat = np.stack([base._vecs[k] for k in keys]).astype(np.float16)
    p = path or vocabulary_dir() / FORMS_FILE
    tmp = p.with_name(p.name + ".tmp.npz")
    np.savez_compressed(tmp, keys=np.asarray(keys), vectors=mat)
    tmp.replace(p)
    return len(keys)


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO)
    log.info("wrote %d form embeddings", write_form_embeddings())


_per_vocab: dict[tuple[str, ...], TargetResolver] = {}


def resolver_for(labels: Iterable[str]) -> TargetResolver:
    """The base resolver plus a detector's class list (e.g. the site's object labels),
    kept per class list (a site's missions reuse it)."""
    key = tuple(sorted(set(labels)))
    base = load_resolver()
    with _lock:
        hit = _per_vocab.get(key)
    if hit is None:
        hit = base.with_detector(key)
        with _lock:
            if len(_per_vocab) > 64:
                _per_vocab.clear()
            _per_vocab[key] = hit
    return hit


def load_embed() -> Embed | None:
    """The text encoder's `embed` (shared with the RSN), or None when it is not installed."""
    try:
        from storage.rsn_store import load_rsn

        return load_rsn().embed
    except Exception as exc:  # noqa: BLE001 - no encoder: names still resolve by words
        log.warning("no text encoder for room names (%s); matching by words only", exc)
        return None
