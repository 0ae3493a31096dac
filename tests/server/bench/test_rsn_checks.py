"""The RSN checked against AI2-THOR / ProcTHOR data (issue 13 point 5), checking only.

The annotations come from the PyPI package procthor==0.0.1.dev2 (extra `rsn-check`). If
it is not installed, its wheel is fetched with pip into the cache folder; offline that
skips with a message, except in CI (CI=true), where it must run.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from server.bench import rsn_checks
from server.bench.paper import default_procthor_dir


def _have_package() -> bool:
    try:
        rsn_checks._read_db("placement-annotations.json")
        return True
    except rsn_checks.ChecksUnavailable:
        return False


@pytest.fixture(scope="module")
def procthor_data() -> None:
    if _have_package():
        return
    cache = rsn_checks.wheel_cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "download",
            "--no-deps",
            "-d",
            str(cache),
            rsn_checks.PROCTHOR_REQUIREMENT,
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if proc.returncode != 0 or not _have_package():
        msg = f"cannot fetch {rsn_checks.PROCTHOR_REQUIREMENT}: {proc.stderr[-300:]}"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg + " (offline; CI runs this)")


@pytest.fixture(scope="module")
def rsn():  # type: ignore[no-untyped-def]
    from storage.rsn_store import load_rsn

    return load_rsn()


def test_placement_annotations(procthor_data: None, rsn) -> None:  # type: ignore[no-untyped-def]
    res = rsn_checks.placement_annotations(rsn)
    assert res["object_types"] >= 100 and res["pairs"] >= 400
    assert 0.8 < res["auc"] <= 1.0  # shipped v2: 0.865; v1 was 0.78
    assert res["spearman"] > 0.5


def test_ithor_and_procthor_rooms(procthor_data: None, rsn) -> None:  # type: ignore[no-untyped-def]
    ithor = rsn_checks.ithor_rooms(rsn)
    assert ithor["rooms"] == 120
    assert ithor["auc"] > 0.8 and ithor["brier"] < ithor["brier_constant"]
    houses = rsn_checks.procthor_houses(rsn, default_procthor_dir())
    assert houses["houses"] == 20 and houses["rooms"] == 80
    assert houses["auc"] > 0.75 and houses["brier"] < houses["brier_constant"]


def test_wheel_is_read_like_the_package(
    procthor_data: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without the installed package, the same JSON comes out of the wheel."""
    wheel = rsn_checks.wheel_cache_dir() / rsn_checks.WHEEL_NAME
    if not wheel.is_file():
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "pip",
                "download",
                "--no-deps",
                "-d",
                str(wheel.parent),
                rsn_checks.PROCTHOR_REQUIREMENT,
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        if proc.returncode != 0:
            if os.environ.get("CI") == "true":
                pytest.fail(proc.stderr[-300:])
            pytest.skip("offline: cannot fetch the wheel")
    direct = rsn_checks._read_db("placement-annotations.json")
    import importlib.resources as res

    def no_package(name: str):  # type: ignore[no-untyped-def]
        raise ModuleNotFoundError(name)

    monkeypatch.setattr(res, "files", no_package)
    monkeypatch.setenv("SEEK_PROCTHOR_WHEEL", str(wheel))
    assert rsn_checks._read_db("placement-annotations.json") == direct
    monkeypatch.setenv("SEEK_PROCTHOR_WHEEL", str(tmp_path / "none.whl"))
    with pytest.raises(rsn_checks.ChecksUnavailable, match="procthor==0.0.1.dev2"):
        rsn_checks._read_db("placement-annotations.json")
