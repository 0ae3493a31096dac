"""Opening IFC files (storage.bim): real files on disk and uploaded bytes, bad input refused."""

from __future__ import annotations

from pathlib import Path

import pytest

from storage.bim import BimFileError, ifc_model_from_bytes, open_ifc_model


def _model_text() -> str:
    import ifcopenshell.api.project
    import ifcopenshell.api.root

    f = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(f, ifc_class="IfcProject", name="P")
    ifcopenshell.api.root.create_entity(f, ifc_class="IfcSpace", name="101")
    return str(f.to_string())


def test_opens_a_file_and_bytes(tmp_path: Path) -> None:
    p = tmp_path / "m.ifc"
    p.write_text(_model_text())
    assert len(open_ifc_model(p).by_type("IfcSpace")) == 1
    assert len(ifc_model_from_bytes(p.read_bytes()).by_type("IfcSpace")) == 1


@pytest.mark.parametrize(
    "content, match",
    [
        (b"garbage", "not an IFC file"),
        (b'{"rooms": []}', "not an IFC file"),
        (
            b"ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\nENDSEC;\nEND-ISO-10303-21;\n",
            "cannot be read as IFC|no IfcProject",
        ),
    ],
)
def test_bad_input_is_named(tmp_path: Path, content: bytes, match: str) -> None:
    p = tmp_path / "bad.ifc"
    p.write_bytes(content)
    with pytest.raises(BimFileError, match=match):
        open_ifc_model(p)
    with pytest.raises(BimFileError, match=match):
        ifc_model_from_bytes(content, "upload.ifc")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(BimFileError, match="no such file"):
        open_ifc_model(tmp_path / "nope.ifc")
