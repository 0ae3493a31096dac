"""`seek site export` and `seek site import-memory`: one site's whole memory as a JSON file.

The commands are attached to the `seek site` group in `server/cli/main.py`.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console

from server.cli.db import DB_HELP

_err = Console(stderr=True)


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
