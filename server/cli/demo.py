"""`seek demo`: the mission server with the demo office loaded and the 3D console beside it.

Prints the API URL, the console URL and an operator token for the console (created for
this run, stored hashed). Missions run on the simulated robot at real time.
"""

from __future__ import annotations

from pathlib import Path

import typer


def demo(
    host: str = typer.Option(None, "--host", help="Interface to listen on (default 127.0.0.1)."),
    port: int = typer.Option(None, "--port", help="API port (default 8000)."),
    console_port: int = typer.Option(None, "--console-port", help="Console port (default 8080)."),
    db: str = typer.Option(
        None, "--db", help="Database URL (default $SEEK_DATABASE_URL, else SQLite in the data dir)."
    ),
    data_dir: Path = typer.Option(
        None, "--data-dir", help="Data directory (default $SEEK_DATA_DIR)."
    ),
    pace: float = typer.Option(
        None, "--pace", help="Real-time factor of simulated missions (default 1 = real time)."
    ),
) -> None:
    """Serve the API and the console with the demo office; open the console URL in a browser."""
    from server.cli.serve import build_settings, open_store, start_server

    settings = build_settings(
        host=host,
        port=port,
        console_port=console_port,
        database_url=db,
        data_dir=data_dir,
        mission_pace=pace,
        site_files=["demo"],
        preload_rsn=True,
    )
    store = open_store(settings)
    try:
        token, _ = store.create_token("demo console", "operator")
    finally:
        store.close()
    api = f"http://{settings.host}:{settings.port}"
    console_url = f"http://{settings.host}:{settings.console_port}"
    typer.echo(
        f"SEEK demo\n  API:     {api}  (OpenAPI {api}/docs)\n  console: {console_url}\n"
        f"  operator token: {token}",
        err=True,
    )
    start_server(settings, with_console=True, console_token=token, banner=False)
