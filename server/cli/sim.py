"""`seek sim run`: one mission of the simulated robot on a site, headless by default."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import typer
from rich.console import Console

app = typer.Typer(
    help="The pybullet simulator: run a whole mission with the simulated robot.",
    no_args_is_help=True,
)
_err = Console(stderr=True, soft_wrap=True)


@app.command("run")
def run(
    site: str = typer.Option(..., "--site", help="Site file, or 'demo' for the demo office."),
    target: str = typer.Option(..., "--target", help="Object to find, e.g. 'fire extinguisher'."),
    start_room: str | None = typer.Option(
        None,
        "--start-room",
        help="Room to start in, by id or name (default: the site's first room).",
    ),
    target_class: str | None = typer.Option(
        None,
        "--target-class",
        help="The class meant when --target is ambiguous (one of the candidates listed).",
    ),
    method: str = typer.Option(
        "seek", "--method", help="Global planner: seek, room_coverage, random, oracle, ..."
    ),
    prior: str = typer.Option(
        "rsn", "--prior", help="Room prior: rsn (the trained RSN), uniform or table."
    ),
    prior_table: Path | None = typer.Option(
        None, "--prior-table", help="JSON table for --prior table (object -> room -> [p, q])."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the camera noise (and Random)."),
    gui: bool = typer.Option(False, "--gui", help="Open the pybullet GUI (needs a display)."),
    pace: float = typer.Option(
        0.0,
        "--pace",
        min=0.0,
        help="Mission time per wall-clock second: 0 = as fast as possible, 1 = real time.",
    ),
    max_distance: float | None = typer.Option(
        None,
        "--max-distance",
        min=1.0,
        help="Distance budget in metres (default: 2.5 x the site's coverage tour).",
    ),
    trace: Path | None = typer.Option(
        None, "--trace", help="Also write the full trace (every pose, event, step) as JSON."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Run one mission headless (or with --gui) and print its result.

    The robot starts at the start room's anchor, the planner chooses global actions, the
    local controller navigates, searches actively and inspects, and the semantic camera
    decides what is seen. The target is resolved to a class first (printed: "searching
    for: defibrillator (from 'AED', 1.00)"). Exit code 0 when the target was found and
    inspected, 1 when the mission failed or ended not_found (every room searched), 2 on
    bad arguments (an ambiguous target lists its candidates).
    """
    import dataclasses

    from mission.executor import MissionParams
    from mission.planners import PLANNERS, PlannerUnavailable
    from mission.site import SiteError
    from server.cli.plan import build_prior
    from sim.robot import MotionParams
    from sim.session import SimSettings, run_sim_mission, trace_summary
    from storage.files import load_site_named

    target = target.strip()
    if not target or len(target) > 200:
        _err.print("error: --target must be 1 to 200 characters")
        raise typer.Exit(2)
    if method not in PLANNERS:
        _err.print(f"error: unknown method {method!r}; known: {', '.join(sorted(PLANNERS))}")
        raise typer.Exit(2)
    try:
        s = load_site_named(site)
    except SiteError as exc:
        _err.print(f"error: site {site}: {exc}")
        raise typer.Exit(1) from None
    if gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        _err.print("error: --gui needs a display (DISPLAY is not set); run headless without it")
        raise typer.Exit(2)
    try:
        prior_fn = build_prior(prior, prior_table)
    except Exception as exc:  # RSN checkpoint missing, unreadable table, ...
        _err.print(f"error: prior {prior!r}: {exc}")
        raise typer.Exit(1) from None
    from server.cli.plan import resolve_cli_room, resolve_cli_target

    start_room = resolve_cli_room(s, start_room)
    resolved = resolve_cli_target(s, target, target_class)
    if not json_out:
        _err.print(f"searching for: {resolved.describe()}")
    settings = SimSettings(
        motion=MotionParams(pace=pace if pace > 0 else None),
        mission=dataclasses.replace(MissionParams(), max_distance_m=max_distance),
    )
    try:
        with _progress(json_out) as on_event:
            tr = run_sim_mission(
                s,
                target,
                prior_fn,
                start_room=start_room,
                method=method,
                seed=seed,
                gui=gui,
                settings=settings,
                on_event=on_event,
                resolution=resolved,
            )
    except PlannerUnavailable as exc:
        _err.print(f"error: {exc}")
        raise typer.Exit(1) from None
    summary = trace_summary(tr)
    summary["site"] = s.name
    if trace is not None:
        trace.write_text(json.dumps(tr.to_dict(), indent=1))
    if json_out:
        typer.echo(json.dumps(summary, indent=2))
    else:
        r = tr.result
        assert r is not None
        from server.cli.ui import out

        labels = {room.id: room.label for room in s.rooms}
        spl_text = f"{r.spl:.2f}" if r.spl is not None else "n/a (the site has none)"
        rtf = r.mission_time_s / max(r.wall_time_s, 1e-9)
        steps = f"{r.steps} planning step" + ("" if r.steps == 1 else "s")
        shortest = (
            f"{r.shortest_path_length:.1f} m" if r.shortest_path_length is not None else "n/a"
        )
        prog = r.progress or {}
        out.print(
            f"{r.reason[:1].upper()}{r.reason[1:]}.\n"
            f"Rooms searched {len(prog.get('rooms_searched', []))} of "
            f"{prog.get('rooms_total', '?')} (belief left in unsearched rooms "
            f"{prog.get('mass_left', 0):.2f}); distance budget {r.max_distance_m or 0:.0f} m.\n"
            f"Walked {r.path_length:.1f} m (shortest possible {shortest}), SPL {spl_text}, "
            f"{steps}, {r.mission_time_s:.0f} s of mission time "
            f"in {r.wall_time_s:.2f} s ({rtf:.0f}x real time).\n"
            "Rooms entered: " + " -> ".join(labels.get(x, x) for x in r.rooms_visited),
            highlight=False,
        )
    raise typer.Exit(0 if tr.result is not None and tr.result.success else 1)


class _progress:
    """A rich status line with the robot's room and controller state (not with --json)."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.status = None
        self.state = "idle"
        self.ticks = 0

    def __enter__(self):  # type: ignore[no-untyped-def]
        if self.quiet:
            return None
        self.status = _err.status("starting the simulator ...")
        self.status.__enter__()

        def on_event(kind: str, payload: dict) -> None:  # type: ignore[type-arg]
            if kind == "controller":
                self.state = str(payload.get("state"))
            elif kind == "pose" and self.status is not None:
                self.ticks += 1
                if self.ticks % 20:
                    return
                self.status.update(
                    f"t={payload['t']:.1f} s  room {payload['room']}  controller {self.state}"
                )

        return on_event

    def __exit__(self, *exc: object) -> None:
        if self.status is not None:
            self.status.__exit__(None, None, None)


def bench_sim(
    site: str = typer.Option("demo", "--site", help="Site file, or 'demo' for the demo office."),
    target: str = typer.Option("fire extinguisher", "--target", help="Object to find."),
    start_rooms: str | None = typer.Option(
        None,
        "--start-rooms",
        help="Comma-separated start rooms, ids or names (default: 7 rooms of the demo office).",
    ),
    runs: int = typer.Option(3, "--runs", min=1, help="Seeded runs per start room and method."),
    methods: str = typer.Option(
        "seek,sb2g", "--methods", help="Comma-separated: seek, seek_paper (the paper's MDP), sb2g."
    ),
    prior: str = typer.Option("rsn", "--prior", help="Room prior: rsn, uniform or table."),
    prior_table: Path | None = typer.Option(
        None, "--prior-table", help="JSON table for --prior table."
    ),
    reveal_model: str = typer.Option(
        "first-entry",
        "--reveal-model",
        help="`seek`'s entry-reveal model: first-entry (default) or stationary (every entry a "
        "look; only half of the paper's MDP: for the paper's MDP use --methods seek_paper).",
    ),
    out: Path = typer.Option(
        Path("bench-sim"), "--out", help="Output folder (runs.jsonl, summary, two PNG plots)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """The paper's simulation study on pybullet: SEEK vs an SB2G-like baseline.

    Every method runs from every start room `--runs` times (seeds 0..runs-1 of the camera
    noise) with the same robot, camera and local controller; SB2G-like is geometric room
    coverage until a detection, then the same active search. Writes runs.jsonl,
    summary.json, summary.md, spl_boxplot.png and distance_over_time.png into --out.
    """
    from rich.progress import Progress

    from mission.site import SiteError
    from server.bench.sim_study import (
        DEFAULT_START_ROOMS,
        METHODS,
        StudyRun,
        run_study,
        summary_markdown,
        write_outputs,
    )
    from server.cli.plan import build_prior
    from storage.files import load_site_named

    try:
        s = load_site_named(site)
    except SiteError as exc:
        _err.print(f"error: site {site}: {exc}")
        raise typer.Exit(1) from None
    rooms = [r.strip() for r in start_rooms.split(",") if r.strip()] if start_rooms else None
    if rooms is None:
        ids = {r.id for r in s.rooms}
        rooms = [r for r in DEFAULT_START_ROOMS if r in ids] or [r.id for r in s.rooms][:7]
    from server.cli.plan import resolve_cli_room

    rooms = [str(resolve_cli_room(s, r)) for r in rooms]  # ids or names; exit 2 when unknown
    ms = [m.strip() for m in methods.split(",") if m.strip()]
    bad = [m for m in ms if m not in METHODS]
    if bad or not ms:
        _err.print(f"error: unknown method(s) {', '.join(bad)}; known: {', '.join(METHODS)}")
        raise typer.Exit(2)
    if reveal_model not in ("first-entry", "stationary"):
        _err.print(f"error: --reveal-model must be first-entry or stationary, not {reveal_model!r}")
        raise typer.Exit(2)
    try:
        prior_fn = build_prior(prior, prior_table)
    except Exception as exc:
        _err.print(f"error: prior {prior!r}: {exc}")
        raise typer.Exit(1) from None
    from mission.mdp import MdpParams

    mdp = MdpParams(reveal_model=reveal_model)  # type: ignore[arg-type]
    total = len(rooms) * len(ms) * runs
    with Progress(console=_err, transient=True) as bar:
        task = bar.add_task("missions", total=total)

        def on_run(r: StudyRun) -> None:
            bar.advance(task)

        done = run_study(
            s,
            prior_fn,
            target=target,
            start_rooms=rooms,
            seeds=list(range(runs)),
            methods=ms,
            mdp=mdp,
            on_run=on_run,
        )
    summary = write_outputs(done, out, target)
    summary["prior"] = prior
    summary["reveal_model"] = reveal_model
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if json_out:
        typer.echo(json.dumps(summary, indent=2))
    else:
        _err.print(summary_markdown(summary, target))
        _err.print(f"wrote {out}/runs.jsonl, summary.json, spl_boxplot.png, distance_over_time.png")
