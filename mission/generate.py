"""Seeded building generator: houses and offices with rooms, doors and placed objects.

`generate_site(GeneratorParams(kind="office", n_rooms=21, floors=1, seed=7))` returns a valid
`Site` (Contract 1): rectangular room polygons on one or more floors, laid out along a
corridor (offices) or hallway (houses) spine split into segments of about 12 m, every room
opening onto the spine through a door at a random point of the shared wall, some
neighbouring rooms joined by an inner door, and floors joined by stairs (a connection with a
fixed `length`). The same parameters always give the same building.

Objects are placed from `PLACEMENT_TABLE`, this module's own table of where things are in
houses and offices. It was written by hand for this generator from everyday knowledge of
buildings (fire safety practice puts extinguishers by kitchens, exits and battery rooms;
mugs live in kitchens and on desks; ...), independently of the RSN's training data, so that
benchmarks on generated buildings measure the RSN against a distribution it has not seen.
For each room of a type and each entry `Placement(label, p_present, max_count, ...)` the
generator draws, independently, whether the room holds the class (probability
`p_present`) and then 1..`max_count` instances. `table_prior` turns the same table into a
planner prior `(object label, room label) -> (p_room, p_visible)`: because it is the true
generating model, it is the upper reference a learned prior can be compared against.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mission.site import Site, site_from_dict

Kind = Literal["house", "office"]
Mount = Literal["wall", "floor", "table", "ceiling"]

TABLE_FLOOR_P = 0.01
"""Prior probability `table_prior` gives to a (class, room type) pair absent from the table.

The generator never places such a pair, but a planner prior of exactly 0 would never let the
robot look there; 0.01 keeps every room searchable at negligible cost."""


@dataclass(frozen=True)
class Placement:
    """One row of the placement table: a class that rooms of one type may hold.

    p_present: probability that a room of this type holds at least one instance.
    max_count: instances when present are drawn uniformly from 1..max_count.
    size: bounding box (x, y, z) in metres.
    mount: where in the room it goes: against a wall, on the floor, on a table/desk
        (height ~0.75 m), or on the ceiling.
    p_visible: probability the object is seen just by entering the room (large or
        wall-mounted things high, small things on desks low); used by `table_prior` when
        the perception model is not reveal-on-entry.
    """

    label: str
    p_present: float
    max_count: int = 1
    size: tuple[float, float, float] = (0.3, 0.3, 0.3)
    mount: Mount = "floor"
    p_visible: float = 0.6


def _p(
    label: str,
    p: float,
    n: int = 1,
    size: tuple[float, float, float] = (0.3, 0.3, 0.3),
    mount: Mount = "floor",
    vis: float = 0.6,
) -> Placement:
    return Placement(label, p, n, size, mount, vis)


_FE = ((0.2, 0.2, 0.6), "wall", 0.8)
_MUG = ((0.09, 0.09, 0.1), "table", 0.35)
_LAPTOP = ((0.35, 0.25, 0.03), "table", 0.4)
_SMOKE = ((0.12, 0.12, 0.05), "ceiling", 0.5)
_TRASH = ((0.35, 0.35, 0.6), "floor", 0.6)
_PLANT = ((0.5, 0.5, 1.0), "floor", 0.8)


def _fe(p: float) -> Placement:
    return _p("fire extinguisher", p, 1, *_FE)  # type: ignore[arg-type]


def _mug(p: float, n: int = 1) -> Placement:
    return _p("coffee mug", p, n, *_MUG)  # type: ignore[arg-type]


def _laptop(p: float) -> Placement:
    return _p("laptop", p, 1, *_LAPTOP)  # type: ignore[arg-type]


def _smoke(p: float) -> Placement:
    return _p("smoke detector", p, 1, *_SMOKE)  # type: ignore[arg-type]


def _trash(p: float) -> Placement:
    return _p("trash can", p, 1, *_TRASH)  # type: ignore[arg-type]


def _plant(p: float) -> Placement:
    return _p("potted plant", p, 1, *_PLANT)  # type: ignore[arg-type]


PLACEMENT_TABLE: dict[str, tuple[Placement, ...]] = {
    # ---- offices ----
    "corridor": (
        _fe(0.25),
        _p("exit sign", 0.5, 1, (0.05, 0.35, 0.2), "wall", 0.9),
        _smoke(0.7),
        _p("fire alarm pull station", 0.3, 1, (0.05, 0.12, 0.18), "wall", 0.7),
        _p("defibrillator", 0.08, 1, (0.3, 0.15, 0.35), "wall", 0.8),
        _p("water cooler", 0.1, 1, (0.35, 0.35, 1.1), "floor", 0.9),
        _plant(0.15),
    ),
    "reception": (
        _fe(0.6),
        _p("first aid kit", 0.4, 1, (0.3, 0.1, 0.25), "wall", 0.6),
        _p("defibrillator", 0.35, 1, (0.3, 0.15, 0.35), "wall", 0.8),
        _plant(0.7),
        _mug(0.3),
        _laptop(0.4),
        _p("printer", 0.25, 1, (0.45, 0.4, 0.35), "table", 0.7),
        _p("exit sign", 0.6, 1, (0.05, 0.35, 0.2), "wall", 0.9),
    ),
    "office": (
        _mug(0.45, 2),
        _laptop(0.7),
        _p("desk lamp", 0.3, 1, (0.2, 0.2, 0.45), "table", 0.5),
        _trash(0.6),
        _plant(0.25),
        _smoke(0.3),
        _p("office chair", 0.85, 2, (0.6, 0.6, 1.0), "floor", 0.9),
    ),
    "meeting room": (
        _p("projector", 0.6, 1, (0.35, 0.3, 0.12), "ceiling", 0.7),
        _p("whiteboard", 0.7, 1, (0.05, 1.8, 1.2), "wall", 0.95),
        _mug(0.35, 2),
        _laptop(0.25),
        _p("conference phone", 0.4, 1, (0.25, 0.25, 0.06), "table", 0.35),
        _smoke(0.4),
    ),
    "kitchen": (
        _fe(0.75),
        _mug(0.9, 3),
        _p("refrigerator", 0.95, 1, (0.7, 0.7, 1.8), "floor", 0.95),
        _p("microwave", 0.8, 1, (0.5, 0.35, 0.3), "table", 0.7),
        _p("coffee machine", 0.8, 1, (0.3, 0.35, 0.4), "table", 0.6),
        _p("first aid kit", 0.35, 1, (0.3, 0.1, 0.25), "wall", 0.6),
        _p("sink", 0.95, 1, (0.6, 0.5, 0.3), "table", 0.8),
        _trash(0.9),
        _smoke(0.7),
    ),
    "break room": (
        _mug(0.7, 2),
        _p("coffee machine", 0.4, 1, (0.3, 0.35, 0.4), "table", 0.6),
        _p("sofa", 0.6, 1, (2.0, 0.9, 0.8), "floor", 0.95),
        _p("television", 0.4, 1, (1.2, 0.1, 0.7), "wall", 0.9),
        _fe(0.2),
        _plant(0.4),
    ),
    "restroom": (
        _p("soap dispenser", 0.9, 2, (0.12, 0.1, 0.2), "wall", 0.6),
        _p("toilet", 0.95, 2, (0.4, 0.7, 0.8), "floor", 0.8),
        _p("sink", 0.95, 2, (0.6, 0.5, 0.3), "wall", 0.8),
        _p("hand dryer", 0.5, 1, (0.3, 0.2, 0.3), "wall", 0.7),
        _trash(0.7),
    ),
    "printer room": (
        _p("printer", 0.95, 2, (0.6, 0.6, 1.0), "floor", 0.95),
        _p("paper shredder", 0.5, 1, (0.4, 0.3, 0.7), "floor", 0.8),
        _trash(0.6),
        _fe(0.15),
    ),
    "server room": (
        _p("server rack", 0.95, 4, (0.6, 1.0, 2.0), "floor", 0.95),
        _p("network switch", 0.7, 2, (0.45, 0.3, 0.05), "wall", 0.5),
        _fe(0.55),
        _smoke(0.8),
        _p("electrical panel", 0.3, 1, (0.6, 0.15, 0.9), "wall", 0.8),
    ),
    "storage room": (
        _p("cardboard box", 0.9, 4, (0.5, 0.4, 0.4), "floor", 0.8),
        _p("shelf", 0.85, 2, (1.0, 0.4, 2.0), "wall", 0.95),
        _p("toolbox", 0.2, 1, (0.5, 0.25, 0.25), "floor", 0.5),
        _p("ladder", 0.25, 1, (0.5, 0.1, 1.8), "wall", 0.8),
        _fe(0.15),
    ),
    "battery charging room": (
        _fe(0.9),
        _p("battery charger", 0.95, 3, (0.5, 0.3, 0.3), "table", 0.7),
        _p("eyewash station", 0.6, 1, (0.3, 0.2, 0.4), "wall", 0.7),
        _p("spill kit", 0.5, 1, (0.5, 0.4, 0.6), "floor", 0.7),
        _p("robot docking station", 0.4, 1, (0.8, 0.6, 0.4), "floor", 0.8),
        _smoke(0.6),
    ),
    "ppe storage": (
        _p("hard hat", 0.9, 3, (0.3, 0.3, 0.2), "wall", 0.5),
        _p("safety goggles", 0.8, 2, (0.18, 0.08, 0.07), "wall", 0.3),
        _p("high-visibility vest", 0.8, 2, (0.5, 0.1, 0.7), "wall", 0.6),
        _p("first aid kit", 0.3, 1, (0.3, 0.1, 0.25), "wall", 0.6),
        _p("shelf", 0.6, 1, (1.0, 0.4, 2.0), "wall", 0.95),
    ),
    "lab": (
        _p("toolbox", 0.7, 2, (0.5, 0.25, 0.25), "floor", 0.5),
        _laptop(0.6),
        _p("first aid kit", 0.4, 1, (0.3, 0.1, 0.25), "wall", 0.6),
        _p("eyewash station", 0.3, 1, (0.3, 0.2, 0.4), "wall", 0.7),
        _fe(0.45),
        _p("workbench", 0.8, 2, (1.8, 0.8, 0.9), "floor", 0.95),
        _mug(0.25),
    ),
    "janitor closet": (
        _p("mop bucket", 0.85, 1, (0.4, 0.4, 0.5), "floor", 0.7),
        _p("electrical panel", 0.35, 1, (0.6, 0.15, 0.9), "wall", 0.8),
        _p("ladder", 0.3, 1, (0.5, 0.1, 1.8), "wall", 0.8),
        _p("cardboard box", 0.3, 2, (0.5, 0.4, 0.4), "floor", 0.8),
    ),
    # ---- houses ----
    "hallway": (
        _smoke(0.6),
        _p("coat rack", 0.3, 1, (0.5, 0.5, 1.8), "floor", 0.9),
        _p("shoe rack", 0.3, 1, (0.8, 0.3, 0.5), "floor", 0.7),
        _plant(0.2),
        _p("umbrella", 0.15, 1, (0.1, 0.1, 0.9), "floor", 0.4),
    ),
    "living room": (
        _p("sofa", 0.95, 1, (2.0, 0.9, 0.8), "floor", 0.95),
        _p("television", 0.85, 1, (1.2, 0.1, 0.7), "wall", 0.9),
        _p("remote control", 0.7, 1, (0.05, 0.18, 0.03), "table", 0.2),
        _p("book", 0.6, 3, (0.15, 0.22, 0.04), "table", 0.3),
        _plant(0.6),
        _mug(0.3),
        _laptop(0.3),
        _p("cell phone", 0.3, 1, (0.07, 0.15, 0.01), "table", 0.15),
        _smoke(0.5),
    ),
    "bedroom": (
        _p("bed", 0.97, 1, (1.6, 2.0, 0.6), "floor", 0.95),
        _p("pillow", 0.9, 2, (0.6, 0.4, 0.15), "table", 0.6),
        _p("alarm clock", 0.5, 1, (0.12, 0.08, 0.1), "table", 0.3),
        _p("dresser", 0.6, 1, (1.2, 0.5, 0.9), "wall", 0.9),
        _p("book", 0.5, 2, (0.15, 0.22, 0.04), "table", 0.3),
        _p("cell phone", 0.35, 1, (0.07, 0.15, 0.01), "table", 0.15),
        _laptop(0.3),
        _p("teddy bear", 0.15, 1, (0.3, 0.25, 0.35), "table", 0.5),
    ),
    "bathroom": (
        _p("toilet", 0.95, 1, (0.4, 0.7, 0.8), "floor", 0.8),
        _p("sink", 0.95, 1, (0.6, 0.5, 0.3), "wall", 0.8),
        _p("towel", 0.85, 2, (0.5, 0.1, 0.8), "wall", 0.6),
        _p("soap bottle", 0.8, 1, (0.08, 0.08, 0.2), "table", 0.3),
        _p("toilet paper", 0.85, 1, (0.12, 0.12, 0.12), "wall", 0.4),
        _p("bathtub", 0.4, 1, (1.7, 0.75, 0.6), "floor", 0.9),
        _p("plunger", 0.4, 1, (0.2, 0.2, 0.5), "floor", 0.4),
    ),
    "dining room": (
        _p("dining table", 0.95, 1, (1.8, 1.0, 0.75), "floor", 0.95),
        _p("chair", 0.9, 4, (0.5, 0.5, 0.9), "floor", 0.85),
        _p("plate", 0.4, 2, (0.25, 0.25, 0.03), "table", 0.3),
        _p("vase", 0.4, 1, (0.15, 0.15, 0.3), "table", 0.5),
        _mug(0.25),
    ),
    "study": (
        _p("desk", 0.95, 1, (1.4, 0.7, 0.75), "floor", 0.95),
        _laptop(0.7),
        _p("book", 0.8, 4, (0.15, 0.22, 0.04), "table", 0.3),
        _p("desk lamp", 0.6, 1, (0.2, 0.2, 0.45), "table", 0.5),
        _mug(0.4),
        _p("office chair", 0.8, 1, (0.6, 0.6, 1.0), "floor", 0.9),
    ),
    "laundry room": (
        _p("washing machine", 0.95, 1, (0.6, 0.6, 0.85), "floor", 0.95),
        _p("laundry hamper", 0.6, 1, (0.45, 0.45, 0.6), "floor", 0.7),
        _p("towel", 0.4, 2, (0.5, 0.1, 0.8), "wall", 0.6),
        _p("spray bottle", 0.4, 1, (0.1, 0.08, 0.25), "table", 0.3),
        _fe(0.1),
    ),
    "garage": (
        _p("toolbox", 0.6, 1, (0.5, 0.25, 0.25), "floor", 0.5),
        _p("ladder", 0.5, 1, (0.5, 0.1, 1.8), "wall", 0.8),
        _p("bicycle", 0.4, 2, (1.7, 0.6, 1.0), "floor", 0.9),
        _fe(0.35),
        _p("electrical panel", 0.4, 1, (0.6, 0.15, 0.9), "wall", 0.8),
        _p("cardboard box", 0.6, 3, (0.5, 0.4, 0.4), "floor", 0.8),
    ),
    "closet": (
        _p("cardboard box", 0.5, 2, (0.5, 0.4, 0.4), "floor", 0.8),
        _p("vacuum cleaner", 0.4, 1, (0.3, 0.3, 1.1), "floor", 0.6),
        _p("shelf", 0.5, 1, (1.0, 0.4, 2.0), "wall", 0.95),
        _p("umbrella", 0.2, 1, (0.1, 0.1, 0.9), "floor", 0.4),
    ),
    "pantry": (
        _p("shelf", 0.9, 2, (1.0, 0.4, 2.0), "wall", 0.95),
        _p("cardboard box", 0.4, 2, (0.5, 0.4, 0.4), "floor", 0.8),
        _p("bottle", 0.7, 3, (0.08, 0.08, 0.3), "table", 0.3),
    ),
}
"""Room type -> the classes such a room may hold. See the module docstring."""


@dataclass(frozen=True)
class RoomType:
    """How a room type looks: its plan label, size range, and how often it is drawn."""

    name: str
    label: str
    numbered: bool
    width: tuple[float, float]
    weight: float


_OFFICE_TYPES = (
    RoomType("office", "Office", True, (3.0, 4.5), 0.36),
    RoomType("meeting room", "Meeting Room", True, (4.0, 6.5), 0.14),
    RoomType("kitchen", "Kitchen", False, (5.0, 7.5), 0.04),
    RoomType("break room", "Break Room", False, (4.0, 6.0), 0.04),
    RoomType("restroom", "Restroom", False, (2.5, 3.5), 0.08),
    RoomType("printer room", "Printer Room", False, (2.5, 3.5), 0.05),
    RoomType("server room", "Server Room", False, (3.5, 5.0), 0.04),
    RoomType("storage room", "Storage Room", False, (2.5, 4.0), 0.07),
    RoomType("battery charging room", "Battery Charging Room", False, (4.0, 7.0), 0.03),
    RoomType("ppe storage", "PPE Storage", False, (2.5, 3.5), 0.03),
    RoomType("lab", "Lab", True, (5.0, 8.0), 0.05),
    RoomType("janitor closet", "Janitor Closet", False, (1.8, 2.5), 0.04),
    RoomType("reception", "Reception", False, (6.0, 8.0), 0.0),
)
_HOUSE_TYPES = (
    RoomType("bedroom", "Bedroom", True, (3.0, 4.5), 0.32),
    RoomType("bathroom", "Bathroom", True, (2.0, 3.0), 0.16),
    RoomType("living room", "Living Room", False, (4.5, 6.5), 0.05),
    RoomType("kitchen", "Kitchen", False, (3.5, 5.0), 0.05),
    RoomType("dining room", "Dining Room", False, (3.5, 5.0), 0.08),
    RoomType("study", "Study", False, (2.5, 3.5), 0.09),
    RoomType("laundry room", "Laundry Room", False, (2.0, 3.0), 0.07),
    RoomType("garage", "Garage", False, (5.5, 7.0), 0.05),
    RoomType("closet", "Closet", False, (1.5, 2.0), 0.09),
    RoomType("pantry", "Pantry", False, (1.5, 2.0), 0.04),
)
_REQUIRED: dict[str, tuple[str, ...]] = {
    "office": ("reception", "kitchen", "restroom", "restroom", "office", "meeting room"),
    "house": ("living room", "kitchen", "bathroom", "bedroom"),
}
_TYPES: dict[str, RoomType] = {t.name: t for t in _OFFICE_TYPES + _HOUSE_TYPES}

ROOM_TYPE_ALIASES: dict[str, str] = {
    "corridor": "corridor",
    "hall": "corridor",
    "hallway": "hallway",
    "open office": "office",
    "private office": "office",
    "meeting room": "meeting room",
    "conference room": "meeting room",
    "restroom": "restroom",
    "toilet": "restroom",
    "wc": "restroom",
    "robotics lab": "lab",
    "laboratory": "lab",
    "workshop": "lab",
    "lobby": "reception",
    "break room": "break room",
    "lounge": "break room",
    "copy room": "printer room",
    "ppe storage room": "ppe storage",
    "storage": "storage room",
    "bedroom": "bedroom",
    "bathroom": "bathroom",
    "livingroom": "living room",
    "living room": "living room",
    "kitchen": "kitchen",
    "office": "office",
}


def room_type_of(label: str) -> str | None:
    """The placement-table room type of a plan label, e.g. "Office 2.14" -> "office".

    Lower-cases, drops numbers, dots and bracketed notes ("Restroom (W)"), then matches a
    table type or an alias; `None` when the label names no known type.
    """
    text = re.sub(r"([a-z])([A-Z])", r"\1 \2", label).lower()
    text = re.sub(r"\(.*?\)", " ", text)
    text = re.sub(r"[0-9._\-#]+", " ", text)
    text = " ".join(text.split())
    if text in PLACEMENT_TABLE:
        return text
    if text in ROOM_TYPE_ALIASES:
        return ROOM_TYPE_ALIASES[text]
    # longest alias or type name contained in the label ("Open Office 1.12" -> office)
    names = sorted(set(PLACEMENT_TABLE) | set(ROOM_TYPE_ALIASES), key=len, reverse=True)
    for name in names:
        if re.search(rf"\b{re.escape(name)}\b", text):
            return ROOM_TYPE_ALIASES.get(name, name)
    return None


def table_prior(p_visible: float | None = None) -> Callable[[str, str], tuple[float, float]]:
    """The placement table as a planner prior: `(object label, room label) -> (p, q)`.

    p is the table's `p_present` for the room's type (`TABLE_FLOOR_P` when the pair is not
    in the table or the label's type is unknown); q is `p_visible` when given (1.0 is the
    truth under reveal-on-entry perception), else the table's own per-class visibility.
    """

    def prior(obj: str, room_label: str) -> tuple[float, float]:
        rt = room_type_of(room_label)
        key = obj.strip().lower()
        vis = 0.5
        for rows in PLACEMENT_TABLE.values():
            for row in rows:
                if row.label == key:
                    vis = row.p_visible
        p = TABLE_FLOOR_P
        if rt is not None:
            for row in PLACEMENT_TABLE.get(rt, ()):
                if row.label == key:
                    p = max(row.p_present, TABLE_FLOOR_P)
                    vis = row.p_visible
        return (p, vis if p_visible is None else p_visible)

    return prior


@dataclass(frozen=True)
class GeneratorParams:
    """What building to generate.

    kind: "house" (hallway spine, bedrooms, bathrooms, ...) or "office" (corridor spine,
        offices, meeting rooms, kitchen, restrooms, ...).
    n_rooms: total rooms including spine segments, 5..60 per floor (the perf benchmark
        builds 200 and 500 rooms on several floors).
    floors: storeys (1..n); rooms are split evenly, floors joined by stairs.
    seed: the same seed gives the same building.
    spine_segment: spine length per corridor/hallway room in metres.
    inner_door_p: probability that two neighbouring rooms get a door between them.
    floor_height: storey height in metres.
    stair_length: travel cost of one flight of stairs in metres.
    """

    kind: Kind = "office"
    n_rooms: int = 21
    floors: int = 1
    seed: int = 0
    spine_segment: float = 12.0
    inner_door_p: float = 0.25
    floor_height: float = 3.0
    stair_length: float = 8.0

    def __post_init__(self) -> None:
        if not 5 <= self.n_rooms <= 60 * self.floors:
            raise ValueError(
                f"n_rooms must be in 5..60 per floor ({60 * self.floors} for "
                f"{self.floors} floors), got {self.n_rooms}"
            )
        if self.floors < 1 or self.n_rooms < 5 * self.floors:
            raise ValueError(
                f"floors must be >= 1 with at least 5 rooms each, got {self.floors} floors "
                f"for {self.n_rooms} rooms"
            )
        if self.kind not in ("house", "office"):
            raise ValueError(f"kind must be 'house' or 'office', got {self.kind!r}")


def _split_counts(n: int, k: int) -> list[int]:
    base, extra = divmod(n, k)
    return [base + (1 if i < extra else 0) for i in range(k)]


def _draw_types(kind: Kind, n: int, rng: np.random.Generator, first_floor: bool) -> list[str]:
    required = list(_REQUIRED[kind])
    if kind == "office" and not first_floor:
        required.remove("reception")
    types = required[:n]
    pool = _OFFICE_TYPES if kind == "office" else _HOUSE_TYPES
    w = np.array([t.weight for t in pool])
    w = w / w.sum()
    while len(types) < n:
        types.append(pool[int(rng.choice(len(pool), p=w))].name)
    order = rng.permutation(len(types))
    return [types[i] for i in order]


def _spine_count(m_rooms: int, kind: Kind, seg: float) -> int:
    mean_w = 4.2 if kind == "office" else 3.4
    length = math.ceil(m_rooms / 2) * mean_w
    return max(1, round(length / seg))


def generate_site(params: GeneratorParams) -> Site:
    """A seeded building as a validated `Site` (see the module docstring)."""
    rng = np.random.default_rng(params.seed)
    kind = params.kind
    prefix = "H" if kind == "house" else "O"
    name = f"{kind}-{params.n_rooms}r-{params.floors}f-s{params.seed}"
    floors_out: list[dict[str, object]] = []
    rooms: list[dict[str, object]] = []
    conns: list[dict[str, object]] = []
    objects: list[dict[str, object]] = []
    numbering: dict[str, int] = {}
    spine_first: list[str] = []
    footprints: dict[str, tuple[float, float, float, float]] = {}
    elevation_of: dict[str, float] = {}
    counts = _split_counts(params.n_rooms, params.floors)
    spine_type = "corridor" if kind == "office" else "hallway"
    spine_label = "Corridor" if kind == "office" else "Hallway"

    for f, n_floor in enumerate(counts):
        fid = f"F{f + 1}"
        elev = f * params.floor_height
        floors_out.append({"id": fid, "elevation": elev, "height": params.floor_height - 0.2})
        c = _spine_count(n_floor - 1, kind, params.spine_segment)
        while c > 1 and n_floor - c < 4:
            c -= 1
        m = n_floor - c
        types = _draw_types(kind, m, rng, first_floor=(f == 0))
        widths = [float(rng.uniform(*_TYPES[t].width)) for t in types]
        south, north = list(range(0, m, 2)), list(range(1, m, 2))
        length = max(sum(widths[i] for i in south), sum(widths[i] for i in north) or 0.0)
        spine_w = float(rng.uniform(2.0, 2.8) if kind == "office" else rng.uniform(1.2, 1.8))
        depth_s = float(rng.uniform(4.5, 7.5))
        depth_n = float(rng.uniform(4.5, 7.5))
        y0, y1 = depth_s, depth_s + spine_w
        # spine segments
        seg_ids: list[str] = []
        seg_edges = np.linspace(0.0, length, c + 1)
        for k in range(c):
            rid = f"{prefix}{f + 1}-spine-{k + 1}"
            seg_ids.append(rid)
            x0, x1 = float(seg_edges[k]), float(seg_edges[k + 1])
            rooms.append(
                {
                    "id": rid,
                    "label": f"{spine_label} {f + 1}.{k + 1:02d}",
                    "floor": fid,
                    "polygon": _rect(x0, y0, x1, y1),
                }
            )
            footprints[rid] = (x0, y0, x1, y1)
            elevation_of[rid] = elev
            if k > 0:
                conns.append(
                    {
                        "rooms": [seg_ids[k - 1], rid],
                        "position": [round(x0, 3), round((y0 + y1) / 2, 3)],
                        "width": round(spine_w, 3),
                        "kind": "opening",
                    }
                )
        spine_first.append(seg_ids[0])

        def seg_at(x: float, _edges: np.ndarray = seg_edges, _ids: list[str] = seg_ids) -> str:
            k = int(np.searchsorted(_edges, x, side="right")) - 1
            return _ids[min(max(k, 0), len(_ids) - 1)]

        for side, idxs in (("S", south), ("N", north)):
            if not idxs:
                continue
            total = sum(widths[i] for i in idxs)
            scale = length / total
            x = 0.0
            prev: str | None = None
            for i in idxs:
                t = _TYPES[types[i]]
                w = widths[i] * scale
                x0, x1 = x, x + w
                x = x1
                if side == "S":
                    ry0, ry1, wall_y = 0.0, y0, y0
                else:
                    ry0, ry1, wall_y = y1, y1 + depth_n, y1
                numbering[t.name] = numbering.get(t.name, 0) + 1
                num = numbering[t.name]
                rid = f"{prefix}{f + 1}-{t.name.replace(' ', '-')}-{num}"
                label = f"{t.label} {f + 1}.{num:02d}" if t.numbered else t.label
                if not t.numbered and num > 1:
                    label = f"{t.label} {num}"
                rooms.append(
                    {"id": rid, "label": label, "floor": fid, "polygon": _rect(x0, ry0, x1, ry1)}
                )
                footprints[rid] = (x0, ry0, x1, ry1)
                elevation_of[rid] = elev
                margin = min(0.6, w / 3)
                dx = float(rng.uniform(x0 + margin, x1 - margin))
                door_w = 1.6 if t.name in ("reception", "battery charging room", "garage") else 0.9
                conns.append(
                    {
                        "rooms": [seg_at(dx), rid],
                        "position": [round(dx, 3), round(wall_y, 3)],
                        "width": door_w,
                        "kind": "door",
                    }
                )
                if prev is not None and rng.random() < params.inner_door_p:
                    lo, hi = min(ry0, ry1), max(ry0, ry1)
                    dy = float(rng.uniform(lo + 0.6, hi - 0.6))
                    conns.append(
                        {
                            "rooms": [prev, rid],
                            "position": [round(x0, 3), round(dy, 3)],
                            "width": 0.9,
                            "kind": "door",
                        }
                    )
                prev = rid
                _place_objects(rid, t.name, (x0, ry0, x1, ry1), elev, rng, objects)
        for rid in seg_ids:
            _place_objects(rid, spine_type, footprints[rid], elev, rng, objects)
    for a, b in zip(spine_first, spine_first[1:], strict=False):
        conns.append({"rooms": [a, b], "length": params.stair_length, "kind": "stairs"})
    site = {
        "schema": "seek.site/v1",
        "name": name,
        "building_type": "home" if kind == "house" else "office",
        "floors": floors_out,
        "rooms": rooms,
        "connections": conns,
        "objects": objects,
    }
    return site_from_dict(site)


def _rect(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    r = lambda v: round(v, 3)  # noqa: E731
    return [[r(x0), r(y0)], [r(x1), r(y0)], [r(x1), r(y1)], [r(x0), r(y1)]]


def _place_objects(
    room_id: str,
    room_type: str,
    box: tuple[float, float, float, float],
    elevation: float,
    rng: np.random.Generator,
    out: list[dict[str, object]],
) -> None:
    x0, y0, x1, y1 = box
    for row in PLACEMENT_TABLE.get(room_type, ()):
        if rng.random() >= row.p_present:
            continue
        n = int(rng.integers(1, row.max_count + 1))
        for _ in range(n):
            sx, sy, sz = row.size
            inset = 0.15
            if row.mount == "wall":
                side = int(rng.integers(4))
                u = float(rng.uniform(0.2, 0.8))
                px = x0 + inset + u * (x1 - x0 - 2 * inset)
                py = y0 + inset + u * (y1 - y0 - 2 * inset)
                px, py = ((x0 + inset, py), (x1 - inset, py), (px, y0 + inset), (px, y1 - inset))[
                    side
                ]
                z = 1.2
            else:
                ins = min(0.5, (x1 - x0) / 4, (y1 - y0) / 4)
                px = float(rng.uniform(x0 + ins, x1 - ins))
                py = float(rng.uniform(y0 + ins, y1 - ins))
                z = {"floor": sz / 2, "table": 0.75 + sz / 2, "ceiling": 2.6}[row.mount]
            k = sum(1 for o in out if o["room"] == room_id) + 1
            out.append(
                {
                    "id": f"{room_id}-obj-{k}",
                    "label": row.label,
                    "room": room_id,
                    "position": [round(px, 3), round(py, 3), round(elevation + z, 3)],
                    "size": list(row.size),
                }
            )


def generate_sites(
    count: int,
    seed: int = 0,
    kind: Kind | Literal["mixed"] = "mixed",
    min_rooms: int = 5,
    max_rooms: int = 60,
    max_floors: int = 1,
) -> list[Site]:
    """`count` buildings with seeds derived from `seed`: kinds alternate when "mixed",
    room counts uniform in min_rooms..max_rooms, floors uniform in 1..max_floors (as many
    as the room count allows)."""
    rng = np.random.default_rng(seed)
    sites: list[Site] = []
    for i in range(count):
        k: Kind = ("office" if i % 2 == 0 else "house") if kind == "mixed" else kind
        n = int(rng.integers(min_rooms, max_rooms + 1))
        fl = int(rng.integers(1, max_floors + 1))
        fl = max(1, min(fl, n // 5))
        s = int(rng.integers(0, 2**31 - 1))
        sites.append(generate_site(GeneratorParams(kind=k, n_rooms=n, floors=fl, seed=s)))
    return sites
