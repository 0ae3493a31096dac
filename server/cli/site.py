"""`seek site ...`: validate site files, print their JSON Schema, import other formats."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console

app = typer.Typer(help="Site files (seek.site/v1): validate, schema, import.", no_args_is_help=True)
_err = Console(stderr=True, soft_wrap=True)
_out = Console(soft_wrap=True)


@app.command("validate")
def validate(
    file: Path = typer.Argument(..., help="Path to a seek.site/v1 JSON file."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Check a site file: shape, ids, geometry and reachability. Exit 1 when it has errors.

    Warnings (e.g. an object outside its room) are printed but do not fail the check.
    """
    from mission.site import SiteError, check_site
    from storage.files import load_site

    try:
        site = load_site(file)
    except SiteError as exc:
        if json_out:
            _out.print_json(
                json.dumps(
                    {
                        "valid": False,
                        "issues": [
                            {"level": i.level, "where": i.where, "message": i.message}
                            for i in exc.issues
                        ],
                    }
                )
            )
        else:
            for issue in exc.issues:
                _err.print(
                    f"[red]{issue.level}[/red] {issue.where}: {issue.message}",
                    markup=True,
                    highlight=False,
                )
            _err.print(f"{file}: invalid ({sum(i.level == 'error' for i in exc.issues)} errors)")
        raise typer.Exit(1) from None
    warnings = [i for i in check_site(site) if i.level == "warning"]
    if json_out:
        _out.print_json(
            json.dumps(
                {
                    "valid": True,
                    "name": site.name,
                    "rooms": len(site.rooms),
                    "connections": len(site.connections),
                    "objects": len(site.objects),
                    "issues": [
                        {"level": i.level, "where": i.where, "message": i.message} for i in warnings
                    ],
                }
            )
        )
        return
    for w in warnings:
        _err.print(f"[yellow]warning[/yellow] {w.where}: {w.message}", highlight=False)
    _out.print(
        f"{file}: valid ({len(site.rooms)} rooms, {len(site.connections)} connections, "
        f"{len(site.objects)} objects, {len(warnings)} warnings)",
        highlight=False,
    )


@app.command("schema")
def schema() -> None:
    """Print the JSON Schema of seek.site/v1."""
    from mission.site import site_json_schema

    typer.echo(json.dumps(site_json_schema(), indent=2))


@app.command("import")
def import_site(
    source: Path = typer.Argument(..., help="The file to import (e.g. a ProcTHOR house JSON)."),
    out: Path = typer.Argument(..., help="Where to write the seek.site/v1 JSON file."),
    from_format: str = typer.Option(..., "--from", help="Input format: procthor."),
    name: str | None = typer.Option(
        None, "--name", help="Site name (default: the input file stem)."
    ),
    force: bool = typer.Option(False, "--force", help="Overwrite OUT if it exists."),
) -> None:
    """Convert another building format to a site file. Exit 1 on bad input, nothing written.

    procthor: AI2-THOR / ProcTHOR house JSON (rooms from floorPolygon, connections from
    doors and open walls, objects typed by their id prefix, children included).
    """
    from mission.importers.procthor import ProcthorError, site_from_procthor

    if from_format != "procthor":
        _err.print(f"error: --from must be procthor, got {from_format!r}")
        raise typer.Exit(2)
    if out.exists() and not force:
        _err.print(f"error: {out} exists (use --force to overwrite)")
        raise typer.Exit(1)
    try:
        data = json.loads(source.read_text(encoding="utf-8"))
    except FileNotFoundError:
        _err.print(f"error: {source}: no such file")
        raise typer.Exit(1) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        _err.print(f"error: {source}: not valid JSON ({exc})")
        raise typer.Exit(1) from None
    try:
        site = site_from_procthor(data, name or source.stem)
    except ProcthorError as exc:
        _err.print(f"error: {source}: {exc}", highlight=False)
        raise typer.Exit(1) from None
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(site.to_json() + "\n", encoding="utf-8")
    tmp.replace(out)
    _out.print(
        f"{out}: {len(site.rooms)} rooms, {len(site.connections)} connections, "
        f"{len(site.objects)} objects",
        highlight=False,
    )
