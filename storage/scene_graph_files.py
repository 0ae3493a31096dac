"""Spark-DSG scene graph files: the file side of `mission.importers.hydra` (which is pure).

Spark-DSG chooses the encoding from the file name: `.json` is JSON, anything else (Hydra
writes `.sparkdsg`) its binary format; both open in Hydra's tools.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


class SceneGraphFileError(ValueError):
    """A file that is not a readable Spark-DSG graph; the message names the file."""


def _spark_dsg() -> Any:
    try:
        import spark_dsg
    except ImportError as exc:  # the optional extra is not installed
        raise SceneGraphFileError(
            "Spark-DSG files need spark-dsg: pip install 'seek-mission[sparkdsg]'"
        ) from exc
    return spark_dsg


def load_spark_dsg(path: str | os.PathLike[str]) -> Any:
    """Open a Spark-DSG file (.json or binary) as a `spark_dsg.DynamicSceneGraph`."""
    spark_dsg = _spark_dsg()
    p = Path(path)
    if not p.is_file():
        raise SceneGraphFileError(f"{p}: no such file")
    try:
        return spark_dsg.DynamicSceneGraph.load(str(p))
    except Exception as exc:  # the bindings raise RuntimeError/ValueError/json errors
        raise SceneGraphFileError(f"{p}: not a Spark-DSG scene graph ({exc})") from exc


def save_spark_dsg(graph: Any, path: str | os.PathLike[str]) -> None:
    """Write atomically: to a temporary name beside `path`, renamed over it when complete."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.stem}.tmp{p.suffix}")  # keep the suffix: it picks the encoding
    graph.save(str(tmp), include_mesh=False)
    tmp.replace(p)


def spark_dsg_from_bytes(data: bytes, where: str = "upload") -> Any:
    """A Spark-DSG graph from file contents held in memory (an API upload): the binary
    encoding, or the JSON one (which Spark-DSG reads only from a file, so it goes through
    a temporary file)."""
    import tempfile

    spark_dsg = _spark_dsg()
    if data.lstrip()[:1] == b"{":
        with tempfile.TemporaryDirectory(prefix="seek-dsg-") as tmp:
            p = Path(tmp) / "graph.json"
            p.write_bytes(data)
            try:
                return spark_dsg.DynamicSceneGraph.load(str(p))
            except Exception as exc:  # the bindings raise RuntimeError/ValueError
                raise SceneGraphFileError(f"{where}: not a Spark-DSG scene graph ({exc})") from exc
    try:
        return spark_dsg.DynamicSceneGraph.from_binary(data)
    except Exception as exc:
        raise SceneGraphFileError(f"{where}: not a Spark-DSG scene graph ({exc})") from exc
