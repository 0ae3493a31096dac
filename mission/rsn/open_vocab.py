"""Open-vocabulary RSN (section V.B, last paragraph): ask a language model instead of the MLP.

Same answers as `RelationalSemanticNetwork.predict` (an `RsnPrediction`, source "llm"),
for any object and any room labels, when an LLM endpoint is reachable. The chat function
is injected (`server.llm.ChatClient` in production, a local fake server in tests), so
this module stays pure. Answers are validated (every label present, values in [0, 1]);
a bad answer is retried, then reported with `OpenVocabularyError`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from typing import Any

from mission.rsn.dataset import DatasetError
from mission.rsn.distill import extract_json
from mission.rsn.network import RsnPrediction, check_text

Chat = Callable[[list[dict[str, str]]], str]

SYSTEM = (
    "You are an expert on buildings and on where objects are usually kept in them. "
    "You answer with JSON only."
)
TEMPLATE = """A robot searches a building for: {object}.
The building's rooms are labelled (free text from the floor plan): {labels}.
For each label, give the probability that a room with that label contains at least one
{object} (independent per room, in [0, 1]), and "p_visible": the probability that the
robot sees the object on entering such a room without a careful search.
Answer exactly: {{"rooms": {{"<label as given>": p, ...}}, "p_visible": q}}"""


class OpenVocabularyError(RuntimeError):
    """The LLM did not give a valid answer after the retries."""


def _prob(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= float(v) <= 1.0:
        raise DatasetError(f"{where}: expected a probability in [0, 1], got {v!r}")
    return float(v)


def parse_answer(text: str, labels: Sequence[str]) -> tuple[dict[str, float], float]:
    data = extract_json(text)
    if not isinstance(data, dict) or not isinstance(data.get("rooms"), dict):
        raise DatasetError('expected {"rooms": {...}, "p_visible": q}')
    rooms = data["rooms"]
    missing = [lbl for lbl in labels if lbl not in rooms]
    if missing:
        raise DatasetError(f"labels missing from the answer: {missing}")
    out = {lbl: _prob(rooms[lbl], f"rooms[{lbl!r}]") for lbl in labels}
    return out, _prob(data.get("p_visible"), "p_visible")


class OpenVocabularyRsn:
    """`RoomPredictor` backed by a chat model; answers cached per (object, label)."""

    def __init__(self, chat: Chat, retries: int = 2) -> None:
        self.chat = chat
        self.retries = retries
        self._p: dict[tuple[str, str], float] = {}
        self._v: dict[str, float] = {}

    def _ask(self, obj: str, labels: Sequence[str]) -> None:
        messages = [
            {"role": "system", "content": SYSTEM},
            {
                "role": "user",
                "content": TEMPLATE.format(object=obj, labels=json.dumps(list(labels))),
            },
        ]
        last = ""
        for _ in range(self.retries + 1):
            answer = self.chat(messages)
            try:
                rooms, p_visible = parse_answer(answer, labels)
            except DatasetError as exc:
                last = str(exc)
                messages = [
                    *messages,
                    {"role": "assistant", "content": answer},
                    {"role": "user", "content": f"That answer was invalid ({last}). Answer again."},
                ]
                continue
            for lbl, p in rooms.items():
                self._p[(obj, lbl)] = p
            self._v[obj] = p_visible
            return
        raise OpenVocabularyError(f"no valid LLM answer for {obj!r}: {last}")

    def predict(
        self,
        object_label: str,
        room_labels: Sequence[str],
        building_type: str | None = None,
    ) -> RsnPrediction:
        """`building_type` is not sent to the LLM yet (the prompt names room labels only)."""
        obj = check_text(object_label)
        labels = [check_text(lbl, "room label") for lbl in room_labels]
        todo = list(dict.fromkeys(lbl for lbl in labels if (obj, lbl) not in self._p))
        if todo or obj not in self._v:
            self._ask(obj, todo or labels)
        return RsnPrediction(
            object=obj,
            rooms={raw: self._p[(obj, lbl)] for raw, lbl in zip(room_labels, labels, strict=True)},
            p_visible=self._v[obj],
            out_of_vocabulary=False,
            source="llm",
        )

    def prior_fn(self, object_label: str, room_label: str) -> tuple[float, float]:
        pred = self.predict(object_label, [room_label])
        return pred.rooms[room_label], pred.p_visible
