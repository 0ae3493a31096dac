"""`seek plan`: one planning step on a site: belief per room, policy, next action."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

from server.cli.ui import err as _err

PRIORS = ("rsn", "uniform", "table")


def build_prior(kind: str, table: Path | None, perception: str | None = None) -> Any:
    """A `PriorFn` by `--prior` value: rsn (default), table, uniform, or a prior FILE.

    FILE is Contract 3's JSON lines (`mission.prior_table`); pairs it lacks fall back to
    the RSN. `--prior table --prior-table FILE` still reads the older JSON map
    (object label -> room label -> [p_room, p_visible]); `--prior table` alone is the
    generator's placement table.
    """
    from mission.prior_table import PriorTableError
    from server.priors import PRIOR_NAMES, resolve_prior

    if kind == "table" and table is not None:
        return _legacy_table(table)
    if kind == "uniform" and perception is None:
        return lambda obj, room: (0.5, 0.5)
    if kind not in PRIOR_NAMES and not Path(kind).exists():
        raise typer.BadParameter(
            f"unknown prior {kind!r}; choose one of {', '.join(PRIOR_NAMES)} or a prior file"
        )
    try:
        return resolve_prior(kind, perception, _load_rsn).fn
    except PriorTableError as exc:
        raise typer.BadParameter(str(exc)) from exc


def _load_rsn() -> Any:
    try:
        from server.cli.ui import load_rsn
    except ImportError as exc:  # the RSN package is part of the `rsn` extra
        raise typer.BadParameter(
            f"the RSN is not installed here ({exc}); use --prior uniform"
        ) from exc
    return load_rsn()


def _legacy_table(table: Path) -> Any:
    data = json.loads(Path(table).read_text())
    from mission.planners import normalize_label

    norm = {
        normalize_label(o): {normalize_label(r): v for r, v in rooms.items()}
        for o, rooms in data.items()
    }

    def prior(obj: str, room: str) -> tuple[float, float]:
        row = norm.get(normalize_label(obj), {})
        p, v = row.get(normalize_label(room), (0.0, 0.5))
        return float(p), float(v)

    return prior


def resolve_cli_target(site: Any, text: str, target_class: str | None) -> Any:
    """The target resolved for the site; exits 2 when ambiguous or the class is unknown.

    Without the text encoder (the `rsn` extra) the target is its own class."""
    from mission.vocabulary import AmbiguousTarget, TargetResolution, UnknownClass

    try:
        from server.targets import resolve_target

        return resolve_target(site, text, target_class)
    except AmbiguousTarget as exc:
        _err.print(f"error: {exc}; say which with --target-class")
        raise typer.Exit(2) from None
    except UnknownClass as exc:
        _err.print(f"error: --target-class: {exc}")
        raise typer.Exit(2) from None
    except ImportError as exc:
        _err.print(f"warning: no target resolver here ({exc}); matching {text!r} literally")
        return TargetResolution.literal(text)


def resolve_cli_room(site: Any, text: str | None) -> str | None:
    """A start room by id or name (by words: no encoder is loaded to refuse a bad one);
    exits 2 with "did you mean" when it is no room."""
    if text is None:
        return None
    from mission.vocabulary import UnknownRoom
    from server.targets import resolve_room

    try:
        return resolve_room(site, text, "start room", encoder=False)
    except UnknownRoom as exc:
        _err.print(f"error: {exc}")
        raise typer.Exit(2) from None


def plan(
    site: str = typer.Option(..., "--site", help="Site file, or 'demo' for the demo office."),
    target: str = typer.Option(..., "--target", help="Object to find, e.g. 'fire extinguisher'."),
    start_room: str | None = typer.Option(
        None, "--start-room", help="Room by id or name (default: the first room)."
    ),
    target_class: str | None = typer.Option(
        None, "--target-class", help="The class meant when --target is ambiguous."
    ),
    method: str = typer.Option(
        "seek", "--method", help="Planner: seek, seek_paper, room_coverage, random, ..."
    ),
    prior: str = typer.Option(
        "rsn",
        "--prior",
        help="Room prior: rsn, uniform, table (the generator's placement table) or FILE "
        '(JSON lines {"object", "room", "p", "p_visible"?}; missing pairs use the RSN).',
    ),
    prior_table: Path | None = typer.Option(
        None, "--prior-table", help="Older JSON map for --prior table (object -> room -> [p, q])."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
) -> None:
    """Plan once: print P(target in room) per room, the policy and the next global action."""
    import time

    from mission.belief import prior_belief
    from mission.planners import (
        PLANNERS,
        PlannerContext,
        PlannerUnavailable,
        PlanningProblem,
        SearchState,
        make_planner,
        oracle_goal,
    )
    from mission.scene_graph import SceneGraph
    from mission.site import SiteError
    from storage.files import load_site_named

    target = target.strip()
    if not target or len(target) > 200:
        _err.print("error: --target must be 1 to 200 characters")
        raise typer.Exit(2)
    try:
        s = load_site_named(site)
    except SiteError as exc:
        _err.print(f"error: site {site}: {exc}")
        raise typer.Exit(1) from None
    if method not in PLANNERS:
        _err.print(f"error: unknown method {method!r}; known: {', '.join(sorted(PLANNERS))}")
        raise typer.Exit(2)
    start_room = resolve_cli_room(s, start_room)
    resolved = resolve_cli_target(s, target, target_class)
    if not json_out:
        _err.print(f"searching for: {resolved.describe()}")
    t0 = time.perf_counter()
    graph = SceneGraph.from_site(s)
    problem = PlanningProblem.from_graph(graph, resolved.prior_class)
    dsg_ms = (time.perf_counter() - t0) * 1000
    room = start_room or problem.rooms[0]
    if room not in problem.rooms:
        _err.print(f"error: unknown start room {room!r}; rooms: {', '.join(problem.rooms)}")
        raise typer.Exit(2)
    try:
        prior_fn = build_prior(prior, prior_table)
    except typer.BadParameter as exc:
        _err.print(f"error: --prior: {exc}")
        raise typer.Exit(2) from None
    belief = prior_belief(resolved.prior_class, problem.rooms, problem.labels, prior_fn)
    sem = None
    if method == "semantic_utility":
        from server.cli.ui import load_rsn

        sem = load_rsn().semantic_distance
    goal = None
    if method == "oracle":
        objs = [(o.id, resolved.cls, o.position) for o in s.objects if resolved.is_match(o.label)]
        found = oracle_goal(graph, objs, resolved.cls, graph.anchor(room))
        goal = (found[0], found[1]) if found else None
    chat = None
    if method == "llm":
        from server.llm import LlmError, default_chat

        try:
            chat = default_chat()
        except LlmError as exc:
            _err.print(f"error: {exc}")
            raise typer.Exit(1) from None
    try:
        planner = make_planner(
            method, PlannerContext(semantic_distance=sem, oracle_goal=goal, chat=chat)
        )
    except PlannerUnavailable as exc:
        _err.print(f"error: {exc}")
        raise typer.Exit(1) from None
    try:
        result = planner.plan(problem, SearchState(room=room, belief=belief))
    except RuntimeError as exc:  # the llm planner's endpoint failing or answering nonsense
        _err.print(f"error: {method}: {exc}")
        raise typer.Exit(1) from None
    report = getattr(prior_fn, "report", None)
    out: dict[str, Any] = {
        "site": s.name,
        "target": target,
        "target_resolved": resolved.to_dict(),
        "method": method,
        "prior": prior,
        "start_room": room,
        "belief": belief.as_dict(),
        "p_visible": dict(zip(belief.rooms, belief.p_visible, strict=True)),
        "policy": (
            {r: a.to_dict() for r, a in result.policy.actions.items()} if result.policy else None
        ),
        "values": result.policy.values if result.policy else None,
        "route": result.policy.route(room) if result.policy else None,
        "next_action": result.action.to_dict(),
        "planning_ms": round(result.plan_ms, 3),
        "dsg_ms": round(dsg_ms, 3),
    }
    if callable(report):
        out["prior_table"] = report()
    if json_out:
        typer.echo(json.dumps(out, indent=2))
        return
    print_plan(out, dict(zip(problem.rooms, problem.labels, strict=True)))


def _room_words(room: str, labels: dict[str, str], with_id: bool = True) -> str:
    label = labels.get(room, room)
    return label if label == room or not with_id else f"{label} ({room})"


def action_words(
    action: dict[str, Any] | None, here: str, labels: dict[str, str], with_id: bool = True
) -> str:
    """A global action as an operator says it: "search here", "go to Reception (r-rec)"."""
    if not action:
        return "-"
    goal = str(action.get("room", here))
    if action.get("kind") == "search":
        return "search here" if goal == here else f"search {_room_words(goal, labels, with_id)}"
    return f"go to {_room_words(goal, labels, with_id)}"


def print_plan(out: dict[str, Any], labels: dict[str, str]) -> None:
    """`seek plan`'s readable output: one row per room (most likely first), then the plan."""
    from server.cli.ui import out as stdout
    from server.cli.ui import table

    belief: dict[str, float] = out["belief"]
    policy: dict[str, Any] | None = out["policy"]
    values: dict[str, float] | None = out["values"]
    start = str(out["start_room"])
    rows = []
    for r in sorted(belief, key=lambda k: (-belief[k], k)):
        rows.append(
            [
                r + (" (robot)" if r == start else ""),
                labels.get(r, r),
                f"{belief[r]:.3f}",
                action_words(policy.get(r) if policy else None, r, labels, with_id=False),
                f"{values[r]:.1f}" if values and r in values else "-",
            ]
        )
    title = (
        f"{out['method']} plan for {out['target']!r} on {out['site']}, "
        f"starting in {_room_words(start, labels)}"
    )
    columns = ["room", "label", "P(target here)", "policy from this room", "cost-to-go (m)"]
    stdout.print(table(title, columns, rows))
    nxt = action_words(out["next_action"], start, labels)
    stdout.print(f"Next action: {nxt}  (planned in {out['planning_ms']:.1f} ms)")
    route = out.get("route") or []
    if route:
        stdout.print("Planned route: " + " -> ".join(_room_words(r, labels) for r in route))
