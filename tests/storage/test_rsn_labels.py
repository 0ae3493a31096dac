"""Loading the shipped room-label splits from the installed package data."""

from __future__ import annotations

import pytest

from mission.rsn.encoder import CharTrigramEncoder
from storage.rsn_labels import load_room_labels, room_label_table


def test_load_splits() -> None:
    val, test = load_room_labels("validation"), load_room_labels("test")
    assert len(val) >= 100 and len(test) >= 200
    with pytest.raises(ValueError, match="split must be"):
        load_room_labels("train")  # type: ignore[arg-type]


def test_room_label_table_with_the_trigram_encoder() -> None:
    r = room_label_table(CharTrigramEncoder())
    assert r.test.n == len(load_room_labels("test"))
    assert 0.5 < r.test.top1 <= r.test.top3 <= 1.0
