"""Global actions of the SEEK planner: move to a room, or search the current room."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal


@dataclass(frozen=True)
class Move:
    """U^move: go to `room` (its anchor, or `goal_node` when the planner names a node)."""

    room: str
    goal_node: str | None = None
    kind: Literal["move"] = "move"

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": "move", "room": self.room}
        if self.goal_node is not None:
            d["goal_node"] = self.goal_node
        return d


@dataclass(frozen=True)
class Search:
    """U^search: walk the coverage tour of `room` (the robot's current room)."""

    room: str
    kind: Literal["search"] = "search"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "search", "room": self.room}


GlobalAction = Move | Search


def action_from_dict(d: dict[str, Any]) -> GlobalAction:
    """Inverse of `to_dict`; raises ValueError on an unknown kind."""
    if d.get("kind") == "move":
        return Move(str(d["room"]), d.get("goal_node"))
    if d.get("kind") == "search":
        return Search(str(d["room"]))
    raise ValueError(f"unknown action kind {d.get('kind')!r}")
