"""`seek serve`: the mission server (uvicorn + `create_app(settings)`).

Settings come from `SEEK_*` environment variables (see `server.settings.Settings`), and the
flags here override them. The first start creates and migrates the database and, unless
`SEEK_ADMIN_TOKEN` is set, creates an admin token and prints it once.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import typer
from rich.console import Console

_err = Console(stderr=True, soft_wrap=True)
log = logging.getLogger(__name__)


def build_settings(**flags: Any) -> Any:
    """`Settings` from the environment with the given non-None flags on top."""
    from pydantic import ValidationError

    from server.settings import Settings

    try:
        return Settings(**{k: v for k, v in flags.items() if v is not None and v != []})
    except ValidationError as exc:
        for err in exc.errors():
            field = ".".join(str(p) for p in err["loc"])
            _err.print(f"[red]error[/red] setting {field}: {err['msg']}")
        raise typer.Exit(2) from None


def open_store(settings: Any) -> Any:
    """Open (create and migrate) the database of the settings; exits 2 with the reason."""
    from storage.repo import Store

    try:
        return Store.open(settings.resolved_database_url())
    except Exception as exc:
        _err.print(f"[red]error[/red] cannot open the database: {exc}")
        raise typer.Exit(2) from None


def ensure_admin_token(store: Any, settings: Any) -> str | None:
    """The admin token to announce: a new one when the database has no live admin token and
    none is given in `SEEK_ADMIN_TOKEN`; None otherwise (nothing is printed twice)."""
    if settings.admin_token is not None and settings.admin_token.get_secret_value():
        return None
    if any(t.role == "admin" and t.revoked_at is None for t in store.list_tokens()):
        return None
    plaintext, _ = store.create_token("first admin", "admin")
    return str(plaintext)


def load_sites(store: Any, sites: list[str], limits: Any = None) -> list[Any]:
    from mission.site import SiteError
    from server.site_limits import SiteLimitError
    from server.sites import load_site_files

    try:
        return load_site_files(store, sites, limits)
    except (SiteError, SiteLimitError) as exc:
        _err.print(f"[red]error[/red] site file: {exc}")
        raise typer.Exit(2) from None


def reuse_port_socket(host: str, port: int) -> Any:
    """A listening TCP socket on host:port with SO_REUSEPORT: every API process of one
    `seek serve --api-processes N` binds its own, and the kernel spreads new connections
    over them (by a hash of the connection)."""
    import socket

    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    sock.bind((host, port))
    sock.listen(2048)
    sock.set_inheritable(False)
    return sock


def run_uvicorn(
    app: Any,
    settings: Any,
    on_started: Any = None,
    access_log: bool = True,
    reuse_port: bool = False,
) -> None:
    """Serve `app` on settings.host:port until Ctrl-C / SIGTERM; `on_started()` once up.

    `access_log=False` keeps the terminal readable when a console polls the API (seek demo).
    `reuse_port`: listen on a SO_REUSEPORT socket (one of several API processes on the port).
    """
    import threading
    import time

    import uvicorn

    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_level="info",
        access_log=access_log,
        ws="websockets-sansio",
        lifespan="on",
        timeout_graceful_shutdown=5,
    )
    from server.access_log import redact_access_log

    redact_access_log()  # after uvicorn.Config set up its loggers
    server = uvicorn.Server(config)
    if on_started is not None:

        def watch() -> None:
            while not server.started and not server.should_exit:
                time.sleep(0.05)
            if server.started:
                on_started()

        threading.Thread(target=watch, name="seek-started", daemon=True).start()
    if reuse_port:
        server.run(sockets=[reuse_port_socket(settings.host, settings.port)])
    else:
        server.run()


def serve(
    host: str = typer.Option(None, "--host", help="Interface to listen on (default 127.0.0.1)."),
    port: int = typer.Option(None, "--port", help="API port (default 8000)."),
    console_port: int = typer.Option(
        None, "--console-port", help="Port of the viser console (default 8080); see --console."
    ),
    console: bool = typer.Option(
        False, "--console/--no-console", help="Also serve the 3D operator console."
    ),
    db: str = typer.Option(
        None, "--db", help="Database URL (default $SEEK_DATABASE_URL, else SQLite in the data dir)."
    ),
    site: list[str] = typer.Option(
        None, "--site", help="Site file to load at start (repeatable; 'demo' = demo office)."
    ),
    data_dir: Path = typer.Option(
        None, "--data-dir", help="Data directory (default $SEEK_DATA_DIR)."
    ),
    pace: float = typer.Option(
        None, "--pace", help="Real-time factor of simulated missions (1 = real time, 0 = max)."
    ),
    max_missions: int = typer.Option(
        None, "--max-missions", help="Missions executed at once (default 8); more wait queued."
    ),
    cors: list[str] = typer.Option(
        None, "--cors", help="Allowed CORS origin (repeatable); CORS is off without it."
    ),
    workers: int = typer.Option(
        None,
        "--workers",
        help="Worker processes to start (default 1); 0 = API only, missions run on "
        "`seek worker` processes elsewhere.",
    ),
    api_processes: int = typer.Option(
        None,
        "--api-processes",
        help="API processes on the one port (default 1): this one and N-1 replicas, each "
        "with its own event loop and GIL; the kernel spreads connections over them.",
    ),
    replica: bool = typer.Option(
        False, "--replica", hidden=True, help="Internal: an API replica of --api-processes."
    ),
) -> None:
    """Run the mission server: REST API under /api, OpenAPI at /docs, event streams; and
    (unless --workers 0) the worker processes that run the missions."""
    settings = build_settings(
        host=host,
        port=port,
        console_port=console_port,
        database_url=db,
        site_files=site,
        data_dir=data_dir,
        mission_pace=pace,
        max_concurrent_missions=max_missions,
        cors_origins=cors,
        workers=workers,
        api_processes=api_processes,
        preload_rsn=True,
    )
    if replica:  # started by another `seek serve`, which owns the workers and the sites
        from server.app import create_app

        run_uvicorn(create_app(settings), settings, reuse_port=True)
        return
    start_server(settings, with_console=console)


class WorkerProcesses:
    """The `seek worker` processes `seek serve` starts (same settings, same database).

    They get `--exit-with-parent` and, on Linux, a parent-death signal, so a killed server
    does not leave them running; `stop()` sends SIGTERM, waits `shutdown_seconds` + 1 s for
    them to record their missions `interrupted`, then kills what is left.
    """

    def __init__(self, settings: Any, count: int | None = None) -> None:
        import threading

        self.settings = settings
        self.count = settings.workers if count is None else count
        self.procs: list[Any] = []
        self.restarts = 0
        self._spawn: Any = None
        self._stopping = threading.Event()
        self._lock = threading.Lock()

    def start(self, cmd: list[str] | None = None) -> WorkerProcesses:
        """Start `settings.workers` processes of `cmd` (default: `seek worker`)."""
        import os
        import subprocess
        import sys

        env = dict(os.environ)
        env["SEEK_DATABASE_URL"] = self.settings.resolved_database_url()
        env["SEEK_DATA_DIR"] = str(self.settings.data_dir)
        env["SEEK_MISSION_PACE"] = str(self.settings.mission_pace)
        env["SEEK_MAX_CONCURRENT_MISSIONS"] = str(self.settings.max_concurrent_missions)
        env["SEEK_LEASE_SECONDS"] = str(self.settings.lease_seconds)
        env["SEEK_EVENT_FLUSH_SECONDS"] = str(self.settings.event_flush_seconds)
        env["SEEK_EVENT_LIVE_FLUSH_SECONDS"] = str(self.settings.event_live_flush_seconds)
        here = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        argv = cmd or [sys.executable, "-m", "server.cli.main", "worker", "--exit-with-parent"]

        def spawn() -> Any:
            return subprocess.Popen(argv, env=env, preexec_fn=_die_with_parent)

        self._spawn = spawn
        with self._lock:
            for _ in range(self.count):
                self.procs.append(spawn())
        import threading

        threading.Thread(target=self._supervise, name="seek-workers", daemon=True).start()
        return self

    def _supervise(self) -> None:
        """A worker that exits on its own (its stall watchdog, a crash) is replaced."""
        while not self._stopping.wait(1.0):
            with self._lock:
                for i, p in enumerate(self.procs):
                    code = p.poll()
                    if code is not None and not self._stopping.is_set():
                        _err.print(f"worker {p.pid} exited with status {code}; starting another")
                        self.procs[i] = self._spawn()
                        self.restarts += 1

    def stop(self) -> None:
        import time

        self._stopping.set()
        with self._lock:
            procs, self.procs = self.procs, []
        for p in procs:
            if p.poll() is None:
                p.terminate()
        deadline = time.monotonic() + self.settings.shutdown_seconds + 1.0
        for p in procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except Exception:
                p.kill()
                p.wait(timeout=5)


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the parent dies (Linux prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    except Exception:  # not Linux: --exit-with-parent's poll does it
        pass


def start_server(
    settings: Any, *, with_console: bool, console_token: str | None = None, banner: bool = True
) -> None:
    """Open the database, announce the admin token, load sites, serve (and the console)."""
    from server.app import create_app

    store = open_store(settings)
    new_admin = ensure_admin_token(store, settings)
    if settings.site_files:
        loaded = load_sites(store, [str(s) for s in settings.site_files], settings.site_limits())
        for rec in loaded:
            _err.print(f"site {rec.id}: {rec.name}")
    settings = settings.model_copy(update={"site_files": []})
    workers = WorkerProcesses(settings) if settings.workers > 0 else None
    replicas = (
        WorkerProcesses(settings, count=settings.api_processes - 1)
        if settings.api_processes > 1
        else None
    )

    def stop_workers() -> None:
        # In the app's shutdown: uvicorn re-raises SIGTERM once it has stopped, so code after
        # `run_uvicorn` would never run.
        if replicas is not None:
            replicas.stop()  # first: nothing can queue a mission once the workers stop
        if workers is None:
            return
        import time

        t0 = time.monotonic()
        workers.stop()
        t1 = time.monotonic()
        # this server's own workers ran its queue; what is still queued will not run
        n = store.interrupt_queued()
        _err.print(
            f"workers stopped in {t1 - t0:.1f} s; {n} queued missions marked interrupted "
            f"in {time.monotonic() - t1:.2f} s"
        )

    app = create_app(settings, store=store, on_shutdown=stop_workers)
    api_url = f"http://{_display_host(settings.host)}:{settings.port}"
    handle: dict[str, Any] = {}

    def started() -> None:
        if new_admin is not None:
            # Plain echo: a rich console would wrap the token on narrow terminals.
            typer.echo(f"admin token (shown once, store it now): {new_admin}", err=True)
        if banner:
            typer.echo(f"API: {api_url}  (OpenAPI: {api_url}/docs)", err=True)
        if with_console:
            try:
                from console.app import run_console
            except ImportError as exc:
                _err.print(f"[yellow]console unavailable[/yellow] ({exc}); serving the API alone")
                return
            token = console_token or new_admin
            handle["console"] = run_console(
                api_url, token, port=settings.console_port, host=settings.host
            )
            typer.echo(f"console: {handle['console'].url}", err=True)

    if workers is not None:
        workers.start()
    if replicas is not None:
        import sys

        cors = [arg for origin in settings.cors_origins for arg in ("--cors", origin)]
        replicas.start(
            [sys.executable, "-m", "server.cli.main", "serve", "--replica", "--workers", "0",
             "--host", str(settings.host), "--port", str(settings.port), *cors]
        )  # fmt: skip
    try:
        # With the console in the same process its polling would drown the terminal.
        run_uvicorn(
            app,
            settings,
            on_started=started,
            access_log=not with_console,
            reuse_port=replicas is not None,
        )
    finally:
        if "console" in handle:
            handle["console"].stop()
        if replicas is not None:
            replicas.stop()
        if workers is not None:
            workers.stop()  # normally done already, in the app's shutdown
        store.close()


def _display_host(host: str) -> str:
    return "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
