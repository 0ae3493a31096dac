"""`seek bench perf`: planning cost against building size (median and p95, log-log plot)."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console


def perf(
    sizes: str = typer.Option(
        "10,20,50,100,200,500,1000", "--sizes", help="Comma-separated room counts to generate."
    ),
    steps: str = typer.Option(
        "",
        "--steps",
        help="Comma-separated steps to time (default all): dsg_build, cost_table, "
        "value_iteration, rsn_predict, replan, replan_seek, replan_seek_paper, replan_seek_bs, "
        "cold_seek_bs, cancel_seek_bs, cancel_seek, cancel_seek_paper, mission.",
    ),
    repeats: int = typer.Option(20, "--repeats", min=1, help="Runs per step and size."),
    out: Path | None = typer.Option(None, "--out", help="Folder for perf.json, perf.md, perf.png."),
    rsn: bool = typer.Option(True, "--rsn/--no-rsn", help="Also time RSN predictions."),
    seed: int = typer.Option(0, "--seed", help="Generator seed."),
    json_out: bool = typer.Option(False, "--json", help="Print the JSON report on stdout."),
    doc: Path | None = typer.Option(
        None,
        "--doc",
        help="A markdown page whose <!-- perf:begin --> ... <!-- perf:end --> block gets "
        "the table (with this command, the commit and the load average).",
    ),
) -> None:
    """Time DSG build, cost table, value iteration, RSN prediction, replans and one mission.

    Runs in this process on one core; each figure is the median and p95 over `--repeats`
    runs (fewer for slow steps on big sites, at least 3). The fitted exponent says how the
    step grows with the number of rooms.
    """
    from server.bench.perf import (
        DOC_BEGIN,
        DOC_END,
        STEPS,
        PerfParams,
        markdown_table,
        run_perf,
        splice_doc,
        write_report,
    )

    err = Console(stderr=True, soft_wrap=True)
    try:
        size_list = tuple(int(s) for s in sizes.split(",") if s.strip())
    except ValueError:
        err.print(f"error: --sizes must be integers separated by commas, got {sizes!r}")
        raise typer.Exit(2) from None
    if not size_list or min(size_list) < 5:
        err.print("error: --sizes needs room counts of at least 5")
        raise typer.Exit(2)
    step_list = tuple(s.strip() for s in steps.split(",") if s.strip()) or STEPS
    unknown = [s for s in step_list if s not in STEPS]
    if unknown:
        err.print(f"error: unknown --steps {', '.join(unknown)}; known: {', '.join(STEPS)}")
        raise typer.Exit(2)
    if doc is not None:
        if not doc.is_file():
            err.print(f"error: --doc {doc}: no such file")
            raise typer.Exit(2)
        text = doc.read_text()
        if text.count(DOC_BEGIN) != 1 or text.count(DOC_END) != 1:
            err.print(f"error: --doc {doc} needs one {DOC_BEGIN} and one {DOC_END} line")
            raise typer.Exit(2)
    model = None
    if rsn and "rsn_predict" in step_list:
        try:
            from storage.rsn_store import load_rsn

            model = load_rsn()
        except Exception as exc:  # the RSN is optional here; say why it is skipped
            err.print(f"[yellow]RSN not timed:[/yellow] {exc}")
    with err.status("measuring") as status:
        report = run_perf(
            PerfParams(sizes=size_list, repeats=repeats, seed=seed, steps=step_list),
            rsn=model,
            progress=lambda msg: status.update(f"measuring {msg}"),
        )
    if out is not None:
        for p in write_report(report, out):
            err.print(f"wrote {p}")
    if doc is not None:
        import shlex
        import sys

        splice_doc(doc, report, shlex.join(["seek", *sys.argv[1:]]))
        err.print(f"wrote the table into {doc}")
    if json_out:
        typer.echo(json.dumps(report, indent=2))
    else:
        Console().print(markdown_table(report))
