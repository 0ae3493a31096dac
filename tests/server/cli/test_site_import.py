"""`seek site import --from procthor IN OUT` through the real typer app."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from server.cli.main import app
from storage.files import load_site

runner = CliRunner()
HOUSE = Path("/work/shared/data/procthor_houses/house_1.json")


@pytest.mark.skipif(not HOUSE.is_file(), reason="shared ProcTHOR houses not present")
def test_import_writes_a_valid_site(tmp_path: Path) -> None:
    out = tmp_path / "sites" / "h1.json"
    res = runner.invoke(app, ["site", "import", "--from", "procthor", str(HOUSE), str(out)])
    assert res.exit_code == 0, res.output
    site = load_site(out)
    assert site.name == "house_1" and len(site.rooms) == 4
    again = runner.invoke(app, ["site", "import", "--from", "procthor", str(HOUSE), str(out)])
    assert again.exit_code == 1 and "exists" in again.output
    forced = runner.invoke(
        app,
        ["site", "import", "--from", "procthor", "--force", "--name", "H1", str(HOUSE), str(out)],
    )
    assert forced.exit_code == 0 and load_site(out).name == "H1"


def test_import_bad_input_writes_nothing(tmp_path: Path) -> None:
    src = tmp_path / "bad.json"
    src.write_text(json.dumps({"rooms": [{"id": "room|1", "floorPolygon": [{"x": 0, "z": 0}]}]}))
    out = tmp_path / "out.json"
    res = runner.invoke(app, ["site", "import", "--from", "procthor", str(src), str(out)])
    assert res.exit_code == 1
    assert "floorPolygon" in res.output
    assert not out.exists()
    src.write_text("{nope")
    res = runner.invoke(app, ["site", "import", "--from", "procthor", str(src), str(out)])
    assert res.exit_code == 1 and "not valid JSON" in res.output and not out.exists()
    res = runner.invoke(app, ["site", "import", "--from", "dwg", str(src), str(out)])
    assert res.exit_code == 2
