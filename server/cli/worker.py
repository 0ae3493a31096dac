"""`seek worker`: a mission worker process (claims queued missions from the database).

Run as many as the machines allow, on any host that reaches the database; each runs up to
`--max-missions` missions at once. `seek serve` starts `--workers N` of them itself. Settings
come from the same `SEEK_*` environment as `seek serve` (`server.settings.Settings`).
SIGTERM / Ctrl-C: stop claiming, record running missions `interrupted`, exit 0.
"""

from __future__ import annotations

import logging
from pathlib import Path

import typer


def worker(
    db: str = typer.Option(
        None, "--db", help="Database URL (default $SEEK_DATABASE_URL, else SQLite in the data dir)."
    ),
    data_dir: Path = typer.Option(
        None, "--data-dir", help="Data directory (default $SEEK_DATA_DIR)."
    ),
    pace: float = typer.Option(
        None, "--pace", help="Real-time factor of simulated missions (1 = real time, 0 = max)."
    ),
    max_missions: int = typer.Option(
        None, "--max-missions", help="Missions run at once by this worker (default 8)."
    ),
    lease: float = typer.Option(
        None, "--lease", help="Seconds a claim lasts without a heartbeat (default 30)."
    ),
    exit_with_parent: bool = typer.Option(
        False, "--exit-with-parent", help="Stop when the starting process is gone (seek serve)."
    ),
) -> None:
    """Run missions: claim queued ones from the database, run them, stream their events."""
    from server.cli.serve import build_settings
    from server.worker import run_worker

    logging.basicConfig(
        level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    settings = build_settings(
        database_url=db,
        data_dir=data_dir,
        mission_pace=pace,
        max_concurrent_missions=max_missions,
        lease_seconds=lease,
        exit_with_parent=exit_with_parent or None,
        preload_rsn=True,
    )
    try:
        code = run_worker(settings)
    except Exception as exc:  # the database cannot be opened, say
        typer.echo(f"error: the worker stopped: {exc}", err=True)
        raise typer.Exit(2) from None
    raise typer.Exit(code)
