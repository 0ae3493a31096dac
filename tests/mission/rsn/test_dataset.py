"""The shipped distilled data set: shape, size, disjointness, sanity of the values."""

from __future__ import annotations

import hashlib
import json
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.rsn.dataset import (
    DatasetError,
    ObjectRecord,
    normalize_object,
    parse_jsonl,
    record_from_dict,
    to_jsonl,
)
from mission.rsn.distill import distill_messages
from mission.rsn.room_types import ROOM_TYPE_INDEX, ROOM_TYPES
from mission.rsn.splits import (
    HELDOUT_SHA256,
    NEAR_DUPLICATE_COSINE,
    SPLIT_SEED,
    VALIDATION_FRACTION,
    in_validation,
    split_validation,
)

from .conftest import DATA


def _p(rec: ObjectRecord, room_type: str) -> float:
    return rec.p_room[ROOM_TYPE_INDEX[room_type]]


def test_sizes_and_files_disjoint(
    train_records: list[ObjectRecord], heldout_records: list[ObjectRecord]
) -> None:
    """No object is in both files, compared after normalising case, `_` and spacing (the
    embedding-distance rule, which needs the real encoder, is
    tests/storage/test_rsn_store.py::test_no_heldout_object_is_a_near_duplicate)."""
    assert len(ROOM_TYPES) == 27
    assert len(train_records) >= 100
    assert len(heldout_records) >= 40
    train = {normalize_object(r.name) for r in train_records}
    held = {normalize_object(r.name) for r in heldout_records}
    assert not train & held, sorted(train & held)


def test_validation_split_is_seeded_by_object(train_records: list[ObjectRecord]) -> None:
    split = split_validation(train_records)
    fit = {normalize_object(r.name) for r in split.fit}
    val = {normalize_object(r.name) for r in split.validation}
    assert not fit & val
    assert len(fit) + len(val) == len(train_records)
    assert 0.1 * len(train_records) <= len(val) <= 0.3 * len(train_records)
    # the same objects whatever the file order, and another seed gives another split
    again = split_validation(list(reversed(train_records)))
    assert {r.name for r in again.validation} == {r.name for r in split.validation}
    other = split_validation(train_records, seed=1)
    assert {r.name for r in other.validation} != {r.name for r in split.validation}


@settings(max_examples=50, deadline=None)
@given(st.lists(st.text(alphabet="abcdefgh ", min_size=1, max_size=12), max_size=30))
def test_adding_objects_moves_no_other_object(extra: list[str]) -> None:
    names = [f"object {i}" for i in range(40)]
    before = {n for n in names if in_validation(n)}
    after = {n for n in [*names, *extra] if in_validation(n)}
    assert before == after & set(names)


def test_heldout_file_is_the_frozen_one() -> None:
    digest = hashlib.sha256((DATA / "heldout.jsonl").read_bytes()).hexdigest()
    assert digest == HELDOUT_SHA256, "the held-out set changed: that is a new release"


def test_common_sense_values(train_records: list[ObjectRecord]) -> None:
    by = {r.name: r for r in train_records}
    toilet = by["toilet"]
    assert _p(toilet, "bathroom") >= 0.9
    assert max(p for t, p in zip(ROOM_TYPES, toilet.p_room, strict=True) if t != "bathroom") < 0.05
    fe = by["fire extinguisher"]
    for t in ("hallway", "kitchen", "lobby", "garage", "utility room"):
        assert _p(fe, t) >= 0.5, t
    assert _p(fe, "bedroom") < 0.1
    mug = by["coffee mug"]
    assert min(_p(mug, t) for t in ("kitchen", "office", "dining room")) >= 0.5
    # prominent objects are seen on entry more often than small ones
    assert by["refrigerator"].p_visible > by["coffee mug"].p_visible
    assert fe.p_visible > by["laptop"].p_visible


def test_readme_matches_the_data_and_the_code(
    train_records: list[ObjectRecord], heldout_records: list[ObjectRecord]
) -> None:
    """The README's file table, quoted prompt and split rules are those of the data and
    code: a change to either without the other fails here."""
    text = (DATA / "README.md").read_text()
    rows = dict(re.findall(r"^\| `(\w+\.jsonl)` \|[^|]*\| (\d+) \|$", text, re.M))
    assert rows == {
        "train.jsonl": str(len(train_records)),
        "heldout.jsonl": str(len(heldout_records)),
    }
    prompt = distill_messages([f"<object {i}>" for i in range(1, 6)])
    quoted = text.split("```", 2)[1].strip("\n")
    assert quoted == f"SYSTEM: {prompt[0]['content']}\n\nUSER: {prompt[1]['content']}"
    split = split_validation(train_records)
    text = " ".join(text.split())
    assert f"seed {SPLIT_SEED}" in text and f"fraction {VALIDATION_FRACTION}" in text
    assert f"{len(split.validation)} of {len(train_records)}" in text
    assert f"cosine similarity {NEAR_DUPLICATE_COSINE}" in text
    assert HELDOUT_SHA256 in text


def _good(name: str = "widget") -> dict:
    return {"object": name, "rooms": {t: 0.1 for t in ROOM_TYPES}, "p_visible": 0.5}


def test_round_trip() -> None:
    rec = record_from_dict(_good())
    again = parse_jsonl(to_jsonl([rec]))
    assert again == [rec]


@pytest.mark.parametrize(
    ("mutate", "msg"),
    [
        (lambda d: d.update(object=""), "non-empty"),
        (lambda d: d.update(object="x" * 201), "longer than 200"),
        (lambda d: d["rooms"].pop("kitchen"), "missing ['kitchen']"),
        (lambda d: d["rooms"].update(attic=0.1), "unknown ['attic']"),
        (lambda d: d["rooms"].update(kitchen=1.5), "outside [0, 1]"),
        (lambda d: d["rooms"].update(kitchen="high"), "expected a number"),
        (lambda d: d["rooms"].update(kitchen=True), "expected a number"),
        (lambda d: d.update(p_visible=float("nan")), "outside [0, 1]"),
        (lambda d: d.pop("p_visible"), "p_visible"),
    ],
)
def test_bad_records_are_named(mutate, msg: str) -> None:  # type: ignore[no-untyped-def]
    d = _good()
    mutate(d)
    with pytest.raises(DatasetError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        record_from_dict(d)


def test_parse_names_line_and_duplicates() -> None:
    line = json.dumps(_good("a"))
    with pytest.raises(DatasetError, match=r"x:2: not JSON"):
        parse_jsonl(line + "\n{oops\n", "x")
    with pytest.raises(DatasetError, match="duplicate object 'A'"):
        parse_jsonl(line + "\n" + json.dumps(_good("A")) + "\n", "x")
