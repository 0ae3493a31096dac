"""The whole path on an imported building: an IFC model written by the test is imported
with `seek site import --from ifc`, planned for with `seek plan`, and searched in the
room-level episode simulator and in the pybullet simulator."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from mission.episode import EpisodeWorld, run_episode
from mission.generate import GeneratorParams, generate_site, table_prior
from mission.perception import Geometric, RevealOnEntry
from mission.planners import PlannerContext, make_planner
from server.bench.bim_model import BimWriteParams, write_bim_model
from server.cli.main import app
from storage.files import load_site

TARGET = "fire extinguisher"


@pytest.fixture(scope="module")
def imported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("ifc-path")
    truth = generate_site(GeneratorParams(kind="office", n_rooms=16, floors=2, seed=2))
    model = tmp / "office.ifc"
    write_bim_model(
        truth, BimWriteParams(unit="millimetre", rotation_deg=30, offset=(40.0, 10.0, 0.0))
    ).write(str(model))
    out = tmp / "office.json"
    res = CliRunner().invoke(app, ["site", "import", "--from", "ifc", str(model), str(out)])
    assert res.exit_code == 0, res.output
    assert "spaces: 16 (16 rooms imported)" in res.output
    return out


def _start_room(site_path: Path) -> str:
    """A room on the upper floor without the target: the robot has to go looking."""
    site = load_site(site_path)
    holding = {o.room for o in site.objects if o.label == TARGET}
    upper = [r.id for r in site.rooms if r.floor == "F2" and r.id not in holding]
    assert upper and holding
    return upper[0]


def test_plan_on_the_imported_building(imported: Path) -> None:
    start = _start_room(imported)
    res = CliRunner().invoke(
        app,
        ["plan", "--site", str(imported), "--target", TARGET, "--start-room", start]
        + ["--prior", "table", "--json"],
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    site = load_site(imported)
    assert set(out["belief"]) == {r.id for r in site.rooms}
    assert out["start_room"] == start and out["policy"][start]["kind"] in ("move", "search")


@pytest.mark.parametrize("perception", [RevealOnEntry(), Geometric()], ids=["reveal", "geometric"])
def test_episode_finds_the_target(imported: Path, perception: object) -> None:
    site = load_site(imported)
    start = _start_room(imported)
    world = EpisodeWorld(site)
    planner = make_planner("seek", PlannerContext(seed=0))
    r = run_episode(world, start, TARGET, planner, table_prior(), perception)  # type: ignore[arg-type]
    assert r.success and r.reason == "found", r.reason
    assert r.found_object in {o.id for o in site.objects if o.label == TARGET}
    assert 0.0 < r.spl <= 1.0 and r.rooms_visited[0] == start and len(r.rooms_visited) > 1


@pytest.mark.slow
def test_pybullet_mission_finds_the_target(imported: Path) -> None:
    from sim.session import run_sim_mission

    site = load_site(imported)
    start = _start_room(imported)
    tr = run_sim_mission(site, TARGET, table_prior(), start_room=start, method="seek", seed=1)
    r = tr.result
    assert r is not None and r.success, r.reason
    assert r.spl is not None and 0.0 < r.spl <= 1.0
