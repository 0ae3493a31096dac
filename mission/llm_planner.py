"""The paper's GPT-4 planner baseline (section VI-A, Appendix A prompt), as planner `llm`.

A chat model is given the Appendix A context (target, rooms with category and centre, the
distance matrix, the robot's room, past actions and observations), asked to reason (chain
of thought) and to end with the action sequence. The planner follows that sequence and
asks again when it runs out or stops making sense (a room already searched, an unknown id).

The chat function is injected (`server.llm.ChatClient`): no endpoint, no planner; the
factory raises `PlannerUnavailable` instead of substituting anything.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from mission.actions import GlobalAction, Move, Search
from mission.planners import Plan, PlannerUnavailable, PlanningProblem, SearchState

Chat = Callable[[list[dict[str, str]]], str]

# Appendix A, word for word; OUTPUT adds the machine-readable last line.
CONTEXT = "\n".join(
    (
        "Context",
        "We want to guide a robot to search and inspect a target object in a house.",
        "We have some prior information from the floor plan of the list of room names "
        "and the centroid position of the room.",
        "We also have a distance matrix of the robot path length to move between the rooms.",
        "We also have the history of action, what room the robot has visited or searched "
        "carefully, and the history of the observation, what the robot sees after "
        "searching carefully.",
        "The action that we can give to the robot is:",
        "1. Go to a room",
        "2. Search a room locally",
        "If the robot sees the target object, the robot can autonomously navigate to and "
        "inspect the target object.",
        "Can you guide the robot to search and navigate to the target object efficiently "
        "by giving a robot a policy?",
    )
)

OUTPUT = "\n".join(
    (
        "Output",
        "Please explain your reason to guide the robot that way and finally provide the "
        "sequence action for the robot until it finds the target object.",
        "End your answer with one line of the form",
        "ACTIONS: go <room id>; search <room id>; go <room id>; ...",
        'using the region ids above ("search" searches the room the robot is in).',
    )
)


class LlmPlanError(RuntimeError):
    """The model's answer held no usable action after the retries."""


def build_prompt(
    problem: PlanningProblem,
    state: SearchState,
    history: Sequence[str] = (),
    centers: Mapping[str, Sequence[float]] | None = None,
) -> str:
    """The Appendix A prompt filled in for this problem and state."""
    lines = [CONTEXT, "", "Input", "Following is the information that we have"]
    lines.append(f"1. Target object: {problem.target}")
    lines.append("2. List of rooms:")
    for r, label in zip(problem.rooms, problem.labels, strict=True):
        c = centers.get(r) if centers else None
        where = "[" + " ".join(f"{v:.1f}" for v in c) + " ]" if c is not None else "unknown"
        lines.append(f"Region id:{r}, category:{label}, center:{where}")
    lines.append("3. Distance matrix following the id of the room")
    lines.append("    " + " ".join(problem.rooms))
    for i, r in enumerate(problem.rooms):
        row = " ".join(
            f"{float(problem.costs.travel[i, j]):.1f}" for j in range(len(problem.rooms))
        )
        lines.append(f"{r}: {row}")
    lines.append(f"4. Current robot location: {state.room}")
    lines.append(f"5. Past action: {'; '.join(history) if history else 'none'}")
    searched = sorted(state.searched)
    obs = (
        "; ".join(f"searched {r} carefully: {problem.target} not seen" for r in searched)
        if searched
        else "none"
    )
    visited = sorted(set(state.visited) - set(searched))
    if visited:
        obs += "; " + "; ".join(f"entered {r}: {problem.target} not seen" for r in visited)
    lines.append(f"6. Past observation: {obs}")
    lines.extend(["", OUTPUT])
    return "\n".join(lines)


_ACTION = re.compile(
    r"\b(go(?:\s+to)?|move(?:\s+to)?|visit|search)\s+(?:room\s+)?([\w.:\-]+)", re.I
)


def parse_actions(text: str, rooms: Sequence[str]) -> list[tuple[str, str]]:
    """(kind, room) pairs from the answer's ACTIONS line (or, failing that, the whole text)."""
    known = {r.lower(): r for r in rooms}
    marker = text.rfind("ACTIONS:")
    body = text[marker + len("ACTIONS:") :] if marker >= 0 else text
    out: list[tuple[str, str]] = []
    for verb, room in _ACTION.findall(body):
        r = known.get(room.strip(".,;:").lower())
        if r is not None:
            out.append(("search" if verb.lower() == "search" else "go", r))
    return out


@dataclass
class LlmPlanner:
    """Follows the chat model's action sequence, asking again when it is used up."""

    chat: Chat
    centers: Mapping[str, Sequence[float]] | None = None
    retries: int = 2
    name: str = "llm"
    _queue: list[tuple[str, str]] = field(default_factory=list)
    _history: list[str] = field(default_factory=list)
    calls: int = 0

    def _next_from_queue(self, state: SearchState) -> GlobalAction | None:
        while self._queue:
            kind, room = self._queue.pop(0)
            if kind == "search":
                if room in state.searched:
                    continue
                if room != state.room:
                    self._queue.insert(0, ("search", room))
                    return Move(room)
                return Search(room)
            if room == state.room:
                continue
            return Move(room)
        return None

    def plan(self, problem: PlanningProblem, state: SearchState) -> Plan:
        t0 = time.perf_counter()
        action = self._next_from_queue(state)
        if action is None:
            prompt = build_prompt(problem, state, self._history, self.centers)
            messages = [{"role": "user", "content": prompt}]
            for _ in range(self.retries + 1):
                self.calls += 1
                answer = self.chat(messages)
                self._queue = parse_actions(answer, problem.rooms)
                action = self._next_from_queue(state)
                if action is not None:
                    break
                messages = [
                    *messages,
                    {"role": "assistant", "content": answer},
                    {
                        "role": "user",
                        "content": "Your answer had no usable action for the robot's state. "
                        "End with a line 'ACTIONS: ...' using the region ids.",
                    },
                ]
            if action is None:
                raise LlmPlanError(
                    f"the model gave no usable action after {self.retries + 1} tries"
                )
        self._history.append(
            f"search {action.room}" if isinstance(action, Search) else f"go to {action.room}"
        )
        return Plan(action, None, (time.perf_counter() - t0) * 1000.0)


def make_llm_planner(
    chat: Chat | None, centers: Mapping[str, Sequence[float]] | None = None
) -> LlmPlanner:
    if chat is None:
        raise PlannerUnavailable(
            "llm needs an OpenAI-compatible chat endpoint (set SEEK_LLM_URL and SEEK_LLM_MODEL)"
        )
    return LlmPlanner(chat, centers)
