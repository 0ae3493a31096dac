"""`seek db upgrade`, `seek site export` and `seek site import-memory` on both backends."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from typer.testing import CliRunner

from server.cli.main import app
from storage.models import MissionCreate
from storage.repo import ObjectSighting, StepRecord, Store

runner = CliRunner()


def _head_revision() -> str:
    """The newest migration's id (file names start with it)."""
    import storage

    versions = Path(storage.__file__).parent / "migrations" / "versions"
    return max(p.name.split("_")[0] for p in versions.glob("[0-9]*_*.py"))


def test_db_upgrade_creates_the_default_sqlite_file(tmp_path: Path) -> None:
    head = _head_revision()
    assert head >= "0002"  # the worker lease columns
    env = {**os.environ, "SEEK_DATA_DIR": str(tmp_path / "data")}
    env.pop("SEEK_DATABASE_URL", None)
    out = subprocess.run(
        [sys.executable, "-m", "server.cli.main", "db", "upgrade"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "data" / "seek.db").is_file()
    assert f"at revision {head}" in out.stdout
    again = subprocess.run(
        [sys.executable, "-m", "server.cli.main", "db", "current"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert again.returncode == 0 and f"current: {head}" in again.stdout


def test_db_upgrade_on_url_and_bad_url(db_url: str) -> None:
    res = runner.invoke(app, ["db", "upgrade", "--db", db_url])
    assert res.exit_code == 0, res.output
    bad = runner.invoke(app, ["db", "upgrade", "--db", "mysql://x/y"])
    assert bad.exit_code == 2 and "not supported" in bad.output


def test_export_then_import_memory(
    db_url: str, three_room_json: dict[str, Any], tmp_path: Path
) -> None:
    store = Store.open(db_url)
    try:
        site = store.create_site("hq", three_room_json)
        m, _ = store.create_mission(MissionCreate(site_id=site.id, query="q", target="mug"))
        store.set_status(m.id, "running")
        store.record_step(
            m.id,
            StepRecord(
                step=0, objects=[ObjectSighting("mug-1", "mug", "r-office", (12, 3, 1), 0.9)]
            ),
        )
    finally:
        store.close()
    out = tmp_path / "mem" / "hq.json"
    res = runner.invoke(app, ["site", "export", "--site", "hq", "--out", str(out), "--db", db_url])
    assert res.exit_code == 0, res.output
    doc = json.loads(out.read_text())
    assert doc["schema"] == "seek.memory/v1" and doc["objects"][0]["object_id"] == "mug-1"

    res = runner.invoke(app, ["site", "import-memory", str(out), "--db", db_url])
    assert res.exit_code == 1 and "exists" in res.output
    res = runner.invoke(app, ["site", "import-memory", str(out), "--name", "hq-2", "--db", db_url])
    assert res.exit_code == 0, res.output
    assert "created site 'hq-2'" in res.output
    res = runner.invoke(app, ["site", "import-memory", str(out), "--replace", "--db", db_url])
    assert res.exit_code == 0 and "replaced" in res.output

    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    res = runner.invoke(app, ["site", "import-memory", str(broken), "--name", "x", "--db", db_url])
    assert res.exit_code == 2 and "not JSON" in res.output
    res = runner.invoke(
        app, ["site", "export", "--site", "nope", "--out", str(out), "--db", db_url]
    )
    assert res.exit_code == 1 and "no site" in res.output
