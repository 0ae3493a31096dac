"""The object source-table format: expansion rules and clear errors."""

from __future__ import annotations

import json

import pytest

from mission.rsn.object_sources import SourceError, expand_source, parse_source
from mission.rsn.room_types import EXTENDED_ROOM_TYPES

SRC = """\
# comment
widget; gadget, gizmo | .6 | < thing
  all: _ .02, kitchen .5, @bath .3
  home: * .5, garage .4
  hospital: ward .7
thing | .7
  all: _ .1
"""


def test_expansion_rules() -> None:
    lines = [json.loads(x) for x in expand_source(SRC, "misc").splitlines()]
    w = lines[0]
    assert w["object"] == "widget" and w["aliases"] == ["gadget", "gizmo"]
    assert w["genus"] == "thing" and w["category"] == "misc" and w["p_visible"] == 0.6
    assert set(w["presence"]) == {"home", "office", "hospital"}
    office, home, hosp = (w["presence"][b] for b in ("office", "home", "hospital"))
    assert list(office) == list(EXTENDED_ROOM_TYPES)
    assert office["kitchen"] == 0.5 and office["restroom"] == 0.3 and office["bathroom"] == 0.3
    assert office["gym"] == 0.02
    assert home["kitchen"] == 0.25 and home["garage"] == 0.4 and home["gym"] == 0.01
    assert hosp["ward"] == 0.7 and hosp["kitchen"] == 0.5
    assert set(lines[1]["presence"]) == {"home", "office"} and "genus" not in lines[1]


def test_scaling_up_is_capped() -> None:
    rec = json.loads(expand_source("x | .5\n  all: _ .9, gym .99\n  industrial: * 2\n", "c"))
    ind = rec["presence"]["industrial"]
    assert ind["kitchen"] == 0.97 and ind["gym"] == 0.99


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("x | .5\n  all: kitchn .3\n", "unknown room type 'kitchn'"),
        ("x | .5\n  all: kitchen 1.3\n", "outside [0, 1]"),
        ("x | .5\n  all: kitchen lots\n", "not a number"),
        ("x | .5\n  all: kitchen .3, gym .1, kitchen .4\n", "given twice"),
        ("x | .5\n  all: @nope .3\n", "unknown room group"),
        ("x | .5\n  home: kitchen .3\n", "has no 'all:' line"),
        ("x | .5\n  all: * .3\n", "only for building-type lines"),
        ("x | .5\n  attic: kitchen .3\n", "unknown line key"),
        ("  all: kitchen .3\n", "before any object header"),
        ("x | .5 | genus\n  all: kitchen .3\n", "'< genus'"),
    ],
)
def test_errors_name_the_line(text: str, message: str) -> None:
    with pytest.raises(SourceError, match="f.txt:") as e:
        parse_source(text, "c", "f.txt")
    assert message in str(e.value)
