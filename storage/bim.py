"""BIM model files (IFC, STEP physical file): the file-opening side of `mission.importers.ifc`.

`mission.importers.ifc.site_from_ifc` takes an opened model and is pure; this adapter
opens one from a path (the CLI) or from uploaded bytes (the API) with clear errors, and
refuses what is not an IFC file before ifcopenshell sees it (its text parser accepts
arbitrary text as an empty model).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

MAX_IFC_BYTES = 512 * 1024 * 1024
_MAGIC = b"ISO-10303-21;"


class BimFileError(ValueError):
    """A file that is not a readable IFC model; the message names the file and the reason."""


def _check_header(head: bytes, where: str) -> None:
    if not head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(_MAGIC):
        raise BimFileError(
            f"{where}: not an IFC file (an IFC STEP file starts with 'ISO-10303-21;'; "
            "ifcXML and ifcZIP are not supported: export as .ifc)"
        )


def _check_project(model: Any, where: str) -> None:
    try:
        projects = model.by_type("IfcProject")
    except RuntimeError as exc:  # e.g. "No schema loaded": the header names no FILE_SCHEMA
        raise BimFileError(f"{where}: cannot be read as IFC ({exc})") from exc
    if not projects:
        raise BimFileError(f"{where}: the IFC file has no IfcProject (truncated or not a model)")


def open_ifc_model(path: str | os.PathLike[str]) -> Any:
    """Open an IFC file as an `ifcopenshell.file`; raises `BimFileError`."""
    try:
        import ifcopenshell
    except ImportError as exc:  # the optional extra is not installed
        raise BimFileError(
            "reading IFC needs ifcopenshell: pip install 'seek-mission[ifc]'"
        ) from exc
    p = Path(path)
    if not p.is_file():
        raise BimFileError(f"{p}: no such file")
    size = p.stat().st_size
    if size > MAX_IFC_BYTES:
        raise BimFileError(f"{p}: {size} bytes is over the {MAX_IFC_BYTES} limit")
    with p.open("rb") as fh:
        _check_header(fh.read(256), str(p))
    try:
        model = ifcopenshell.open(str(p))
    except (ifcopenshell.Error, RuntimeError, OSError) as exc:
        raise BimFileError(f"{p}: cannot be read as IFC ({exc})") from exc
    _check_project(model, str(p))
    return model


def ifc_model_from_bytes(data: bytes, where: str = "upload") -> Any:
    """Open IFC file contents held in memory (an API upload); raises `BimFileError`."""
    try:
        import ifcopenshell
    except ImportError as exc:
        raise BimFileError(
            "reading IFC needs ifcopenshell: pip install 'seek-mission[ifc]'"
        ) from exc
    if len(data) > MAX_IFC_BYTES:
        raise BimFileError(f"{where}: {len(data)} bytes is over the {MAX_IFC_BYTES} limit")
    _check_header(data[:256], where)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")  # STEP files are 7-bit; stray 8-bit bytes are kept
    try:
        model = ifcopenshell.file.from_string(text)
    except (ifcopenshell.Error, RuntimeError) as exc:
        raise BimFileError(f"{where}: cannot be read as IFC ({exc})") from exc
    _check_project(model, where)
    return model
