"""The `seek` command line: one typer app, one sub-app per command group.

Heavy libraries (torch, pybullet, viser, sqlmodel) are imported inside commands, so
`seek --help` stays fast.
"""

from __future__ import annotations

import logging

import typer

from server.cli import bench as bench_cli
from server.cli import console as console_cli
from server.cli import db as db_cli
from server.cli import memory as memory_cli
from server.cli import plan as plan_cli
from server.cli import rsn as rsn_cli
from server.cli import sim as sim_cli
from server.cli import site as site_cli
from server.cli import token as token_cli
from server.cli.demo import demo as demo_cmd
from server.cli.serve import serve as serve_cmd
from server.cli.worker import worker as worker_cmd

app = typer.Typer(
    name="seek",
    help="SEEK mission server: semantic object search for inspection robots (RSS 2024).",
    no_args_is_help=True,
    add_completion=False,
)
app.add_typer(site_cli.app, name="site")
site_cli.app.command("import-memory")(memory_cli.import_memory)
app.add_typer(rsn_cli.app, name="rsn")
app.add_typer(db_cli.app, name="db")
app.add_typer(sim_cli.app, name="sim")
app.command("plan")(plan_cli.plan)
app.command("console")(console_cli.console)
app.command("serve")(serve_cmd)
app.command("worker")(worker_cmd)
app.command("demo")(demo_cmd)
app.add_typer(token_cli.app, name="token")
app.add_typer(bench_cli.app, name="bench")


@app.callback()
def _main(verbose: bool = typer.Option(False, "--verbose", "-v", help="Log debug output.")) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.WARNING,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )


if __name__ == "__main__":
    app()
