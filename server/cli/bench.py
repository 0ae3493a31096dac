"""`seek bench ...`: planner SPL on buildings (Table I layout), generated buildings, perf."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import typer
from rich.console import Console

from server.cli.memory import bench_memory as memory_command
from server.cli.paper import bench_paper as paper_command
from server.cli.perf import perf as perf_command
from server.cli.placement import bench_placement as placement_command
from server.cli.sim import bench_sim as sim_command

app = typer.Typer(
    help="Benchmarks: SPL of the global planners, buildings to run them on, perf.",
    no_args_is_help=True,
)
app.command("perf")(perf_command)
app.command("memory")(memory_command)
app.command("sim")(sim_command)
app.command("placement")(placement_command)
app.command("paper")(paper_command)


@app.command(
    "api",
    context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
    add_help_option=False,
)
def api(ctx: typer.Context) -> None:
    """Latency of POST/GET /api/missions under N clients, or N sustained missions.

    Starts `seek serve` on a free port with a fresh SQLite file (or --db URL) and drives it
    over real HTTP. Options: --clients 50 --requests 20 --pace 1 --max-missions 8 --db URL
    --site FILE|demo --sustained N --json (see `seek bench api --help`).
    """
    from server.bench.api import main

    raise typer.Exit(main(list(ctx.args)))


@app.command(
    "cancel",
    context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
    add_help_option=False,
)
def cancel(ctx: typer.Context) -> None:
    """Cancel latency while missions start on a large site (issue 16: within 1 s).

    Starts `seek serve` (one worker, fresh SQLite or --db URL) with generated-office-500,
    cancels --trials missions at delays spread over --span times the start phase, and
    reports the time from each cancel request to a GET showing the final status. Options:
    --site generated-office-N --trials 10 --span 1 --db URL --pace 1 --out FILE; --report
    RESULT.json ... [--doc docs/server.md] makes the docs table (see `seek bench cancel
    --help`).
    """
    from server.bench.cancel import main

    raise typer.Exit(main(list(ctx.args)))


@app.command(
    "console",
    context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
    add_help_option=False,
)
def console_latency(ctx: typer.Context) -> None:
    """Console latency in headless Chromium: pose -> robot drawn in the page, first frame.

    Starts `seek serve --workers 1` (fresh SQLite, demo office), the console and Chromium;
    one mission per viewport. Options: --viewport 1024x700 (repeatable) --pace 2 --db URL
    --out artifacts/console/latency.json --doc docs/console.md --json
    (see `seek bench console --help`).
    """
    from server.bench.console_latency import main

    raise typer.Exit(main(list(ctx.args)))


@app.command(
    "shutdown",
    context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
    add_help_option=False,
)
def shutdown(ctx: typer.Context) -> None:
    """SIGTERM to `seek serve` with N queued missions: time to exit, all `interrupted`.

    Starts `seek serve` (one worker, one mission at a time) on a fresh SQLite file (or
    --db URL), queues --missions 1000 over HTTP, sends SIGTERM, times the exit and checks
    the database. Options: --missions N --db URL --shutdown-seconds S --json --out FILE;
    --report RESULT.json ... [--doc docs/server.md] (see `seek bench shutdown --help`).
    """
    from server.bench.shutdown import main

    raise typer.Exit(main(list(ctx.args)))


_err = Console(stderr=True, soft_wrap=True)


@app.command("ifc")
def ifc(
    spaces: int = typer.Option(100, "--spaces", help="Spaces (rooms) per building."),
    storeys: int = typer.Option(2, "--storeys", help="Storeys per building."),
    seeds: int = typer.Option(3, "--seeds", help="Buildings to write and import."),
    unit: str = typer.Option("millimetre", "--unit", help="metre, millimetre or foot."),
    schema: str = typer.Option("IFC4", "--schema", help="IFC4, IFC2X3 or IFC4X3."),
    boundaries: bool = typer.Option(
        True, "--boundaries/--no-boundaries", help="Write IfcRelSpaceBoundary for doors."
    ),
    walls: bool = typer.Option(
        False, "--walls/--no-walls", help="Doors in wall openings (ArchiCAD-style)."
    ),
    space_body: str = typer.Option(
        "extrusion", "--space-body", help="Spaces as extrusion, brep or footprint."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Time `seek site import --from ifc` on written IFC buildings (open + convert).

    Each building is a generated office written as IFC (doors, stairs, objects, a rotated
    placement); every import is checked whole (every space a room, every door found).
    """
    from server.bench.ifc_import import IfcBenchParams, run_ifc_bench

    if unit not in ("metre", "millimetre", "foot") or schema not in ("IFC4", "IFC2X3", "IFC4X3"):
        _err.print("error: --unit must be metre|millimetre|foot and --schema IFC4|IFC2X3|IFC4X3")
        raise typer.Exit(2)
    try:
        if space_body not in ("extrusion", "brep", "footprint"):
            raise ValueError(
                f"--space-body must be extrusion, brep or footprint, not {space_body!r}"
            )
        p = IfcBenchParams(spaces, storeys, seeds, unit, schema, boundaries, walls, space_body)
        with _err.status(f"writing and importing {seeds} IFC buildings of {spaces} spaces"):
            out = run_ifc_bench(p)
    except ValueError as exc:  # e.g. a building size the generator cannot make
        _err.print(f"error: {exc}")
        raise typer.Exit(2) from None
    if json_out:
        typer.echo(json.dumps(out, indent=2))
        return
    for r in out["runs"]:
        typer.echo(
            f"seed {r['seed']}: {r['spaces']} spaces, {r['storeys']} storeys, {r['doors']} doors, "
            f"{r['stairs']} stairs, {r['objects']} objects: open {r['open_s']:.2f} s + "
            f"convert {r['convert_s']:.2f} s = {r['total_s']:.2f} s"
        )
    typer.echo(
        f"median {out['total_s_median']:.2f} s, max {out['total_s_max']:.2f} s "
        f"(load average {out['load_average']}, {out['cpus']} cpus)"
    )


def _semantic_distance(rsn: Any) -> Any:
    """Cosine distance of text embeddings: the RSN's when loaded, else the bare encoder's."""
    if rsn is not None:
        return rsn.semantic_distance
    from storage.rsn_store import load_encoder

    enc = load_encoder()
    cache: dict[str, Any] = {}

    def vec(text: str) -> Any:
        if text not in cache:
            cache[text] = enc.encode([text])[0]
        return cache[text]

    def dist(a: str, b: str) -> float:
        return float(max(0.0, min(2.0, 1.0 - float(vec(a) @ vec(b)))))

    return dist


@app.command("run")
def run(
    sites: str = typer.Option(
        ...,
        "--sites",
        help="A site file, a folder of *.json site files, or 'dev' (generated development "
        "buildings, seeds disjoint from every evaluation seed: the only set to tune on).",
    ),
    dev_count: int = typer.Option(
        40, "--dev-count", min=2, help="With --sites dev: how many dev buildings (half offices)."
    ),
    methods: str = typer.Option(
        "seek,seek_paper,room_coverage,random,semantic_utility,oracle",
        "--methods",
        help="Comma-separated planners: seek, seek_paper, room_coverage, random, "
        "semantic_utility, oracle, llm (and any other registered planner).",
    ),
    perception: str = typer.Option(
        "reveal-on-entry", "--perception", help="reveal-on-entry or geometric."
    ),
    episodes: Path | None = typer.Option(
        None,
        "--episodes",
        help="Episodes JSON lines (id, site, start_room, target); without it episodes are sampled.",
    ),
    samples_per_site: int = typer.Option(
        10, "--samples-per-site", min=1, help="Sampled episodes per site (without --episodes)."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the sampling and of every run."),
    out: Path = typer.Option(
        ..., "--out", help="Output folder: episodes.jsonl, summary.json, summary.md."
    ),
    prior: str = typer.Option(
        "rsn",
        "--prior",
        help="Planner prior: rsn (the trained RSN), table (the generator's own placement "
        "table, an upper reference on generated buildings), uniform, or FILE: JSON lines "
        '{"object", "room", "p", "p_visible"?}; pairs the file lacks fall back to the RSN '
        "and are counted in summary.json.",
    ),
    workers: int = typer.Option(0, "--workers", min=0, help="Worker processes (0 = all cores)."),
    false_positive_rate: float = typer.Option(
        0.0,
        "--false-positive-rate",
        min=0.0,
        max=1.0,
        help="Geometric perception: per-look rate at which a look-alike is reported as the target.",
    ),
    executor: str = typer.Option(
        "process",
        "--executor",
        help="process (local process pool, the default) or ray (the 'cluster' extra).",
    ),
    address: str | None = typer.Option(
        None, "--address", help="Ray cluster address (with --executor ray; default: local Ray)."
    ),
) -> None:
    """Run every method on every episode and write Contract-2 results (SPL, Table I layout).

    Invalid site files and episodes whose site, start room or target does not exist are
    reported and skipped. The same --seed gives the same numbers, whatever --workers.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from mission.perception import GeometricParams
    from mission.planners import PLANNERS
    from server.bench.runner import (
        BenchConfig,
        check_episodes,
        load_sites,
        read_episodes,
        run_bench,
        sample_episodes,
        site_files,
        write_outputs,
    )

    method_list = tuple(m.strip() for m in methods.split(",") if m.strip())
    unknown = [m for m in method_list if m not in PLANNERS]
    if not method_list or unknown:
        _err.print(
            f"error: unknown method(s) {', '.join(unknown) or '(none given)'}; "
            f"known: {', '.join(sorted(PLANNERS))}"
        )
        raise typer.Exit(2)
    if perception not in ("reveal-on-entry", "geometric"):
        _err.print(f"error: --perception must be reveal-on-entry or geometric, got {perception!r}")
        raise typer.Exit(2)
    from mission.prior_table import PriorTableError
    from server.priors import PRIOR_NAMES, read_prior_file

    if prior not in PRIOR_NAMES:
        try:  # a file: check it before any work
            read_prior_file(Path(prior))
        except PriorTableError as exc:
            _err.print(f"error: {exc}")
            raise typer.Exit(2) from None
    if executor not in ("process", "ray"):
        _err.print(f"error: --executor must be process or ray, got {executor!r}")
        raise typer.Exit(2)
    if address and executor != "ray":
        _err.print("error: --address only applies to --executor ray")
        raise typer.Exit(2)
    if sites == "dev":
        from server.bench.sets import dev_sites

        loaded, problems = dev_sites(dev_count), []
    else:
        try:
            files = site_files(Path(sites))
        except FileNotFoundError as exc:
            _err.print(f"error: {exc}")
            raise typer.Exit(2) from None
        loaded, problems = load_sites(files)
    for p in problems:
        _err.print(f"[yellow]skipped site[/yellow] {p.id}: {p.message}", highlight=False)
    if not loaded:
        _err.print(f"error: no usable site under {sites}")
        raise typer.Exit(1)
    if episodes is not None:
        if not episodes.is_file():
            _err.print(f"error: --episodes {episodes}: no such file")
            raise typer.Exit(2)
        eps, ep_problems = read_episodes(episodes)
    else:
        eps, ep_problems = [], []
        for key, (_, site) in loaded.items():
            eps.extend(sample_episodes(key, site, samples_per_site, seed))
    pairs, bad = check_episodes(eps, loaded)
    ep_problems += bad
    for p in ep_problems:
        _err.print(f"[yellow]skipped episode[/yellow] {p.id}: {p.message}", highlight=False)
    problems += ep_problems
    if not pairs:
        _err.print("error: no episode to run")
        raise typer.Exit(1)

    from server.bench.runner import make_prior_for_building
    from server.priors import resolve_prior

    rsn_cache: dict[str, Any] = {}

    def get_rsn() -> Any:
        if "rsn" not in rsn_cache:
            try:
                from server.cli.ui import load_rsn

                rsn_cache["rsn"] = load_rsn()
            except Exception as exc:
                _err.print(
                    f"error: the RSN is not available here ({exc}); "
                    "use --prior table, uniform or a complete prior file"
                )
                raise typer.Exit(1) from None
        return rsn_cache["rsn"]

    resolved = resolve_prior(prior, perception, get_rsn)
    prior_fn = resolved.fn
    rsn = rsn_cache.get("rsn")
    sem = None
    if "semantic_utility" in method_list:
        try:
            sem = _semantic_distance(rsn)
        except Exception as exc:
            _err.print(f"[yellow]semantic_utility skipped[/yellow]: no text encoder ({exc})")
    config = BenchConfig(
        methods=method_list,
        perception=perception,  # type: ignore[arg-type]
        prior=prior,  # type: ignore[arg-type]
        samples_per_site=samples_per_site,
        seed=seed,
        workers=workers or None,
        geometric=GeometricParams(false_positive_rate=false_positive_rate),
        executor=executor,  # type: ignore[arg-type]
        ray_address=address,
    )
    t0 = time.perf_counter()
    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=_err,
    ) as bar:
        task = bar.add_task("episodes", total=len(pairs))
        from server.bench.ray_executor import RayUnavailable

        try:
            result = run_bench(
                loaded,
                pairs,
                config,
                prior_fn,
                sem,
                progress=lambda done, total: bar.update(task, completed=done),
                problems=problems,
                # --prior rsn: each site's prior for its building type (unknown: the mix)
                prior_for_building=(
                    make_prior_for_building("rsn", resolved.rsn) if resolved.name == "rsn" else None
                ),
            )
        except RayUnavailable as exc:
            _err.print(f"error: {exc}")
            raise typer.Exit(1) from None
    elapsed = time.perf_counter() - t0
    result.summary["elapsed_s"] = round(elapsed, 3)
    result.summary["prior"] = resolved.name
    if resolved.table is not None:
        rep = resolved.report()
        result.summary["prior_table"] = rep
        if rep and rep["pairs_fallback"]:
            _err.print(
                f"[yellow]prior[/yellow]: {rep['pairs_fallback']} (object, room) pairs not in "
                f"{prior} fell back to the RSN (see summary.json)",
                highlight=False,
            )
    for path in write_outputs(result, out, [e for _, e in pairs]):
        _err.print(f"wrote {path}")
    from server.bench.runner import summary_markdown

    typer.echo(summary_markdown(result.summary))
    _err.print(f"{len(pairs)} episodes x {len(config.methods)} methods in {elapsed:.1f} s")


@app.command("resolve")
def resolve(
    fit: bool = typer.Option(
        True, "--fit/--no-fit", help="Re-choose threshold and margin on the validation list."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Target resolver: accuracy on the validation and test lists, time per resolution.

    The validation list (development vocabulary) chooses the threshold and margin; the
    test list (demo office) is only reported. Times: one resolution with the encoder
    running (cold) and with its embedding cached (warm), median and p95.
    """
    from server.bench.resolve import run as run_resolve

    with _err.status("loading the text encoder and resolving ..."):
        r = run_resolve(fit)
    if json_out:
        typer.echo(json.dumps(r, indent=2))
        return
    v, t, ms = r["validation"], r["test"], r["resolve_ms"]
    typer.echo(
        f"validation: {v['accuracy']:.3f} of {v['n']} texts; test: {t['accuracy']:.3f} of {t['n']}"
    )
    if "fit" in r:
        same = "= the defaults" if r["defaults_match_fit"] else "!= the defaults"
        fit = r["fit"]
        typer.echo(f"fit on validation: threshold {fit['threshold']}, margin {fit['margin']}")
        typer.echo(f"  ({same})")
    typer.echo(
        f"texts the encoder scores ({ms['encoder_n']}): {ms['encoder_median']} ms median "
        f"(p95 {ms['encoder_p95']}); exact names and aliases ({ms['words_n']}): "
        f"{ms['words_median']} ms median"
    )
    typer.echo(
        f"all test texts: {ms['cold_median']} ms median (p95 {ms['cold_p95']}) uncached, "
        f"{ms['warm_median']} ms (p95 {ms['warm_p95']}) cached; site vocabulary "
        f"{r['site_vocabulary_ms']} ms; loading {r['load_s']} s"
    )
    for name in ("validation", "test"):
        for w in r[name]["wrong"]:
            typer.echo(
                f"  {name} miss: {w['text']!r} -> {w['got']!r} ({w['method']}), want {w['expect']}"
            )


@app.command("generate")
def generate(
    out: Path = typer.Option(..., "--out", help="Folder to write the site files into."),
    count: int = typer.Option(50, "--count", min=1, help="How many buildings."),
    seed: int = typer.Option(0, "--seed", help="Seed; the same seed gives the same buildings."),
    kind: str = typer.Option("mixed", "--kind", help="house, office or mixed (alternating)."),
    min_rooms: int = typer.Option(5, "--min-rooms", min=5, max=60, help="Fewest rooms."),
    max_rooms: int = typer.Option(60, "--max-rooms", min=5, max=60, help="Most rooms."),
    max_floors: int = typer.Option(1, "--max-floors", min=1, help="Most floors per building."),
) -> None:
    """Write seeded generated buildings (houses and offices with placed objects) as site files."""
    from mission.generate import generate_sites

    if kind not in ("house", "office", "mixed"):
        _err.print(f"error: --kind must be house, office or mixed, got {kind!r}")
        raise typer.Exit(2)
    if min_rooms > max_rooms:
        _err.print("error: --min-rooms is larger than --max-rooms")
        raise typer.Exit(2)
    out.mkdir(parents=True, exist_ok=True)
    sites = generate_sites(count, seed, kind, min_rooms, max_rooms, max_floors)  # type: ignore[arg-type]
    for i, s in enumerate(sites):
        (out / f"{i:03d}-{s.name}.json").write_text(s.to_json() + "\n", encoding="utf-8")
    _err.print(f"wrote {len(sites)} site files to {out}")
    typer.echo(json.dumps({"count": len(sites), "out": str(out)}))
