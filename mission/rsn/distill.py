"""Distilling the data set from a language model (section V.B): prompt and answer checking.

The paper queried GPT-4 five objects at a time for P(object in a room of each of the 27
room types) and P(seeing it without a careful search). `distill_messages` builds that query
(the same prompt the shipped data set answers, see data/README.md); `parse_distill_answer`
checks an answer strictly (JSON shape, every object and room type present, values in
[0, 1]) and raises `DatasetError` saying what is wrong, so the caller can retry.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from typing import Any

from mission.rsn.dataset import DatasetError, ObjectRecord, normalize_object, record_from_dict
from mission.rsn.room_types import ROOM_TYPES

BATCH_SIZE = 5

SYSTEM_PROMPT = (
    "You are an expert on buildings (offices, industrial sites and homes) and on where "
    "objects are usually kept in them. You answer with JSON only."
)

USER_TEMPLATE = """For each object below, estimate:
1. for each of these 27 room types, the probability that a room of that type in a typical
   office, industrial site or home contains at least one such object: {room_types};
   ("none" is a region with no room type);
2. "p_visible": the probability that a robot entering a room that contains the object sees
   it without a careful search (prominent, large or wall-mounted objects high; small
   objects that are often in drawers or clutter low).
Probabilities are independent per room type (they need not sum to one) and lie in [0, 1].
Answer with a JSON list, one element per object, in this form:
[{{"object": "<name as given>", "rooms": {{"<room type>": p, ...all 27...}}, "p_visible": q}}]
Objects: {objects}"""


def distill_messages(objects: Sequence[str]) -> list[dict[str, str]]:
    """The chat messages asking for one batch (normally five objects)."""
    user = USER_TEMPLATE.format(
        room_types=", ".join(ROOM_TYPES), objects="; ".join(str(o) for o in objects)
    )
    return [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": user}]


_FENCE = re.compile(r"```(?:json)?\s*(.*?)```", re.S)


def extract_json(text: str) -> Any:
    """The JSON value in a chat answer: bare, in a ``` fence, or the outermost [...] / {...}."""
    candidates = [m.group(1) for m in _FENCE.finditer(text)] + [text]
    for c in candidates:
        try:
            return json.loads(c.strip())
        except json.JSONDecodeError:
            pass
    for open_, close in (("[", "]"), ("{", "}")):
        i, j = text.find(open_), text.rfind(close)
        if 0 <= i < j:
            try:
                return json.loads(text[i : j + 1])
            except json.JSONDecodeError:
                pass
    raise DatasetError("the answer holds no JSON")


def parse_distill_answer(text: str, objects: Sequence[str]) -> list[ObjectRecord]:
    """Validated records, in the order of `objects`; `DatasetError` if anything is off."""
    data = extract_json(text)
    if isinstance(data, dict) and isinstance(data.get("objects"), list):
        data = data["objects"]
    if not isinstance(data, list):
        raise DatasetError("the answer must be a JSON list of objects")
    by_name: dict[str, ObjectRecord] = {}
    for k, item in enumerate(data):
        rec = record_from_dict(item, f"answer[{k}]")
        by_name[normalize_object(rec.name)] = rec
    missing = [o for o in objects if normalize_object(o) not in by_name]
    if missing:
        raise DatasetError(f"the answer lacks objects {missing}")
    return [
        ObjectRecord(o, by_name[normalize_object(o)].p_room, by_name[normalize_object(o)].p_visible)
        for o in objects
    ]
