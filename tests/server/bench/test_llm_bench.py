"""The `llm` planner inside `seek bench run`, against a real local chat-completions server."""

from __future__ import annotations

import re
from typing import Any

import pytest

from mission.site import site_from_dict
from server.bench.runner import BenchConfig, Episode, run_bench
from tests.llm_fake import FakeChatServer
from tests.support import three_room_dict


def _coverage_answer(body: dict[str, Any]) -> str:
    """Search every room the prompt lists, in the order given (a simple, valid plan)."""
    prompt = body["messages"][-1]["content"]
    rooms = re.findall(r"Region id:\s*([\w-]+)", prompt)
    steps = "; ".join(f"go {r}; search {r}" for r in rooms)
    return f"Cover every room.\nACTIONS: {steps}"


@pytest.fixture
def site() -> dict:
    return {"three": (None, site_from_dict(three_room_dict()))}


def test_llm_runs_in_the_bench_against_an_endpoint(site, monkeypatch: pytest.MonkeyPatch) -> None:
    eps = [("three", Episode("e1", "three", "r-office", "fire extinguisher"))]
    cfg = BenchConfig(methods=("llm", "seek"), prior="uniform", workers=1)
    with FakeChatServer(_coverage_answer) as srv:
        monkeypatch.setenv("SEEK_LLM_URL", srv.url)
        monkeypatch.setenv("SEEK_LLM_MODEL", "gpt-fake")
        res = run_bench(site, eps, cfg, lambda o, r: (0.5, 0.5))
        assert srv.requests, "the planner never asked the endpoint"
    rows = {r["method"]: r for r in res.rows}
    assert rows["llm"]["success"] is True
    assert rows["llm"]["rooms_visited"][0] == "r-office"
    assert res.summary["methods"]["llm"]["runs"] == 1


def test_llm_without_endpoint_is_reported_not_replaced(site, monkeypatch) -> None:
    monkeypatch.delenv("SEEK_LLM_URL", raising=False)
    eps = [("three", Episode("e1", "three", "r-office", "fire extinguisher"))]
    res = run_bench(
        site,
        eps,
        BenchConfig(methods=("llm",), prior="uniform", workers=1),
        lambda o, r: (0.5, 0.5),
    )
    assert not res.rows
    assert [p.message for p in res.problems] == [
        "llm: llm needs an OpenAI-compatible chat endpoint (set SEEK_LLM_URL and SEEK_LLM_MODEL)"
    ]
