"""Synthetic BIM models: a site written as an IFC model with `ifcopenshell.api`.

The IFC import tests and `seek bench ifc` need IFC buildings whose truth is known. This
module writes one from a `Site` (e.g. a generated `dev` building, `mission.generate`) the
way an authoring tool would:

- an `IfcProject` with the chosen length unit (metre, millimetre or foot), an `IfcSite`,
  an `IfcBuilding` placed with an offset and a rotation about z, one `IfcBuildingStorey`
  per floor placed relative to the building; every coordinate below is written in the
  file's unit and relative to its parent's placement, so an importer must compose
  placements and convert units to get the site back;
- one `IfcSpace` per room: the room's polygon shrunk by half a wall (`wall`) and extruded
  by the floor height, `LongName` the label without its trailing number and `Name` the
  number (or the label when it has none), as plans write them;
- one `IfcDoor` per door connection (placement in the wall, `OverallWidth`, a box body),
  an `IfcVirtualElement` per opening, an `IfcStair` with one `IfcStairFlight` per stairs
  connection (a box spanning the two floors inside both rooms), each joined to its two
  spaces by `IfcRelSpaceBoundary` when `boundaries` is on;
- objects as `IfcSanitaryTerminal`, `IfcFireSuppressionTerminal`, `IfcFurniture` ... with
  a predefined type where IFC has one for the label and `ObjectType` otherwise, contained
  in their space (IFC2X3: `IfcFlowTerminal` / `IfcFurnishingElement` with `ObjectType`);
- `Pset_BuildingCommon.OccupancyType` set to `building_type` when given.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Literal

from shapely.geometry import Point, Polygon
from shapely.ops import nearest_points

from mission.site import Site

Unit = Literal["metre", "millimetre", "foot"]
UNIT_M: dict[str, float] = {"metre": 1.0, "millimetre": 0.001, "foot": 0.3048}

# label -> (IFC4 class, predefined type); anything else is IfcFurniture USERDEFINED
_IFC4_CLASS: dict[str, tuple[str, str]] = {
    "toilet": ("IfcSanitaryTerminal", "TOILETPAN"),
    "sink": ("IfcSanitaryTerminal", "SINK"),
    "bathtub": ("IfcSanitaryTerminal", "BATH"),
    "fire extinguisher": ("IfcFireSuppressionTerminal", "USERDEFINED"),
    "fire hose reel": ("IfcFireSuppressionTerminal", "HOSEREEL"),
    "sprinkler": ("IfcFireSuppressionTerminal", "SPRINKLER"),
    "chair": ("IfcFurniture", "CHAIR"),
    "desk": ("IfcFurniture", "DESK"),
    "bed": ("IfcFurniture", "BED"),
    "sofa": ("IfcFurniture", "SOFA"),
    "microwave": ("IfcElectricAppliance", "MICROWAVE"),
    "refrigerator": ("IfcElectricAppliance", "REFRIGERATOR"),
    "hand dryer": ("IfcElectricAppliance", "HANDDRYER"),
    "smoke detector": ("IfcSensor", "SMOKESENSOR"),
    "fire alarm pull station": ("IfcAlarm", "MANUALPULLBOX"),
}
_IFC2X3_CLASS = {
    "IfcSanitaryTerminal": "IfcFlowTerminal",
    "IfcFireSuppressionTerminal": "IfcFlowTerminal",
    "IfcElectricAppliance": "IfcFlowTerminal",
    "IfcSensor": "IfcDistributionControlElement",
    "IfcAlarm": "IfcDistributionControlElement",
    "IfcFurniture": "IfcFurnishingElement",
}


@dataclass(frozen=True)
class BimWriteParams:
    """How to write the model (see the module docstring).

    space_body: spaces as extruded profiles, as faceted boundary representations (as
        some exporters write them), or with only a 'FootPrint' polyline and no body.
    walls: doors sit in `IfcOpeningElement`s that void an `IfcWall` and that the door
        fills, space boundaries name the opening (not the door), and openings are unfilled
        wall openings (not virtual elements), as ArchiCAD-style exports do.
    """

    schema: Literal["IFC4", "IFC2X3", "IFC4X3"] = "IFC4"
    unit: Unit = "metre"
    boundaries: bool = True
    wall: float = 0.2
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_deg: float = 0.0
    building_type: str | None = None
    objects: bool = True
    space_body: Literal["extrusion", "brep", "footprint"] = "extrusion"
    walls: bool = False


class _Writer:
    def __init__(self, params: BimWriteParams) -> None:
        import ifcopenshell.api.context
        import ifcopenshell.api.project
        import ifcopenshell.api.root
        import ifcopenshell.api.unit

        self.p = params
        self.k = 1.0 / UNIT_M[params.unit]  # metres -> file units
        f = ifcopenshell.api.project.create_file(version=params.schema)
        self.f = f
        if params.schema == "IFC2X3":  # IFC2X3 requires an owner history on every object
            person = f.createIfcPerson(None, "Writer", None)
            org = f.createIfcOrganization(None, "SEEK", None)
            f.createIfcPersonAndOrganization(person, org)
            f.createIfcApplication(org, "0.1", "seek bench", "seek")
        self.project = ifcopenshell.api.root.create_entity(f, ifc_class="IfcProject", name="P")
        if params.unit == "foot":
            length = ifcopenshell.api.unit.add_conversion_based_unit(f, name="foot")
        else:
            length = ifcopenshell.api.unit.add_si_unit(
                f, unit_type="LENGTHUNIT", prefix="MILLI" if params.unit == "millimetre" else None
            )
        ifcopenshell.api.unit.assign_unit(f, units=[length])
        model = ifcopenshell.api.context.add_context(f, context_type="Model")
        self.body = ifcopenshell.api.context.add_context(
            f,
            context_type="Model",
            context_identifier="Body",
            target_view="MODEL_VIEW",
            parent=model,
        )
        self.footprint = ifcopenshell.api.context.add_context(
            f,
            context_type="Model",
            context_identifier="FootPrint",
            target_view="MODEL_VIEW",
            parent=model,
        )

    # -- small builders
    def entity(self, cls: str, **attrs: Any) -> Any:
        import ifcopenshell.api.root

        e = ifcopenshell.api.root.create_entity(self.f, ifc_class=cls)
        for k, v in attrs.items():
            setattr(e, k, v)
        return e

    def guid(self) -> str:
        import ifcopenshell.guid

        return str(ifcopenshell.guid.new())

    def placement(self, rel: Any, xyz: tuple[float, float, float], angle: float = 0.0) -> Any:
        f = self.f
        axis = f.createIfcAxis2Placement3D(
            f.createIfcCartesianPoint(tuple(float(v) for v in xyz)),
            f.createIfcDirection((0.0, 0.0, 1.0)),
            f.createIfcDirection((math.cos(angle), math.sin(angle), 0.0)),
        )
        return f.createIfcLocalPlacement(rel, axis)

    def extrusion(self, pts: list[tuple[float, float]], depth: float, z0: float = 0.0) -> Any:
        f = self.f
        ring = [f.createIfcCartesianPoint((float(x), float(y))) for x, y in pts]
        ring.append(ring[0])
        prof = f.createIfcArbitraryClosedProfileDef("AREA", None, f.createIfcPolyline(ring))
        solid = f.createIfcExtrudedAreaSolid(
            prof,
            f.createIfcAxis2Placement3D(f.createIfcCartesianPoint((0.0, 0.0, float(z0)))),
            f.createIfcDirection((0.0, 0.0, 1.0)),
            float(depth),
        )
        rep = f.createIfcShapeRepresentation(self.body, "Body", "SweptSolid", [solid])
        return f.createIfcProductDefinitionShape(None, None, [rep])

    def brep(self, pts: list[tuple[float, float]], depth: float) -> Any:
        """A prism as an `IfcFacetedBrep`: bottom, top and one quad per side."""
        f = self.f
        lo = [f.createIfcCartesianPoint((float(x), float(y), 0.0)) for x, y in pts]
        hi = [f.createIfcCartesianPoint((float(x), float(y), float(depth))) for x, y in pts]
        n = len(pts)

        def face(loop: list[Any]) -> Any:
            return f.createIfcFace([f.createIfcFaceOuterBound(f.createIfcPolyLoop(loop), True)])

        faces = [face(list(reversed(lo))), face(hi)]
        faces += [face([lo[i], lo[(i + 1) % n], hi[(i + 1) % n], hi[i]]) for i in range(n)]
        solid = f.createIfcFacetedBrep(f.createIfcClosedShell(faces))
        rep = f.createIfcShapeRepresentation(self.body, "Body", "Brep", [solid])
        return f.createIfcProductDefinitionShape(None, None, [rep])

    def aggregate(self, parent: Any, children: list[Any]) -> None:
        if children:
            self.f.createIfcRelAggregates(self.guid(), None, None, None, parent, children)

    def contain(self, parent: Any, children: list[Any]) -> None:
        if children:
            self.f.createIfcRelContainedInSpatialStructure(
                self.guid(), None, None, None, children, parent
            )

    def boundary(self, space: Any, element: Any, virtual: bool = False) -> None:
        self.f.createIfcRelSpaceBoundary(
            self.guid(),
            None,
            None,
            None,
            space,
            element,
            None,
            "VIRTUAL" if virtual else "PHYSICAL",
            "INTERNAL",
        )


def _split_label(label: str) -> tuple[str, str]:
    """(Name, LongName) as plans write them: 'Office 1.02' -> ('1.02', 'Office');
    a label without a number is both ('Kitchen' -> ('Kitchen', 'Kitchen'))."""
    m = re.match(r"^(.*\S)\s+(\S*\d\S*)$", label)
    if m:
        return m.group(2), m.group(1)
    return label, label


def write_bim_model(site: Site, params: BimWriteParams = BimWriteParams()) -> Any:
    """An in-memory `ifcopenshell.file` of the site (call `.write(path)` to save it)."""
    w = _Writer(params)
    k = w.k
    theta = math.radians(params.rotation_deg)
    ox, oy, oz = params.offset
    cos, sin = math.cos(-theta), math.sin(-theta)

    def local(x: float, y: float) -> tuple[float, float]:
        """Site (world) metres -> building-local file units (inverse placement)."""
        dx, dy = x - ox, y - oy
        return ((dx * cos - dy * sin) * k, (dx * sin + dy * cos) * k)

    ifc_site = w.entity("IfcSite", Name="Site")
    ifc_site.ObjectPlacement = w.placement(None, (0.0, 0.0, 0.0))
    building = w.entity("IfcBuilding", Name=site.name)
    building.ObjectPlacement = w.placement(
        ifc_site.ObjectPlacement, (ox * k, oy * k, oz * k), theta
    )
    w.aggregate(w.project, [ifc_site])
    w.aggregate(ifc_site, [building])
    if params.building_type:
        import ifcopenshell.api.pset

        pset = ifcopenshell.api.pset.add_pset(w.f, product=building, name="Pset_BuildingCommon")
        ifcopenshell.api.pset.edit_pset(
            w.f, pset=pset, properties={"OccupancyType": params.building_type}
        )
    floors = site.floors or []
    storeys: dict[str, Any] = {}
    heights: dict[str, float] = {}
    for fl in floors:
        st = w.entity("IfcBuildingStorey", Name=fl.label or fl.id, Elevation=fl.elevation * k)
        st.ObjectPlacement = w.placement(building.ObjectPlacement, (0.0, 0.0, fl.elevation * k))
        storeys[fl.id] = st
        heights[fl.id] = fl.height
    w.aggregate(building, list(storeys.values()))
    spaces: dict[str, Any] = {}
    polys: dict[str, Polygon] = {}
    per_storey: dict[str, list[Any]] = {fid: [] for fid in storeys}
    for r in site.rooms:
        fid = site.floor_of(r).id
        fp = r.footprint()
        polys[r.id] = fp
        shrunk = fp.buffer(-params.wall / 2, join_style="mitre") if params.wall > 0 else fp
        if not isinstance(shrunk, Polygon) or shrunk.is_empty:
            shrunk = fp
        number, long_name = _split_label(r.label)
        sp = w.entity("IfcSpace", Name=number, LongName=long_name)
        sp.ObjectPlacement = w.placement(storeys[fid].ObjectPlacement, (0.0, 0.0, 0.0))
        ring = [local(x, y) for x, y in shrunk.exterior.coords[:-1]]
        if params.space_body == "footprint":
            f = w.f
            pts = [f.createIfcCartesianPoint((float(x), float(y))) for x, y in ring]
            curve = f.createIfcPolyline([*pts, pts[0]])
            rep = f.createIfcShapeRepresentation(w.footprint, "FootPrint", "Curve2D", [curve])
            sp.Representation = f.createIfcProductDefinitionShape(None, None, [rep])
        elif params.space_body == "brep":
            if Polygon(ring).exterior.is_ccw is False:
                ring.reverse()
            sp.Representation = w.brep(ring, heights[fid] * k)
        else:
            sp.Representation = w.extrusion(ring, heights[fid] * k)
        spaces[r.id] = sp
        per_storey[fid].append(sp)
    for fid, sps in per_storey.items():
        w.aggregate(storeys[fid], sps)
    contained: dict[str, list[Any]] = {fid: [] for fid in storeys}
    for c in site.connections:
        a, b = c.rooms
        fa, fb = site.floor_of(site.room(a)).id, site.floor_of(site.room(b)).id
        if c.kind in ("stairs", "elevator") or fa != fb:
            lo, hi = (
                (a, b)
                if site.floor_of(site.room(a)).elevation <= site.floor_of(site.room(b)).elevation
                else (b, a)
            )
            both = polys[lo].intersection(polys[hi])
            where = both if both.area > 1.0 else polys[lo]
            c0 = where.representative_point()
            x, y = local(c0.x, c0.y)
            flo, fhi = site.floor_of(site.room(lo)), site.floor_of(site.room(hi))
            rise = (fhi.elevation - flo.elevation) * k
            half = 0.5 * k
            stair = w.entity("IfcStair", Name="Stair")
            stair.ObjectPlacement = w.placement(storeys[flo.id].ObjectPlacement, (0.0, 0.0, 0.0))
            flight = w.entity("IfcStairFlight", Name="Flight")
            flight.ObjectPlacement = w.placement(stair.ObjectPlacement, (0.0, 0.0, 0.0))
            flight.Representation = w.extrusion(
                [(x - half, y - half), (x + half, y - half), (x + half, y + half)]
                + [(x - half, y + half)],
                rise,
            )
            w.aggregate(stair, [flight])
            contained[flo.id].append(stair)
            continue
        pos = c.position
        if pos is None:
            pa, pb = nearest_points(polys[a], polys[b])
            pos = ((pa.x + pb.x) / 2, (pa.y + pb.y) / 2)
        # the wall direction at the door: along the nearest outline edge of room a
        ring = polys[a].exterior
        t = ring.project(Point(pos))
        p0, p1 = ring.interpolate(max(t - 0.01, 0.0)), ring.interpolate(t + 0.01)
        ang = math.atan2(p1.y - p0.y, p1.x - p0.x) - theta
        width = c.width or 0.9
        lx, ly = local(*pos)
        if c.kind != "opening":
            el_cls = "IfcDoor"
        else:
            el_cls = "IfcOpeningElement" if params.walls else "IfcVirtualElement"
        el = w.entity(el_cls, Name="Door" if el_cls == "IfcDoor" else "Opening")
        el.ObjectPlacement = w.placement(storeys[fa].ObjectPlacement, (lx, ly, 0.0), ang)
        hw, ht = width / 2 * k, max(params.wall, 0.1) / 2 * k
        if el_cls != "IfcVirtualElement":
            el.Representation = w.extrusion([(-hw, -ht), (hw, -ht), (hw, ht), (-hw, ht)], 2.1 * k)
        named = el
        if params.walls:
            # a wall piece around the passage, voided by an opening the door (if any) fills
            wall = w.entity("IfcWall", Name="Wall")
            wall.ObjectPlacement = w.placement(storeys[fa].ObjectPlacement, (lx, ly, 0.0), ang)
            contained[fa].append(wall)
            opening = el if el_cls == "IfcOpeningElement" else w.entity("IfcOpeningElement")
            if opening is not el:
                opening.ObjectPlacement = w.placement(wall.ObjectPlacement, (0.0, 0.0, 0.0))
            w.f.createIfcRelVoidsElement(w.guid(), None, None, None, wall, opening)
            if el_cls == "IfcDoor":
                w.f.createIfcRelFillsElement(w.guid(), None, None, None, opening, el)
            named = opening
        if el_cls == "IfcDoor":
            el.OverallWidth = width * k
            el.OverallHeight = 2.1 * k
        if el_cls != "IfcOpeningElement":
            contained[fa].append(el)
        if params.boundaries:
            for rid in (a, b):
                w.boundary(spaces[rid], named, virtual=el_cls == "IfcVirtualElement")
    if params.objects:
        for o in site.objects:
            room = site.room(o.room)
            fl = site.floor_of(room)
            cls, pre = _IFC4_CLASS.get(o.label, ("IfcFurniture", "USERDEFINED"))
            if params.schema == "IFC2X3":
                cls, pre = _IFC2X3_CLASS.get(cls, cls), "USERDEFINED"
            el = w.entity(cls, Name=o.label)
            if pre == "USERDEFINED":
                el.ObjectType = o.label
            if hasattr(el, "PredefinedType"):
                el.PredefinedType = pre
            x, y = local(o.position[0], o.position[1])
            z = (o.position[2] - o.size[2] / 2 - fl.elevation) * k
            el.ObjectPlacement = w.placement(spaces[room.id].ObjectPlacement, (x, y, z))
            sx, sy = o.size[0] / 2 * k, o.size[1] / 2 * k
            # the box is written in the building frame, rotated back by the placement
            corners = [(-sx, -sy), (sx, -sy), (sx, sy), (-sx, sy)]
            el.Representation = w.extrusion(corners, o.size[2] * k)
            w.contain(spaces[room.id], [el])
    for fid, els in contained.items():
        w.contain(storeys[fid], els)
    return w.f
