"""`seek bench paper`: every table and figure of the paper's evaluation, and RESULTS.md."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console


def bench_paper(
    out: Path = typer.Option(..., "--out", help="Folder for every part's tables and plots."),
    quick: bool = typer.Option(
        False, "--quick", help="Reduced sizes (minutes): what CI runs so the pipeline cannot rot."
    ),
    results: Path | None = typer.Option(
        None, "--results", help="Also write this RESULTS.md (e.g. docs/RESULTS.md) + figures."
    ),
    readme: Path | None = typer.Option(
        None,
        "--readme",
        help="Also rewrite the generated results block of this README (between its "
        "<!-- results:begin --> and <!-- results:end --> markers).",
    ),
    parts: str = typer.Option(
        "dev,table1,belief_search,placement,rsn,memory,sim",
        "--parts",
        help="Comma-separated parts to run.",
    ),
    add_to: Path | None = typer.Option(
        None,
        "--add-to",
        help="An earlier paper.json: the parts run now replace its parts of the same name, "
        "the others are kept, and the pages are generated from the merged report.",
    ),
    seeds: str = typer.Option(
        "0,1,2", "--seeds", help="Evaluation seeds of Table I (at least three for a report)."
    ),
    from_report: Path | None = typer.Option(
        None,
        "--from-report",
        help="Do not run anything: regenerate --results / --readme from this paper.json "
        "(its figures are looked for beside it).",
    ),
    episodes: int | None = typer.Option(
        None, "--episodes", min=1, help="Episodes per method per building set (default 50)."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of every sampled episode and generator."),
) -> None:
    """Reproduce Table I, Appendix B and C, Fig. 6 and the Gazebo study in one run.

    Table I runs on the demo office, the 20 ProcTHOR houses of shared/data, and generated
    houses and offices, under reveal-on-entry and geometric perception, for every
    evaluation seed, with paired differences and 95 % intervals. The dev part runs the
    SEEK planners on the development buildings (the data their choices were made on). The
    LLM planner runs only when SEEK_LLM_URL names an endpoint (else its row says "not run").
    """
    from server.bench.paper import PARTS, PaperParams, run_paper

    err = Console(stderr=True, soft_wrap=True)
    if from_report is not None:
        import json

        if not from_report.is_file():
            err.print(f"error: --from-report {from_report}: no such file")
            raise typer.Exit(2)
        try:
            report = json.loads(from_report.read_text())
        except json.JSONDecodeError as exc:
            err.print(f"error: --from-report {from_report}: not JSON ({exc.msg})")
            raise typer.Exit(2) from None
        _publish(report, from_report.parent, results, readme, err)
        return
    chosen = tuple(x.strip() for x in parts.split(",") if x.strip())
    bad = [x for x in chosen if x not in PARTS]
    if bad or not chosen:
        err.print(f"error: unknown parts {bad}; known: {', '.join(PARTS)}")
        raise typer.Exit(2)
    try:
        seed_list = tuple(int(x) for x in seeds.split(",") if x.strip())
    except ValueError:
        err.print(f"error: --seeds must be comma-separated integers, got {seeds!r}")
        raise typer.Exit(2) from None
    from server.bench.sets import DEV_EPISODE_SEED, DEV_SEED

    if not seed_list or {DEV_SEED, DEV_EPISODE_SEED} & set(seed_list):
        err.print(f"error: --seeds must be evaluation seeds (not {DEV_SEED} / {DEV_EPISODE_SEED})")
        raise typer.Exit(2)
    if readme is not None and not readme.is_file():
        err.print(f"error: --readme {readme}: no such file")
        raise typer.Exit(2)
    p = (
        PaperParams.quick(seed=seed, parts=chosen, seeds=seed_list)
        if quick
        else PaperParams(seed=seed, parts=chosen, seeds=seed_list)
    )
    if episodes is not None:
        from dataclasses import replace

        p = replace(p, episodes=episodes)
    base = None
    if add_to is not None:
        import json

        try:
            base = json.loads(add_to.read_text())
            base["parts"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            err.print(f"error: --add-to {add_to}: not a paper.json ({exc})")
            raise typer.Exit(2) from None
    with err.status("seek bench paper") as status:
        report = run_paper(p, out, progress=lambda msg: (status.update(msg), err.print(msg)))
    err.print(f"wrote {out / 'paper.json'} ({report['timings_s']['total']} s)")
    if base is not None:
        import json

        from server.bench.paper import merge_reports

        report = merge_reports(base, report)
        (out / "paper.json").write_text(json.dumps(report, indent=1, default=str))
        err.print(f"merged into {add_to}'s parts: {out / 'paper.json'}")
    _publish(report, out, results, readme, err)


def _publish(
    report: dict, out: Path, results: Path | None, readme: Path | None, err: Console
) -> None:
    from server.bench.results_page import publish

    if readme is not None and not readme.is_file():
        err.print(f"error: --readme {readme}: no such file")
        raise typer.Exit(2)
    if results is not None:
        for path in publish(report, out, results):
            err.print(f"wrote {path}")
    if readme is not None:
        from server.bench.results_page import update_readme

        try:
            update_readme(report, readme)
        except ValueError as exc:
            err.print(f"error: {exc}")
            raise typer.Exit(1) from None
        err.print(f"updated {readme}")
