"""The RSN's Appendix C evaluation, shared by `seek rsn eval` and `seek bench paper`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any


def appendix_c(
    checkpoint: Path | None = None,
    seed: int = 0,
    on_phase: Callable[[str], None] | None = None,
    max_epochs: int = 2500,
) -> dict[str, Any]:
    """Held-out MSE per offline encoder plus baselines, and the label-mapping comparison.

    The held-out set is the frozen one (`storage.rsn_store.load_heldout` checks its
    SHA-256). Rows: the shipped checkpoint (all-MiniLM-L6-v2 + MLP), an MLP on character
    trigrams (no pretrained knowledge; trained here with `seed` and the same validation
    choices as `seek rsn train`), k-NN on the MiniLM embeddings (k chosen on the validation
    split), and the training mean. Label mapping: both mappers on the test labels x
    held-out objects. Raises `storage.rsn_store.RsnUnavailable` when the model is missing.
    """
    from mission.rsn.encoder import CharTrigramEncoder
    from mission.rsn.labels import TEST_LABELS
    from mission.rsn.mlp import TrainParams
    from mission.rsn.training import (
        ChoiceGrid,
        FitResult,
        choose_and_fit,
        choose_knn_k,
        evaluate,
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
        load_heldout,
    )

    say = on_phase or (lambda _m: None)
    tr, ho = load_dataset("train"), load_heldout()
    ckpt = load_checkpoint(checkpoint or default_checkpoint())
    enc = load_encoder()
    rows = [evaluate(f"{ENCODER_NAME} (checkpoint)", enc, ckpt.mlp, ho)]
    say("training the encoder-free comparison (char trigrams), choices on validation")
    tri = CharTrigramEncoder()
    grid = ChoiceGrid(max_epochs=max_epochs, epoch_step=min(100, max_epochs))
    tri_fit, _, _ = choose_and_fit(tri, tr, grid, TrainParams(seed=seed), on_phase=say)
    rows.append(evaluate(tri.name, tri, tri_fit.mlp, ho))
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
    k = choose_knn_k(enc, tr)
    rows.append(knn_baseline(enc, tr, ho, k=k))
    rows.append(mean_baseline(tr, ho))
    return {
        "heldout_objects": len(ho),
        "train_objects": len(tr),
        "rows": rows,
        "label_mapping": mapping,
        "mapper_in_use": ckpt.mapper,
        "knn_k": k,
        "test_labels": len(TEST_LABELS),
        "checkpoint_choices": ckpt.info.get("choices", {}),
    }
