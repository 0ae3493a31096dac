"""Open-vocabulary RSN against a real local chat-completions server."""

from __future__ import annotations

import json
from typing import Any

import pytest

from mission.rsn.open_vocab import OpenVocabularyError, OpenVocabularyRsn
from server.llm import ChatClient, LlmConfig
from tests.llm_fake import FakeChatServer


def _labels_in(body: dict[str, Any]) -> list[str]:
    user = body["messages"][1]["content"]
    start = user.index("(free text from the floor plan): ") + len(
        "(free text from the floor plan): "
    )
    return json.loads(user[start : user.index("\n", start)].rstrip("."))


def test_answers_become_predictions() -> None:
    def reply(body: dict[str, Any]) -> str:
        labels = _labels_in(body)
        return json.dumps(
            {
                "rooms": {lbl: 0.9 if "kitchen" in lbl.lower() else 0.1 for lbl in labels},
                "p_visible": 0.3,
            }
        )

    with FakeChatServer(reply) as srv:
        rsn = OpenVocabularyRsn(ChatClient(LlmConfig(srv.url, "fake", retries=0)))
        pred = rsn.predict("coffee mug", ["Kitchenette 3.12", "Corridor 2.01"])
        assert pred.rooms == {"Kitchenette 3.12": 0.9, "Corridor 2.01": 0.1}
        assert pred.p_visible == 0.3 and pred.source == "llm"
        assert rsn.prior_fn("coffee mug", "Corridor 2.01") == (0.1, 0.3)
        assert len(srv.requests) == 1  # cached


def test_bad_answer_is_retried_then_reported() -> None:
    answers = iter(["not json", json.dumps({"rooms": {"lab": 0.5}, "p_visible": 0.2})])
    with FakeChatServer(lambda body: next(answers)) as srv:
        rsn = OpenVocabularyRsn(ChatClient(LlmConfig(srv.url, "fake", retries=0)), retries=1)
        assert rsn.predict("hard hat", ["lab"]).rooms == {"lab": 0.5}
        assert "invalid" in srv.requests[1]["messages"][-1]["content"]
    with FakeChatServer(lambda body: json.dumps({"rooms": {"lab": 7}, "p_visible": 0.2})) as srv:
        rsn = OpenVocabularyRsn(ChatClient(LlmConfig(srv.url, "fake", retries=0)), retries=1)
        with pytest.raises(OpenVocabularyError, match=r"probability in \[0, 1\]"):
            rsn.predict("hard hat", ["lab"])
        assert len(srv.requests) == 2
