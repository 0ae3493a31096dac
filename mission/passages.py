"""Passages between rooms: where a connection physically is, or that it has no geometry.

A site connection is a door when its two rooms touch on the same floor: at its `position`
when the plan gives one, otherwise at the middle of the boundary the two rooms share.
Connections between rooms that do not touch (stairs, elevators) and connections with a
`length` (a corridor drawn only as its length) are portals: the simulator lets the robot
through without wall collisions (charging it the scene graph's length) and a real robot
hands them to its own navigation. The simulator cuts door openings in its
walls here and the local controller routes paths through the same points, so both agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shapely.geometry import Point, Polygon
from shapely.ops import nearest_points

from mission.site import Site

DEFAULT_DOOR_WIDTH = 1.0
TOUCH_TOLERANCE = 0.3
"""Rooms whose footprints are at most this far apart (metres) touch."""


@dataclass(frozen=True)
class Passage:
    """A connection between rooms `a` and `b`: a door at (x, y) on floor height z, or a portal."""

    a: str
    b: str
    x: float
    y: float
    z: float
    width: float
    portal: bool

    def joins(self, r1: str, r2: str) -> bool:
        return {self.a, self.b} == {r1, r2}


def passages(site: Site) -> list[Passage]:
    """One `Passage` per site connection, in site order."""
    footprints: dict[str, Polygon] = {r.id: r.footprint() for r in site.rooms}
    z_of = {r.id: site.floor_of(r).elevation for r in site.rooms}
    out: list[Passage] = []
    for c in site.connections:
        a, b = c.rooms
        fa, fb = footprints[a], footprints[b]
        width = c.width if c.width is not None else DEFAULT_DOOR_WIDTH
        same_floor = math.isclose(z_of[a], z_of[b], abs_tol=1e-6)
        touching = same_floor and fa.distance(fb) <= TOUCH_TOLERANCE
        if c.length is not None:
            # A fixed `length` is the connection's geometry (the scene graph's edge between
            # the rooms' anchors): a portal, so the robot is charged that length too.
            ca, cb = fa.centroid, fb.centroid
            out.append(Passage(a, b, (ca.x + cb.x) / 2, (ca.y + cb.y) / 2, z_of[a], width, True))
            continue
        if c.position is not None:
            pt = Point(c.position)
            on_both = (
                fa.exterior.distance(pt) <= 0.5 + TOUCH_TOLERANCE
                and fb.exterior.distance(pt) <= 0.5 + TOUCH_TOLERANCE
            )
            out.append(
                Passage(
                    a, b, c.position[0], c.position[1], z_of[a], width, not (touching and on_both)
                )
            )
            continue
        if not touching:
            ca, cb = fa.centroid, fb.centroid
            out.append(Passage(a, b, (ca.x + cb.x) / 2, (ca.y + cb.y) / 2, z_of[a], width, True))
            continue
        shared = fa.exterior.buffer(TOUCH_TOLERANCE).intersection(
            fb.exterior.buffer(TOUCH_TOLERANCE)
        )
        if shared.is_empty:
            pa, pb = nearest_points(fa, fb)
            x, y = (pa.x + pb.x) / 2, (pa.y + pb.y) / 2
        else:
            # The middle of the shared stretch of wall, snapped onto room a's boundary.
            centre = shared.centroid
            on_a = fa.exterior.interpolate(fa.exterior.project(centre))
            x, y = on_a.x, on_a.y
        out.append(Passage(a, b, x, y, z_of[a], width, False))
    return out


def passage_between(items: list[Passage], r1: str, r2: str) -> Passage | None:
    """The first passage joining rooms r1 and r2, or None."""
    for p in items:
        if p.joins(r1, r2):
            return p
    return None
