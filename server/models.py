"""Request and response bodies of the REST API (pydantic), as published in the OpenAPI.

Requests forbid unknown fields and bound every string and list, so a malformed or absurd
request is a 422 that names the field, never a 500 or a half-written row.
"""

from __future__ import annotations

import math
import unicodedata
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

MAX_TARGET_CHARS = 64
MAX_TARGET_WORDS = 6
MAX_ROOMS_PER_QUERY = 200
MAX_LABEL_CHARS = 120

MissionStatus = Literal[
    "queued", "running", "succeeded", "not_found", "failed", "cancelled", "interrupted"
]


def check_target(value: str) -> str:
    """Normalise an object label; refuse empty, over-long, control-character or non-word text.

    "Absurd" means: no letter at all, more than `MAX_TARGET_WORDS` words or
    `MAX_TARGET_CHARS` characters, or characters outside letters, digits, spaces and `-'/.`.
    """
    text = " ".join(value.split())
    if not text:
        raise ValueError("target is empty")
    if len(text) > MAX_TARGET_CHARS:
        raise ValueError(f"target is {len(text)} characters, the limit is {MAX_TARGET_CHARS}")
    if len(text.split(" ")) > MAX_TARGET_WORDS:
        raise ValueError(f"target has more than {MAX_TARGET_WORDS} words")
    if not any(ch.isalpha() for ch in text):
        raise ValueError(
            "target must contain a letter (an object name such as 'fire extinguisher')"
        )
    for ch in text:
        if not (ch.isalnum() or ch in " -'/.") or unicodedata.category(ch).startswith("C"):
            raise ValueError(f"target contains the character {ch!r}, not allowed in an object name")
    return text.lower()


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Pose2DIn(_Request):
    x: float = Field(ge=-1e5, le=1e5, allow_inf_nan=False)
    y: float = Field(ge=-1e5, le=1e5, allow_inf_nan=False)
    yaw: float = Field(default=0.0, ge=-2 * math.pi, le=2 * math.pi, allow_inf_nan=False)


class StartRoom(_Request):
    room: str = Field(
        min_length=1,
        max_length=200,
        description="Room of the site: its id, or its name (case-insensitive, resolved like "
        "targets; an unknown or ambiguous name is a 422 with 'did you mean').",
    )


class StartPose(_Request):
    pose: Pose2DIn = Field(description="Start pose in the site frame (metres, radians).")


MAX_PRIOR_ROWS = 20_000


class PriorRow(_Request):
    """One row of an uploaded prior table (ARCHITECTURE.md, Contract 3)."""

    object: str = Field(min_length=1, max_length=MAX_LABEL_CHARS)
    room: str = Field(min_length=1, max_length=MAX_LABEL_CHARS, description="Room label.")
    p: float = Field(ge=0.0, le=1.0, allow_inf_nan=False)
    p_visible: float = Field(default=1.0, ge=0.0, le=1.0, allow_inf_nan=False)


MissionMethod = Literal["seek", "seek_paper", "room_coverage", "random", "semantic_utility"]


class MissionCreate(_Request):
    site_id: int = Field(ge=1, le=2**31 - 1, description="Id of a stored site.")
    target: str = Field(
        min_length=1,
        max_length=256,
        description="Object to find, e.g. 'fire extinguisher'.",
        examples=["fire extinguisher"],
    )
    start: StartRoom | StartPose | None = Field(
        default=None, description="Start room or pose; default the site's first room."
    )
    robot: Literal["sim"] = Field(default="sim", description="Robot to use (only 'sim' here).")
    method: MissionMethod = Field(
        default="seek",
        description="Global planner: seek (the project's default), seek_paper (the paper's "
        "MDP exactly), or a paper baseline.",
    )
    prior: Literal["rsn", "uniform", "table"] | list[PriorRow] = Field(
        default="rsn",
        max_length=MAX_PRIOR_ROWS,
        description="Room prior: rsn (default), uniform, table (the generator's placement "
        "table), or an uploaded table of {object, room, p, p_visible} rows; pairs the table "
        "lacks fall back to the RSN.",
    )
    seed: int = Field(default=0, ge=0, le=2**31 - 1, description="Seed of the simulation.")
    target_class: str | None = Field(
        default=None,
        min_length=1,
        max_length=MAX_LABEL_CHARS,
        description="The class meant when `target` is ambiguous (one of the candidates of "
        "the 422 answer), e.g. 'first aid kit' for 'kit'.",
    )

    @field_validator("prior")
    @classmethod
    def _prior(cls, v: Any) -> Any:
        if isinstance(v, list):
            if not v:
                raise ValueError("an uploaded prior table needs at least one row")
            seen: set[tuple[str, str]] = set()
            from mission.prior_table import normalize_key

            for i, row in enumerate(v):
                key = (normalize_key(row.object), normalize_key(row.room))
                if key in seen:
                    raise ValueError(f"row {i}: duplicate pair ({row.object!r}, {row.room!r})")
                seen.add(key)
        return v

    @field_validator("target")
    @classmethod
    def _target(cls, v: str) -> str:
        return check_target(v)


class MissionOut(BaseModel):
    id: str
    site_id: int
    target: str
    status: MissionStatus
    robot: str = "sim"
    method: str = "seek"
    prior: str = "rsn"
    start: dict[str, Any] | None = None
    reason: str | None = None
    created_at: float | None = None
    started_at: float | None = None
    finished_at: float | None = None
    current_action: dict[str, Any] | None = Field(
        default=None, description="The controller's current action while running."
    )
    target_resolved: dict[str, Any] | None = Field(
        default=None,
        description="What `target` resolved to: {class, matches (the detector labels that "
        "count as the target), confidence, known (false: no label of this site's detector "
        "is of the class; the mission still runs), prior_class, method, candidates}.",
    )
    result: dict[str, Any] | None = None


class SiteSummary(BaseModel):
    id: int
    name: str
    revision: int | None = None
    rooms: int
    connections: int
    objects: int


class SiteOut(SiteSummary):
    site: dict[str, Any] = Field(description="The seek.site/v1 document.")
    warnings: list[str] = Field(default_factory=list)


class BeliefOut(BaseModel):
    site_id: int
    target: str
    rooms: dict[str, float] = Field(description="P(target in room) by room id.")
    p_visible: dict[str, float] = Field(description="P(seen on entry | in room) by room id.")
    labels: dict[str, str] = Field(description="Room label by room id.")
    source: str = Field(description="Where the probabilities come from (prior, posterior).")
    target_resolved: dict[str, Any] | None = Field(
        default=None, description="What `target` resolved to (as in a mission)."
    )


class RsnPredictIn(_Request):
    object: str = Field(min_length=1, max_length=256, examples=["fire extinguisher"])
    rooms: list[str] = Field(min_length=1, max_length=MAX_ROOMS_PER_QUERY)
    building_type: str | None = Field(
        default=None,
        min_length=1,
        max_length=200,
        description="home, office, industrial, hospital, school, retail or free text; "
        "absent = unknown (the stated mix of building types)",
    )

    @field_validator("object")
    @classmethod
    def _object(cls, v: str) -> str:
        return check_target(v)

    @field_validator("rooms")
    @classmethod
    def _rooms(cls, v: list[str]) -> list[str]:
        for k, label in enumerate(v):
            if not label.strip():
                raise ValueError(f"rooms[{k}] is empty")
            if len(label) > MAX_LABEL_CHARS:
                raise ValueError(f"rooms[{k}] is longer than {MAX_LABEL_CHARS} characters")
        return v


class RsnPredictOut(BaseModel):
    object: str
    rooms: dict[str, float]
    p_visible: float | None = None


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    database: str
    missions_executing: int


class ErrorOut(BaseModel):
    detail: Any


class EventOut(BaseModel):
    type: str
    mission_id: str
    seq: int
    t: float
    payload: dict[str, Any]

    @model_validator(mode="after")
    def _seq(self) -> EventOut:
        if self.seq < 0:
            raise ValueError("seq must be >= 0")
        return self


class SiteImportReport(BaseModel):
    """What an import found in the uploaded model (`POST /api/sites/import`)."""

    schema_: str = Field(alias="schema", description="IFC schema of the model.")
    length_unit: str
    storeys: int
    spaces: int
    doors: int
    door_connections: int = Field(description="Doors joining two imported rooms.")
    openings: int
    vertical_connections: int = Field(description="Stairs and elevators joining floors.")
    unreached: list[str] = Field(description="Spaces no door, opening or stair reaches.")
    joined_by_boundary: list[str] = Field(description="Unreached spaces joined by a boundary.")
    left_out: list[str] = Field(description="Unreached spaces left out of the site.")
    objects: int
    building_type: str | None
    building_type_source: str = Field(description="model, option (the query) or unknown.")
    shift: list[float] = Field(
        default_factory=lambda: [0.0, 0.0],
        description="Metres added to x and y (recenter); model coordinates = site - shift.",
    )

    model_config = ConfigDict(populate_by_name=True)


class SiteImportOut(SiteOut):
    report: SiteImportReport | None = Field(
        default=None, description="What an IFC import found (none for Spark-DSG)."
    )
