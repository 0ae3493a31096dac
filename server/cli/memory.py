"""`seek site export` and `seek site import-memory`: one site's whole memory as a JSON file.

The commands are attached to the `seek site` group in `server/cli/main.py`.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console

from server.cli.db import DB_HELP

_err = Console(stderr=True, soft_wrap=True)


def _fail(message: str, code: int = 1) -> typer.Exit:
    _err.print(f"[red]error[/red] {message}", highlight=False)
    return typer.Exit(code)


def export(
    site: str = typer.Option(..., "--site", help="Site id (a number) or name."),
    out: Path = typer.Option(..., "--out", help="Output file (seek.memory/v1 JSON)."),
    db: str | None = typer.Option(None, "--db", help=DB_HELP),
) -> None:
    """Write a site's memory (site files, DSG snapshots, object nodes, RSN posterior) to FILE."""
    from storage.memory import export_memory
    from storage.repo import Store

    try:
        store = Store.open(db)
    except ValueError as exc:
        raise _fail(str(exc), 2) from None
    try:
        found = store.get_site(int(site)) if site.isdigit() else store.get_site_by_name(site)
        if found is None:
            raise _fail(f"no site {site!r} in the database", 1)
        doc = export_memory(store, found.id)
    finally:
        store.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1), encoding="utf-8")
    tmp.replace(out)
    typer.echo(
        f"{out}: site {found.name!r}, {len(doc['revisions'])} revisions, "
        f"{len(doc['posterior'])} posterior rows, {len(doc['objects'])} objects"
    )


def import_memory(
    file: Path = typer.Argument(..., help="A seek.memory/v1 JSON file (from seek site export)."),
    name: str | None = typer.Option(
        None, "--name", help="Site name to import as (default: the file's)."
    ),
    replace: bool = typer.Option(
        False, "--replace", help="Overwrite the memory of an existing site of that name."
    ),
    db: str | None = typer.Option(None, "--db", help=DB_HELP),
) -> None:
    """Import a site's memory from FILE in one transaction (nothing is written on error)."""
    from mission.site import SiteError
    from storage.memory import import_memory as do_import
    from storage.repo import ConflictError, Store

    if not file.is_file():
        raise _fail(f"{file}: no such file", 2)
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise _fail(f"{file}: not JSON: {exc}", 2) from None
    try:
        store = Store.open(db)
    except ValueError as exc:
        raise _fail(str(exc), 2) from None
    try:
        summary = do_import(store, data, name=name, replace=replace)
    except SiteError as exc:
        raise _fail(
            f"{file}: " + "; ".join(f"{i.where}: {i.message}" for i in exc.issues), 2
        ) from None
    except ConflictError as exc:
        raise _fail(f"{file}: {exc} (use --replace or --name)", 1) from None
    except ValueError as exc:
        raise _fail(f"{file}: {exc}", 2) from None
    finally:
        store.close()
    verb = "created" if summary.created else "replaced the memory of"
    typer.echo(
        f"{verb} site {summary.site_name!r} (id {summary.site_id}): "
        f"{summary.revisions_added} revisions added, {summary.posterior_rows} posterior rows, "
        f"{summary.objects} objects"
    )


def bench_memory(
    out: Path = typer.Option(
        ..., "--out", help="Output folder: memory.json, memory.md, memory.png."
    ),
    site: str = typer.Option("demo", "--site", help="Site file, or 'demo' for the demo office."),
    target: str = typer.Option("coffee mug", "--target", help="Object class searched for."),
    runs: int = typer.Option(12, "--runs", min=1, help="Consecutive missions."),
    start_rooms: str = typer.Option(
        "r-reception,r-lab,r-office-104",
        "--start-rooms",
        help="Comma-separated start room ids, used in turn.",
    ),
    perception: str = typer.Option(
        "geometric", "--perception", help="geometric or reveal-on-entry."
    ),
    prior: str = typer.Option(
        "rsn", "--prior", help="rsn (the trained RSN), table (generator table) or uniform."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of perception and planners (run k: seed+k)."),
    baseline: bool = typer.Option(
        True, "--baseline/--no-baseline", help="Also run the same missions with memory off."
    ),
    db: str | None = typer.Option(
        None, "--db", help="Database for the study (default: a fresh SQLite file in --out)."
    ),
) -> None:
    """Paper Fig. 6: Brier score of the RSN's room prediction and SPL over consecutive runs.

    Each run is a room-level episode whose steps are written to the store; with memory on the
    next run starts from the stored posterior and object nodes. Writes a table and a plot.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID

    from mission.belief import PriorFn
    from mission.site import SiteError
    from server.bench.memory_study import (
        MemoryStudyParams,
        markdown_table,
        run_memory_study,
        write_outputs,
    )
    from storage.files import load_site_named
    from storage.repo import Store

    if perception not in ("geometric", "reveal-on-entry"):
        raise _fail(f"--perception must be geometric or reveal-on-entry, got {perception!r}", 2)
    if prior not in ("rsn", "table", "uniform"):
        raise _fail(f"--prior must be rsn, table or uniform, got {prior!r}", 2)
    try:
        site_obj = load_site_named(site)
    except SiteError as exc:
        raise _fail("; ".join(f"{i.where}: {i.message}" for i in exc.issues), 2) from None
    starts = tuple(s.strip() for s in start_rooms.split(",") if s.strip())
    room_ids = {r.id for r in site_obj.rooms}
    bad = [s for s in starts if s not in room_ids]
    if not starts or bad:
        raise _fail(f"--start-rooms: unknown room(s) {', '.join(bad) or '(none given)'}", 2)
    prior_fn: PriorFn
    if prior == "rsn":
        try:
            from server.cli.ui import load_rsn

            prior_fn = load_rsn().prior_fn
        except Exception as exc:
            raise _fail(f"the RSN is not available here ({exc}); use --prior table", 1) from None
    else:
        from server.bench.runner import make_prior_fn

        prior_fn = make_prior_fn(prior, perception)  # type: ignore[arg-type]
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    modes = [True, False] if baseline else [True]
    with Progress(
        "[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(), console=_err
    ) as bar:
        for memory in modes:
            name = "memory" if memory else "no-memory"
            url = db if (db and memory) else f"sqlite:///{out / f'{name}.db'}"
            if db is None or not memory:
                (out / f"{name}.db").unlink(missing_ok=True)
                for suffix in ("-wal", "-shm"):
                    (out / f"{name}.db{suffix}").unlink(missing_ok=True)
            store = Store.open(url)
            task = bar.add_task(name, total=runs)

            def advance(done: int, _total: int, task: TaskID = task) -> None:
                bar.update(task, completed=done)

            try:
                results[memory] = run_memory_study(
                    site_obj,
                    store,
                    prior_fn,
                    MemoryStudyParams(
                        target=target,
                        runs=runs,
                        start_rooms=starts,
                        perception=perception,
                        seed=seed,
                        memory=memory,
                    ),
                    progress=advance,
                )
            except ValueError as exc:
                raise _fail(str(exc), 2) from None
            finally:
                store.close()
    on, off = results[True], results.get(False)
    provenance: dict[str, str] = {"prior": prior, "perception": perception, "site": site}
    if prior == "rsn":
        import hashlib

        from storage.rsn_store import shipped_checkpoint

        ckpt = shipped_checkpoint()
        provenance["rsn_checkpoint"] = str(ckpt)
        provenance["rsn_checkpoint_sha256"] = hashlib.sha256(ckpt.read_bytes()).hexdigest()
    for path in write_outputs(on, off, out, provenance):
        _err.print(f"wrote {path}")
    typer.echo(markdown_table(on, off))
