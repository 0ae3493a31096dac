"""`POST /api/sites/import?format=ifc` over real HTTP: admin only, the model stored as a site."""

from __future__ import annotations

from typing import Any

from mission.site import Site
from server.bench.bim_model import BimWriteParams, write_bim_model
from tests.mission.importers.conftest import doorless_doc, two_storey_doc
from tests.server.conftest import scripted_body

STEP = {"Content-Type": "application/x-step"}


def _ifc(doc: dict[str, Any], **kw: Any) -> bytes:
    return str(write_bim_model(Site.model_validate(doc), BimWriteParams(**kw)).to_string()).encode()


def test_admin_imports_a_model_and_gets_the_report(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    body = _ifc(doorless_doc(), wall=0.0, unit="millimetre")
    with srv.client("admin") as c:
        r = c.post("/api/sites/import?format=ifc&building_type=office", content=body, headers=STEP)
        assert r.status_code == 201, r.text
        out = r.json()
        assert out["name"] == "doorless" and out["rooms"] == 3
        rep = out["report"]
        assert rep["schema"] == "IFC4" and rep["spaces"] == 4 and rep["storeys"] == 1
        assert len(rep["unreached"]) == 2 and len(rep["left_out"]) == 1
        assert rep["building_type"] == "office" and rep["building_type_source"] == "option"
        assert any("JAN CLO" in w for w in out["warnings"])
        assert out["site"]["building_type"] == "office"
        got = c.get(f"/api/sites/{out['id']}").json()
        assert got["site"] == out["site"]
        again = c.post(
            "/api/sites/import?format=ifc&building_type=office", content=body, headers=STEP
        )
        assert again.status_code == 200 and again.json()["id"] == out["id"]
        named = c.post(
            "/api/sites/import?format=ifc&name=Zwei", content=_ifc(two_storey_doc()), headers=STEP
        )
        assert named.status_code == 201 and named.json()["name"] == "Zwei"
        assert named.json()["report"]["vertical_connections"] == 1


def test_refusals(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    body = _ifc(two_storey_doc())
    with srv.client("operator") as c:
        assert c.post("/api/sites/import?format=ifc", content=body, headers=STEP).status_code == 403
    with srv.client(None) as c:
        assert c.post("/api/sites/import?format=ifc", content=body, headers=STEP).status_code == 401
    with srv.client("admin") as c:
        r = c.post("/api/sites/import?format=ifc", content=b"not ifc", headers=STEP)
        assert r.status_code == 422 and "not an IFC file" in r.json()["detail"][0]["msg"]
        r = c.post(
            "/api/sites/import?format=ifc", content=body, headers={"Content-Type": "text/plain"}
        )
        assert r.status_code == 415
        r = c.post("/api/sites/import?format=dwg", content=body, headers=STEP)
        assert r.status_code == 422
        import ifcopenshell.api.project
        import ifcopenshell.api.root

        f = ifcopenshell.api.project.create_file(version="IFC4")
        ifcopenshell.api.root.create_entity(f, ifc_class="IfcProject", name="P")
        r = c.post("/api/sites/import?format=ifc", content=f.to_string().encode(), headers=STEP)
        assert r.status_code == 422 and "no IfcSpace" in r.json()["detail"][0]["msg"]
        assert c.get("/api/sites").json() == []  # nothing stored by any refusal


def test_two_buildings_through_the_api(live: Any) -> None:
    from tests.mission.importers.test_ifc import _add_second_building

    model = write_bim_model(Site.model_validate(two_storey_doc()))
    _add_second_building(model)
    body = str(model.to_string()).encode()
    srv = live(mission_body=scripted_body())
    with srv.client("admin") as c:
        r = c.post("/api/sites/import?format=ifc", content=body, headers=STEP)
        assert r.status_code == 422 and "Annex" in r.json()["detail"][0]["msg"]
        r = c.post("/api/sites/import?format=ifc&building=Annex", content=body, headers=STEP)
        assert r.status_code == 201 and r.json()["name"] == "Annex" and r.json()["rooms"] == 1


def test_spark_dsg_upload_binary_and_json(live: Any, tmp_path: Any) -> None:
    from mission.importers.hydra import spark_dsg_from_site
    from storage.files import load_site_named
    from storage.scene_graph_files import save_spark_dsg

    demo = load_site_named("demo")
    graph = spark_dsg_from_site(demo)
    path = tmp_path / "demo.json"
    save_spark_dsg(graph, path)
    srv = live(mission_body=scripted_body())
    binary = {"Content-Type": "application/octet-stream"}
    with srv.client("admin") as c:
        r = c.post("/api/sites/import?format=spark-dsg", content=graph.to_binary(), headers=binary)
        assert r.status_code == 201, r.text
        assert r.json()["site"] == demo.to_dict() and r.json()["report"] is None
        r = c.post(
            "/api/sites/import?format=spark-dsg&name=demo from json",
            content=path.read_bytes(),
            headers={"Content-Type": "application/json"},
        )
        assert r.status_code == 201 and r.json()["rooms"] == len(demo.rooms)
        r = c.post("/api/sites/import?format=spark-dsg", content=b"nope", headers=binary)
        assert r.status_code == 422 and "not a Spark-DSG scene graph" in r.text
        assert (
            c.post("/api/sites/import?format=spark-dsg", content=b"x", headers=STEP).status_code
            == 415
        )
