"""`seek bench cancel`: its options and the measured JSON it wrote (docs/results/cancel/)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.bench.cancel import _summary, main

RESULTS = Path(__file__).resolve().parents[3] / "docs" / "results" / "cancel"


@pytest.mark.parametrize(
    "argv", [["--site", "demo"], ["--trials", "0"], ["--site", "generated-office-x1"]]
)
def test_bad_options_are_refused_before_any_server_starts(argv: list[str]) -> None:
    with pytest.raises((SystemExit, ValueError)):
        main(argv)


def test_summary() -> None:
    assert _summary([0.3, 0.1, 0.2]) == {"p50": 0.2, "max": 0.3, "n": 3}


def test_stored_results_are_consistent() -> None:
    files = sorted(RESULTS.glob("*.json"))
    assert files
    for f in files:
        r = json.loads(f.read_text())
        finals = [t["final_s"] for t in r["trials"]]
        assert r["cancel_to_final_s"] == _summary(finals)
        assert r["within_1s"] == sum(x <= 1.0 for x in finals)
        assert r["cancelled"] == sum(t["final_status"] == "cancelled" for t in r["trials"])
        assert r["loadavg_before"] and r["loadavg_after"]
