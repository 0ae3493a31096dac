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


FORMATS = ("procthor", "ifc", "spark-dsg")


def _write_site(site: object, out: Path) -> None:
    """Write atomically: a temporary file beside OUT, renamed over it when complete."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(site.to_json() + "\n", encoding="utf-8")  # type: ignore[attr-defined]
    tmp.replace(out)


def _import_procthor(source: Path, name: str) -> object:
    from mission.importers.procthor import ProcthorError, site_from_procthor

    try:
        data = json.loads(source.read_text(encoding="utf-8"))
    except FileNotFoundError:
        _err.print(f"error: {source}: no such file")
        raise typer.Exit(1) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        _err.print(f"error: {source}: not valid JSON ({exc})")
        raise typer.Exit(1) from None
    try:
        return site_from_procthor(data, name)
    except ProcthorError as exc:
        _err.print(f"error: {source}: {exc}", highlight=False)
        raise typer.Exit(1) from None


def _import_ifc(
    source: Path,
    name: str | None,
    building_type: str | None,
    room_ids: str,
    building: str | None = None,
    report: dict[str, object] | None = None,
    recenter: bool = False,
) -> object:
    """Import an IFC model; prints what it found, or fills `report` (for --json) instead."""
    import time

    from mission.importers.ifc import IfcImportError, IfcImportParams, site_from_ifc
    from storage.bim import BimFileError, open_ifc_model

    if room_ids not in ("auto", "name", "globalid"):
        _err.print(f"error: --room-ids must be auto, name or globalid, got {room_ids!r}")
        raise typer.Exit(2)
    t0 = time.perf_counter()
    with _err.status(f"reading {source}"):
        try:
            model = open_ifc_model(source)
        except BimFileError as exc:
            _err.print(f"error: {exc}", highlight=False)
            raise typer.Exit(1) from None
    t1 = time.perf_counter()
    if name is None:
        chosen = [b for b in model.by_type("IfcBuilding") if building in (None, b.Name, b.GlobalId)]
        name = (chosen[0].Name if len(chosen) == 1 and chosen[0].Name else None) or source.stem
    params = IfcImportParams(
        room_ids=room_ids,  # type: ignore[arg-type]
        building_type=building_type,
        building=building,
        recenter=recenter,
    )
    with _err.status(f"converting {source} (geometry of spaces, doors, stairs, objects)"):
        try:
            result = site_from_ifc(model, name, params)
        except IfcImportError as exc:
            _err.print(f"error: {source}: {exc}", highlight=False)
            raise typer.Exit(1) from None
    t2 = time.perf_counter()
    for w in result.warnings:
        _err.print(f"[yellow]warning[/yellow] {w}", highlight=False)
    if result.building_type_source == "unknown":
        _err.print(
            "[yellow]warning[/yellow] the model does not say what kind of building it is "
            "(Pset_BuildingCommon.OccupancyType); pass --building-type (office, home, "
            "hospital, ...)",
            highlight=False,
        )
    site = result.site
    if report is not None:
        report.update(
            {
                "schema": result.schema,
                "length_unit": result.length_unit,
                "storeys": result.storeys,
                "floors_imported": len(site.floors),
                "spaces": result.spaces,
                "rooms_imported": len(site.rooms),
                "doors": result.doors,
                "door_connections": result.door_connections,
                "openings": result.openings,
                "vertical_connections": result.vertical_connections,
                "unreached": list(result.unreached),
                "joined_by_boundary": list(result.joined_by_boundary),
                "left_out": list(result.left_out),
                "objects": result.objects,
                "building_type": result.building_type,
                "building_type_source": result.building_type_source,
                "shift": list(result.shift),
                "read_s": round(t1 - t0, 3),
                "convert_s": round(t2 - t1, 3),
                "warnings": list(result.warnings),
            }
        )
        return site
    left = ": " + ", ".join(result.left_out) if result.left_out else ""
    btype_from = {"model": "from the model", "option": "--building-type", "unknown": "not known"}
    _out.print(
        f"{source}: {result.schema}, lengths in {result.length_unit}\n"
        f"  storeys: {result.storeys} ({len(site.floors)} imported)\n"
        f"  spaces: {result.spaces} ({len(site.rooms)} rooms imported)\n"
        f"  doors: {result.doors} ({result.door_connections} joining two rooms), "
        f"openings: {result.openings}, stairs/elevators: {result.vertical_connections}\n"
        f"  unreached spaces: {len(result.unreached)} "
        f"({len(result.joined_by_boundary)} joined through a shared boundary, "
        f"{len(result.left_out)} left out{left})\n"
        f"  objects: {result.objects}\n"
        f"  building type: {result.building_type or 'unknown'} "
        f"({btype_from[result.building_type_source]})\n"
        + (
            f"  plan shifted by ({result.shift[0]:g}, {result.shift[1]:g}) m (--recenter)\n"
            if recenter
            else ""
        )
        + f"  time: {t1 - t0:.2f} s reading, {t2 - t1:.2f} s converting",
        highlight=False,
    )
    return site


@app.command("import")
def import_site(
    source: Path = typer.Argument(..., help="The file to import (.ifc, ProcTHOR JSON, ...)."),
    out: Path = typer.Argument(..., help="Where to write the seek.site/v1 JSON file."),
    from_format: str = typer.Option(..., "--from", help="Input format: ifc, spark-dsg, procthor."),
    name: str | None = typer.Option(
        None, "--name", help="Site name (default: the building's name, else the file stem)."
    ),
    building_type: str | None = typer.Option(
        None,
        "--building-type",
        help="ifc: the kind of building (office, home, ...) when the model does not say.",
    ),
    room_ids: str = typer.Option(
        "auto",
        "--room-ids",
        help="ifc: room ids from the space Name (when all distinct), GlobalId, or auto.",
    ),
    building: str | None = typer.Option(
        None,
        "--building",
        help="ifc: the IfcBuilding (Name or GlobalId) when the model holds several.",
    ),
    recenter: bool = typer.Option(
        False,
        "--recenter",
        help="ifc: shift the plan so the building's south-west corner is at the origin "
        "(models in survey coordinates); the shift is printed.",
    ),
    force: bool = typer.Option(False, "--force", help="Overwrite OUT if it exists."),
    json_out: bool = typer.Option(
        False, "--json", help="Print the result (and for ifc what was found) as JSON."
    ),
) -> None:
    """Convert another building format to a site file. Exit 1 on bad input, nothing written.

    ifc: a BIM model (IFC2X3, IFC4, IFC4X3): storeys -> floors, spaces -> rooms (plan outline,
    plan names), doors/openings -> connections, stairs/elevators join floors, furniture and
    terminals -> objects; prints what it found. spark-dsg: a Hydra scene graph (.json or
    binary): rooms with their semantic labels, places, objects.
    procthor: AI2-THOR / ProcTHOR house JSON (rooms from floorPolygon, connections from
    doors and open walls, objects typed by their id prefix, children included).
    """
    if from_format not in FORMATS:
        _err.print(f"error: --from must be one of {', '.join(FORMATS)}, got {from_format!r}")
        raise typer.Exit(2)
    if out.exists() and not force:
        _err.print(f"error: {out} exists (use --force to overwrite)")
        raise typer.Exit(1)
    site: object
    if from_format == "procthor":
        site = _import_procthor(source, name or source.stem)
    elif from_format == "ifc":
        found: dict[str, object] | None = {} if json_out else None
        site = _import_ifc(source, name, building_type, room_ids, building, found, recenter)
    else:
        site = _import_spark_dsg(source, name)
    _write_site(site, out)
    if json_out:
        doc: dict[str, object] = {
            "out": str(out),
            "name": site.name,  # type: ignore[attr-defined]
            "rooms": len(site.rooms),  # type: ignore[attr-defined]
            "connections": len(site.connections),  # type: ignore[attr-defined]
            "objects": len(site.objects),  # type: ignore[attr-defined]
        }
        if from_format == "ifc":
            doc["found"] = found
        typer.echo(json.dumps(doc, indent=2))
        return
    _out.print(
        f"{out}: {len(site.rooms)} rooms, {len(site.connections)} connections, "  # type: ignore[attr-defined]
        f"{len(site.objects)} objects",  # type: ignore[attr-defined]
        highlight=False,
    )


def _import_spark_dsg(source: Path, name: str | None) -> object:
    from mission.importers.hydra import HydraGraphError, site_from_spark_dsg
    from storage.scene_graph_files import SceneGraphFileError, load_spark_dsg

    try:
        graph = load_spark_dsg(source)
        site = site_from_spark_dsg(graph, name)
    except (SceneGraphFileError, HydraGraphError) as exc:
        _err.print(
            f"error: {source}: {exc}" if isinstance(exc, HydraGraphError) else f"error: {exc}",
            highlight=False,
        )
        raise typer.Exit(1) from None
    layers = {k: graph.get_layer(k).num_nodes() for k in (2, 3, 4) if graph.has_layer(k)}
    _out.print(
        f"{source}: {layers.get(4, 0)} rooms, {layers.get(3, 0)} places, "
        f"{layers.get(2, 0)} objects in the scene graph",
        highlight=False,
    )
    return site


@app.command("export")
def export_site(
    site_file: str | None = typer.Argument(
        None, help="--to spark-dsg: the site file (or 'demo') to export."
    ),
    out_file: Path | None = typer.Argument(
        None, help="--to spark-dsg: the output file (.json for JSON, else binary .sparkdsg)."
    ),
    to: str = typer.Option(
        "memory", "--to", help="memory (a stored site's memory, --site/--out) or spark-dsg."
    ),
    site: str | None = typer.Option(None, "--site", help="--to memory: site id or name."),
    out: Path | None = typer.Option(None, "--out", help="--to memory: output file."),
    db: str | None = typer.Option(None, "--db", help="--to memory: database URL."),
    force: bool = typer.Option(False, "--force", help="--to spark-dsg: overwrite OUT."),
) -> None:
    """Export a site: its memory from the database, or its DSG as a Spark-DSG file.

    seek site export --site ID|NAME --out FILE [--db URL]: the seek.memory/v1 file.
    seek site export --to spark-dsg SITE OUT: building, rooms (labels, footprints, floors),
    places and their edges, objects, room connections, as Hydra's Spark-DSG file.
    """
    if to == "memory":
        from server.cli.memory import export as export_memory

        if site_file is not None or out_file is not None or site is None or out is None:
            _err.print("error: --to memory takes --site ID|NAME and --out FILE (no arguments)")
            raise typer.Exit(2)
        export_memory(site=site, out=out, db=db)
        return
    if to != "spark-dsg":
        _err.print(f"error: --to must be memory or spark-dsg, got {to!r}")
        raise typer.Exit(2)
    if site_file is None or out_file is None:
        _err.print("error: --to spark-dsg takes SITE OUT")
        raise typer.Exit(2)
    from mission.importers.hydra import spark_dsg_from_site
    from mission.site import SiteError
    from storage.files import load_site_named
    from storage.scene_graph_files import SceneGraphFileError, save_spark_dsg

    if out_file.exists() and not force:
        _err.print(f"error: {out_file} exists (use --force to overwrite)")
        raise typer.Exit(1)
    try:
        loaded = load_site_named(site_file)
    except SiteError as exc:
        _err.print(f"error: {site_file}: {exc}", highlight=False)
        raise typer.Exit(1) from None
    try:
        graph = spark_dsg_from_site(loaded)
    except SceneGraphFileError as exc:
        _err.print(f"error: {exc}")
        raise typer.Exit(1) from None
    except ImportError:
        _err.print("error: Spark-DSG export needs spark-dsg: pip install 'seek-mission[sparkdsg]'")
        raise typer.Exit(1) from None
    save_spark_dsg(graph, out_file)
    n = {k: graph.get_layer(k).num_nodes() for k in (2, 3, 4, 5)}
    _out.print(
        f"{out_file}: Spark-DSG with {n[5]} building, {n[4]} rooms, {n[3]} places, "
        f"{n[2]} objects, {graph.num_edges()} edges",
        highlight=False,
    )
