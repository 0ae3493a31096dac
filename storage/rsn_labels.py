"""The shipped room-label sets (`mission/rsn/data/room_labels/*.jsonl`) read from disk.

`load_room_labels("validation")` / `load_room_labels("test")` parse a split with
`mission.rsn.labels.parse_room_labels`; `room_label_table(encoder)` chooses the plan label
mapper on validation and scores it on test (`mission.rsn.labels.room_label_report`), what
`seek rsn eval` prints as its room-label table.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Literal

from mission.rsn.encoder import TextEncoder
from mission.rsn.labels import RoomLabel, RoomLabelReport, parse_room_labels, room_label_report

LabelSplit = Literal["validation", "test"]


def room_labels_dir() -> Path:
    return Path(str(resources.files("mission.rsn") / "data" / "room_labels"))


def load_room_labels(split: LabelSplit) -> list[RoomLabel]:
    """One split of the shipped room labels; `LabelSetError` names a bad line."""
    if split not in ("validation", "test"):
        raise ValueError(f"split must be 'validation' or 'test', got {split!r}")
    path = room_labels_dir() / f"{split}.jsonl"
    return parse_room_labels(path.read_text(encoding="utf-8"), path.name)


def room_label_table(encoder: TextEncoder) -> RoomLabelReport:
    """Mapper chosen on the validation labels, scored once on the test labels."""
    return room_label_report(encoder, load_room_labels("validation"), load_room_labels("test"))
