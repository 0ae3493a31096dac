"""`seek site import --from ifc MODEL.ifc OUT.json` through the real typer app."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from mission.site import Site
from server.bench.bim_model import BimWriteParams, write_bim_model
from server.cli.main import app
from storage.files import load_site, load_site_named
from tests.mission.importers.conftest import doorless_doc

runner = CliRunner()


def test_import_prints_what_it_found(tmp_path: Path) -> None:
    src = tmp_path / "doorless.ifc"
    write_bim_model(Site.model_validate(doorless_doc()), BimWriteParams(wall=0.0)).write(str(src))
    out = tmp_path / "site.json"
    res = runner.invoke(
        app, ["site", "import", "--from", "ifc", str(src), str(out), "--building-type", "office"]
    )
    assert res.exit_code == 0, res.output
    assert "storeys: 1" in res.output and "spaces: 4 (3 rooms imported)" in res.output
    assert "doors: 1 (1 joining two rooms)" in res.output
    assert "unreached spaces: 2 (1 joined through a shared boundary, 1 left out" in res.output
    assert "JAN CLO" in res.output  # the warning names the space left out
    assert "building type: office (--building-type)" in res.output
    site = load_site(out)
    assert site.name == "doorless" and len(site.rooms) == 3


def test_bad_model_writes_nothing(tmp_path: Path) -> None:
    src = tmp_path / "bad.ifc"
    src.write_text("not a model")
    out = tmp_path / "site.json"
    res = runner.invoke(app, ["site", "import", "--from", "ifc", str(src), str(out)])
    assert res.exit_code == 1 and "not an IFC file" in res.output
    assert not out.exists() and not (tmp_path / "site.json.tmp").exists()


def test_model_without_spaces_names_what_is_missing(tmp_path: Path) -> None:
    import ifcopenshell.api.project
    import ifcopenshell.api.root

    f = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(f, ifc_class="IfcProject", name="P")
    src = tmp_path / "nospace.ifc"
    f.write(str(src))
    out = tmp_path / "site.json"
    res = runner.invoke(app, ["site", "import", "--from", "ifc", str(src), str(out)])
    assert res.exit_code == 1 and "no IfcSpace" in res.output
    assert not out.exists()


def test_unknown_format_is_a_usage_error(tmp_path: Path) -> None:
    res = runner.invoke(app, ["site", "import", "--from", "dwg", "a", str(tmp_path / "o.json")])
    assert res.exit_code == 2 and "ifc" in res.output


def test_spark_dsg_export_then_import(tmp_path: Path) -> None:
    graph = tmp_path / "demo.sparkdsg"
    res = runner.invoke(app, ["site", "export", "--to", "spark-dsg", "demo", str(graph)])
    assert res.exit_code == 0, res.output
    assert "21 rooms" in res.output and "54 objects" in res.output
    again = runner.invoke(app, ["site", "export", "--to", "spark-dsg", "demo", str(graph)])
    assert again.exit_code == 1 and "exists" in again.output
    out = tmp_path / "back.json"
    res = runner.invoke(app, ["site", "import", "--from", "spark-dsg", str(graph), str(out)])
    assert res.exit_code == 0, res.output
    assert load_site(out).to_dict() == load_site_named("demo").to_dict()


def test_spark_dsg_bad_input(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("[]")
    out = tmp_path / "o.json"
    res = runner.invoke(app, ["site", "import", "--from", "spark-dsg", str(bad), str(out)])
    assert res.exit_code == 1 and "not a Spark-DSG scene graph" in res.output
    assert not out.exists()
    res = runner.invoke(app, ["site", "export", "--to", "svg", "demo", str(out)])
    assert res.exit_code == 2 and "memory or spark-dsg" in res.output
    res = runner.invoke(app, ["site", "export", "--to", "spark-dsg", "demo"])
    assert res.exit_code == 2


def test_two_buildings_need_the_building_option(tmp_path: Path) -> None:
    from tests.mission.importers.conftest import two_storey_doc
    from tests.mission.importers.test_ifc import _add_second_building

    model = write_bim_model(Site.model_validate(two_storey_doc()))
    _add_second_building(model)
    src = tmp_path / "campus.ifc"
    model.write(str(src))
    out = tmp_path / "annex.json"
    res = runner.invoke(app, ["site", "import", "--from", "ifc", str(src), str(out)])
    assert res.exit_code == 1 and "--building" in res.output and not out.exists()
    res = runner.invoke(
        app, ["site", "import", "--from", "ifc", str(src), str(out), "--building", "Annex"]
    )
    assert res.exit_code == 0, res.output
    site = load_site(out)
    assert site.name == "Annex" and [r.label for r in site.rooms] == ["Workshop A.01"]


def test_import_json_report(tmp_path: Path) -> None:
    from tests.mission.importers.conftest import two_storey_doc

    src = tmp_path / "zwei.ifc"
    write_bim_model(Site.model_validate(two_storey_doc()), BimWriteParams(unit="foot")).write(
        str(src)
    )
    out = tmp_path / "zwei.json"
    res = runner.invoke(app, ["site", "import", "--from", "ifc", str(src), str(out), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["rooms"] == 4 and doc["connections"] == 3 and doc["objects"] == 3
    found = doc["found"]
    assert found["schema"] == "IFC4" and found["length_unit"].startswith("foot")
    assert found["storeys"] == 2 and found["spaces"] == 4 and found["door_connections"] == 2
    assert found["vertical_connections"] == 1 and found["unreached"] == []
    assert found["building_type_source"] == "unknown"


def test_recenter_prints_the_shift(tmp_path: Path) -> None:
    from mission.importers.ifc import _shift_doc
    from tests.mission.importers.conftest import two_storey_doc

    doc = two_storey_doc()
    _shift_doc(doc, (600_010.2, 20.7))
    src = tmp_path / "survey.ifc"
    write_bim_model(Site.model_validate(doc)).write(str(src))
    out = tmp_path / "s.json"
    res = runner.invoke(app, ["site", "import", "--from", "ifc", str(src), str(out), "--recenter"])
    assert res.exit_code == 0, res.output
    assert "plan shifted by (-600010, -20) m (--recenter)" in res.output
    assert min(x for r in load_site(out).rooms for x, _ in r.polygon or []) < 1.0
