"""The paper's GPT-4 planner baseline (`llm`), driven through a real local chat server."""

from __future__ import annotations

from typing import Any

import pytest

from mission.actions import Move, Search
from mission.belief import prior_belief
from mission.llm_planner import LlmPlanError, build_prompt, parse_actions
from mission.planners import (
    PLANNERS,
    PlannerContext,
    PlannerUnavailable,
    PlanningProblem,
    SearchState,
    advance_state,
    make_planner,
)
from mission.scene_graph import SceneGraph
from mission.site import site_from_dict
from server.llm import ChatClient, LlmConfig
from tests.llm_fake import FakeChatServer
from tests.support import three_room_dict


@pytest.fixture(scope="module")
def problem() -> PlanningProblem:
    g = SceneGraph.from_site(site_from_dict(three_room_dict()))
    return PlanningProblem.from_graph(g, "coffee mug")


def _state(problem: PlanningProblem) -> SearchState:
    b = prior_belief("coffee mug", problem.rooms, problem.labels, lambda o, r: (0.5, 0.2))
    return SearchState(room="r-kitchen", belief=b)


def test_prompt_is_appendix_a(problem: PlanningProblem) -> None:
    text = build_prompt(problem, _state(problem), ["search r-kitchen"])
    assert "We want to guide a robot to search and inspect a target object in a house." in text
    assert "1. Target object: coffee mug" in text
    assert "Region id:r-hall, category:Corridor 2.01, center:unknown" in text
    assert "3. Distance matrix following the id of the room" in text
    assert "4. Current robot location: r-kitchen" in text
    assert "5. Past action: search r-kitchen" in text
    assert text.rstrip().endswith('("search" searches the room the robot is in).')


def test_parse_actions(problem: PlanningProblem) -> None:
    text = "Mugs are in offices.\nACTIONS: go r-office; search r-office; go to r-hall."
    assert parse_actions(text, problem.rooms) == [
        ("go", "r-office"),
        ("search", "r-office"),
        ("go", "r-hall"),
    ]
    assert parse_actions("ACTIONS: go nowhere", problem.rooms) == []


def test_registered_and_unavailable_without_endpoint() -> None:
    assert "llm" in PLANNERS
    with pytest.raises(PlannerUnavailable, match="SEEK_LLM_URL"):
        make_planner("llm", PlannerContext())


def test_follows_the_model_over_http(problem: PlanningProblem) -> None:
    answers = iter(
        [
            "Mugs are in offices.\nACTIONS: search r-kitchen; go r-office; search r-office",
            "Only the hall is left.\nACTIONS: go r-hall; search r-hall",
        ]
    )

    def reply(body: dict[str, Any]) -> str:
        return next(answers)

    with FakeChatServer(reply) as srv:
        chat = ChatClient(LlmConfig(srv.url, "gpt-fake", retries=0))
        planner = make_planner("llm", PlannerContext(chat=chat))
        s = _state(problem)
        a1 = planner.plan(problem, s).action
        assert a1 == Search("r-kitchen")
        s = advance_state(s, a1, ["r-kitchen"], 0.9)
        a2 = planner.plan(problem, s).action
        assert a2 == Move("r-office")
        s = advance_state(s, a2, ["r-hall", "r-office"], 0.9)
        assert planner.plan(problem, s).action == Search("r-office")
        assert len(srv.requests) == 1  # one answer, three actions
        assert srv.requests[0]["model"] == "gpt-fake"
        assert "Target object: coffee mug" in srv.requests[0]["messages"][0]["content"]
        s = advance_state(s, Search("r-office"), [], 0.9)
        # the sequence is used up: ask again, with the history in the prompt
        assert planner.plan(problem, s).action == Move("r-hall")
        assert len(srv.requests) == 2
        assert "searched r-office carefully" in srv.requests[1]["messages"][0]["content"]


def test_unusable_answers_raise(problem: PlanningProblem) -> None:
    with FakeChatServer(lambda body: "I cannot help with that.") as srv:
        chat = ChatClient(LlmConfig(srv.url, "m", retries=0))
        planner = make_planner("llm", PlannerContext(chat=chat))
        with pytest.raises(LlmPlanError, match="no usable action"):
            planner.plan(problem, _state(problem))
        assert len(srv.requests) == 3
