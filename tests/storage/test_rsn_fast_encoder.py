"""The fast MiniLM encoder (`storage.minilm`) against the sentence-transformers one it replaced.

Same weights, same tokenizer: embeddings and RSN predictions must agree to float32 noise,
for vocabulary names, plan labels and awkward strings (accents, CJK, long, digits only).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from mission.rsn.dataset import normalize_object
from storage.rsn_store import (
    SentenceTransformerEncoder,
    default_checkpoint_v2,
    load_checkpoint_v2,
    load_encoder,
    load_objects_v2,
    minilm_dir,
)

ODD = [
    "Kitchenette 3.12",
    "PPE storage",
    "staricase",
    "Ünïcödé café",
    "会议室",
    "x",
    "12",
    "fire extinguisher (CO2) - 5kg, wall-mounted, next to door " * 3,
    " ".join(["word"] * 300),  # longer than the 256-token limit: truncated alike
]


@pytest.fixture(scope="module")
def reference() -> SentenceTransformerEncoder:
    return SentenceTransformerEncoder(minilm_dir(), "all-MiniLM-L6-v2")


@pytest.fixture(scope="module")
def texts() -> list[str]:
    names = sorted({normalize_object(n) for r in load_objects_v2() for n in r.names})
    from storage.rsn_labels import load_room_labels

    labels = [lab.label for lab in load_room_labels("validation")][::3]
    return names[::7] + labels + ODD


def test_embeddings_equal_sentence_transformers(reference, texts) -> None:  # type: ignore[no-untyped-def]
    fast = load_encoder()
    assert type(fast).__name__ == "MiniLMEncoder"
    assert (fast.dim, fast.n_params) == (reference.dim, reference.n_params)
    a, b = fast.encode(texts), reference.encode(texts)
    assert a.shape == b.shape == (len(texts), 384)
    assert a.dtype == np.float32
    assert np.abs(a - b).max() < 1e-5
    # One text alone (no padding) gives what it gives inside a padded batch.
    one = np.stack([fast.encode([t])[0] for t in texts[:20]])
    assert np.abs(one - a[:20]).max() < 1e-5
    assert fast.encode([]).shape == (0, 384)


def test_predictions_equal_old_path(reference) -> None:  # type: ignore[no-untyped-def]
    ck = load_checkpoint_v2(default_checkpoint_v2())
    new, old = ck.network(load_encoder()), ck.network(reference)
    objects = ["coffee mug", "fire extinguisher", "red valve 3", "telescope", "tie", "xyz"]
    labels = ["kitchen", "Corridor 2.01", "PPE storage room", "Büro 4", "lab", "restroom"]
    for building in (None, "office", "home", "hospital"):
        pn, vn = new.predict_matrix(objects, labels, building)
        po, vo = old.predict_matrix(objects, labels, building)
        assert np.abs(pn - po).max() < 1e-5
        assert np.abs(vn - vo).max() < 1e-5
    a, b = new.predict("red valve 3", labels), old.predict("red valve 3", labels)
    assert [n for n, _ in a.nearest] == [n for n, _ in b.nearest]


def test_loading_the_rsn_imports_no_sentence_transformers() -> None:
    """What made the load slow and large must stay out of the load path."""
    code = (
        "import sys; from storage.rsn_store import load_rsn; "
        "r = load_rsn(); r.predict('red valve 3', ['kitchen']); "
        "print(sorted(m for m in ('sentence_transformers', 'transformers', 'sklearn', "
        "'scipy', 'pandas') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip().splitlines()[-1] == "[]"
