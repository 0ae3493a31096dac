"""The RSN checked against data nobody here wrote (issue 13 point 5). For checking only.

- AI2-THOR placement annotations (`placement-annotations.json` of the PyPI package
  `procthor==0.0.1.dev2`, Apache-2.0): people scored ~109 object types x 4 room types
  (kitchen, living room, bedroom, bathroom) 0/1/2. AUC of P(object in a home room of that
  type) for "score >= 1" vs 0 pooled over all (object, room) pairs (the issue's goal,
  >= 0.90), and Spearman rank correlation with the score. Beside it, a diagnostic that is
  not the goal (`within_object_auc`): the annotations score *plausibility* (could the
  object be put there) while the RSN predicts *prevalence* (the share of rooms of the type
  that hold one), and the pooled AUC mixes "how common" with "where"; the within-object
  AUC ranks each object's own rooms only.
- The object types present in AI2-THOR's 120 artist-designed iTHOR rooms
  (`ai2thor-object-metadata.json`, same package; 30 rooms per type): AUC over (room,
  object type) pairs (present or not), Brier score, and Spearman correlation of the
  prediction with the share of rooms of each type holding the object.
- The 20 ProcTHOR houses in shared/data/procthor_houses (Apache-2.0, LICENSE there): the
  same over their rooms (an object's room is the middle field of its id, `Type|room|n`).

None of these is read by `seek rsn train` or used to write the data (see
mission/rsn/data/README.md). The package's files are read from the installed package, or
from its wheel (`SEEK_PROCTHOR_WHEEL`, or the cache folder where tests put it).
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

PROCTHOR_REQUIREMENT = "procthor==0.0.1.dev2"
WHEEL_NAME = "procthor-0.0.1.dev2-py3-none-any.whl"
ROOMS = {
    "Kitchen": "kitchen",
    "LivingRoom": "living room",
    "Bedroom": "bedroom",
    "Bathroom": "bathroom",
}
ANNOTATION_KEYS = {
    "inKitchens": "kitchen",
    "inLivingRooms": "living room",
    "inBedrooms": "bedroom",
    "inBathrooms": "bathroom",
}
ITHOR_KEYS = {
    "kitchens": "kitchen",
    "living_rooms": "living room",
    "bedrooms": "bedroom",
    "bathrooms": "bathroom",
}
# Room structure, not objects a robot is sent to find.
STRUCTURE = {"floor", "wall", "ceiling", "doorway", "doorframe", "window", "light switch"}


class ChecksUnavailable(RuntimeError):
    """The procthor package (or its wheel) is not there; the message says how to get it."""


def wheel_cache_dir() -> Path:
    base = os.environ.get("SEEK_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "seek"
    )
    return Path(base)


def _read_db(name: str) -> Any:
    try:
        from importlib import resources

        p = resources.files("procthor") / "databases" / name
        return json.loads(p.read_text(encoding="utf-8"))
    except (ImportError, FileNotFoundError, ModuleNotFoundError):
        pass
    wheel = Path(os.environ.get("SEEK_PROCTHOR_WHEEL") or wheel_cache_dir() / WHEEL_NAME)
    if wheel.is_file():
        with zipfile.ZipFile(wheel) as z:
            return json.loads(z.read(f"procthor/databases/{name}").decode("utf-8"))
    raise ChecksUnavailable(
        f"the AI2-THOR annotations come from the PyPI package {PROCTHOR_REQUIREMENT}: "
        f"pip install -c constraints.txt '{PROCTHOR_REQUIREMENT}' (extra rsn-check), or put "
        f"its wheel at {wheel} (SEEK_PROCTHOR_WHEEL)"
    )


def thor_name(object_type: str) -> str:
    from mission.importers.procthor import object_class

    return object_class(object_type)


def _predict(rsn: Any, objects: Sequence[str], labels: Sequence[str]) -> np.ndarray:
    """(n_obj, n_labels) P(object in room) for a home."""
    if hasattr(rsn, "predict_matrix"):
        p, _ = rsn.predict_matrix(list(objects), list(labels), "home")
        return np.asarray(p, dtype=np.float64)
    return np.asarray(
        [[rsn.predict(o, list(labels)).rooms[lbl] for lbl in labels] for o in objects],
        dtype=np.float64,
    )


def _score(p: np.ndarray, present: np.ndarray, share: np.ndarray | None) -> dict[str, float]:
    from mission.rsn.metrics import auc, brier, spearman

    out = {
        "auc": auc(p.ravel(), present.ravel().astype(bool)),
        "brier": brier(p.ravel(), present.ravel()),
        "brier_constant": brier(np.full(present.size, present.mean()), present.ravel()),
        "pairs": int(present.size),
        "positives": int(present.sum()),
    }
    if share is not None:
        out["spearman_share"] = spearman(share[0].ravel(), share[1].ravel())
    return out


def within_object_auc(p: np.ndarray, score: np.ndarray, threshold: float = 1.0) -> dict[str, Any]:
    """Diagnostic, not the goal: how well each object's own rooms are ranked.

    p: (n_objects, n_rooms) predictions; score: the same shape, the annotation per pair,
    nan where the pair is not annotated. The pooled AUC (the issue's goal) ranks every
    (object, room) pair against every other, so it also rewards knowing *how common* an
    object is; these two take that out and keep *where*:

    - `auc_within_object`: for each object with both classes among its annotated rooms
      (score >= threshold and below), the AUC of its rooms; the mean over those objects
      (`objects_with_both_classes` of them).
    - `auc_normalised`: the pooled AUC of p / (the object's largest p over its annotated
      rooms), which puts every object's best room at 1.
    """
    from mission.rsn.metrics import auc

    p, score = np.asarray(p, dtype=np.float64), np.asarray(score, dtype=np.float64)
    known = ~np.isnan(score)
    per: list[float] = []
    for i in range(p.shape[0]):
        m = known[i]
        pos = score[i, m] >= threshold
        if pos.any() and not pos.all():
            per.append(auc(p[i, m], pos))
    top = np.where(known, p, -np.inf).max(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        norm = np.where(top > 0, p / top, 1.0)
    return {
        "auc_within_object": float(np.mean(per)) if per else float("nan"),
        "objects_with_both_classes": len(per),
        "auc_normalised": auc(norm[known], score[known] >= threshold),
    }


def placement_annotations(rsn: Any) -> dict[str, Any]:
    from mission.rsn.metrics import auc, spearman

    ann = _read_db("placement-annotations.json")
    objs = sorted({o for k in ANNOTATION_KEYS for o, v in ann[k].items() if v is not None})
    names = [thor_name(o) for o in objs]
    labels = list(ANNOTATION_KEYS.values())
    p = _predict(rsn, names, labels)
    score = np.full(p.shape, np.nan)
    for i, o in enumerate(objs):
        for j, key in enumerate(ANNOTATION_KEYS):
            v = ann[key].get(o)
            if v is not None:
                score[i, j] = float(v)
    known = ~np.isnan(score)
    pa, sa = p[known], score[known]  # row-major: the pairs in (object, room) order
    return {
        # the goal (AUC >= 0.90): pooled over every annotated (object, room) pair
        "auc": auc(pa, sa >= 1),
        "auc_likely": auc(pa, sa >= 2),
        "spearman": spearman(pa, sa),
        "pairs": int(len(pa)),
        "object_types": len(objs),
        # diagnostic beside it, not the goal: each object's rooms ranked among themselves
        "within_object": within_object_auc(p, score, 1.0),
    }


def _rooms_score(rsn: Any, rooms: list[tuple[str, set[str]]]) -> dict[str, float]:
    """rooms: (room label, object names present). Pairs over every name seen anywhere."""
    vocab = sorted({n for _, s in rooms for n in s} - STRUCTURE)
    labels = sorted({lbl for lbl, _ in rooms})
    p = _predict(rsn, vocab, labels)  # (n_obj, n_types)
    col = {lbl: j for j, lbl in enumerate(labels)}
    pred = np.asarray([[p[i, col[lbl]] for i in range(len(vocab))] for lbl, _ in rooms])
    present = np.asarray([[float(n in s) for n in vocab] for _, s in rooms])
    share = np.zeros((len(labels), len(vocab)))
    for j, lbl in enumerate(labels):
        rows = [k for k, (lb, _) in enumerate(rooms) if lb == lbl]
        share[j] = present[rows].mean(axis=0)
    res = _score(pred, present, (p.T, share))
    res["rooms"] = len(rooms)
    res["object_types"] = len(vocab)
    return res


def ithor_rooms(rsn: Any) -> dict[str, float]:
    meta = _read_db("ai2thor-object-metadata.json")
    rooms: list[tuple[str, set[str]]] = []
    for key, label in ITHOR_KEYS.items():
        for objs in meta[key]:
            rooms.append((label, {thor_name(o["objectType"]) for o in objs}))
    return _rooms_score(rsn, rooms)


def procthor_houses(rsn: Any, folder: Path) -> dict[str, float]:
    files = sorted(folder.glob("house_*.json"))
    if not files:
        raise ChecksUnavailable(f"no ProcTHOR houses under {folder}")
    rooms: list[tuple[str, set[str]]] = []
    for f in files:
        house = json.loads(f.read_text(encoding="utf-8"))
        present: dict[str, set[str]] = {r["id"]: set() for r in house["rooms"]}

        def walk(o: dict[str, Any], present: dict[str, set[str]] = present) -> None:
            parts = str(o.get("id", "")).split("|")
            if len(parts) >= 2 and f"room|{parts[1]}" in present:
                present[f"room|{parts[1]}"].add(thor_name(parts[0]))
            for c in o.get("children") or []:
                walk(c)

        for o in house.get("objects", []):
            walk(o)
        for r in house["rooms"]:
            rooms.append((ROOMS.get(r["roomType"], r["roomType"].lower()), present[r["id"]]))
    res = _rooms_score(rsn, rooms)
    res["houses"] = len(files)
    return res


def run_checks(rsn: Any, procthor_dir: Path | None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    try:
        out["placement_annotations"] = placement_annotations(rsn)
        out["ithor_rooms"] = ithor_rooms(rsn)
    except ChecksUnavailable as exc:
        out["unavailable"] = str(exc)
    if procthor_dir is not None and procthor_dir.is_dir():
        out["procthor_houses"] = procthor_houses(rsn, procthor_dir)
    return out
