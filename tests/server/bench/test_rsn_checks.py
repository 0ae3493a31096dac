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

import numpy as np
import pytest

from mission.rsn import metrics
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


def test_within_object_auc_is_one_where_the_pooled_auc_is_not() -> None:
    """Every object's rooms in the right order, but a rare object's best room below a common
    object's worst: the pooled AUC mixes "how common" with "where"; the diagnostic does not."""
    p = np.array([[0.5, 0.4], [0.1, 0.05]])
    score = np.array([[1.0, 0.0], [2.0, 0.0]])
    w = rsn_checks.within_object_auc(p, score)
    assert w["auc_within_object"] == 1.0 and w["objects_with_both_classes"] == 2
    assert w["auc_normalised"] == 1.0
    assert metrics.auc(p.ravel(), score.ravel() >= 1) == 0.75


def test_pooled_auc_high_where_the_within_object_auc_is_zero() -> None:
    """The reverse: objects that belong in all their rooms (high p) or in none (low p) make
    the pooled AUC high although the one object with both classes has its rooms in the wrong
    order. (A pooled AUC of exactly 1 forces a within-object AUC of 1: every within-object
    pair is also a pooled pair.) Unannotated pairs (nan) are left out of both."""
    p = np.array([[0.5, 0.6, 0.99], [0.9, 0.9, 0.0], [0.01, 0.01, 0.5]])
    score = np.array([[1.0, 0.0, np.nan], [2.0, 1.0, np.nan], [0.0, 0.0, np.nan]])
    known = ~np.isnan(score)
    pooled = metrics.auc(p[known], score[known] >= 1)
    assert pooled == pytest.approx(8 / 9)
    w = rsn_checks.within_object_auc(p, score)
    assert w["auc_within_object"] == 0.0 and w["objects_with_both_classes"] == 1
    # p / max over the annotated rooms: every object's best room at 1 (ties count 1/2)
    assert w["auc_normalised"] == pytest.approx(3 / 9)


def test_placement_annotations_reports_both(monkeypatch: pytest.MonkeyPatch) -> None:
    """The pooled AUC stays the figure under "auc"; the diagnostic sits beside it."""
    ann = {
        "inKitchens": {"Apple": 2, "Mug": 1, "Towel": 0},
        "inLivingRooms": {"Apple": 1, "Mug": 0, "Towel": None},
        "inBedrooms": {"Apple": 0, "Mug": 0, "Towel": 0},
        "inBathrooms": {"Apple": 0, "Mug": 0, "Towel": 2},
    }
    table = {
        "apple": [0.5, 0.4, 0.3, 0.2],
        "mug": [0.1, 0.05, 0.02, 0.01],
        "towel": [0.2, 0.9, 0.1, 0.6],
    }

    class Fake:
        def predict_matrix(self, objects, labels, building_type):  # type: ignore[no-untyped-def]
            assert building_type == "home" and len(labels) == 4
            return np.array([table[o] for o in objects]), None

    monkeypatch.setattr(rsn_checks, "_read_db", lambda name: ann)
    res = rsn_checks.placement_annotations(Fake())
    assert res["pairs"] == 11 and res["object_types"] == 3
    # pooled: positives 0.5 0.4 0.1 0.6 vs negatives 0.3 0.2 0.05 0.02 0.01 0.2 0.1 (the
    # mug's 0.1 ties the towel's bedroom: one half)
    assert res["auc"] == pytest.approx((7 + 7 + 3.5 + 7) / 28)
    w = res["within_object"]
    assert w["auc_within_object"] == 1.0 and w["objects_with_both_classes"] == 3


@pytest.fixture(scope="module")
def rsn():  # type: ignore[no-untyped-def]
    from storage.rsn_store import load_rsn

    return load_rsn()


def test_placement_annotations(procthor_data: None, rsn) -> None:  # type: ignore[no-untyped-def]
    res = rsn_checks.placement_annotations(rsn)
    assert res["object_types"] >= 100 and res["pairs"] >= 400
    assert 0.8 < res["auc"] <= 1.0  # shipped v2: 0.865; v1 was 0.78
    assert res["spearman"] > 0.5
    w = res["within_object"]
    assert 0.0 <= w["auc_within_object"] <= 1.0 and 0.0 <= w["auc_normalised"] <= 1.0
    assert 0 < w["objects_with_both_classes"] <= res["object_types"]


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
