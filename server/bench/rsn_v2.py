"""RSN v2 pipeline: freeze the split, train (choices on validation), evaluate held-out.

Shared by `seek rsn split`, `seek rsn train` and `seek rsn eval`. The held-out set is the
frozen one (`mission/rsn/data/splits_v2.json`); training never reads its objects' values
(they are dropped before `choose_and_fit_v2` sees the records).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

Say = Callable[[str], None]


def name_embeddings(encoder: Any, records: Sequence[Any]) -> dict[str, np.ndarray]:
    from mission.rsn.dataset import normalize_object

    names = sorted({normalize_object(n) for r in records for n in r.names})
    return dict(zip(names, encoder.encode(names), strict=True))


def freeze_split(out: Path | None = None, say: Say | None = None) -> dict[str, Any]:
    """Compute the v2 held-out split (categories minus near-duplicates) and write it."""
    from mission.rsn.presence import HELDOUT_CATEGORIES, split_heldout
    from mission.rsn.splits import NEAR_DUPLICATE_COSINE_V2
    from storage.rsn_store import load_encoder, load_objects_v2, splits_v2_path

    recs = load_objects_v2()
    (say or (lambda _m: None))(f"embedding the names and aliases of {len(recs)} objects")
    emb = name_embeddings(load_encoder(), recs)
    sp = split_heldout(recs, emb, NEAR_DUPLICATE_COSINE_V2, HELDOUT_CATEGORIES)
    doc = {
        "heldout_categories": list(HELDOUT_CATEGORIES),
        "near_duplicate_cosine": NEAR_DUPLICATE_COSINE_V2,
        "encoder": "all-MiniLM-L6-v2",
        "objects": len(recs),
        "heldout": sorted(r.name for r in sp.heldout),
        "moved_to_training": [list(m) for m in sp.moved],
    }
    path = out or splits_v2_path()
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    tmp.replace(path)
    return doc


def train_v2(
    out: Path | None = None,
    seed: int = 0,
    grid: Any = None,
    say: Say | None = None,
) -> tuple[Path, Any, dict[str, Any]]:
    """`seek rsn train` on the v2 data: returns (checkpoint path, FitV2, info)."""
    from mission.rsn.labels import choose_plan_mapper
    from mission.rsn.training_v2 import GridV2, choose_and_fit_v2
    from storage.rsn_labels import load_room_labels
    from storage.rsn_store import (
        ENCODER_NAME,
        CheckpointV2,
        default_checkpoint_v2,
        load_encoder,
        load_objects_v2,
        save_checkpoint_v2,
        v2_train_heldout,
    )

    t0, c0 = time.perf_counter(), time.process_time()
    recs = load_objects_v2()
    train, _held = v2_train_heldout(recs)
    del _held  # never used by training
    enc = load_encoder()
    fitted = choose_and_fit_v2(enc, train, grid or GridV2(), seed=seed, on_phase=say)
    (say or (lambda _m: None))("room-label mapper on the validation labels")
    mapper, label_val = choose_plan_mapper(load_room_labels("validation"), enc)
    info = {
        "seed": seed,
        "train_objects": len(train),
        "choices": fitted.choices.as_dict(),
        "label_mapper": mapper.describe,
        "label_mapper_validation": [
            {"mapper": a.mapper, "top1": a.top1, "top3": a.top3} for a in label_val
        ],
        "train_seconds": round(time.perf_counter() - t0, 2),
        "train_cpu_seconds": round(time.process_time() - c0, 2),
    }
    path = out or default_checkpoint_v2()
    save_checkpoint_v2(
        path,
        CheckpointV2(
            encoder=ENCODER_NAME,
            model=fitted.model,
            train_objects=fitted.train_objects,
            mapper=mapper,
            info=info,
        ),
    )
    return path, fitted, info


def heldout_table(checkpoint: Path | None = None, say: Say | None = None) -> dict[str, Any]:
    """Held-out MSE / Brier of the shipped v2 model vs training mean and nearest neighbours
    (k=1, and k as chosen on validation), on the frozen held-out objects."""
    from mission.rsn.presence import targets_v2
    from mission.rsn.prior_model import PriorModel
    from mission.rsn.training_v2 import encode_records, heldout_row
    from storage.rsn_store import (
        default_checkpoint_v2,
        load_checkpoint_v2,
        load_encoder,
        load_objects_v2,
        v2_train_heldout,
    )

    ck = load_checkpoint_v2(checkpoint or default_checkpoint_v2())
    train, held = v2_train_heldout(load_objects_v2())
    enc = load_encoder()
    (say or (lambda _m: None))(f"scoring {len(held)} held-out objects")
    xh, yh = encode_records(enc, held), targets_v2(held)
    xt, yt = ck.model.train_embeddings, ck.model.train_targets
    ch = ck.info.get("choices", {})
    k = int(ch.get("k", 5))
    tk = float(ch.get("temperatures", {}).get("knn", 1.0))
    rows = [
        heldout_row(f"shipped ({ck.model.kind})", ck.model, xh, yh),
        heldout_row("training mean", PriorModel("mean", xt, yt), xh, yh),
        heldout_row("nearest neighbour (k=1)", PriorModel("knn", xt, yt, k=1), xh, yh),
        heldout_row(
            f"{k}-NN, logit mean, temperature {tk:.2f} (validation)",
            PriorModel("knn", xt, yt, k=k, temperature=tk),
            xh,
            yh,
        ),
    ]
    return {
        "heldout_objects": len(held),
        "train_objects": len(train),
        "rows": [r.as_dict() for r in rows],
        "choices": dict(ch),
        "kind": ck.model.kind,
    }


def appendix_c_v2(
    encoders: dict[str, Any], grid: Any = None, seed: int = 0, say: Say | None = None
) -> list[dict[str, Any]]:
    """Per encoder: choices on validation (as `seek rsn train`), then held-out MSE / Brier
    of the chosen kind and of the MLP and k-NN separately, on the frozen held-out set."""
    from mission.rsn.presence import targets_v2
    from mission.rsn.prior_model import PriorModel
    from mission.rsn.training_v2 import GridV2, choose_and_fit_v2, encode_records, heldout_row
    from storage.rsn_store import load_objects_v2, v2_train_heldout

    train, held = v2_train_heldout(load_objects_v2())
    yh = targets_v2(held)
    rows = []
    for name, enc in encoders.items():
        (say or (lambda _m: None))(f"Appendix C: {name}")
        fitted = choose_and_fit_v2(enc, train, grid or GridV2(), seed=seed, on_phase=say)
        xh = encode_records(enc, held)
        m = fitted.model
        c = fitted.choices
        row: dict[str, Any] = {
            "encoder": name,
            "encoder_params": int(getattr(enc, "n_params", 0)),
            "chosen": c.kind,
            "chosen_on": c.chosen_on,  # which validation split (category folds by default)
            "validation": {k: v for k, v in c.scores.items() if " " not in k},
            "heldout_chosen": heldout_row(c.kind, m, xh, yh).as_dict(),
        }
        knn = PriorModel(
            "knn", m.train_embeddings, m.train_targets, k=c.k, temperature=c.temperatures["knn"]
        )
        row["heldout_knn"] = heldout_row(f"{c.k}-NN", knn, xh, yh).as_dict()
        if c.kind == "mlp":
            row["heldout_mlp"] = row["heldout_chosen"]
        elif "mlp_fit_part" in fitted.extra:
            row["heldout_mlp"] = heldout_row(
                "MLP (fit part)", fitted.extra["mlp_fit_part"], xh, yh
            ).as_dict()
        rows.append(row)
    return rows
