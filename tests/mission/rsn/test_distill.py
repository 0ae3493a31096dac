"""Distillation prompt and strict checking of answers."""

from __future__ import annotations

import json

import pytest

from mission.rsn.dataset import DatasetError
from mission.rsn.distill import BATCH_SIZE, distill_messages, parse_distill_answer
from mission.rsn.room_types import ROOM_TYPES


def _rec(name: str, p: float = 0.2) -> dict:
    return {"object": name, "rooms": {t: p for t in ROOM_TYPES}, "p_visible": 0.4}


def test_prompt_lists_types_and_objects() -> None:
    msgs = distill_messages(["hard hat", "valve"])
    assert BATCH_SIZE == 5
    user = msgs[-1]["content"]
    assert all(t in user for t in ROOM_TYPES)
    assert "hard hat; valve" in user


def test_parses_fenced_answer_in_order() -> None:
    text = "Sure!\n```json\n" + json.dumps([_rec("Valve", 0.3), _rec("hard hat")]) + "\n```"
    recs = parse_distill_answer(text, ["hard hat", "valve"])
    assert [r.name for r in recs] == ["hard hat", "valve"]
    assert recs[1].p_room[0] == pytest.approx(0.3)


@pytest.mark.parametrize(
    ("text", "msg"),
    [
        ("no json here", "no JSON"),
        (json.dumps({"a": 1}), "JSON list"),
        (json.dumps([_rec("hard hat")]), "lacks objects"),
        (json.dumps([_rec("hard hat", 1.2), _rec("valve")]), r"outside \[0, 1\]"),
    ],
)
def test_bad_answers(text: str, msg: str) -> None:
    with pytest.raises(DatasetError, match=msg):
        parse_distill_answer(text, ["hard hat", "valve"])
