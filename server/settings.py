"""Server settings: one `Settings` object read from `SEEK_*` environment variables and flags.

Everything the server needs to start is here, so `create_app(settings)` is a pure function of
it and tests build apps with their own settings instead of patching globals.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

if TYPE_CHECKING:
    from server.site_limits import SiteLimits


def default_data_dir() -> Path:
    """`$SEEK_DATA_DIR`, else `$XDG_DATA_HOME/seek`, else `~/.local/share/seek`."""
    env = os.environ.get("SEEK_DATA_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_DATA_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".local" / "share") / "seek"


class Settings(BaseSettings):
    """Configuration of the mission server (environment prefix `SEEK_`)."""

    model_config = SettingsConfigDict(env_prefix="SEEK_", extra="ignore", frozen=True)

    database_url: str | None = Field(
        default=None,
        description="SQLAlchemy URL; None means a SQLite file in the data directory.",
    )
    data_dir: Path = Field(default_factory=default_data_dir, description="Data directory.")
    host: str = Field(default="127.0.0.1", description="Interface the API listens on.")
    port: int = Field(default=8000, ge=0, le=65535, description="API port.")
    console_port: int = Field(default=8080, ge=0, le=65535, description="viser console port.")
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="Origins allowed by CORS (comma separated in the env); empty = CORS off.",
    )
    max_body_bytes: int = Field(
        default=8 * 1024 * 1024, ge=1024, description="Request bodies above this get 413."
    )
    mission_pace: float = Field(
        default=1.0,
        ge=0.0,
        le=1000.0,
        description="Real-time factor of simulated missions: 1 = real time, 10 = ten times "
        "faster, 0 = as fast as the machine allows.",
    )
    camera_fps: float = Field(
        default=1.5,
        ge=0.0,
        le=10.0,
        description="Camera images per wall-clock second a simulated mission sends to the "
        "console (a `camera` event: RGB and semantic JPEG, detections boxed); 0 = none.",
    )
    max_concurrent_missions: int = Field(
        default=8, ge=1, le=64, description="Missions executed at once; more wait queued."
    )
    admin_token: SecretStr | None = Field(
        default=None, description="Admin bearer token accepted and stored (hashed) at start."
    )
    site_files: Annotated[list[Path], NoDecode] = Field(
        default_factory=list, description="Site files (or 'demo') loaded at start."
    )
    token_cache_seconds: float = Field(
        default=5.0, ge=0.0, description="How long a verified token is trusted without a lookup."
    )
    sse_keepalive_seconds: float = Field(
        default=15.0, gt=0.0, description="Comment line sent on idle SSE streams."
    )
    event_flush_seconds: float = Field(
        default=0.5,
        gt=0.0,
        le=5.0,
        description="Events of a running mission are written to storage at least this often.",
    )
    event_live_flush_seconds: float = Field(
        default=0.03,
        gt=0.0,
        le=5.0,
        description="... and at least this often while a console or client streams it live "
        "(API processes tell the workers; the delay a live view sees from the database "
        "hop). 0.03: under the 50 ms between poses at pace 2, so each pose of a watched "
        "mission is written as it is published (demo office runs).",
    )

    site_max_rooms: int = Field(default=500, ge=1, description="Rooms per site.")
    site_max_polygon_vertices: int = Field(
        default=500, ge=3, description="Vertices of one room polygon."
    )
    site_max_extent_m: float = Field(
        default=1000.0, gt=0.0, description="Width or depth of a site's bounding box (m)."
    )
    site_max_location_nodes: int = Field(
        default=20_000, ge=1, description="Location nodes the scene graph samples per site."
    )
    site_max_objects: int = Field(default=2000, ge=0, description="Objects per site file.")

    workers: int = Field(
        default=1,
        ge=0,
        le=64,
        description="`seek serve`: worker processes it starts itself (0: missions run only "
        "on `seek worker` processes elsewhere).",
    )
    api_processes: int = Field(
        default=1,
        ge=1,
        le=64,
        description="`seek serve`: API processes serving the one port (SO_REUSEPORT: the "
        "kernel spreads connections over them); each is a full replica on the same database.",
    )
    lease_seconds: float = Field(
        default=30.0,
        ge=1.0,
        le=600.0,
        description="A worker's claim on a running mission lasts this long unless renewed; "
        "a worker that dies leaves its missions `interrupted` after it (one of this host: "
        "at once). 30 s: with 10 s, 17-21 of 64 missions started at once on a 2-core host "
        "lost their lease while their worker was busy starting them (seek bench api "
        "--sustained 64 on PostgreSQL).",
    )
    heartbeat_seconds: float = Field(
        default=0.25,
        gt=0.0,
        le=5.0,
        description="How often a worker checks its missions' claims and cancel flags (and "
        "renews leases every third of a lease); cancels reach it sooner through "
        "`cancel_poll_seconds` (and NOTIFY on PostgreSQL).",
    )
    cancel_poll_seconds: float = Field(
        default=0.1,
        gt=0.0,
        le=60.0,
        description="How often a worker reads which of its running missions were cancelled "
        "(one primary-key query for all of them, in a thread of its own; PostgreSQL also "
        "wakes it at once on `NOTIFY seek_cancel`, the poll is the safety net there). 0.1 s "
        "chosen on the dev building generated-office-500 (`seek bench cancel --span 2`).",
    )
    worker_stall_seconds: float = Field(
        default=60.0,
        ge=0.0,
        le=3600.0,
        description="`seek worker` exits (status 1, with every thread's traceback on stderr) "
        "when its interpreter made no progress for this long, e.g. a C call holding the GIL: "
        "a frozen worker would keep its database locks (0: never).",
    )
    worker_poll_seconds: float = Field(
        default=0.2, gt=0.0, le=10.0, description="How often an idle worker looks for work."
    )
    event_poll_seconds: float = Field(
        default=0.1,
        gt=0.0,
        le=5.0,
        description="How often an API process polls stored events for its streams on SQLite "
        "(PostgreSQL streams wake on NOTIFY).",
    )
    shutdown_seconds: float = Field(
        default=3.0,
        gt=0.0,
        le=60.0,
        description="A stopping worker waits this long for its missions to record `interrupted`.",
    )
    exit_with_parent: bool = Field(
        default=False, description="A worker stops when the process that started it is gone."
    )

    preload_rsn: bool = Field(
        default=False,
        description="Load the RSN in the background at start so the first mission is quick.",
    )
    hot_path: bool = Field(
        default=True,
        description="Serve plainly valid POST /api/missions and GET /api/missions/{id} "
        "requests without FastAPI's request handling (`server.hot_path`); off: every "
        "request goes through FastAPI (the same answers, more CPU per request).",
    )
    otel_telemetry: bool = Field(
        default=False,
        description="FastAPI's native OpenTelemetry spans, metrics and logs, for a process "
        "that configures an OpenTelemetry provider (off: FastAPI then skips its provider "
        "check on every request; Prometheus metrics at /metrics are not affected).",
    )

    @field_validator("cors_origins", "site_files", mode="before")
    @classmethod
    def _split_commas(cls, v: object) -> object:
        if isinstance(v, str):
            return [s.strip() for s in v.split(",") if s.strip()]
        return v

    def site_limits(self) -> SiteLimits:
        """The per-site caps (`server.site_limits`), checked before any work on a site."""
        from server.site_limits import SiteLimits

        return SiteLimits(
            max_rooms=self.site_max_rooms,
            max_polygon_vertices=self.site_max_polygon_vertices,
            max_extent_m=self.site_max_extent_m,
            max_location_nodes=self.site_max_location_nodes,
            max_objects=self.site_max_objects,
        )

    def resolved_database_url(self) -> str:
        """The database URL in use: the explicit one, else SQLite in the data directory."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{self.data_dir / 'seek.db'}"
