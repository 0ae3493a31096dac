"""Perception models of the room-level episode simulator: what the robot sees where.

Two models, chosen per benchmark run:

- `RevealOnEntry`: entering, or passing through, a room reveals every object in it. This is
  the idealised detector of a room-level evaluation (the robot is assumed to look around
  as it crosses a room); it isolates the global planner from detector noise.
- `Geometric`: at each location node the robot passes it looks once, forward along its
  direction of travel. An object in the robot's current room (walls block the view into
  other rooms) is seen with a probability that falls linearly with distance to zero at an
  effective range that shrinks with the object's size (small objects only close up), within
  the camera's field of view. Objects within `close_range` are always seen (the robot is
  next to them). While searching (walking a room's coverage tour) the robot scans all
  around, and every object within `search_range` of a tour node is seen.
  Detections may be false positives: an object of a class confusable with the target is
  reported as the target with probability `false_positive_rate` per look.

Both are pure: values in (node position, heading, objects of the current room, a numpy
random generator), sightings out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

PerceptionName = Literal["reveal-on-entry", "geometric"]


@dataclass(frozen=True)
class GroundTruthObject:
    """A ground-truth object instance as the simulator sees it."""

    id: str
    label: str
    room: str
    position: tuple[float, float, float]
    size: tuple[float, float, float]


@dataclass(frozen=True)
class Sighting:
    """The robot believes it sees `reported_label` at object `object_id`."""

    object_id: str
    reported_label: str
    true_label: str

    @property
    def false_positive(self) -> bool:
        return self.reported_label != self.true_label


class Perception(Protocol):
    """What the robot sees at one location node."""

    name: str

    def look(
        self,
        position: np.ndarray,
        heading: np.ndarray | None,
        searching: bool,
        target: str,
        objects: Sequence[GroundTruthObject],
        rng: np.random.Generator,
    ) -> list[Sighting]:
        """Sightings from `position`; `objects` are those of the robot's current room."""
        ...


@dataclass(frozen=True)
class RevealOnEntry:
    """Entering or passing through a room reveals every object in it (no false positives)."""

    name: str = "reveal-on-entry"

    def look(
        self,
        position: np.ndarray,
        heading: np.ndarray | None,
        searching: bool,
        target: str,
        objects: Sequence[GroundTruthObject],
        rng: np.random.Generator,
    ) -> list[Sighting]:
        return [Sighting(o.id, o.label, o.label) for o in objects]


DEFAULT_CONFUSABLE: tuple[tuple[str, str], ...] = (
    ("fire extinguisher", "trash can"),
    ("fire extinguisher", "spray bottle"),
    ("coffee mug", "bowl"),
    ("coffee mug", "cup"),
    ("coffee mug", "vase"),
    ("laptop", "book"),
    ("printer", "paper shredder"),
    ("server rack", "shelf"),
    ("hard hat", "bowl"),
    ("defibrillator", "first aid kit"),
    ("first aid kit", "defibrillator"),
    ("television", "whiteboard"),
)
"""(target, look-alike) pairs a detector may confuse: the look-alike is reported as the target."""


@dataclass(frozen=True)
class GeometricParams:
    """Parameters of the geometric perception model (defaults and why).

    sensor_range=6.0 m: a YOLO-class detector on a 640 px camera resolves a 0.5 m object
        (a fire extinguisher with its sign) out to about 6 m; indoor rooms rarely exceed it.
    ref_size=0.5 m: objects at least this large (largest side) reach the full range; a
        smaller object's range scales with sqrt(size / ref_size), so a 0.1 m mug is seen
        out to ~2.7 m (it occupies about the same pixel count there).
    fov_deg=120: field of view of the forward cameras (Spot's front pair is ~120 deg).
    p_max=0.85: per-look detection probability close up for a large object in view; a
        single look misses now and then (occlusion, motion blur).
    close_range=1.2 m: the robot next to an object always sees it (nodes are 1 m apart,
        so every object has a node within this distance and the final approach is sure).
    search_range=2.5 m: while walking a coverage tour the robot turns its cameras all
        around; every object within this of a tour node is seen. Tour viewpoints cover
        every location node within `DsgParams.search_radius` (1.5 m) and objects lie within
        ~0.8 m of a node, so a search finds whatever is in the room, as the issue asks; a
        0.1 m mug is detectable out to ~2.7 m, so 2.5 m is within what the camera resolves.
    false_positive_rate=0.0: per-look probability that a look-alike of the target (see
        `confusable`) in view is reported as the target; 0 by default so that runs are
        comparable with the paper, e.g. 0.05 for a noisy detector.
    confusable: (target, look-alike) label pairs.
    """

    sensor_range: float = 6.0
    ref_size: float = 0.5
    fov_deg: float = 120.0
    p_max: float = 0.85
    close_range: float = 1.2
    search_range: float = 2.5
    false_positive_rate: float = 0.0
    confusable: tuple[tuple[str, str], ...] = DEFAULT_CONFUSABLE

    def __post_init__(self) -> None:
        for name in ("sensor_range", "ref_size", "fov_deg", "close_range", "search_range"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        for name in ("p_max", "false_positive_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {v!r}")


def effective_range(params: GeometricParams, size: Sequence[float]) -> float:
    """How far an object of this size can be detected at all."""
    s = max(float(max(size)), 1e-3)
    return params.sensor_range * min(1.0, math.sqrt(s / params.ref_size))


def detection_probability(
    params: GeometricParams, distance: float, size: Sequence[float], in_view: bool
) -> float:
    """Per-look probability of seeing an object `distance` away (same room)."""
    if distance <= params.close_range:
        return 1.0
    if not in_view:
        return 0.0
    r = effective_range(params, size)
    if distance >= r:
        return 0.0
    return params.p_max * (1.0 - distance / r)


@dataclass(frozen=True)
class Geometric:
    """Distance, size, field of view and walls decide what is seen (see module docstring)."""

    params: GeometricParams = GeometricParams()
    name: str = "geometric"

    def look(
        self,
        position: np.ndarray,
        heading: np.ndarray | None,
        searching: bool,
        target: str,
        objects: Sequence[GroundTruthObject],
        rng: np.random.Generator,
    ) -> list[Sighting]:
        p = self.params
        half_fov = math.radians(p.fov_deg) / 2
        look_alikes = {b for a, b in p.confusable if a == target}
        out: list[Sighting] = []
        for o in objects:
            d_vec = np.asarray(o.position[:2], dtype=float) - position[:2]
            dist = float(math.hypot(d_vec[0], d_vec[1]))
            if searching and dist <= p.search_range:
                seen = True
            else:
                in_view = True
                if heading is not None and not searching and dist > 1e-9:
                    hn = float(math.hypot(heading[0], heading[1]))
                    if hn > 1e-9:
                        cos = float(d_vec[0] * heading[0] + d_vec[1] * heading[1]) / (dist * hn)
                        in_view = math.acos(max(-1.0, min(1.0, cos))) <= half_fov
                pr = detection_probability(p, dist, o.size, in_view or searching)
                seen = pr >= 1.0 or (pr > 0.0 and rng.random() < pr)
            if not seen:
                continue
            if (
                o.label in look_alikes
                and p.false_positive_rate > 0
                and rng.random() < p.false_positive_rate
            ):
                out.append(Sighting(o.id, target, o.label))
            else:
                out.append(Sighting(o.id, o.label, o.label))
        return out


def make_perception(
    name: PerceptionName | str, params: GeometricParams | None = None
) -> RevealOnEntry | Geometric:
    """A perception model by its benchmark name."""
    if name == "reveal-on-entry":
        return RevealOnEntry()
    if name == "geometric":
        return Geometric(params or GeometricParams())
    raise ValueError(f"unknown perception model {name!r}; known: reveal-on-entry, geometric")
