"""Building types: the site file's free-text `building_type` onto a closed set.

A site may say what kind of building it is ("home", "Warehouse", "Klinik", "hotel", ...;
Contract 1, optional). Where objects are depends on it (a fire extinguisher in a home
kitchen is not one in an office kitchen), so the RSN data and model use a closed set:
`BUILDING_TYPES`. `normalize_building_type` maps free text onto it; anything it does not
recognise, and an absent field, is "unknown". `UNKNOWN_MIX` is the stated mix a consumer
uses for "unknown" (what kinds of building a mission server like this one is most often
run in, the data writer's judgement, not a measured share).
"""

from __future__ import annotations

import re
import unicodedata
from typing import Final, Literal, get_args

BuildingType = Literal["home", "office", "industrial", "hospital", "school", "retail", "unknown"]
BUILDING_TYPES: Final[tuple[BuildingType, ...]] = get_args(BuildingType)

UNKNOWN_MIX: Final[dict[str, float]] = {
    "home": 0.35,
    "office": 0.35,
    "industrial": 0.1,
    "hospital": 0.05,
    "school": 0.05,
    "retail": 0.1,
}

# Words (after lower-casing and accent folding) -> type. Checked word by word and for
# multi-word phrases; the first listed phrase found in the text wins, phrases before words.
_PHRASES: Final[tuple[tuple[str, BuildingType], ...]] = (
    ("data center", "industrial"),
    ("data centre", "industrial"),
    ("distribution center", "industrial"),
    ("distribution centre", "industrial"),
    ("power plant", "industrial"),
    ("nursing home", "hospital"),
    ("care home", "hospital"),
    ("medical center", "hospital"),
    ("medical centre", "hospital"),
    ("health center", "hospital"),
    ("health centre", "hospital"),
    ("doctor's office", "hospital"),
    ("dental office", "hospital"),
    ("shopping center", "retail"),
    ("shopping centre", "retail"),
    ("shopping mall", "retail"),
    ("office building", "office"),
    ("business park", "office"),
    ("town hall", "office"),
    ("city hall", "office"),
    ("single family", "home"),
    ("multi family", "home"),
    ("apartment building", "home"),
)
_WORDS: Final[dict[str, BuildingType]] = {
    # home
    **dict.fromkeys(
        "home house residence residential dwelling apartment flat condo condominium villa"
        " bungalow cottage townhouse duplex maisonette wohnung wohnhaus haus einfamilienhaus"
        " maison appartement logement casa vivienda piso woning huis appartement".split(),
        "home",
    ),
    # office
    **dict.fromkeys(
        "office offices headquarters hq coworking workplace bank administration government"
        " ministry embassy courthouse buro bureau bureaux oficina oficinas kantoor"
        " kantoren verwaltung".split(),
        "office",
    ),
    # industrial
    **dict.fromkeys(
        "industrial warehouse factory plant manufacturing workshop depot logistics"
        " fulfillment fulfilment mill refinery foundry substation datacenter hangar"
        " lager fabrik werk halle entrepot usine atelier almacen fabrica nave magazijn"
        " fabriek werkplaats loods".split(),
        "industrial",
    ),
    # hospital
    **dict.fromkeys(
        "hospital clinic clinics infirmary healthcare medical surgery hospice sanatorium"
        " laboratory krankenhaus klinik klinikum praxis arztpraxis hopital clinique"
        " hospital clinica ziekenhuis kliniek".split(),
        "hospital",
    ),
    # school
    **dict.fromkeys(
        "school schools university college campus kindergarten nursery academy"
        " elementary highschool preschool daycare library museum schule grundschule"
        " gymnasium universitat hochschule kita ecole college lycee universite escuela"
        " colegio universidad instituto school basisschool universiteit hogeschool".split(),
        "school",
    ),
    # retail and hospitality
    **dict.fromkeys(
        "retail shop shops store stores supermarket mall boutique showroom hotel motel"
        " hostel inn restaurant cafe cafeteria bar pub diner bistro canteen hospitality"
        " geschaft laden supermarkt kaufhaus gaststatte magasin boutique supermarche"
        " tienda comercio hotel restaurante winkel supermarkt horeca".split(),
        "retail",
    ),
}


def _fold(text: str) -> str:
    decomposed = unicodedata.normalize("NFKD", text.casefold())
    plain = "".join(ch for ch in decomposed if not unicodedata.combining(ch))
    return " ".join(re.sub(r"[^a-z0-9' ]+", " ", plain.replace("-", " ")).split())


def normalize_building_type(text: str | None) -> BuildingType:
    """Free text ("Warehouse", "medical centre", "Klinik", "hotel") -> a `BuildingType`.

    None, empty text and anything unrecognised give "unknown" (never an error: the field is
    a hint, and an unknown building uses `UNKNOWN_MIX`).
    """
    if text is None:
        return "unknown"
    folded = _fold(text)
    if not folded:
        return "unknown"
    if folded in BUILDING_TYPES:
        return folded  # type: ignore[return-value]
    for phrase, kind in _PHRASES:
        if re.search(rf"\b{re.escape(phrase)}\b", folded):
            return kind
    for word in folded.split():
        hit = _WORDS.get(word) or _WORDS.get(word.rstrip("s"))
        if hit is not None:
            return hit
    return "unknown"


def building_type_weights(kind: BuildingType) -> dict[str, float]:
    """The building types a prediction mixes: the type itself, or `UNKNOWN_MIX`."""
    return dict(UNKNOWN_MIX) if kind == "unknown" else {kind: 1.0}
