"""The RSN's Appendix C evaluation, shared by `seek rsn eval` and `seek bench paper`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any


def appendix_c(
    checkpoint: Path | None = None,
    seed: int = 0,
    on_phase: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Held-out MSE per offline encoder plus baselines, and the label-mapping comparison.

    Rows: the shipped checkpoint (all-MiniLM-L6-v2 + MLP), an MLP on character trigrams
    (no pretrained knowledge, trained here with `seed`), 3-NN on the MiniLM embeddings, and
    the training mean. Raises `storage.rsn_store.RsnUnavailable` when the model is missing.
    """
    from mission.rsn.encoder import CharTrigramEncoder
    from mission.rsn.mlp import TrainParams
    from mission.rsn.training import (
        FitResult,
        evaluate,
        fit,
        knn_baseline,
        label_mapping_report,
        mean_baseline,
    )
    from storage.rsn_store import (
        ENCODER_NAME,
        default_checkpoint,
        load_checkpoint,
        load_dataset,
        load_encoder,
    )

    tr, ho = load_dataset("train"), load_dataset("heldout")
    ckpt = load_checkpoint(checkpoint or default_checkpoint())
    enc = load_encoder()
    rows = [evaluate(f"{ENCODER_NAME} (checkpoint)", enc, ckpt.mlp, ho)]
    if on_phase:
        on_phase("training the encoder-free comparison (char trigrams)")
    tri = CharTrigramEncoder()
    rows.append(evaluate(tri.name, tri, fit(tri, tr, TrainParams(seed=seed)).mlp, ho))
    fitted = FitResult(
        mlp=ckpt.mlp,
        train_objects=ckpt.train_objects,
        train_embeddings=ckpt.train_embeddings,
        prototypes=ckpt.prototypes,
        prototype_type=ckpt.prototype_type,
        label_head=ckpt.label_head,
        params=TrainParams(),
    )
    mapping = label_mapping_report(enc, fitted, ho)
    rows.append(knn_baseline(enc, tr, ho))
    rows.append(mean_baseline(tr, ho))
    return {
        "heldout_objects": len(ho),
        "train_objects": len(tr),
        "rows": rows,
        "label_mapping": mapping,
        "mapper_in_use": ckpt.mapper,
    }
