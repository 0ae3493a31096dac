"""Room types: the 27 Matterport3D region categories the RSN predicts over.

The MLP outputs one probability per type (in this order) plus the probability of seeing the
object on entering without a careful search. Free-text room labels on a plan are mapped onto
these types by `mission.rsn.labels`; the synonym lists below are the prototypes that mapping
compares a label with (and the training examples of the learned label head). They were
written for this project and are kept disjoint from the evaluation labels in
`mission.rsn.labels.EVAL_LABELS`, so the label-mapping comparison is measured on labels the
mapper never saw.
"""

from __future__ import annotations

from typing import Final

ROOM_TYPES: Final[tuple[str, ...]] = (
    "balcony",
    "bar",
    "bathroom",
    "bedroom",
    "classroom",
    "closet",
    "conference room",
    "dining room",
    "family room",
    "game room",
    "garage",
    "gym",
    "hallway",
    "kitchen",
    "laundry room",
    "library",
    "living room",
    "lobby",
    "lounge",
    "none",
    "office",
    "porch",
    "spa",
    "staircase",
    "television room",
    "utility room",
    "yard",
)
N_ROOM_TYPES: Final[int] = len(ROOM_TYPES)
ROOM_TYPE_INDEX: Final[dict[str, int]] = {t: i for i, t in enumerate(ROOM_TYPES)}

# Prototypes for label mapping. Each list starts with the type's own name.
ROOM_TYPE_SYNONYMS: Final[dict[str, tuple[str, ...]]] = {
    "balcony": ("balcony", "veranda", "loggia", "roof deck"),
    "bar": ("bar", "pub", "wine bar", "cocktail bar", "taproom"),
    "bathroom": (
        "bathroom",
        "restroom",
        "toilet",
        "lavatory",
        "washroom",
        "shower room",
        "men's room",
        "ladies room",
        "powder room",
    ),
    "bedroom": ("bedroom", "guest room", "sleeping room", "dormitory", "nursery"),
    "classroom": ("classroom", "seminar room", "training room", "teaching room", "auditorium"),
    "closet": (
        "closet",
        "PPE storage room",
        "storage room",
        "storage closet",
        "cupboard",
        "walk-in closet",
        "stockroom",
        "supply room",
        "storeroom",
        "equipment store",
    ),
    "conference room": (
        "conference room",
        "meeting room",
        "huddle room",
        "video conference room",
        "council chamber",
        "meeting space",
    ),
    "dining room": ("dining room", "dining hall", "mess hall", "eating area", "refectory"),
    "family room": ("family room", "rec room", "sitting room", "recreation room"),
    "game room": ("game room", "games room", "billiard room", "arcade"),
    "garage": ("garage", "car park", "carport", "vehicle bay", "warehouse", "depot"),
    "gym": ("gym", "gymnasium", "fitness room", "weight room", "exercise room"),
    "hallway": ("hallway", "corridor", "passage", "passageway", "walkway", "aisle", "circulation"),
    "kitchen": ("kitchen", "galley", "tea kitchen", "food preparation area", "cookhouse"),
    "laundry room": ("laundry room", "washing room", "laundromat", "linen room"),
    "library": ("library", "reading room", "archive", "book room"),
    "living room": ("living room", "front room", "parlour", "drawing room"),
    "lobby": (
        "lobby",
        "reception",
        "foyer",
        "entrance",
        "vestibule",
        "atrium",
        "front desk",
        "welcome desk",
        "check-in",
    ),
    "lounge": (
        "lounge",
        "break room",
        "staff room",
        "common room",
        "waiting room",
        "coffee corner",
        "rest area",
        "kitchen lounge",
    ),
    "none": ("none", "unknown", "unlabeled", "other", "miscellaneous"),
    "office": (
        "office",
        "lab",
        "copy room",
        "printer room",
        "workspace",
        "cubicle",
        "desk area",
        "private office",
        "administration",
        "workroom",
    ),
    "porch": ("porch", "deck", "front porch", "stoop"),
    "spa": ("spa", "steam room", "massage room", "wellness room", "swimming pool"),
    "staircase": ("staircase", "stairwell", "stairs", "stairway", "stair core", "fire stairs"),
    "television room": ("television room", "tv room", "home cinema", "screening room"),
    "utility room": (
        "utility room",
        "battery charging room",
        "server room",
        "electrical room",
        "printer room",
        "copy room",
        "mechanical room",
        "boiler room",
        "machine room",
        "switchgear room",
        "pump room",
        "data centre",
        "electrical closet",
        "telecom cupboard",
        "maintenance room",
        "hvac room",
    ),
    "yard": ("yard", "backyard", "lawn", "courtyard", "outdoor area"),
}
