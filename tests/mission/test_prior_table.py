"""Priors as data (Contract 3): parsing, normalised matching, counted fallbacks."""

from __future__ import annotations

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission.prior_table import (
    PriorTableError,
    TablePrior,
    normalize_key,
    parse_prior_lines,
    table_from_rows,
)


def test_rows_match_after_normalising_case_separators_and_spacing() -> None:
    t = parse_prior_lines(
        '{"object": "Fire_Extinguisher", "room": "Corridor-2.01", "p": 0.3, "p_visible": 0.8}\n'
        "\n"
        '{"object": "coffee mug", "room": "kitchen", "p": 0.6}\n'
    )
    assert t.get("fire extinguisher", "corridor  2.01") == (0.3, 0.8)
    assert t.get("COFFEE-MUG", "Kitchen") == (0.6, 1.0)  # p_visible left out: 1.0
    assert t.get("coffee mug", "office") is None


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("not json\n", "line 1: not valid JSON"),
        ('{"object": "a", "room": "k", "p": 0.5}\n[1]\n', "line 2: a row must be a JSON object"),
        ('{"object": "a", "room": "k"}\n', "line 1: p is missing"),
        ('{"object": "a", "room": "k", "p": 1.5}\n', "line 1: p must lie in [0, 1]"),
        ('{"object": "a", "room": "k", "p": NaN}\n', "line 1: p must lie in [0, 1]"),
        ('{"object": "a", "room": "k", "p": "0.5"}\n', "line 1: p must be a number"),
        ('{"object": "a", "room": "k", "p": 0.5, "p_visible": -1}\n', "p_visible must lie"),
        ('{"object": "", "room": "k", "p": 0.5}\n', "line 1: object must be a non-empty"),
        ('{"object": "a", "p": 0.5}\n', "line 1: room must be a non-empty"),
        ('{"object": "a", "room": "k", "p": 0.5, "q": 1}\n', "unknown field(s) q"),
        (
            '{"object": "a", "room": "k", "p": 0.5}\n\n{"object": "A", "room": "K", "p": 0.1}\n',
            "line 3: duplicate pair",
        ),
        ("\n\n", "has no rows"),
    ],
)
def test_bad_files_name_the_line_and_the_field(text: str, needle: str) -> None:
    with pytest.raises(PriorTableError) as exc:
        parse_prior_lines(text, "prior.jsonl")
    assert needle in str(exc.value)
    assert str(exc.value).startswith("prior.jsonl")


def test_missing_pairs_fall_back_and_are_counted() -> None:
    t = table_from_rows([{"object": "mug", "room": "kitchen", "p": 0.7, "p_visible": 0.4}])
    calls: list[tuple[str, str]] = []

    def rsn(obj: str, room: str) -> tuple[float, float]:
        calls.append((obj, room))
        return (0.1, 0.2)

    prior = TablePrior(t, fallback=rsn)
    assert prior("Mug", "Kitchen") == (0.7, 0.4)
    assert prior("mug", "office") == (0.1, 0.2)
    assert prior("mug", "Office") == (0.1, 0.2)  # the same pair: counted once
    assert calls == [("mug", "office"), ("mug", "Office")]
    rep = prior.report()
    assert rep["pairs_from_table"] == 1 and rep["pairs_fallback"] == 1
    assert rep["fallback_examples"] == [["mug", "office"]]
    strict = TablePrior(t)
    with pytest.raises(KeyError, match="office"):
        strict("mug", "office")


labels = st.text(alphabet="abcXYZ _-", min_size=1, max_size=12).filter(
    lambda s: normalize_key(s) != ""
)


@given(
    rows=st.dictionaries(
        st.tuples(labels, labels),
        st.tuples(st.floats(0, 1), st.floats(0, 1)),
        min_size=1,
        max_size=8,
    )
)
def test_round_trip_of_any_table(rows: dict[tuple[str, str], tuple[float, float]]) -> None:
    """Whatever is written is read back, under any spelling of the same key."""
    uniq: dict[tuple[str, str], tuple[str, str, float, float]] = {}
    for (o, r), (p, q) in rows.items():
        uniq.setdefault((normalize_key(o), normalize_key(r)), (o, r, p, q))
    text = "".join(
        json.dumps({"object": o, "room": r, "p": p, "p_visible": q}) + "\n"
        for o, r, p, q in uniq.values()
    )
    t = parse_prior_lines(text)
    assert len(t) == len(uniq)
    for o, r, p, q in uniq.values():
        assert t.get(o.upper(), f"  {r} ") == (p, q)
