"""`seek token ...`: create, list and revoke API bearer tokens (stored as SHA-256 hashes)."""

from __future__ import annotations

import typer
from rich.console import Console

app = typer.Typer(
    help="API bearer tokens: create (printed once), list, revoke.", no_args_is_help=True
)
_err = Console(stderr=True, soft_wrap=True)

_DB_HELP = "Database URL (default $SEEK_DATABASE_URL, else SQLite in $SEEK_DATA_DIR)."


def _open(db: str | None):  # noqa: ANN202 - returns storage.repo.Store
    from storage.repo import Store

    try:
        return Store.open(db)
    except ValueError as exc:
        _err.print(f"[red]error[/red] {exc}")
        raise typer.Exit(2) from None


@app.command("create")
def create(
    role: str = typer.Option(..., "--role", help="viewer (read), operator (missions) or admin."),
    name: str = typer.Option("cli", "--name", help="A label to tell tokens apart in listings."),
    db: str | None = typer.Option(None, "--db", help=_DB_HELP),
) -> None:
    """Create a token and print it once on stdout; only its hash is stored."""
    from server.auth import ROLES

    if role not in ROLES:
        _err.print(f"[red]error[/red] --role must be one of {', '.join(ROLES)}, got {role!r}")
        raise typer.Exit(2)
    store = _open(db)
    try:
        plaintext, rec = store.create_token(name, role)
    finally:
        store.close()
    typer.echo(plaintext)
    _err.print(f"token {rec.id} ({role}, {name!r}) created; it is not shown again")


@app.command("list")
def list_tokens(db: str | None = typer.Option(None, "--db", help=_DB_HELP)) -> None:
    """List tokens (id, role, name, prefix, created, revoked); never the tokens themselves."""
    from server.cli.ui import out, table

    store = _open(db)
    try:
        tokens = store.list_tokens()
    finally:
        store.close()
    rows = [
        [
            str(t.id),
            t.role,
            t.name,
            f"{t.prefix}...",
            f"{t.created_at:%Y-%m-%d %H:%M}",
            f"{t.revoked_at:%Y-%m-%d %H:%M}" if t.revoked_at else "",
        ]
        for t in tokens
    ]
    out.print(table(None, ["id", "role", "name", "starts with", "created", "revoked"], rows))
    if not rows:
        _err.print("no tokens yet: create one with `seek token create --role operator`")


@app.command("revoke")
def revoke(
    token_id: int = typer.Argument(..., help="Id from `seek token list`."),
    db: str | None = typer.Option(None, "--db", help=_DB_HELP),
) -> None:
    """Revoke a token: it is refused from then on (a running server within a few seconds)."""
    from storage.repo import NotFoundError

    store = _open(db)
    try:
        store.revoke_token(token_id)
    except NotFoundError as exc:
        _err.print(f"[red]error[/red] {exc}")
        raise typer.Exit(1) from None
    finally:
        store.close()
    _err.print(f"token {token_id} revoked")
