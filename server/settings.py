"""Server settings: one `Settings` object read from `SEEK_*` environment variables and flags.

Everything the server needs to start is here, so `create_app(settings)` is a pure function of
it and tests build apps with their own settings instead of patching globals.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict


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

    preload_rsn: bool = Field(
        default=False,
        description="Load the RSN in the background at start so the first mission is quick.",
    )

    @field_validator("cors_origins", "site_files", mode="before")
    @classmethod
    def _split_commas(cls, v: object) -> object:
        if isinstance(v, str):
            return [s.strip() for s in v.split(",") if s.strip()]
        return v

    def resolved_database_url(self) -> str:
        """The database URL in use: the explicit one, else SQLite in the data directory."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{self.data_dir / 'seek.db'}"
