"""`seek console`: attach a viser operator console to a running mission server."""

from __future__ import annotations

import os
import signal
import threading

import typer
from rich.console import Console

_err = Console(stderr=True, soft_wrap=True)


def console(
    server: str = typer.Option(
        "http://127.0.0.1:8000", "--server", help="Base URL of the mission server's API."
    ),
    token: str = typer.Option(
        None,
        "--token",
        help="Bearer token (viewer to watch, operator to start missions); "
        "default: $SEEK_TOKEN. It can also be set later in the console's Connection panel.",
    ),
    port: int = typer.Option(8080, "--port", help="Port of the console's web page (viser)."),
    host: str = typer.Option(
        "127.0.0.1", "--host", help="Address to serve the console on (0.0.0.0 for all)."
    ),
    transport: str = typer.Option(
        "ws", "--transport", help="Event stream transport: ws (WebSocket) or sse."
    ),
) -> None:
    """Serve the 3D operator console for the server at --server; runs until Ctrl-C.

    The console talks to the server only through its REST API and event stream, so it
    can run on another machine. It keeps retrying while the server is unreachable.
    """
    if transport not in ("ws", "sse"):
        _err.print(f"--transport must be ws or sse, got {transport!r}")
        raise typer.Exit(2)
    if not server.startswith(("http://", "https://")):
        _err.print(f"--server must be an http(s) URL, got {server!r}")
        raise typer.Exit(2)
    from console.app import run_console

    handle = run_console(
        server, token or os.environ.get("SEEK_TOKEN"), port=port, host=host, transport=transport
    )
    _err.print(f"console: {handle.url}  (server {server}); Ctrl-C to stop")
    _err.print(f"  (no GPU? {handle.url}/?fixedDpr=0.5 draws a quarter of the pixels)")
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    try:
        while not done.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        handle.stop()
