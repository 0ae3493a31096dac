"""Consistency checks of the RSN object data (mission/rsn/data/objects/*.jsonl).

The data is one language model's judgement (see the data README); these checks do not make
it right, they catch the mistakes such data is prone to: values out of range or missing,
duplicates, a kind more common than its genus, compressed probabilities for ubiquitous
objects, inflated ones for rare objects, furniture missing where it belongs, and files out
of step with their source tables.
"""

from __future__ import annotations

import json
import re
import statistics
from pathlib import Path
from typing import Any

import pytest

from mission.rsn.object_sources import BUILDING_TYPES, expand_source
from mission.rsn.room_types import EXTENDED_ROOM_TYPES

DATA = Path(__file__).resolve().parents[3] / "mission" / "rsn" / "data"
SOURCES = sorted((DATA / "sources").glob("*.txt"))
OBJECT_FILES = sorted((DATA / "objects").glob("*.jsonl"))
MIN_OBJECTS = 1000


def _load() -> list[dict[str, Any]]:
    out = []
    for f in OBJECT_FILES:
        for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            rec = json.loads(line)
            rec["_where"] = f"{f.name}:{n}"
            out.append(rec)
    return out


RECORDS = _load()
BY_NAME = {r["object"]: r for r in RECORDS}


def _key(name: str) -> str:
    """A name's comparison key: lower case, letters and digits only ("TVStand", "tv_stand"
    and "tv stand" are one name; so are "coat rack" and "coatrack")."""
    return re.sub(r"[^a-z0-9]", "", name.lower())


NAMES_AND_ALIASES = {_key(r["object"]) for r in RECORDS} | {
    _key(a) for r in RECORDS for a in r["aliases"]
}


def presence(rec: dict[str, Any], building: str) -> dict[str, float]:
    """The object's presence in a building type (office where the type is not written)."""
    p: dict[str, float] = rec["presence"].get(building, rec["presence"]["office"])
    return p


def test_sources_and_files_match() -> None:
    assert {s.stem for s in SOURCES} == {f.stem for f in OBJECT_FILES}
    for src in SOURCES:
        expected = expand_source(src.read_text(encoding="utf-8"), src.stem, src.name)
        got = (DATA / "objects" / f"{src.stem}.jsonl").read_text(encoding="utf-8")
        assert got == expected, f"{src.stem}.jsonl is stale: run build_objects.py"


def test_enough_objects() -> None:
    assert len(RECORDS) >= MIN_OBJECTS


def test_records_have_every_field_and_room_type() -> None:
    for r in RECORDS:
        where = f"{r['_where']} {r['object']!r}"
        assert set(r) <= {
            "object",
            "category",
            "aliases",
            "p_visible",
            "presence",
            "genus",
            "_where",
        }
        assert r["object"].strip() == r["object"] and r["object"], where
        assert r["category"] == Path(r["_where"].split(":")[0]).stem, where
        assert isinstance(r["aliases"], list), where
        assert 0.0 <= r["p_visible"] <= 1.0, where
        assert {"home", "office"} <= set(r["presence"]) <= set(BUILDING_TYPES), where
        for b, rooms in r["presence"].items():
            assert list(rooms) == list(EXTENDED_ROOM_TYPES), f"{where} {b}"
            for room, p in rooms.items():
                assert 0.0 <= p <= 1.0, f"{where} {b}/{room} = {p}"


def test_no_duplicate_names_or_aliases() -> None:
    seen: dict[str, str] = {}
    for r in RECORDS:
        for n in [r["object"], *r["aliases"]]:
            k = _key(n)
            assert k not in seen or seen[k] == r["object"], (
                f"{n!r} of {r['object']!r} is already {seen[k]!r}"
            )
            seen[k] = r["object"]


def test_kind_never_above_genus() -> None:
    for r in RECORDS:
        g = r.get("genus")
        if g is None:
            continue
        assert g in BY_NAME, f"{r['object']!r}: genus {g!r} is not an object"
        genus = BY_NAME[g]
        for b in set(r["presence"]) | set(genus["presence"]):
            kind_p, genus_p = presence(r, b), presence(genus, b)
            bad = {t: (kind_p[t], genus_p[t]) for t in kind_p if kind_p[t] > genus_p[t] + 1e-9}
            assert not bad, f"{r['object']!r} above its genus {g!r} in {b}: {bad}"


def test_each_object_has_a_typical_room() -> None:
    """Somewhere (in the building type where it is most common) it is common enough, and
    that place stands out from the median room there, unless the object is in most rooms
    anyway (lights, walls, doors, smoke detectors)."""
    for r in RECORDS:
        best = max(r["presence"].values(), key=lambda rooms: max(rooms.values()))
        peak = max(best.values())
        median = statistics.median(best.values())
        assert peak >= 0.01, f"{r['object']!r}: never above {peak}"
        assert peak >= 3 * median or median >= 0.35, (
            f"{r['object']!r}: peak {peak} does not stand out from median {median}"
        )


def test_extra_building_types_differ_from_office() -> None:
    """industrial/hospital/school/retail are written only where they differ."""
    for r in RECORDS:
        office = r["presence"]["office"]
        for b in set(r["presence"]) - {"home", "office"}:
            diff = max(abs(r["presence"][b][t] - office[t]) for t in office)
            assert diff >= 0.05, f"{r['object']!r}: {b} is the office dict again"


# Furniture and fixtures that nearly every room of a type has (lower bound).
NEARLY_EVERYWHERE = [
    ("bed", "home", "bedroom", 0.9),
    ("bed", "hospital", "ward", 0.9),
    ("chair", "office", "conference room", 0.9),
    ("chair", "home", "dining room", 0.9),
    ("chair", "school", "classroom", 0.9),
    ("table", "home", "dining room", 0.9),
    ("desk", "office", "office", 0.9),
    ("sofa", "home", "living room", 0.85),
    ("cabinet", "home", "kitchen", 0.9),
    ("counter", "home", "kitchen", 0.9),
    ("ceiling light", "office", "office", 0.85),
    ("door", "office", "office", 0.9),
    ("window", "home", "bedroom", 0.85),
    ("refrigerator", "home", "kitchen", 0.9),
    ("sink", "home", "kitchen", 0.9),
    ("sink", "home", "bathroom", 0.9),
    ("stove", "home", "kitchen", 0.85),
    ("microwave", "home", "kitchen", 0.75),
    ("shelf", "home", "pantry", 0.85),
    ("fire extinguisher", "industrial", "production hall", 0.8),
    ("smoke detector", "home", "hallway", 0.6),
    ("exit sign", "office", "staircase", 0.8),
]


@pytest.mark.parametrize(("obj", "building", "room", "lo"), NEARLY_EVERYWHERE)
def test_common_furniture_nearly_everywhere_it_belongs(
    obj: str, building: str, room: str, lo: float
) -> None:
    if obj not in BY_NAME:
        pytest.fail(f"{obj!r} is missing from the data")
    assert presence(BY_NAME[obj], building)[room] >= lo


# Ubiquitous but not universal objects: realistic presence, not compressed to 0.05-0.1
# (issue 13, failure mode 1) and not inflated to certainty either.
UBIQUITOUS = [
    ("chair", "home", "living room"),
    ("chair", "home", "bedroom"),
    ("chair", "home", "kitchen"),
    ("lamp", "home", "living room"),
    ("lamp", "office", "lounge"),
    ("picture", "home", "living room"),
    ("picture", "home", "bedroom"),
    ("picture", "office", "office"),
    ("picture", "office", "conference room"),
    ("potted plant", "home", "living room"),
    ("potted plant", "office", "lobby"),
    ("potted plant", "office", "office"),
    ("potted plant", "home", "kitchen"),
    ("cushion", "home", "bedroom"),
    ("rug", "home", "bedroom"),
    ("wall clock", "home", "kitchen"),
    ("trash can", "home", "bathroom"),
    ("book", "home", "living room"),
    ("book", "home", "bedroom"),
    ("tissue box", "home", "bedroom"),
    ("television", "home", "bedroom"),
]


@pytest.mark.parametrize(("obj", "building", "room"), UBIQUITOUS)
def test_ubiquitous_objects_are_not_compressed(obj: str, building: str, room: str) -> None:
    if obj not in BY_NAME:
        pytest.fail(f"{obj!r} is missing from the data")
    p = presence(BY_NAME[obj], building)[room]
    assert 0.25 <= p <= 0.85, f"{obj} in a {building} {room}: {p}"


# Objects found in few rooms (issue 13, failure mode 2): under 5 % in most room types.
RARE = [
    "apple",
    "banana",
    "orange",
    "wine glass",
    "sandwich",
    "pizza",
    "hot dog",
    "donut",
    "cake",
    "broccoli",
    "carrot",
    "rocking chair",
    "high chair",
    "bunk bed",
    "fire hydrant",
    "tie",
    "cell phone",
    "hair dryer",
    "credit card",
    "watch",
    "ring",
    "camera",
    "drone",
]


@pytest.mark.parametrize("obj", RARE)
def test_rare_objects_are_rare(obj: str) -> None:
    if obj not in BY_NAME:
        pytest.fail(f"{obj!r} is missing from the data")
    for b, rooms in BY_NAME[obj]["presence"].items():
        low = sum(p < 0.05 for p in rooms.values())
        assert low >= 0.8 * len(rooms), f"{obj} in {b}: only {low} of {len(rooms)} rooms < 0.05"


def test_large_objects_are_visible_small_ones_less() -> None:
    for big in ("bed", "sofa", "refrigerator", "table", "wardrobe"):
        if big in BY_NAME:
            assert BY_NAME[big]["p_visible"] >= 0.8, big
    for small in ("pen", "key", "credit card", "battery", "usb stick", "ring"):
        if small in BY_NAME:
            assert BY_NAME[small]["p_visible"] <= 0.5, small


@pytest.mark.parametrize(
    "vocabulary",
    [
        "COCO_80",
        "MPCAT40",
        "NYU_40",
        "AI2THOR",
        "SCANNET_200",
        "OBJECTS365_INDOOR",
        "LVIS_INDOOR",
    ],
)
def test_detector_vocabularies_are_covered(vocabulary: str) -> None:
    from tests.mission.rsn import vocabularies

    names = getattr(vocabularies, vocabulary)
    missing = [
        n for n in names if n not in vocabularies.NOT_OBJECTS and _key(n) not in NAMES_AND_ALIASES
    ]
    assert not missing, f"{vocabulary}: no object or alias for {missing}"


# Building type matters (issue 13, failure mode 4): (object, room, more common in, than in).
BUILDING_ORDER = [
    ("fire extinguisher", "kitchen", "office", "home"),
    ("fire extinguisher", "hallway", "office", "home"),
    ("fire extinguisher", "hallway", "industrial", "office"),
    ("aed", "lobby", "office", "home"),
    ("aed", "gym", "school", "home"),
    ("exit sign", "hallway", "office", "home"),
    ("first aid kit", "break room", "office", "home"),
    ("refrigerator", "break room", "office", "home"),
    ("stove", "kitchen", "home", "office"),
    ("bathtub", "bathroom", "home", "office"),
    ("bathtub", "bathroom", "retail", "office"),
    ("hospital bed", "ward", "hospital", "home"),
    ("school desk", "classroom", "school", "office"),
    ("cash register", "sales floor", "retail", "home"),
    ("pallet", "warehouse", "industrial", "office"),
    ("hand sanitizer", "hallway", "hospital", "office"),
    ("toy", "child's room", "home", "office"),
]


@pytest.mark.parametrize(("obj", "room", "more", "less"), BUILDING_ORDER)
def test_building_type_changes_presence(obj: str, room: str, more: str, less: str) -> None:
    rec = BY_NAME[obj]
    assert presence(rec, more)[room] > presence(rec, less)[room] + 0.05


def test_counts_stated_in_the_docs_are_the_data() -> None:
    """docs/rsn-data.md and the data README quote the counts; they must be the data's."""
    from collections import Counter

    n = f"{len(RECORDS):,}"
    aliases = f"{sum(len(r['aliases']) for r in RECORDS):,}"
    genus = sum(1 for r in RECORDS if r.get("genus"))
    per_building = Counter(b for r in RECORDS for b in r["presence"])
    n_categories = len({r["category"] for r in RECORDS})
    root = DATA.parents[2]
    for doc in (root / "docs" / "rsn-data.md", DATA / "README.md"):
        text = " ".join(doc.read_text(encoding="utf-8").split())
        assert f"{n} objects" in text, doc
        assert f"{n_categories} categories" in text, doc
        assert f"{aliases} aliases, {genus} with a genus" in text, doc
        for b in ("industrial", "hospital", "school", "retail"):
            assert f"{per_building[b]} `{b}`" in text, (doc, b)
