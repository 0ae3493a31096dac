"""Free-text building types onto the closed set."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission.building_type import (
    BUILDING_TYPES,
    UNKNOWN_MIX,
    building_type_weights,
    normalize_building_type,
)


@pytest.mark.parametrize(
    ("text", "kind"),
    [
        ("home", "home"),
        ("House", "home"),
        ("single-family house", "home"),
        ("Apartment", "home"),
        ("Wohnung", "home"),
        ("office", "office"),
        ("Office building", "office"),
        ("Headquarters", "office"),
        ("Büro", "office"),
        ("warehouse", "industrial"),
        ("Factory", "industrial"),
        ("distribution centre", "industrial"),
        ("Data center", "industrial"),
        ("Fabrik", "industrial"),
        ("clinic", "hospital"),
        ("Hospital", "hospital"),
        ("medical center", "hospital"),
        ("Krankenhaus", "hospital"),
        ("hôpital", "hospital"),
        ("ziekenhuis", "hospital"),
        ("school", "school"),
        ("University campus", "school"),
        ("École primaire", "school"),
        ("hotel", "retail"),
        ("restaurant", "retail"),
        ("Shop", "retail"),
        ("shopping mall", "retail"),
        ("supermarket", "retail"),
        ("unknown", "unknown"),
        ("spaceship", "unknown"),
        ("", "unknown"),
        ("   ", "unknown"),
    ],
)
def test_normalize(text: str, kind: str) -> None:
    assert normalize_building_type(text) == kind


def test_none_is_unknown_and_unknown_is_the_stated_mix() -> None:
    assert normalize_building_type(None) == "unknown"
    w = building_type_weights("unknown")
    assert w == UNKNOWN_MIX
    assert sum(w.values()) == pytest.approx(1.0)
    assert set(w) == set(BUILDING_TYPES) - {"unknown"}
    assert building_type_weights("office") == {"office": 1.0}


@given(st.text(max_size=60))
def test_always_a_member_of_the_closed_set(text: str) -> None:
    assert normalize_building_type(text) in BUILDING_TYPES
