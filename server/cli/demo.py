"""`seek demo`: the mission server with the demo office loaded and the 3D console beside it.

Prints the API URL, the console URL and the demo's operator token on stdout. The token is
made on the first start and kept in the data directory (`demo-operator-token`, readable
by its owner only; the database stores only its hash), so every later start shows the same
one; a revoked or foreign token (another database) is replaced by a new one. Missions run
on the simulated robot at real time.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Any

import typer

TOKEN_FILE = "demo-operator-token"


def demo_token(store: Any, data_dir: Path) -> tuple[str, bool]:
    """The demo's operator token and whether it was made now (else reused from the file)."""
    path = Path(data_dir) / TOKEN_FILE
    with contextlib.suppress(OSError):
        kept = path.read_text().strip()
        rec = store.verify_token(kept) if kept else None
        if rec is not None and rec.role == "operator":
            return kept, False
    token, _ = store.create_token("demo console", "operator")
    path.parent.mkdir(parents=True, exist_ok=True)
    # Written owner-only from the start (no moment where others could read it).
    fd = os.open(path.with_suffix(".tmp"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(token + "\n")
    os.replace(path.with_suffix(".tmp"), path)
    return token, True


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
        token, made = demo_token(store, settings.data_dir)
    finally:
        store.close()
    api = f"http://{settings.host}:{settings.port}"
    console_url = f"http://{settings.host}:{settings.console_port}"
    kept = Path(settings.data_dir) / TOKEN_FILE
    # Plain echo on stdout: what the operator needs; a rich console could wrap the token.
    typer.echo(
        f"SEEK demo\n  API:     {api}  (OpenAPI {api}/docs)\n  console: {console_url}  "
        "(open it in a browser)\n"
        f"    (no GPU? {console_url}/?fixedDpr=0.5 draws a quarter of the pixels: the robot "
        "moves smoother)\n"
        f"  operator token: {token}\n"
        f"    ({'new, ' if made else 'the same as last time, '}kept in {kept}; "
        "use it with `seek console --token` or the console's Connection folder)"
    )
    start_server(settings, with_console=True, console_token=token, banner=False)
