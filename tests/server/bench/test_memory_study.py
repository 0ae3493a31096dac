"""The Fig. 6 memory study: memory lowers the Brier score and shortens later searches."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from mission.site import Site
from server.bench.memory_study import MemoryStudyParams, run_memory_study, write_outputs
from storage.repo import Store

TABLE = {"kitchen": (0.8, 0.3), "corridor 2.01": (0.05, 0.3), "office": (0.3, 0.3)}


def table_prior(_obj: str, label: str) -> tuple[float, float]:
    return TABLE[label.lower()]


def _params(memory: bool) -> MemoryStudyParams:
    return MemoryStudyParams(
        target="coffee mug", runs=4, start_rooms=("r-kitchen", "r-hall"), memory=memory
    )


def test_memory_lowers_brier_and_raises_spl(three_room_site: Site, tmp_path: Path) -> None:
    on_store = Store.open(f"sqlite:///{tmp_path / 'on.db'}")
    off_store = Store.open(f"sqlite:///{tmp_path / 'off.db'}")
    try:
        on = run_memory_study(three_room_site, on_store, table_prior, _params(True))
        off = run_memory_study(three_room_site, off_store, table_prior, _params(False))
        missions = on_store.list_missions()
        assert len(missions) == 4 and all(m.status == "succeeded" for m in missions)
        assert all(on_store.list_steps(m.id) for m in missions)
        assert on_store.list_objects(missions[0].site_id, "coffee mug")[0].room_id == "r-office"
    finally:
        on_store.close()
        off_store.close()
    assert on.truth == {"r-kitchen": 0, "r-hall": 0, "r-office": 1}
    # Memory off: every run starts from the same prior.
    assert len({r.brier for r in off.runs}) == 1
    # Memory on: the prior improves after the first run and never gets worse.
    briers = [r.brier for r in on.runs] + [on.brier_final]
    assert briers[1] < briers[0]
    assert all(b2 <= b1 + 1e-12 for b1, b2 in zip(briers, briers[1:], strict=False))
    # From the kitchen, run 3 goes straight to the remembered office.
    assert on.runs[0].start_room == on.runs[2].start_room == "r-kitchen"
    assert on.runs[2].spl > on.runs[0].spl
    assert on.runs[2].spl > off.runs[2].spl
    paths = write_outputs(on, off, tmp_path / "out")
    assert all(p.stat().st_size > 0 for p in paths)
    assert "| 1 | r-kitchen |" in paths[1].read_text()


def test_bad_study_input(three_room_site: Site, tmp_path: Path) -> None:
    store = Store.open(f"sqlite:///{tmp_path / 'x.db'}")
    try:
        with pytest.raises(ValueError, match="r-attic"):
            run_memory_study(
                three_room_site, store, table_prior, MemoryStudyParams(start_rooms=("r-attic",))
            )
        with pytest.raises(ValueError, match="no 'unicorn'"):
            run_memory_study(
                three_room_site,
                store,
                table_prior,
                MemoryStudyParams(target="unicorn", start_rooms=("r-hall",)),
            )
    finally:
        store.close()


@pytest.mark.slow
def test_seek_bench_memory_on_the_demo_office(tmp_path: Path) -> None:
    from server.cli.main import app

    res = CliRunner().invoke(
        app, ["bench", "memory", "--out", str(tmp_path), "--prior", "table", "--runs", "3"]
    )
    assert res.exit_code == 0, res.output
    for name in ("memory.json", "memory.md", "memory.png", "memory.db", "no-memory.db"):
        assert (tmp_path / name).is_file(), name
    bad: Any = CliRunner().invoke(
        app, ["bench", "memory", "--out", str(tmp_path), "--start-rooms", "r-nowhere"]
    )
    assert bad.exit_code == 2 and "r-nowhere" in bad.output


@pytest.mark.parametrize("start", ["r-lab", "r-reception", "r-office-104"])
def test_step_records_replay_to_the_episode_belief(start: str) -> None:
    """The evidence written per step replays (naive Bayes) to the episode's own belief."""
    from mission.belief import prior_belief
    from mission.episode import EpisodeParams, EpisodeWorld, run_episode
    from mission.perception import make_perception
    from mission.planners import PLANNERS, PlannerContext
    from mission.rsn.posterior import Evidence, apply_evidence
    from server.bench.memory_study import _id_labelled, _records
    from server.bench.runner import make_prior_fn
    from storage.files import load_site_named

    site = load_site_named("demo")
    prior_fn = make_prior_fn("table", "geometric")
    rooms = [r.id for r in site.rooms]
    rsn = prior_belief("coffee mug", rooms, [r.label for r in site.rooms], prior_fn)
    world = EpisodeWorld(_id_labelled(site))
    result = run_episode(
        world,
        start,
        "coffee mug",
        PLANNERS["seek"](PlannerContext(seed=0)),
        lambda _o, room: (rsn.prob(room), rsn.visible(room)),
        make_perception("geometric"),
        EpisodeParams(),
        seed=0,
    )
    assert result.success and result.steps
    records = _records(world, result, start, rsn, EpisodeParams().p_detect)
    evidence = [e for r in records for e in r.evidence]
    replay = apply_evidence(rsn, [Evidence(e.room_id, e.kind, e.p_detect or 0.0) for e in evidence])
    final = dict(result.steps[-1].belief)
    final[world.room_of_object(result.found_object or "")] = 1.0
    assert replay.as_dict() == pytest.approx(final)
