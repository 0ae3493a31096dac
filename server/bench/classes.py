"""Which object classes count as fixed and which as movable in `summary.md` (Table I layout).

The SEEK paper (section VI-A, Table I) reports SPL separately for *fixed* objects (its
examples: bed, sink) and *movable* ones (clothes, towel). We call a class fixed when it is
installed in the building or is heavy furniture or an appliance that stays where it was put
(it has a strong tie to one room type), and movable when people carry it around. The list
below decides; a class not in it counts as movable, since an unknown object is more likely
a small carried thing than an installation. Labels are compared lower-cased with runs of
spaces, underscores and hyphens collapsed (`mission.planners.normalize_label`).
"""

from __future__ import annotations

from typing import Literal

from mission.planners import normalize_label

FIXED_CLASSES: frozenset[str] = frozenset(
    {
        # installed safety equipment (wall-mounted, inspected in place)
        "fire extinguisher",
        "exit sign",
        "smoke detector",
        "fire alarm pull station",
        "defibrillator",
        "eyewash station",
        "electrical panel",
        "thermostat",
        # sanitary and kitchen installations, appliances
        "toilet",
        "sink",
        "bathtub",
        "shower",
        "soap dispenser",
        "hand dryer",
        "refrigerator",
        "fridge",
        "microwave",
        "coffee machine",
        "dishwasher",
        "oven",
        "stove",
        "washing machine",
        "water cooler",
        # IT and building equipment
        "server rack",
        "network switch",
        "printer",
        "projector",
        "whiteboard",
        "television",
        "battery charger",
        "robot docking station",
        # heavy furniture
        "bed",
        "sofa",
        "dining table",
        "desk",
        "dresser",
        "shelf",
        "shelving unit",
        "workbench",
        "countertop",
    }
)
"""Classes reported under "Fixed objects"; everything else is "Movable objects"."""


def object_category(label: str) -> Literal["fixed", "movable"]:
    """ "fixed" for a class in `FIXED_CLASSES`, else "movable" (unknown classes included)."""
    return "fixed" if normalize_label(label) in FIXED_CLASSES else "movable"
