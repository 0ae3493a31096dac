"""Room-label normalisation and the two label mappers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.rsn.encoder import CharTrigramEncoder
from mission.rsn.labels import (
    EVAL_LABELS,
    PLAN_TEMPERATURES,
    LabelSetError,
    RoomLabel,
    SimilarityLabelMapper,
    build_plan_mapper,
    canonical_label,
    choose_plan_mapper,
    exact_prototype_weights,
    extended_prototypes,
    extended_to_matterport,
    label_accuracy,
    normalize_label,
    parse_room_labels,
    prototype_phrases,
    room_label_report,
    train_label_head,
)
from mission.rsn.room_types import (
    EXTENDED_ROOM_TYPE_SYNONYMS,
    EXTENDED_ROOM_TYPES,
    MATTERPORT_FALLBACK,
    MATTERPORT_TYPES,
    NEW_ROOM_TYPES,
    ROOM_TYPE_SYNONYMS,
    ROOM_TYPES,
)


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


# ---- plan labels onto the extended types ------------------------------------------------
LABELS = Path(__file__).resolve().parents[3] / "mission" / "rsn" / "data" / "room_labels"


@pytest.mark.parametrize(
    ("raw", "canonical"),
    [
        ("CONF RM 2.14", "conference room"),
        ("JAN CLO", "janitor closet"),
        ("RR", "restroom"),
        ("STOR. 112", "storage"),
        ("MECH", "mechanical"),
        ("ELEC. RM", "electrical room"),
        ("WC", "toilet"),
        ("KIT", "kitchen"),
        ("BDRM 3", "bedroom"),
        ("Küche", "kitchen"),
        ("K\\X2\\00FC\\X0\\che", "kitchen"),
        ("Gro\\X2\\00DF\\X0\\raumb\\X2\\00FC\\X0\\ro", "open office"),
        ("Salle à manger", "dining room"),
        ("Salle d’eau", "shower room"),
        ("Baño 2", "bathroom"),
        ("Slaapkamer 3", "bedroom"),
        ("Damen-WC", "toilets"),
        ("Restroom (W)", "restroom"),
        ("3.12", "room"),
        ("B2-15", "room"),
    ],
)
def test_canonical_label(raw: str, canonical: str) -> None:
    assert canonical_label(raw) == canonical


def test_extended_types_keep_the_matterport_ones() -> None:
    assert MATTERPORT_TYPES == ROOM_TYPES and len(ROOM_TYPES) == 27
    assert set(EXTENDED_ROOM_TYPES) == set(ROOM_TYPES) | set(NEW_ROOM_TYPES)
    assert set(EXTENDED_ROOM_TYPE_SYNONYMS) == set(EXTENDED_ROOM_TYPES)
    for t, syn in EXTENDED_ROOM_TYPE_SYNONYMS.items():
        assert syn[0] == t
    for t in NEW_ROOM_TYPES:
        w = MATTERPORT_FALLBACK[t]
        assert set(w) <= set(ROOM_TYPES) and sum(w.values()) == pytest.approx(1.0)


def test_no_prototype_belongs_to_two_types() -> None:
    phrases, idx = extended_prototypes()
    owner: dict[str, int] = {}
    for p, i in zip(phrases, idx, strict=True):
        assert owner.setdefault(p, int(i)) == int(i), f"{p!r} is a prototype of two types"


@pytest.fixture(scope="module")
def plan_mapper():  # type: ignore[no-untyped-def]
    enc = CharTrigramEncoder()
    return enc, build_plan_mapper(enc, phrase_bonus=0.25)


def test_every_prototype_maps_to_its_own_type(plan_mapper) -> None:  # type: ignore[no-untyped-def]
    enc, m = plan_mapper
    labels = [
        RoomLabel(s, t, "prototype") for t, syn in EXTENDED_ROOM_TYPE_SYNONYMS.items() for s in syn
    ]
    acc = label_accuracy(m, labels, enc)
    assert acc.top1 == 1.0, acc.misses


def test_empty_room_is_not_a_bathroom(plan_mapper, mappers) -> None:  # type: ignore[no-untyped-def]
    enc, m = plan_mapper
    for label in ("empty room", "Empty Room", "unfurnished room", "vacant room"):
        w = m.weights([label], enc)[0]
        assert EXTENDED_ROOM_TYPES[int(w.argmax())] == "unfurnished room"
        row = exact_prototype_weights([normalize_label(label)])[0]
        assert ROOM_TYPES[int(row.argmax())] == "none"  # the 27-type mapper too


@settings(deadline=None, max_examples=30)
@given(st.lists(st.text(min_size=1, max_size=30), min_size=1, max_size=5))
def test_plan_weights_are_distributions(plan_mapper, labels: list[str]) -> None:  # type: ignore[no-untyped-def]
    enc, m = plan_mapper
    w = m.weights(labels, enc)
    assert w.shape == (len(labels), len(EXTENDED_ROOM_TYPES))
    assert np.all(w >= 0) and np.allclose(w.sum(axis=1), 1.0, atol=1e-5)
    mp = extended_to_matterport(w)
    assert mp.shape == (len(labels), 27) and np.allclose(mp.sum(axis=1), 1.0, atol=1e-5)


def _label_sets() -> tuple[list[RoomLabel], list[RoomLabel]]:
    val = parse_room_labels((LABELS / "validation.jsonl").read_text(encoding="utf-8"), "validation")
    test = parse_room_labels((LABELS / "test.jsonl").read_text(encoding="utf-8"), "test")
    return val, test


def test_room_label_sets() -> None:
    val, test = _label_sets()
    assert len(val) + len(test) >= 300 and len(test) >= 200 and len(val) >= 100
    assert not {x.label for x in val} & {x.label for x in test}, "a label in both splits"
    sources = {x.source for x in val + test}
    for needed in ("us-plan", "uk-plan", "de-plan", "fr-plan", "es-plan", "nl-plan", "ifc", "typo"):
        assert needed in sources
    assert any("\\X2\\" in x.label for x in test)
    # every extended type is the intended type of some label
    assert {x.type for x in val + test} >= set(EXTENDED_ROOM_TYPES) - {"none"}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{", "not JSON"),
        ('{"label": "x", "type": "kitchen"}', "exactly the keys"),
        ('{"label": "x", "type": "kitchn", "source": "s"}', "unknown room type"),
        ('{"label": " ", "type": "kitchen", "source": "s"}', "non-empty"),
    ],
)
def test_bad_label_files(text: str, message: str) -> None:
    with pytest.raises(LabelSetError, match=message):
        parse_room_labels(text, "f")


def test_mapper_is_chosen_on_validation_only() -> None:
    """The choice depends on the validation labels alone: changing the test set changes the
    test score, never the chosen mapper."""
    enc = CharTrigramEncoder()
    val, test = _label_sets()
    chosen, accs = choose_plan_mapper(val, enc)
    assert len(accs) == 5 and chosen.name in {a.mapper for a in accs}
    best = max(a.top1 for a in accs)
    assert next(a for a in accs if a.mapper == chosen.name).top1 == best
    r1 = room_label_report(enc, val, test)
    r2 = room_label_report(enc, val, test[: len(test) // 2])
    assert r1.chosen == r2.chosen == chosen.describe
    assert chosen.temperature in PLAN_TEMPERATURES
    assert 0.0 <= r1.test.top1 <= r1.test.top3 <= 1.0
    assert [row["split"] for row in r1.rows()] == ["validation"] * 5 + ["test"]
    # the canonical form is worth something even without a semantic encoder
    plain = build_plan_mapper(enc, canonicalize=False, phrase_bonus=0.0)
    assert r1.test.top1 > label_accuracy(plain, test, enc).top1
