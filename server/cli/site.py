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
