"""The console latency bench's pure parts: matching page poses to events, the summary, the
generated table in the doc (the browser measurement itself runs in
tests/console/test_browser.py and `seek bench console`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.bench.console_latency import (
    DOC_BEGIN,
    DOC_END,
    markdown_table,
    pose_latencies,
    summary_ms,
    write_doc,
)


def _pose(seq: int, t: float, x: float) -> dict:
    return {"type": "pose", "seq": seq, "t": t, "payload": {"x": x, "y": 1.0}}


def test_pose_latency_is_from_the_latest_publication_of_that_position() -> None:
    events = [
        _pose(1, 100.0, 0.0),
        _pose(2, 100.1, 0.5),
        _pose(3, 100.3, 0.5),
        _pose(4, 100.4, 1.0),
    ]
    seen = [
        [100_050.0, 0.0, 1.0],  # pose 1, 50 ms later
        [100_350.0, 0.5, 1.0],  # the robot stood still: pose 3 (the latest before), 50 ms
        [100_390.0, 1.0, 1.0],  # drawn before pose 4 was published: not a match
        [100_600.0, 7.0, 1.0],  # no pose there at all
    ]
    lat = pose_latencies(events, seen)
    assert lat == pytest.approx([0.05, 0.05])


def test_summary_ms() -> None:
    assert summary_ms([]) is None
    s = summary_ms([0.1, 0.2, 0.3, 0.4, 1.0])
    assert s == {"n": 5, "median": 300.0, "p95": 400.0, "max": 1000.0}


def _report() -> dict:
    run = {
        "viewport": "1024x700",
        "page_load": {"first_frame_s": 0.8, "building_frame_s": 1.2, "panel_s": 0.9},
        "pose_ms": {
            "stream": {"n": 10, "median": 30.0, "p95": 60.0, "max": 70.0},
            "console_received": None,
            "console_drawn": {"n": 9, "median": 40.0, "p95": 70.0, "max": 80.0},
            "page": {"n": 8, "median": 120.0, "p95": 200.0, "max": 300.0},
        },
        "page_fps": 9.5,
        "load_average_1m": 3.2,
    }
    return {"command": "seek bench console", "git": "abc123", "when": "now", "cpus": 2,
            "database": "sqlite", "pace": 2.0, "runs": [run]}  # fmt: skip


def test_table_and_doc_block(tmp_path: Path) -> None:
    table = markdown_table(_report())
    assert "| 1024x700 |" in table and "**120 ms (p95 200, n 8)**" in table
    assert "**1.20 s**" in table and "| – |" in table  # a stage without samples
    doc = tmp_path / "console.md"
    doc.write_text(f"# Console\n\nbefore\n{DOC_BEGIN}\nold table\n{DOC_END}\nafter\n")
    write_doc(doc, _report())
    text = doc.read_text()
    assert "old table" not in text and table in text
    assert text.startswith("# Console\n\nbefore\n") and text.endswith(f"{DOC_END}\nafter\n")
    doc.write_text("no block here\n")
    with pytest.raises(ValueError, match="no generated latency block"):
        write_doc(doc, _report())


def test_median_load_and_the_breakdown_rows() -> None:
    from server.bench.console_latency import median_load

    loads = [
        {"first_frame_s": 0.9, "building_frame_s": 1.2, "socket_open_s": 0.7},
        {"first_frame_s": 1.1, "building_frame_s": 1.0, "socket_open_s": None},
        {"first_frame_s": 0.8, "building_frame_s": 1.4, "socket_open_s": 0.9},
    ]
    m = median_load(loads)
    assert m == {"first_frame_s": 0.9, "building_frame_s": 1.2, "socket_open_s": 0.8, "loads": 3}
    report = _report()
    report["runs"][0]["page_load"] = {**m, "building_received_s": 0.75}
    table = markdown_table(report)
    assert "median of 3 loads" in table and "**1.20 s**" in table
    assert "| 0.80 / 0.75 s |" in table  # socket open / building received
    assert "| – / – s |" in table  # the console's times: not in this report
