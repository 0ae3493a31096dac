"""`seek db ...`: create or migrate the database (SQLite file by default, PostgreSQL by URL)."""

from __future__ import annotations

import typer
from rich.console import Console

app = typer.Typer(help="The mission database: migrations.", no_args_is_help=True)
_err = Console(stderr=True, soft_wrap=True)

DB_HELP = (
    "Database URL (sqlite:///FILE or postgresql+psycopg://USER@HOST/DB). "
    "Default: $SEEK_DATABASE_URL, else $SEEK_DATA_DIR/seek.db (~/.local/share/seek/seek.db)."
)


def _redacted(url: str) -> str:
    from sqlalchemy.engine import make_url

    return make_url(url).render_as_string(hide_password=True)


@app.command("upgrade")
def upgrade(
    db: str | None = typer.Option(None, "--db", help=DB_HELP),
    revision: str = typer.Option("head", "--revision", help="Alembic revision to migrate to."),
) -> None:
    """Create the database or migrate it to the newest schema (safe to run again)."""
    from storage import db as storage_db

    try:
        url = storage_db.upgrade(db, revision)
    except ValueError as exc:
        _err.print(f"[red]error[/red] {exc}", highlight=False)
        raise typer.Exit(2) from None
    except Exception as exc:  # connection refused, permission denied, ...
        _err.print(f"[red]error[/red] cannot migrate the database: {exc}", highlight=False)
        raise typer.Exit(1) from None
    engine = storage_db.make_engine(url)
    try:
        current = storage_db.current_revision(engine)
    finally:
        engine.dispose()
    typer.echo(f"{_redacted(url)}: at revision {current}")


@app.command("current")
def current(db: str | None = typer.Option(None, "--db", help=DB_HELP)) -> None:
    """Print the database's schema revision and the newest one this code ships."""
    from storage import db as storage_db

    try:
        engine = storage_db.make_engine(db)
    except ValueError as exc:
        _err.print(f"[red]error[/red] {exc}", highlight=False)
        raise typer.Exit(2) from None
    try:
        rev = storage_db.current_revision(engine)
    except Exception as exc:
        _err.print(f"[red]error[/red] cannot read the database: {exc}", highlight=False)
        raise typer.Exit(1) from None
    finally:
        engine.dispose()
    typer.echo(
        f"current: {rev or 'none (run seek db upgrade)'}; newest: {storage_db.head_revision()}"
    )
