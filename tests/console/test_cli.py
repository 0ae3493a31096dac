"""`seek console`: options and refusals (the running console is tested in test_app.py)."""

from __future__ import annotations

from typer.testing import CliRunner

from server.cli.main import app


def test_help_documents_every_option():
    out = CliRunner().invoke(app, ["console", "--help"])
    assert out.exit_code == 0
    for option in ("--server", "--token", "--port", "--host", "--transport"):
        assert option in out.output


def test_bad_transport_and_server_url_are_refused():
    runner = CliRunner()
    out = runner.invoke(app, ["console", "--transport", "carrier-pigeon"])
    assert out.exit_code == 2 and "--transport" in out.output
    out = runner.invoke(app, ["console", "--server", "localhost:8000"])
    assert out.exit_code == 2 and "http" in out.output
