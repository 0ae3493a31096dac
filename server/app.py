"""The FastAPI application: `create_app(settings)` builds the store, event bus, metrics and
routes, and nothing happens at import time.

The API process never runs a mission: it stores it `queued` and a worker (`server.worker`,
`seek worker`, or the worker processes `seek serve` starts) claims and runs it. Event
streams read the stored events, woken by `server.event_watch` (PostgreSQL NOTIFY, SQLite a
short poll), so any replica streams any mission.

Start-up (lifespan): missions of workers that are gone are marked `interrupted`
(`MissionRepo.expire_leases`, then every half lease), the site files named in the settings
are loaded. Shut-down: the engine is disposed.

`create_app(settings, mission_body=...)` (or `in_process_worker=True`) also runs a `Worker`
in a thread of this process with that body: the test harness's way to run missions next to
one app. Production runs workers as processes.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from server.auth import Role, TokenVerifier
from server.auth_gate import AuthGate
from server.dsg_cache import DsgCache
from server.event_watch import EventWatcher
from server.events import EventBus
from server.metrics import RequestLatencyMiddleware, ServerMetrics
from server.runner import MissionBody
from server.service import MissionService
from server.settings import Settings

log = logging.getLogger(__name__)
VERSION = "0.1.0"


@dataclass
class ServerState:
    """Everything the routes reach through `server.deps`."""

    settings: Settings
    store: Any
    store_adapter: MissionService
    bus: EventBus
    metrics: ServerMetrics
    verifier: TokenVerifier
    dsg: DsgCache
    watcher: EventWatcher
    worker: Any = None
    """The in-process `server.worker.Worker` (tests), else None."""
    hot_path_served: dict[str, int] = field(default_factory=lambda: {"GET": 0, "POST": 0})
    """Requests `server.hot_path.HotPath` answered itself, by method."""
    started_at: float = field(default_factory=time.time)
    _rsn: Any = None
    _rsn_lock: threading.Lock = field(default_factory=threading.Lock)

    def rsn(self) -> Any:
        """The RSN, loaded on first use (seconds: the encoder) and kept for the process."""
        with self._rsn_lock:
            if self._rsn is None:
                from storage.rsn_store import load_rsn

                self._rsn = load_rsn()
            return self._rsn

    def wake_worker(self) -> None:
        if self.worker is not None:
            self.worker.wake()


def create_app(
    settings: Settings | None = None,
    *,
    mission_body: MissionBody | None = None,
    store: Any = None,
    in_process_worker: bool | None = None,
    on_shutdown: Callable[[], None] | None = None,
) -> FastAPI:
    """Build the app. `store`: an already open `Store`. `mission_body` / `in_process_worker`:
    run a worker thread in this process (tests; `mission_body` None = the simulated robot).
    `on_shutdown`: called (in a thread) when the app shuts down, before the store closes."""
    from storage.repo import Store

    settings = settings or Settings()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    owns_store = store is None
    if store is None:
        store = Store.open(settings.resolved_database_url())
    service = MissionService(store)
    dsg_cache = DsgCache(store)
    watcher = EventWatcher(store, poll_seconds=settings.event_poll_seconds)
    bus = EventBus(
        service.persist_events,
        service.events_after,
        service.is_final,
        flush_seconds=settings.event_flush_seconds,
        wait=watcher.wait,
    )
    holder: dict[str, ServerState] = {}

    def in_process_published() -> int:  # the in-process worker's bus publishes the events
        st = holder.get("state")
        return st.worker.bus.published_total if st is not None and st.worker is not None else 0

    metrics = ServerMetrics(
        count_by_status=service.count_by_status,
        queue_depth=bus.queue_depth,
        running=lambda: store.count_status("running"),
        published_total=lambda: bus.published_total + in_process_published(),
        workers=lambda: store.list_workers(seen_within_s=600.0),
    )
    static: dict[str, Role] = {}
    if settings.admin_token is not None and settings.admin_token.get_secret_value():
        static[settings.admin_token.get_secret_value()] = "admin"

    def lookup(token: str) -> str | None:
        rec = store.verify_token(token)
        return None if rec is None else str(rec.role)

    verifier = TokenVerifier(lookup, static, cache_seconds=settings.token_cache_seconds)
    state = ServerState(settings, store, service, bus, metrics, verifier, dsg_cache, watcher)
    holder["state"] = state
    if in_process_worker is None:
        in_process_worker = mission_body is not None

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        marked = store.expire_leases()
        if marked:
            log.warning("%d missions of stopped workers marked interrupted", len(marked))
        stop_reaper = threading.Event()

        def reap() -> None:  # a worker that died: its missions end when the lease runs out
            while not stop_reaper.wait(settings.lease_seconds / 2):
                try:
                    store.expire_leases()
                except Exception as exc:
                    log.warning("lease check failed: %s", exc)

        threading.Thread(target=reap, name="seek-lease-reaper", daemon=True).start()
        if settings.preload_rsn:

            def warm() -> None:
                try:
                    from storage.vocabulary_store import load_resolver

                    load_resolver()  # first: POST /api/missions resolves its target with it
                    state.rsn()
                except Exception as exc:  # reported again, as a 503, when it is used
                    log.warning("RSN not loaded: %s", exc)

            threading.Thread(target=warm, name="seek-rsn-preload", daemon=True).start()
        if settings.site_files:
            from server.sites import load_site_files

            load_site_files(store, settings.site_files, settings.site_limits())
        if in_process_worker:
            from server.worker import Worker

            state.worker = Worker(
                store,
                settings,
                mission_body,
                rsn=state.rsn,
                on_plan_seconds=metrics.planning_seconds.observe,
            ).start()
        try:
            yield
        finally:
            stop_reaper.set()
            if on_shutdown is not None:  # e.g. `seek serve` stopping its worker processes
                try:
                    await asyncio.to_thread(on_shutdown)
                except Exception:
                    log.exception("shutdown hook failed")
            if state.worker is not None:
                state.worker.stop()
                store.interrupt_queued()  # nothing else runs this app's queue
            watcher.close()
            service.close()
            if owns_store:
                store.close()

    app = FastAPI(
        title="SEEK mission server",
        version=VERSION,
        description=(
            "Semantic object search for inspection robots (SEEK, RSS 2024): sites, RSN "
            "predictions, missions on the simulated robot, and their live event streams."
        ),
        lifespan=lifespan,
        max_body_size=settings.max_body_bytes,
        docs_url=None,  # served below from local assets (no CDN: /docs works offline)
        redoc_url=None,
        # Off unless asked for: with it on, FastAPI looks up the global OpenTelemetry
        # providers on every request (about 4% of the API's CPU in a `seek bench api` profile)
        telemetry=None
        if settings.otel_telemetry
        else {"tracing": False, "metrics": False, "logs": False},
    )
    app.state.seek = state
    gate_routes: list[Any] = []  # filled with the resource routers' routes below
    from server.hot_path import HotPath
    from server.routes import missions as missions_routes

    if settings.hot_path:  # inside the gate: its requests are authenticated already
        app.add_middleware(
            HotPath,
            state=state,
            routes=lambda: missions_routes.router.routes,
            exception_handlers=lambda: app.exception_handlers,
            max_body_bytes=settings.max_body_bytes,
        )
    app.add_middleware(AuthGate, verifier=verifier, routes=lambda: gate_routes)
    _local_docs(app)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST"],
            allow_headers=["Authorization", "Content-Type", "Idempotency-Key", "Last-Event-ID"],
        )
    app.add_middleware(RequestLatencyMiddleware, metrics=metrics)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = []
        for err in exc.errors():
            loc = [str(p) for p in err.get("loc", ())]
            errors.append(
                {
                    "field": ".".join(p for p in loc if p != "body") or "body",
                    "loc": loc,
                    "msg": str(err.get("msg", "")),
                    "type": str(err.get("type", "")),
                }
            )
        return JSONResponse({"detail": errors}, status_code=422)

    from storage.database import DatabaseBusyError

    @app.exception_handler(DatabaseBusyError)
    async def _busy(request: Request, exc: DatabaseBusyError) -> JSONResponse:
        # the write lock was not free within the store's deadline: try again later
        return JSONResponse({"detail": str(exc)}, status_code=503, headers={"Retry-After": "5"})

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> Any:
        if exc.status_code == 400 and exc.detail == "There was an error parsing the body":
            # FastAPI's answer to a body it could not decode (e.g. JSON nested too deeply):
            # a malformed body is a 422 naming the body, like any other invalid JSON.
            return JSONResponse(
                {
                    "detail": [
                        {
                            "field": "body",
                            "msg": "the body could not be parsed as JSON "
                            "(malformed or nested too deeply)",
                            "type": "json_invalid",
                        }
                    ]
                },
                status_code=422,
            )
        return await http_exception_handler(request, exc)

    from server.routes import events, health, missions, rsn, site_import, sites, workers
    from server.routes import metrics as metrics_routes

    # site_import before sites: its /api/sites/import must not match /api/sites/{site_id}
    for module in (health, metrics_routes, site_import, sites, rsn, missions, events, workers):
        app.include_router(module.router)
        gate_routes.extend(module.router.routes)
    return app


DOCS_ASSETS = "/docs-assets"


def _local_docs(app: FastAPI) -> None:
    """Swagger UI at /docs with its script, style and icon served by this server (from the
    `fastapi-offline` package's copy), so the page works without internet access."""
    import os

    import fastapi_offline
    from fastapi.openapi.docs import get_swagger_ui_html
    from fastapi.responses import HTMLResponse
    from fastapi.staticfiles import StaticFiles

    static = os.path.join(os.path.dirname(fastapi_offline.__file__), "static")
    app.mount(DOCS_ASSETS, StaticFiles(directory=static), name="docs-assets")

    @app.get("/docs", include_in_schema=False)
    async def swagger_ui() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title=f"{app.title} - API",
            swagger_js_url=f"{DOCS_ASSETS}/swagger-ui-bundle.js",
            swagger_css_url=f"{DOCS_ASSETS}/swagger-ui.css",
            swagger_favicon_url=f"{DOCS_ASSETS}/favicon.png",
        )
