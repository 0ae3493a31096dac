"""IFC building models (BIM: IFC2X3, IFC4, IFC4X3) to a `seek.site/v1` site.

Facility teams have BIM models exported from Revit, ArchiCAD and friends, with every space
named as the plan names it. This module turns an *already opened* `ifcopenshell.file` into a
validated `Site` plus a report of what it found. It does not open files: the adapters do
(`storage.bim.open_ifc_model` for the CLI and the API), so this module stays pure in the
sense of `mission/` (a model value in, a site value out, no file or network I/O), and the
same function serves a path on disk and an upload held in memory. The geometry kernel of
ifcopenshell runs in-process on the model, like shapely does on polygons.

Mapping:

- floors: one per `IfcBuildingStorey`, sorted by elevation, ids `F1`, `F2`, ... in that
  order, the storey's Name as the floor label. Elevation is the storey placement's world z
  (its `Elevation` attribute when it has no placement); height is the tallest space on it,
  else the distance to the next storey, else 2.8 m.
- building: a site is one building; a model with several `IfcBuilding`s holding spaces
  needs `building` (Name or GlobalId), and another building's elements are left out.
- rooms: one per `IfcSpace` with a body geometry (else a 'FootPrint' polyline, with a
  height of 2.8 m). The footprint is the plan outline: the space's triangulated body in
  world coordinates (local placements composed, units converted to metres by the geometry
  kernel) projected onto the floor plane and unioned (shapely); a space in several pieces
  keeps its largest piece, holes are dropped. The id
  is the space's Name when every space has a distinct one, else its GlobalId (`room_ids`
  chooses); the label keeps the plan's words: the LongName, followed by the Name where the
  Name adds a number ("Office" + "1.02" -> "Office 1.02"), else whichever of the two is set.
- connections, in this order of evidence:
  1. `IfcDoor` -> `door`, `IfcOpeningElement` in a wall without a filling and
     `IfcVirtualElement` -> `opening`: between the spaces that name the element in an
     `IfcRelSpaceBoundary` (a door in an opening is found through the opening too); when no
     boundary names it (or only one space does), the nearest space outlines within
     `door_reach` of the element's centre on its storey complete the pair. Position is
     the element's centre, width its `OverallWidth` or the long side of its plan outline.
     An element reaching only one space (an exterior door) joins nothing.
  2. `IfcStair` (with its flights), `IfcStairFlight`, `IfcRamp` -> `stairs`, and
     `IfcTransportElement` elevators -> `elevator`: each pair of consecutive storeys the
     element's vertical extent spans is joined between the space on each that overlaps the
     element's plan outline most (or lies nearest it, within `stair_reach`).
  3. Spaces outside the largest connected part are *unreached* (reported as warnings) and
     are joined only where they share a boundary with a reached space: outlines within
     `touch_gap` of each other along at least `min_shared_boundary` metres, i.e. no wall
     between them (walls have thickness, so walled neighbours are never that close; models
     that draw spaces to wall centre lines touch everywhere, which is why this rule is
     applied to unreached spaces only). Spaces still unreached are left out of the site and
     listed, with their objects, so the site is valid and connected; a storey no stair or
     elevator joins is left out as a whole, with one warning saying what is missing.
- building_type: the building's `Pset_BuildingCommon.OccupancyType`, else its
  `ObjectType`; else the caller's `building_type` (the CLI's `--building-type`).
- objects: every furnishing (`IfcFurnishingElement`, `IfcFurniture`), flow terminal
  (`IfcFireSuppressionTerminal`, `IfcSanitaryTerminal`, `IfcElectricAppliance`,
  `IfcLightFixture`, `IfcOutlet`, ... in IFC4; `IfcFlowTerminal` with a type in IFC2X3) and
  control element (`IfcAlarm`, `IfcSensor`, ...), and every `IfcBuildingElementProxy` no
  larger than `PROXY_MAX_SIZE` (3 m: exporters write unmapped families such as
  extinguishers as proxies; larger ones are building parts). Class from its predefined
  type ("FIREHYDRANT" -> "fire hydrant", "TOILETPAN" -> "toilet"), else its user-defined
  type, else its type object's name, else its own Name (up to a ':', Revit's
  "Family:Type:Id"), else its IFC class in words; position and size from its geometry's
  bounding box; room from its spatial container when that is a space, else the space on
  its storey that contains (or lies nearest, within `door_reach`) its centre.
- coordinates: the model's world frame, in metres; `recenter` shifts the plan by whole
  metres so the building's south-west corner is at the origin (survey-placed models).
- text: ifcopenshell already decodes the STEP string encodings; `plan_text` decodes any
  `\\X2\\...\\X0\\`, `\\X\\hh` and `\\S\\c` sequences left in a string by exporters that
  escape twice, with `mission.ifc_text.decode_ifc_text` (the RSN label mapper's decoder).

A model without an `IfcSpace` (or none with a geometry) raises `IfcImportError` naming what
is missing; nothing is half-imported: the result is a whole validated `Site` or an error.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPoint, Point, Polygon, box
from shapely.ops import linemerge, nearest_points

from mission.ifc_text import decode_ifc_text
from mission.site import Site, SiteError, site_from_dict

OTHER_BUILDING: Any = object()
"""`storey_for`'s answer for an element on a storey of a building not imported."""


class IfcImportError(ValueError):
    """A model that cannot become a site; the message names what is missing or wrong."""


@dataclass(frozen=True)
class IfcImportParams:
    """Geometric tolerances of the import, in metres.

    They are physical, not fitted: `door_reach` covers a door centred in a wall up to 1.6 m
    thick plus slack (a door sits in its wall, so it lies within half the wall thickness
    of each space it joins); `touch_gap` is below the thinnest internal partition (~5 cm);
    `min_shared_boundary` is a narrow door's width; `stair_reach` lets a stair outside
    its landing space by a wall's thickness still find it.
    room_ids: "auto" uses the space Names when all are distinct and set, else GlobalIds.
    building_type: used when the model does not say what kind of building it is.
    building: which `IfcBuilding` (Name or GlobalId) when the model holds several with
        spaces; a site is one building.
    recenter: shift the plan (x, y; whole metres) so the building's south-west corner is
        at the origin, for models placed in survey coordinates hundreds of kilometres
        out; the shift is reported (`IfcImport.shift`) to map positions back.
    """

    door_reach: float = 0.8
    touch_gap: float = 0.03
    min_shared_boundary: float = 0.6
    stair_reach: float = 1.0
    room_ids: Literal["auto", "name", "globalid"] = "auto"
    building_type: str | None = None
    building: str | None = None
    recenter: bool = False


@dataclass(frozen=True)
class IfcImport:
    """A converted model and what the conversion found (the CLI prints it)."""

    site: Site
    schema: str
    length_unit: str
    storeys: int
    spaces: int
    doors: int
    door_connections: int
    openings: int
    vertical_connections: int
    unreached: tuple[str, ...]
    joined_by_boundary: tuple[str, ...]
    left_out: tuple[str, ...]
    objects: int
    building_type: str | None
    building_type_source: Literal["model", "option", "unknown"]
    warnings: tuple[str, ...] = field(default_factory=tuple)
    shift: tuple[float, float] = (0.0, 0.0)
    """Metres added to every x and y (`recenter`); model coordinates = site - shift."""


# -- text ----------------------------------------------------------------------------------


def plan_text(text: str | None) -> str:
    """A plan string with any IFC (ISO 10303-21) character escapes decoded, trimmed.

    ifcopenshell decodes the file's encoding when it reads; escapes still present were
    escaped twice by the exporter and are decoded by the RSN data's decoder
    (`mission.ifc_text.decode_ifc_text`), the one decoder of the project.
    """
    if not text:
        return ""
    return " ".join(decode_ifc_text(text).split())


def room_label(name: str | None, long_name: str | None) -> str:
    """The plan's words for a space: LongName, plus the Name where it adds the number."""
    n, ln = plan_text(name), plan_text(long_name)
    if ln and n and n.casefold() not in ln.casefold() and re.search(r"\d", n):
        return f"{ln} {n}"
    return ln or n or "space"


_PREDEFINED_WORDS: dict[str, str] = {
    # IfcFireSuppressionTerminalTypeEnum
    "BREECHINGINLET": "breeching inlet",
    "FIREHYDRANT": "fire hydrant",
    "FIREMONITOR": "fire monitor",
    "HOSEREEL": "fire hose reel",
    "SPRINKLER": "sprinkler",
    "SPRINKLERDEFLECTOR": "sprinkler deflector",
    # IfcSanitaryTerminalTypeEnum
    "BATH": "bathtub",
    "BIDET": "bidet",
    "CISTERN": "cistern",
    "SHOWER": "shower",
    "SINK": "sink",
    "SANITARYFOUNTAIN": "drinking fountain",
    "TOILETPAN": "toilet",
    "URINAL": "urinal",
    "WASHHANDBASIN": "washbasin",
    "WCSEAT": "toilet seat",
    # IfcFurnitureTypeEnum
    "CHAIR": "chair",
    "TABLE": "table",
    "DESK": "desk",
    "BED": "bed",
    "FILECABINET": "file cabinet",
    "SHELF": "shelf",
    "SOFA": "sofa",
    # IfcElectricApplianceTypeEnum
    "DISHWASHER": "dishwasher",
    "ELECTRICCOOKER": "cooker",
    "FREESTANDINGELECTRICHEATER": "electric heater",
    "FREESTANDINGFAN": "fan",
    "FREESTANDINGWATERHEATER": "water heater",
    "FREESTANDINGWATERCOOLER": "water cooler",
    "FREEZER": "freezer",
    "FRIDGE_FREEZER": "fridge freezer",
    "HANDDRYER": "hand dryer",
    "KITCHENMACHINE": "kitchen machine",
    "MICROWAVE": "microwave",
    "PHOTOCOPIER": "photocopier",
    "REFRIGERATOR": "refrigerator",
    "TUMBLEDRYER": "tumble dryer",
    "VENDINGMACHINE": "vending machine",
    "WASHINGMACHINE": "washing machine",
    # IfcAlarmTypeEnum, IfcSensorTypeEnum (the ones found in buildings)
    "BELL": "alarm bell",
    "BREAKGLASSBUTTON": "fire alarm call point",
    "MANUALPULLBOX": "fire alarm pull station",
    "SIREN": "siren",
    "SMOKESENSOR": "smoke detector",
    "HEATSENSOR": "heat detector",
    "FIRESENSOR": "fire detector",
    "CO2SENSOR": "co2 sensor",
    "MOVEMENTSENSOR": "motion sensor",
    # IfcLightFixture / IfcOutlet / IfcCommunicationsAppliance / IfcAudioVisualAppliance
    "POINTSOURCE": "light",
    "DIRECTIONSOURCE": "light",
    "SECURITYLIGHTING": "emergency light",
    "POWEROUTLET": "power outlet",
    "DATAOUTLET": "data outlet",
    "TELEPHONEOUTLET": "telephone outlet",
    "COMPUTER": "computer",
    "PRINTER": "printer",
    "SCANNER": "scanner",
    "FAX": "fax",
    "TELEPHONE": "telephone",
    "DISPLAY": "display",
    "PROJECTOR": "projector",
    "SPEAKER": "speaker",
    "CAMERA": "camera",
    "TV": "tv",
}
_VAGUE = {"", "NOTDEFINED", "USERDEFINED", "NULL"}
_OBJECT_CLASSES = (
    "IfcFurnishingElement",  # IfcFurniture, IfcSystemFurnitureElement in IFC4
    "IfcFlowTerminal",  # fire suppression / sanitary terminals, appliances, lights, ...
    "IfcDistributionControlElement",  # alarms, sensors, ...
    "IfcBuildingElementProxy",  # what exporters write for unmapped families (extinguishers)
)
PROXY_MAX_SIZE = 3.0
"""A proxy larger than this (metres, any side) is a building part, not an object."""


def _class_words(ifc_class: str) -> str:
    name = ifc_class[3:] if ifc_class.startswith("Ifc") else ifc_class
    return " ".join(re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", name).lower().split())


def object_class(
    ifc_class: str,
    predefined: str | None,
    type_name: str | None = None,
    object_type: str | None = None,
    name: str | None = None,
) -> str:
    """The readable class of a BIM element (see the module docstring for the order)."""
    p = plan_text(predefined)
    if p and p.upper() not in _VAGUE:
        if p.upper() in _PREDEFINED_WORDS:
            return _PREDEFINED_WORDS[p.upper()]
        if p.isupper() and " " not in p:  # an enum value this table does not know
            return p.lower().replace("_", " ")
        return p
    for text in (type_name, object_type, name):
        t = plan_text(text).split(":")[0].strip()  # "Desk:1600x800:12345" (Revit) -> "Desk"
        if t and t.upper() not in _VAGUE:
            return t
    return _class_words(ifc_class)


# -- geometry ------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Shape:
    outline: Polygon | None  # plan outline, metres, world frame
    points: np.ndarray  # (n, 3) world vertices, metres
    zmin: float
    zmax: float

    @property
    def center(self) -> tuple[float, float, float]:
        lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        c = (lo + hi) / 2
        return (float(c[0]), float(c[1]), float(c[2]))

    @property
    def size(self) -> tuple[float, float, float]:
        d = self.points.max(axis=0) - self.points.min(axis=0)
        return (float(d[0]), float(d[1]), float(d[2]))


def _outline(verts: np.ndarray, faces: np.ndarray) -> Polygon | None:
    """Plan outline of a triangulated solid: its triangles projected on z = 0, unioned."""
    if len(faces) == 0:
        return None
    tri = verts[faces][:, :, :2]  # (m, 3, 2)
    a = tri[:, 1] - tri[:, 0]
    b = tri[:, 2] - tri[:, 0]
    signed = (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]) / 2
    # The upward-facing triangles of a closed solid (counter-clockwise seen from above)
    # usually tile its footprint exactly once: a coverage, whose union is cheap. Where
    # they overlap (an overhang) the general union is used.
    up = tri[signed > 1e-8]
    merged = None
    if len(up):
        polys = shapely.polygons(np.concatenate([up, up[:, :1]], axis=1))
        cover = shapely.coverage_union_all(polys)
        if cover.is_valid and abs(cover.area - float(signed[signed > 1e-8].sum())) < 1e-6 * max(
            cover.area, 1.0
        ):
            merged = cover
    if merged is None:
        tri = tri[np.abs(signed) > 1e-8]
        if len(tri) == 0:
            return None
        polys = shapely.polygons(np.concatenate([tri, tri[:, :1]], axis=1))
        merged = shapely.union_all(polys, grid_size=1e-6)
        # close the hair cracks float noise leaves between triangles of one face
        merged = merged.buffer(1e-4, join_style="mitre").buffer(-1e-4, join_style="mitre")
    pieces = [merged] if isinstance(merged, Polygon) else list(getattr(merged, "geoms", []))
    pieces = [p for p in pieces if isinstance(p, Polygon) and p.area > 1e-6]
    if not pieces:
        return None
    best = max(pieces, key=lambda p: p.area)
    return Polygon(best.exterior).simplify(1e-3, preserve_topology=True)


def _shapes(model: Any, elements: Sequence[Any], outline: bool = False) -> dict[int, _Shape]:
    """World-frame, metre geometry of `elements` (by STEP id); elements without body skipped.

    The hybrid kernel meshes simple solids (extrusions, breps) with CGAL's fast path and
    falls back to OpenCascade for the rest: five times faster than OpenCascade alone on
    the bench's models, same vertices. `outline` also computes the plan outline.
    """
    import ifcopenshell.geom

    if not elements:
        return {}
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    out: dict[int, _Shape] = {}
    it = ifcopenshell.geom.iterator(
        settings,
        model,
        1,
        include=list(elements),
        geometry_library="hybrid-cgal-simple-opencascade",
    )
    if not it.initialize():
        return out
    while True:
        sh = it.get()
        verts = np.asarray(sh.geometry.verts, dtype=float).reshape(-1, 3)
        faces = np.asarray(sh.geometry.faces, dtype=int).reshape(-1, 3)
        if len(verts):
            out[int(sh.id)] = _Shape(
                outline=_outline(verts, faces) if outline else None,
                points=verts,
                zmin=float(verts[:, 2].min()),
                zmax=float(verts[:, 2].max()),
            )
        if not it.next():
            break
    return out


def _footprint_shape(space: Any, scale: float, height: float) -> _Shape | None:
    """A space's plan outline from its 'FootPrint' curve (IfcPolyline or IfcIndexedPolyCurve),
    placed in the world, for spaces whose exporter wrote no body; `height` is assumed."""
    import ifcopenshell.util.placement

    shape = getattr(space, "Representation", None)
    if shape is None or space.ObjectPlacement is None:
        return None
    try:
        m = np.asarray(ifcopenshell.util.placement.get_local_placement(space.ObjectPlacement))
    except Exception:  # a placement kind the helper does not know
        return None
    for rep in shape.Representations or ():
        if rep.RepresentationIdentifier != "FootPrint":
            continue
        for item in rep.Items or ():
            curves = [item]
            if item.is_a("IfcGeometricCurveSet") or item.is_a("IfcGeometricSet"):
                curves = list(item.Elements)
            for c in curves:
                if c.is_a("IfcPolyline"):
                    pts = [tuple(p.Coordinates) for p in c.Points]
                elif c.is_a("IfcIndexedPolyCurve"):
                    pts = [tuple(p) for p in c.Points.CoordList]
                else:
                    continue
                xy = np.array([(float(p[0]), float(p[1])) for p in pts])
                if len(xy) < 3:
                    continue
                local = np.c_[xy, np.zeros(len(xy)), np.ones(len(xy))]
                world = (m @ local.T).T[:, :3] * scale
                poly = Polygon(world[:, :2])
                if not poly.is_valid or poly.area <= 1e-6:
                    continue
                z = float(world[:, 2].min())
                top = np.c_[world[:, :2], np.full(len(world), z + height)]
                return _Shape(
                    outline=Polygon(poly.exterior).simplify(1e-3, preserve_topology=True),
                    points=np.r_[world, top],
                    zmin=z,
                    zmax=z + height,
                )
    return None


def _placement_xyz(element: Any, scale: float) -> tuple[float, float, float] | None:
    """World position of an element's placement origin, metres (placements composed)."""
    import ifcopenshell.util.placement

    pl = getattr(element, "ObjectPlacement", None)
    if pl is None:
        return None
    try:
        m = ifcopenshell.util.placement.get_local_placement(pl)
    except Exception:  # a placement kind the helper does not know (e.g. grid placement)
        return None
    return (float(m[0, 3]) * scale, float(m[1, 3]) * scale, float(m[2, 3]) * scale)


# -- the model's structure -------------------------------------------------------------------


def _storey_of(element: Any) -> Any:
    """The `IfcBuildingStorey` an element belongs to (aggregate or container chain)."""
    import ifcopenshell.util.element as ue

    node = element
    for _ in range(16):  # spatial trees are shallow; a cycle in a broken model stops here
        if node is None or node.is_a("IfcBuildingStorey"):
            return node
        node = ue.get_aggregate(node) or ue.get_container(node)
    return None


def _building_of(element: Any) -> Any:
    """The `IfcBuilding` an element belongs to (aggregate or container chain), or None."""
    import ifcopenshell.util.element as ue

    node = element
    for _ in range(16):
        if node is None or node.is_a("IfcBuilding"):
            return node
        node = ue.get_aggregate(node) or ue.get_container(node)
    return None


def _choose_building(model: Any, spaces: Sequence[Any], wanted: str | None) -> Any:
    """The building to import: the one asked for, else the only one holding spaces."""
    buildings = list(model.by_type("IfcBuilding"))
    if wanted is not None:
        for b in buildings:
            if wanted in (plan_text(b.Name), str(b.GlobalId)):
                return b
        names = ", ".join(f"{plan_text(b.Name)!r} ({b.GlobalId})" for b in buildings) or "none"
        raise IfcImportError(f"no IfcBuilding named {wanted!r} in the model (buildings: {names})")
    holding = {b.id(): b for s in spaces if (b := _building_of(s)) is not None}
    if len(holding) > 1:
        names = ", ".join(f"{plan_text(b.Name)!r} ({b.GlobalId})" for b in holding.values())
        raise IfcImportError(
            f"the model holds {len(holding)} buildings with spaces ({names}); a site is one "
            "building: choose one by Name or GlobalId (--building)"
        )
    return next(iter(holding.values()), None)


def _pset_value(element: Any, pset: str, prop: str) -> Any:
    import ifcopenshell.util.element as ue

    try:
        return ue.get_psets(element).get(pset, {}).get(prop)
    except Exception:  # malformed property sets: the model simply does not say
        return None


def _length_unit_name(model: Any, scale: float) -> str:
    import ifcopenshell.util.unit as uu

    try:
        unit = uu.get_project_unit(model, "LENGTHUNIT")
    except Exception:
        unit = None
    name = uu.get_full_unit_name(unit).lower() if unit is not None else "metre (assumed)"
    return f"{name} (x{scale:g} to metres)"


@dataclass
class _Space:
    element: Any
    id: str
    label: str
    floor: str
    outline: Polygon
    zmin: float
    zmax: float


class _SpaceIndex:
    """Spaces by plan position (an STRtree), so that models with thousands of objects and
    doors do not test every one against every space."""

    def __init__(self, spaces: Sequence[_Space]) -> None:
        self.spaces = list(spaces)
        self.tree = shapely.STRtree([sp.outline for sp in self.spaces])
        self._margins: dict[int, tuple[Polygon, Polygon]] = {}

    def near(self, p: Point, reach: float, floor: str | None) -> list[tuple[float, int, _Space]]:
        """(distance, index, space) of the spaces within `reach` of `p`, nearest first."""
        idx = self.tree.query(box(p.x - reach, p.y - reach, p.x + reach, p.y + reach))
        out = []
        for i in sorted(int(k) for k in idx):
            sp = self.spaces[i]
            if floor is None or sp.floor == floor:
                d = sp.outline.distance(p)
                if d <= reach:
                    out.append((d, i, sp))
        return sorted(out, key=lambda t: t[:2])

    def margins(self, i: int) -> tuple[Polygon, Polygon]:
        """The space's outline grown by 4 cm (on its wall) and shrunk by 5 cm (just inside)."""
        if i not in self._margins:
            o = self.spaces[i].outline
            inner = o.buffer(-0.05)
            self._margins[i] = (o.buffer(0.04), inner if isinstance(inner, Polygon) else o)
        return self._margins[i]


def _choose_ids(spaces: Sequence[Any], how: str) -> list[str]:
    names = [plan_text(s.Name) for s in spaces]
    distinct = all(names) and len(set(names)) == len(names)
    if how == "name" and not distinct:
        raise IfcImportError(
            "room_ids=name: space Names are not all set and distinct "
            f"({sum(1 for n in names if not n)} unnamed, {len(names) - len(set(names))} "
            "repeated); use GlobalIds"
        )
    if how == "name" or (how == "auto" and distinct):
        return names
    return [str(s.GlobalId) for s in spaces]


def _width_of(element: Any, shape: _Shape | None, scale: float) -> float | None:
    w = getattr(element, "OverallWidth", None)
    if isinstance(w, int | float) and w > 0:
        return float(w) * scale
    if shape is not None and len(shape.points):
        rect = MultiPoint(shape.points[:, :2]).minimum_rotated_rectangle
        if isinstance(rect, Polygon):
            xy = np.asarray(rect.exterior.coords)[:3]
            sides = [float(np.linalg.norm(xy[1] - xy[0])), float(np.linalg.norm(xy[2] - xy[1]))]
            if max(sides) > 0:
                return max(sides)
    return None


def _shared_boundary(a: Polygon, b: Polygon, gap: float) -> LineString | None:
    """The part of `b`'s outline within `gap` of `a`'s (their common wall-less edge)."""
    if a.distance(b) > gap:
        return None
    inter = b.exterior.intersection(a.buffer(gap, join_style="mitre"))
    lines = [g for g in getattr(inter, "geoms", [inter]) if isinstance(g, LineString)]
    if not lines:
        return None
    merged = linemerge(lines) if len(lines) > 1 else lines[0]
    parts = [merged] if isinstance(merged, LineString) else list(merged.geoms)
    line = max(parts, key=lambda p: p.length)
    # drop the stubs where b's outline turns away from a's within the gap
    pts = list(line.coords)
    while len(pts) > 2 and math.dist(pts[0], pts[1]) <= 1.5 * gap:
        pts.pop(0)
    while len(pts) > 2 and math.dist(pts[-1], pts[-2]) <= 1.5 * gap:
        pts.pop()
    return LineString(pts)


def site_from_ifc(model: Any, name: str, params: IfcImportParams = IfcImportParams()) -> IfcImport:
    """Convert an opened IFC model (`ifcopenshell.file`) to a site (module docstring)."""
    import ifcopenshell.util.element as ue
    import ifcopenshell.util.unit as uu

    schema = str(getattr(model, "schema", "?"))
    if schema not in ("IFC2X3", "IFC4", "IFC4X3", "IFC4X3_ADD2"):
        raise IfcImportError(f"schema {schema}: only IFC2X3, IFC4 and IFC4X3 models are supported")
    try:
        scale = float(uu.calculate_unit_scale(model))
    except Exception:  # no IfcUnitAssignment: IFC's default is the metre
        scale = 1.0
    warnings: list[str] = []

    # -- storeys -> floors
    storeys = list(model.by_type("IfcBuildingStorey"))
    spaces_in = list(model.by_type("IfcSpace"))
    if not spaces_in:
        raise IfcImportError(
            "the model has no IfcSpace: a site needs rooms, and a BIM model names them as "
            f"spaces (found {len(storeys)} IfcBuildingStorey, "
            f"{len(model.by_type('IfcDoor'))} IfcDoor, {len(model.by_type('IfcWall'))} "
            "IfcWall; export the model with its spaces/rooms)"
        )
    building = _choose_building(model, spaces_in, params.building)
    if building is not None:
        spaces_in = [s for s in spaces_in if _building_of(s) in (building, None)]
        storeys = [s for s in storeys if _building_of(s) in (building, None)]
    shapes = _shapes(model, spaces_in, outline=True)
    storey_z: dict[int, float] = {}
    for s in storeys:
        xyz = _placement_xyz(s, scale)
        if xyz is not None:
            storey_z[s.id()] = xyz[2]
        elif isinstance(getattr(s, "Elevation", None), int | float):
            storey_z[s.id()] = float(s.Elevation) * scale
        else:
            storey_z[s.id()] = 0.0
    storeys.sort(key=lambda s: (storey_z[s.id()], s.id()))
    floor_of_storey = {s.id(): f"F{k + 1}" for k, s in enumerate(storeys)}

    storey_ids = {s.id() for s in storeys}

    def storey_for(element: Any, z: float | None) -> Any:
        st = _storey_of(element)
        if st is not None and st.id() not in storey_ids:
            return OTHER_BUILDING
        if st is not None or z is None or not storeys:
            return st
        below = [s for s in storeys if storey_z[s.id()] <= z + 0.05]
        return below[-1] if below else storeys[0]

    # -- spaces -> rooms (a space without a body may still have a 'FootPrint' curve)
    for s in spaces_in:
        if s.id() not in shapes or shapes[s.id()].outline is None:
            fp = _footprint_shape(s, scale, 2.8)
            if fp is not None:
                shapes[s.id()] = fp
                warnings.append(
                    f"space {s.GlobalId} ({room_label(s.Name, s.LongName)!r}) has no body: "
                    "outline from its FootPrint curve, height taken as 2.8 m"
                )
    with_geom = [s for s in spaces_in if s.id() in shapes and shapes[s.id()].outline is not None]
    geom_ids = {s.id() for s in with_geom}
    for s in spaces_in:
        if s.id() not in geom_ids:
            warnings.append(
                f"space {s.GlobalId} ({room_label(s.Name, s.LongName)!r}) has neither a body "
                "geometry with a plan outline nor a FootPrint curve; left out"
            )
    if not with_geom:
        raise IfcImportError(
            f"none of the model's {len(spaces_in)} IfcSpace has a body geometry with a plan "
            "outline (Representation 'Body') or a 'FootPrint' curve; a room needs its footprint"
        )
    ids = _choose_ids(with_geom, params.room_ids)
    spaces: list[_Space] = []
    for s, rid in zip(with_geom, ids, strict=True):
        sh = shapes[s.id()]
        st = storey_for(s, sh.zmin)
        if st is None:
            floor = "F1"
        else:
            floor = floor_of_storey[st.id()]
        assert sh.outline is not None
        spaces.append(
            _Space(s, rid, room_label(s.Name, s.LongName), floor, sh.outline, sh.zmin, sh.zmax)
        )
    by_elem = {sp.element.id(): sp for sp in spaces}
    floors_out: list[dict[str, Any]] = []
    floor_ids = [floor_of_storey[s.id()] for s in storeys] or ["F1"]
    for k, fid in enumerate(floor_ids):
        on = [sp for sp in spaces if sp.floor == fid]
        if storeys:
            z = storey_z[storeys[k].id()]
            label = plan_text(storeys[k].Name) or plan_text(storeys[k].LongName) or None
        else:
            z = min(sp.zmin for sp in spaces)
            label = None
        if on:
            height = max(sp.zmax - sp.zmin for sp in on)
        elif k + 1 < len(storeys):
            height = storey_z[storeys[k + 1].id()] - z
        else:
            height = 2.8
        if not height > 0.1:
            height = 2.8
        f: dict[str, Any] = {"id": fid, "elevation": round(z, 4), "height": round(height, 4)}
        if label:
            f["label"] = label
        floors_out.append(f)
    used_floors = {sp.floor for sp in spaces}
    floors_out = [f for f in floors_out if f["id"] in used_floors]
    storeys_used = [s for s in storeys if floor_of_storey[s.id()] in used_floors]

    # -- boundaries: which spaces name which element
    named_by: dict[int, set[int]] = {}
    for rel in model.by_type("IfcRelSpaceBoundary"):
        sp, el = rel.RelatingSpace, rel.RelatedBuildingElement
        if sp is None or el is None or sp.id() not in by_elem:
            continue
        named_by.setdefault(el.id(), set()).add(sp.id())
    for opening in model.by_type("IfcOpeningElement"):
        for fill in getattr(opening, "HasFillings", None) or ():
            door = fill.RelatedBuildingElement
            if opening.id() in named_by and door is not None:
                named_by.setdefault(door.id(), set()).update(named_by[opening.id()])

    # -- passages: doors, unfilled wall openings, virtual elements
    doors = list(model.by_type("IfcDoor"))
    open_els = [
        o
        for o in model.by_type("IfcOpeningElement")
        if not (getattr(o, "HasFillings", None) or ())
        and any(
            v.RelatingBuildingElement is not None and v.RelatingBuildingElement.is_a("IfcWall")
            for v in (getattr(o, "VoidsElements", None) or ())
        )
    ]
    virtual = list(model.by_type("IfcVirtualElement"))
    passage_shapes = _shapes(model, doors + open_els + virtual)
    conns: list[dict[str, Any]] = []
    joined: dict[str, set[str]] = {sp.id: set() for sp in spaces}

    all_index = _SpaceIndex(spaces)

    def connect(a: _Space, b: _Space, conn: dict[str, Any]) -> None:
        conns.append({"rooms": [a.id, b.id], **conn})
        joined[a.id].add(b.id)
        joined[b.id].add(a.id)

    for el in doors + open_els + virtual:
        kind = "door" if el.is_a("IfcDoor") else "opening"
        psh = passage_shapes.get(el.id())
        if psh is not None:
            cx, cy, cz = psh.center
        else:
            xyz = _placement_xyz(el, scale)
            if xyz is None:
                warnings.append(f"{el.is_a()} {el.GlobalId} has neither geometry nor placement")
                continue
            cx, cy, cz = xyz
        pt = Point(cx, cy)
        named = [by_elem[i] for i in sorted(named_by.get(el.id(), ()))]
        pair = sorted(named, key=lambda sp: sp.outline.distance(pt))[:2]
        if len(pair) < 2:
            # no boundary names it, or only one space does (an exterior door, or a model
            # whose boundaries are one-sided): the nearest outlines complete the pair
            st = storey_for(el, cz)
            if st is OTHER_BUILDING:
                continue
            pfid = floor_of_storey.get(st.id()) if st is not None else None
            for _d, _k, sp in all_index.near(pt, params.door_reach, pfid):
                if len(pair) == 2:
                    break
                if sp not in pair:
                    pair.append(sp)
        if len(pair) < 2:
            continue  # reaches one space: an exterior door
        conn: dict[str, Any] = {"position": [round(cx, 4), round(cy, 4)], "kind": kind}
        w = _width_of(el, psh, scale)
        if w is not None and w > 0:
            conn["width"] = round(w, 4)
        connect(pair[0], pair[1], conn)

    # -- vertical: stairs, ramps, elevators
    stairs = list(model.by_type("IfcStair")) + list(model.by_type("IfcRamp"))
    in_stair = set()
    for st_el in stairs:
        for part in ue.get_decomposition(st_el):
            in_stair.add(part.id())
    flights = [
        f
        for f in list(model.by_type("IfcStairFlight")) + list(model.by_type("IfcRampFlight"))
        if f.id() not in in_stair
    ]
    lifts = [
        t
        for t in model.by_type("IfcTransportElement")
        # IFC4 says PredefinedType, IFC2X3 OperationType
        if {str(ue.get_predefined_type(t) or "").upper(), str(getattr(t, "OperationType", ""))}
        & {"ELEVATOR", "LIFT"}
    ]
    groups: list[tuple[Any, list[Any], str]] = [
        (s, [s, *ue.get_decomposition(s)], "stairs") for s in stairs
    ]
    groups += [(f, [f], "stairs") for f in flights] + [(t, [t], "elevator") for t in lifts]
    vshapes = _shapes(model, [e for _, els, _ in groups for e in els])
    for head, els, kind in groups:
        if building is not None and _building_of(head) not in (building, None):
            continue
        got = [vshapes[e.id()] for e in els if e.id() in vshapes]
        if not got:
            warnings.append(f"{head.is_a()} {head.GlobalId} has no geometry; joins no floors")
            continue
        pts = np.concatenate([g.points for g in got])
        zmin, zmax = float(pts[:, 2].min()), float(pts[:, 2].max())
        plan = MultiPoint(pts[:, :2]).convex_hull.buffer(0.05)
        lo = [s for s in storeys_used if storey_z[s.id()] <= zmin + 0.5]
        base = lo[-1] if lo else (storeys_used[0] if storeys_used else None)
        if base is None:
            continue
        span = [base] + [
            s for s in storeys_used if storey_z[base.id()] < storey_z[s.id()] <= zmax + 0.5
        ]
        if len(span) < 2:
            above = [s for s in storeys_used if storey_z[s.id()] > storey_z[base.id()]]
            span = [base, above[0]] if above else span
        c = plan.centroid
        for s_lo, s_hi in zip(span, span[1:], strict=False):
            ends = []
            for s in (s_lo, s_hi):
                fid = floor_of_storey[s.id()]
                cand = [
                    (-sp.outline.intersection(plan).area, sp.outline.distance(plan), k, sp)
                    for k, sp in enumerate(spaces)
                    if sp.floor == fid and sp.outline.distance(plan) <= params.stair_reach
                ]
                ends.append(min(cand, key=lambda t: t[:3])[3] if cand else None)
            a, b = ends
            if a is None or b is None:
                warnings.append(
                    f"{head.is_a()} {head.GlobalId}: no space at its plan position on "
                    f"{'storey ' + repr(plan_text((s_lo if a is None else s_hi).Name))}; "
                    "joins nothing there"
                )
                continue
            connect(a, b, {"position": [round(c.x, 4), round(c.y, 4)], "kind": kind})

    # -- reachability: the largest connected part, then shared boundaries for the rest
    def components() -> list[set[str]]:
        seen: set[str] = set()
        comps = []
        for sp in spaces:
            if sp.id in seen:
                continue
            comp = {sp.id}
            stack = [sp.id]
            while stack:
                for n in joined[stack.pop()]:
                    if n not in comp:
                        comp.add(n)
                        stack.append(n)
            seen |= comp
            comps.append(comp)
        return comps

    by_id = {sp.id: sp for sp in spaces}
    comps = components()
    main = max(comps, key=len)
    unreached = [sp.id for sp in spaces if sp.id not in main]
    joined_by_boundary: list[str] = []
    changed = True
    while changed and len(main) < len(spaces):
        changed = False
        for comp in sorted((c for c in components() if not c & main), key=lambda c: -len(c)):
            best: tuple[float, _Space, _Space, LineString] | None = None
            for u in sorted(comp):
                su = by_id[u]
                for v in sorted(main):
                    sv = by_id[v]
                    if sv.floor != su.floor:
                        continue
                    line = _shared_boundary(sv.outline, su.outline, params.touch_gap)
                    if line is not None and line.length >= params.min_shared_boundary:
                        if best is None or line.length > best[0]:
                            best = (line.length, su, sv, line)
            if best is None:
                continue
            length, su, sv, line = best
            mid = line.interpolate(0.5, normalized=True)
            connect(
                su,
                sv,
                {
                    "position": [round(mid.x, 4), round(mid.y, 4)],
                    "width": round(length, 4),
                    "kind": "opening",
                },
            )
            joined_by_boundary.extend(sorted(comp))
            main = main | comp
            changed = True
    left_out = [sp.id for sp in spaces if sp.id not in main]
    for u in unreached:
        sp = by_id[u]
        how = "joined through a shared boundary" if u in joined_by_boundary else "left out"
        warnings.append(f"space {u!r} ({sp.label!r}, {sp.floor}): no door reaches it; {how}")
    kept = [sp for sp in spaces if sp.id in main]
    conns = [c for c in conns if c["rooms"][0] in main and c["rooms"][1] in main]
    kept_floors = {sp.floor for sp in kept}
    for f in floors_out:
        if f["id"] not in kept_floors:
            n = sum(1 for sp in spaces if sp.floor == f["id"])
            warnings.append(
                f"floor {f['id']} ({f.get('label') or 'no name'}): no stair or elevator joins "
                f"it to the floors imported, so its {n} spaces are left out (the model needs "
                "an IfcStair, IfcStairFlight, IfcRamp or elevator IfcTransportElement spanning "
                "both storeys)"
            )
    floors_out = [f for f in floors_out if f["id"] in kept_floors]

    # -- objects
    obj_els = []
    seen_ids: set[int] = set()
    for cls in _OBJECT_CLASSES:
        try:
            found = model.by_type(cls)
        except RuntimeError:  # class not in this schema
            continue
        for e in found:
            if e.id() not in seen_ids:
                seen_ids.add(e.id())
                obj_els.append(e)
    oshapes = _shapes(model, obj_els)
    objects: list[dict[str, Any]] = []
    kept_index = _SpaceIndex(kept)
    kept_by_elem = {sp.element.id(): k for k, sp in enumerate(kept)}
    lost_objects = 0
    big_proxies = 0
    for e in obj_els:
        osh = oshapes.get(e.id())
        if e.is_a("IfcBuildingElementProxy") and (osh is None or max(osh.size) > PROXY_MAX_SIZE):
            big_proxies += 1  # without a size it cannot be told from a building part
            continue
        if osh is not None:
            pos, size = osh.center, osh.size
        else:
            xyz = _placement_xyz(e, scale)
            if xyz is None:
                lost_objects += 1
                continue
            pos, size = xyz, (0.3, 0.3, 0.3)
        container = ue.get_container(e)
        p = Point(pos[0], pos[1])
        ri: int | None = None
        if container is not None and container.id() in kept_by_elem:
            ri = kept_by_elem[container.id()]
        else:
            st = storey_for(e, pos[2])
            if st is OTHER_BUILDING:
                continue  # another building's furniture: not this site's ground truth
            ofid = floor_of_storey.get(st.id()) if st is not None else None
            near = kept_index.near(p, params.door_reach, ofid)
            inside = [t for t in near if t[0] == 0.0]  # covers: inside or on the outline
            ri = (inside or near)[0][1] if near else None
        if ri is None:
            lost_objects += 1
            continue
        room = kept[ri]
        on_wall, just_inside = kept_index.margins(ri)
        if not on_wall.covers(p):
            # an object on a wall or under a door swing: keep it, just inside its room
            q, _ = nearest_points(just_inside, p)
            pos = (q.x, q.y, pos[2])
        typ = ue.get_type(e)
        objects.append(
            {
                "id": str(e.GlobalId),
                "label": object_class(
                    e.is_a(),
                    ue.get_predefined_type(e),
                    getattr(typ, "Name", None) if typ is not None else None,
                    getattr(e, "ObjectType", None),
                    getattr(e, "Name", None),
                ),
                "room": room.id,
                "position": [round(float(v), 4) for v in pos],
                "size": [round(max(float(v), 0.05), 4) for v in size],
            }
        )
    if big_proxies:
        warnings.append(
            f"{big_proxies} IfcBuildingElementProxy without geometry or larger than "
            f"{PROXY_MAX_SIZE:g} m taken as building parts, not objects"
        )
    if lost_objects:
        warnings.append(
            f"{lost_objects} objects lie in no imported space (outside, or in a space left "
            "out) or have no position; not imported"
        )

    # -- building type and name
    btype: str | None = None
    source: Literal["model", "option", "unknown"] = "unknown"
    for b in [building] if building is not None else model.by_type("IfcBuilding"):
        said = plan_text(str(_pset_value(b, "Pset_BuildingCommon", "OccupancyType") or ""))
        said = said or plan_text(getattr(b, "ObjectType", None))
        if said:
            btype, source = said, "model"
            break
    if btype is None and params.building_type:
        btype, source = params.building_type, "option"
    elif btype is not None and params.building_type and params.building_type != btype:
        warnings.append(
            f"the model says the building is {btype!r} (Pset_BuildingCommon.OccupancyType "
            f"or ObjectType); kept that, not the building_type given ({params.building_type!r})"
        )
    doc: dict[str, Any] = {
        "schema": "seek.site/v1",
        "name": name,
        "floors": floors_out,
        "rooms": [
            {
                "id": sp.id,
                "label": sp.label,
                "floor": sp.floor,
                "polygon": [[round(x, 4), round(y, 4)] for x, y in sp.outline.exterior.coords[:-1]],
            }
            for sp in kept
        ],
        "connections": conns,
        "objects": objects,
    }
    if btype is not None:
        doc["building_type"] = btype[:200]  # free text, as the plan says; the RSN maps it
    shift = (0.0, 0.0)
    if params.recenter:
        x0 = min(x for r in doc["rooms"] for x, _ in r["polygon"])
        y0 = min(y for r in doc["rooms"] for _, y in r["polygon"])
        shift = (-float(math.floor(x0)), -float(math.floor(y0)))
        _shift_doc(doc, shift)
    try:
        site = site_from_dict(doc)
    except SiteError as exc:
        raise IfcImportError(f"the imported site is invalid: {exc}") from exc
    return IfcImport(
        site=site,
        schema=schema,
        length_unit=_length_unit_name(model, scale),
        storeys=len(storeys),
        spaces=len(spaces_in),
        doors=len(doors),
        door_connections=sum(1 for c in conns if c.get("kind") == "door"),
        openings=sum(1 for c in conns if c.get("kind") == "opening"),
        vertical_connections=sum(1 for c in conns if c.get("kind") in ("stairs", "elevator")),
        unreached=tuple(unreached),
        joined_by_boundary=tuple(joined_by_boundary),
        left_out=tuple(left_out),
        objects=len(objects),
        building_type=btype,
        building_type_source=source,
        warnings=tuple(warnings),
        shift=shift,
    )


def _shift_doc(doc: dict[str, Any], shift: tuple[float, float]) -> None:
    """Translate every plan coordinate of a site document by `shift` (in place)."""
    dx, dy = shift
    for r in doc["rooms"]:
        r["polygon"] = [[round(x + dx, 4), round(y + dy, 4)] for x, y in r["polygon"]]
    for c in doc["connections"]:
        if "position" in c:
            c["position"] = [round(c["position"][0] + dx, 4), round(c["position"][1] + dy, 4)]
    for o in doc["objects"]:
        x, y, z = o["position"]
        o["position"] = [round(x + dx, 4), round(y + dy, 4), z]
