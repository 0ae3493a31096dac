"""`seek bench placement`: Appendix B, the target placed in every room in turn."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn


def bench_placement(
    out: Path = typer.Option(..., "--out", help="Folder for placement.{json,md} and the PNGs."),
    site: str = typer.Option("demo", "--site", help="Site file, or 'demo' (the demo office)."),
    target: str = typer.Option("coffee mug", "--target", help="The object placed and sought."),
    starts: str = typer.Option(
        "r-reception,r-open-office,r-lab", "--starts", help="Comma-separated start room ids."
    ),
    methods: str = typer.Option("seek,room_coverage", "--methods", help="Planners to compare."),
    seeds: int = typer.Option(2, "--seeds", min=1, help="Seeded runs per start and placement."),
    perception: str = typer.Option(
        "geometric", "--perception", help="geometric or reveal-on-entry."
    ),
    prior: str = typer.Option("rsn", "--prior", help="Room prior: rsn or uniform."),
) -> None:
    """Place one target in each non-corridor room and measure SPL against the RSN's prior.

    Writes the paper's Fig. 9 (SPL per placement against P(y_G) of its room, SEEK vs Room
    Coverage) and Fig. 10 (SEEK's action sequence and belief for the least expected room).
    """
    from mission.planners import PLANNERS
    from mission.site import SiteError
    from server.bench.placement_study import PlacementParams, run_placement_study, write_outputs
    from server.cli.plan import build_prior
    from storage.files import load_site_named

    err = Console(stderr=True, soft_wrap=True)
    try:
        s = load_site_named(site)
    except SiteError as exc:
        err.print(f"error: site {site}: {exc}")
        raise typer.Exit(1) from None
    start_ids = tuple(x.strip() for x in starts.split(",") if x.strip())
    unknown = [r for r in start_ids if r not in s.room_ids()]
    if unknown or not start_ids:
        err.print(f"error: unknown start rooms {unknown}; rooms: {', '.join(s.room_ids())}")
        raise typer.Exit(2)
    method_ids = tuple(m.strip() for m in methods.split(",") if m.strip())
    bad = [m for m in method_ids if m not in PLANNERS or m in ("oracle", "semantic_utility", "llm")]
    if bad or not method_ids:
        err.print(
            f"error: methods {bad} cannot run here; use seek, seek_paper, room_coverage, random"
        )
        raise typer.Exit(2)
    if perception not in ("geometric", "reveal-on-entry"):
        err.print(f"error: unknown perception {perception!r}")
        raise typer.Exit(2)
    prior_fn = build_prior(prior, None)
    params = PlacementParams(
        target=target, starts=start_ids, methods=method_ids, seeds=seeds, perception=perception
    )
    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err,
    ) as bar:
        task = bar.add_task("episodes", total=None)
        report = run_placement_study(
            s, prior_fn, params, progress=lambda d, t: bar.update(task, completed=d, total=t)
        )
    for p in write_outputs(report, out):
        err.print(f"wrote {p}")
    typer.echo((out / "placement.md").read_text())
