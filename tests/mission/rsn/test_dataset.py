"""The shipped distilled data set: shape, size, disjointness, sanity of the values."""

from __future__ import annotations

import json

import pytest

from mission.rsn.dataset import (
    DatasetError,
    ObjectRecord,
    normalize_object,
    parse_jsonl,
    record_from_dict,
    to_jsonl,
)
from mission.rsn.room_types import ROOM_TYPE_INDEX, ROOM_TYPES

from .conftest import DATA


def _p(rec: ObjectRecord, room_type: str) -> float:
    return rec.p_room[ROOM_TYPE_INDEX[room_type]]


def test_sizes_and_disjoint(
    train_records: list[ObjectRecord], heldout_records: list[ObjectRecord]
) -> None:
    assert len(ROOM_TYPES) == 27
    assert len(train_records) >= 100
    assert len(heldout_records) >= 40
    train = {normalize_object(r.name) for r in train_records}
    held = {normalize_object(r.name) for r in heldout_records}
    assert not train & held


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


def test_readme_records_provenance() -> None:
    text = (DATA / "README.md").read_text()
    for needle in ("2026-12-13", "prompt", "limits", "train.jsonl", "heldout.jsonl"):
        assert needle.lower() in text.lower(), needle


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
