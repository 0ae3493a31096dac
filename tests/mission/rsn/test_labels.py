"""Room-label normalisation and the two label mappers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.rsn.encoder import CharTrigramEncoder
from mission.rsn.labels import (
    EVAL_LABELS,
    SimilarityLabelMapper,
    exact_prototype_weights,
    normalize_label,
    prototype_phrases,
    train_label_head,
)
from mission.rsn.room_types import ROOM_TYPE_SYNONYMS, ROOM_TYPES


@pytest.mark.parametrize(
    ("raw", "norm"),
    [
        ("Kitchenette 3.12", "kitchenette"),
        ("living_room", "living room"),
        ("Corridor 2.01", "corridor"),
        ("staricase", "staircase"),
        ("Mech. room B2", "mech room"),
        ("Restroom (W)", "restroom"),
        ("PPE Storage", "ppe storage"),
        ("3.12", "room"),
        ("  Office   1.04 ", "office"),
    ],
)
def test_normalize(raw: str, norm: str) -> None:
    assert normalize_label(raw) == norm


def test_eval_labels_are_not_prototypes() -> None:
    protos = {p.lower() for syn in ROOM_TYPE_SYNONYMS.values() for p in syn}
    raw = [lbl.lower() for lbl, _ in EVAL_LABELS]
    assert not set(raw) & protos
    for _, accepted in EVAL_LABELS:
        assert all(a in ROOM_TYPES for a in accepted)


def test_every_type_has_prototypes_starting_with_its_name() -> None:
    assert set(ROOM_TYPE_SYNONYMS) == set(ROOM_TYPES)
    for t, syn in ROOM_TYPE_SYNONYMS.items():
        assert syn[0] == t


def test_exact_prototype_rows() -> None:
    rows = exact_prototype_weights(["corridor", "no such thing", "stairwell"])
    assert set(rows) == {0, 2}
    assert ROOM_TYPES[int(rows[0].argmax())] == "hallway"
    assert ROOM_TYPES[int(rows[2].argmax())] == "staircase"
    assert rows[0].sum() == pytest.approx(1.0)


@pytest.fixture(scope="module")
def mappers():  # type: ignore[no-untyped-def]
    enc = CharTrigramEncoder()
    phrases, idx = prototype_phrases()
    protos = enc.encode([normalize_label(p) for p in phrases])
    return enc, SimilarityLabelMapper(protos, idx), train_label_head(protos, idx, steps=300)


@settings(deadline=None)
@given(st.lists(st.text(min_size=1, max_size=30), min_size=1, max_size=5))
def test_weights_are_distributions(mappers, labels: list[str]) -> None:  # type: ignore[no-untyped-def]
    enc, sim, learned = mappers
    emb = enc.encode([normalize_label(x) for x in labels])
    for m in (sim, learned):
        w = m.weights(emb)
        assert w.shape == (len(labels), len(ROOM_TYPES))
        assert np.all(w >= 0)
        assert np.allclose(w.sum(axis=1), 1.0, atol=1e-5)
        assert np.all((w > 0).sum(axis=1) <= m.top_k)


def test_learned_head_fits_its_prototypes(mappers) -> None:  # type: ignore[no-untyped-def]
    enc, _, learned = mappers
    phrases, idx = prototype_phrases()
    pred = learned.weights(enc.encode([normalize_label(p) for p in phrases])).argmax(axis=1)
    assert np.mean(pred == idx) > 0.8
