"""Full missions on the demo office: planner + controller + SimRobot + camera, headless."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mission.site import Site
from sim.robot import MotionParams, SimRobot
from sim.session import SimSettings, run_sim_mission, trace_summary
from storage.files import load_site_named

TARGET = "fire extinguisher"
# A small hand-written prior (room label keyword -> P(fire extinguisher)); not the RSN.
PRIOR_TABLE = {"kitchen": 0.7, "battery": 0.7, "reception": 0.5, "corridor": 0.3, "lab": 0.3}


def prior_fn(obj: str, room_label: str) -> tuple[float, float]:
    label = room_label.lower()
    for key, p in PRIOR_TABLE.items():
        if key in label:
            return p, 0.8
    return 0.05, 0.8


@pytest.fixture(scope="module")
def demo() -> Site:
    return load_site_named("demo")


def _true_instances(site: Site) -> list[tuple[float, float]]:
    return [(o.position[0], o.position[1]) for o in site.objects if o.label == TARGET]


@pytest.mark.slow
@pytest.mark.parametrize("start", ["r-corridor-101", "r-office-116", "r-lab", "r-meeting-102"])
def test_seek_finds_the_fire_extinguisher(demo: Site, start: str) -> None:
    tr = run_sim_mission(demo, TARGET, prior_fn, start_room=start, method="seek", seed=1)
    r = tr.result
    assert r is not None and r.success, r.reason
    x, y = tr.poses[-1][1], tr.poses[-1][2]
    assert min(math.hypot(x - a, y - b) for a, b in _true_instances(demo)) <= 1.0
    assert r.spl is not None and 0.0 < r.spl <= 1.0
    assert [t.target for t in tr.transitions][-3:] == ["search", "inspect", "idle"]
    # Motion is continuous: no pose jumps more than a tick's travel (1 m/s x 0.1 s).
    for a, b in zip(tr.poses, tr.poses[1:], strict=False):
        assert math.hypot(b[1] - a[1], b[2] - a[2]) <= 0.1 + 1e-6


@pytest.mark.slow
def test_coverage_baseline_finds_it_too(demo: Site) -> None:
    tr = run_sim_mission(demo, TARGET, prior_fn, start_room="r-lab", method="room_coverage", seed=2)
    assert tr.result is not None and tr.result.success, tr.result.reason
    assert tr.actions[0]["kind"] == "search"


@pytest.mark.slow
def test_headless_mission_runs_at_least_20x_real_time(demo: Site) -> None:
    tr = run_sim_mission(demo, TARGET, prior_fn, start_room="r-office-116", seed=3)
    r = tr.result
    assert r is not None and r.mission_time_s > 10.0
    assert r.mission_time_s / r.wall_time_s >= 20.0


def test_pacing_follows_the_wall_clock(demo: Site) -> None:
    from mission.robot import Pose2D, Waypoint
    from sim.world import SimWorld, WorldParams

    world = SimWorld.from_site(demo, WorldParams(robot_model="box"))
    try:
        robot = SimRobot(world, Pose2D(2.0, 4.0, 0.0), MotionParams(pace=4.0))
        t0 = time.monotonic()
        res = robot.follow_path([Waypoint(4.0, 4.0)])  # 2 s of mission time
        wall = time.monotonic() - t0
        assert res.status == "reached"
        assert res.duration == pytest.approx(2.0, abs=0.15)
        assert wall >= 0.9 * res.duration / 4.0
    finally:
        world.close()


@pytest.mark.slow
def test_trace_summary_is_json(demo: Site) -> None:
    tr = run_sim_mission(
        demo, TARGET, prior_fn, start_room="r-corridor-101", seed=4, settings=SimSettings()
    )
    s = trace_summary(tr)
    # JSON-safe means a lossless round trip (no tuples, numpy scalars or NaN survive it)
    assert json.loads(json.dumps(s, allow_nan=False)) == s
    full = tr.to_dict()
    assert json.loads(json.dumps(full, allow_nan=False)) == full
    assert s["start_room"] == "r-corridor-101" and s["poses"] == len(tr.poses)
    assert tr.result is not None
    assert s["success"] == tr.result.success and s["spl"] == tr.result.payload()["spl"]
    assert s["final_pose"]["t"] == tr.poses[-1][0] and s["final_pose"]["room"] == tr.poses[-1][5]
    assert s["actions"] == tr.actions and len(s["controller"]) == len(tr.transitions)


@pytest.mark.slow
def test_cli_sim_run_json(tmp_path: Path) -> None:
    table = tmp_path / "prior.json"
    table.write_text(json.dumps({TARGET: {"Kitchen": [0.8, 0.8], "Corridor 1.01": [0.3, 0.8]}}))
    cmd = [
        sys.executable,
        "-m",
        "server.cli.main",
        "sim",
        "run",
        "--site",
        "demo",
        "--target",
        TARGET,
        "--start-room",
        "r-corridor-101",
        "--prior",
        "table",
        "--prior-table",
        str(table),
        "--json",
        "--trace",
        str(tmp_path / "trace.json"),
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)  # stdout is only the JSON (pybullet's chatter is silenced)
    assert d["success"] is True and d["site"] == "demo-office"
    assert 0 < d["spl"] <= 1 and d["real_time_factor"] > 1
    trace = json.loads((tmp_path / "trace.json").read_text())
    assert trace["poses"] and trace["steps"]


def test_cli_sim_run_prints_the_result_in_words_on_stdout() -> None:
    cmd = [sys.executable, "-m", "server.cli.main", "sim", "run", "--site", "demo"]
    cmd += ["--target", TARGET, "--start-room", "r-corridor-101", "--prior", "uniform"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode in (0, 1), out.stderr
    first = out.stdout.splitlines()[0]
    # Plain words: found where (label and id), or why not; no codes like "budget".
    if out.returncode == 0:
        assert first.startswith(f"Found the {TARGET} in ") and "inspected it" in first
    else:
        assert first.startswith(f"No {TARGET} found") or "look-alike" in first, first
    assert "SPL" in out.stdout and "Rooms entered: Corridor 1.01" in out.stdout
    assert "pybullet build time" not in out.stderr + out.stdout


def test_cli_sim_run_rejects_bad_input(tmp_path: Path) -> None:
    base = [
        sys.executable,
        "-m",
        "server.cli.main",
        "sim",
        "run",
        "--site",
        "demo",
        "--prior",
        "uniform",
    ]
    out = subprocess.run(
        base + ["--target", "fire extinguisher", "--start-room", "r-nowhere"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "unknown start room 'r-nowhere'" in out.stderr
    out = subprocess.run(base + ["--target", "  "], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--target" in out.stderr
    out = subprocess.run(
        base + ["--target", "x", "--method", "nope"], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 2 and "unknown method" in out.stderr
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    out = subprocess.run(
        base + ["--target", "x", "--gui"], capture_output=True, text=True, timeout=60, env=env
    )
    assert out.returncode == 2 and "--gui needs a display" in out.stderr
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "server.cli.main",
            "sim",
            "run",
            "--site",
            str(bad),
            "--target",
            "x",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1 and "not valid JSON" in out.stderr


def test_mission_across_floors_through_stairs() -> None:
    from mission.site import site_from_dict

    d = {
        "schema": "seek.site/v1",
        "name": "two floors",
        "floors": [
            {"id": "F1", "elevation": 0.0, "height": 3.0},
            {"id": "F2", "elevation": 3.0, "height": 3.0},
        ],
        "rooms": [
            {
                "id": "r-hall",
                "label": "corridor",
                "floor": "F1",
                "polygon": [[0, 0], [8, 0], [8, 4], [0, 4]],
            },
            {
                "id": "r-kitchen",
                "label": "kitchen",
                "floor": "F2",
                "polygon": [[0, 0], [8, 0], [8, 4], [0, 4]],
            },
        ],
        "connections": [{"rooms": ["r-hall", "r-kitchen"], "length": 8.0, "kind": "stairs"}],
        "objects": [
            {
                "id": "fe",
                "label": TARGET,
                "room": "r-kitchen",
                "position": [7.0, 3.5, 3.4],
                "size": [0.2, 0.2, 0.6],
            }
        ],
    }
    site = site_from_dict(d)
    tr = run_sim_mission(site, TARGET, prior_fn, start_room="r-hall", seed=0)
    r = tr.result
    assert r is not None and r.success, r.reason
    assert r.rooms_visited == ["r-hall", "r-kitchen"]
    assert tr.poses[-1][3] == pytest.approx(3.0)  # the robot ends on the upper floor


def test_cli_sim_run_not_found_exits_1_and_says_every_room_was_searched(tmp_path: Path) -> None:
    from tests.support import three_room_dict

    site = tmp_path / "three.json"
    site.write_text(json.dumps(three_room_dict()))
    cmd = [sys.executable, "-m", "server.cli.main", "sim", "run", "--site", str(site)]
    cmd += ["--target", "giraffe", "--start-room", "office", "--prior", "uniform"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 1, out.stderr
    first = out.stdout.splitlines()[0]
    assert first.startswith("No giraffe found: searched all 3 rooms"), first
    assert "Rooms searched 3 of 3" in out.stdout
