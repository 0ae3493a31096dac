"""`seek bench run`: episodes in, Contract-2 results out, seeded, over a process pool."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from mission.generate import GeneratorParams, generate_site
from mission.planners import normalize_label
from server.bench.classes import object_category
from server.bench.runner import (
    BenchConfig,
    Episode,
    check_episodes,
    load_sites,
    make_prior_fn,
    read_episodes,
    run_bench,
    sample_episodes,
    site_files,
    summary_markdown,
    write_outputs,
)
from server.cli.main import app
from storage.files import SITES_DIR

CONTRACT_KEYS = {
    "id",
    "site",
    "method",
    "target",
    "start_room",
    "success",
    "path_length",
    "shortest_path_length",
    "spl",
    "rooms_visited",
    "moves",
    "plan_ms",
}
runner = CliRunner()


@pytest.fixture
def site_dir(tmp_path: Path) -> Path:
    d = tmp_path / "sites"
    d.mkdir()
    (d / "demo-office.json").write_text((SITES_DIR / "demo-office.json").read_text())
    for i, kind in enumerate(("office", "house")):
        s = generate_site(GeneratorParams(kind=kind, n_rooms=9, seed=i))  # type: ignore[arg-type]
        (d / f"gen-{i}.json").write_text(s.to_json())
    (d / "broken.json").write_text('{"schema": "seek.site/v1", "name": "b", "rooms": []}')
    return d


def test_invalid_sites_are_reported_and_skipped(site_dir: Path) -> None:
    sites, problems = load_sites(site_files(site_dir))
    assert set(sites) == {"demo-office", "gen-0", "gen-1"}
    assert [p.kind for p in problems] == ["site"] and "broken.json" in problems[0].id


def test_sampling_is_seeded_and_avoids_target_rooms(site_dir: Path) -> None:
    sites, _ = load_sites(site_files(site_dir))
    _, demo = sites["demo-office"]
    a = sample_episodes("demo-office", demo, 30, seed=5)
    assert a == sample_episodes("demo-office", demo, 30, seed=5)
    assert a != sample_episodes("demo-office", demo, 30, seed=6)
    for e in a:
        rooms_with = {o.room for o in demo.objects if o.label == e.target}
        assert rooms_with and e.start_room not in rooms_with
    assert len({e.id for e in a}) == 30


def test_bad_episodes_are_reported_with_their_id(site_dir: Path, tmp_path: Path) -> None:
    sites, _ = load_sites(site_files(site_dir))
    f = tmp_path / "eps.jsonl"
    f.write_text(
        "\n".join(
            [
                json.dumps(
                    {
                        "id": "ok",
                        "site": "demo-office",
                        "start_room": "r-lab",
                        "target": "coffee mug",
                    }
                ),
                json.dumps(
                    {
                        "id": "by-name",
                        "site": "demo-office",
                        "start_room": "r-lab",
                        "target": "Hard Hat",
                    }
                ),
                json.dumps(
                    {
                        "id": "no-room",
                        "site": "demo-office",
                        "start_room": "r-x",
                        "target": "coffee mug",
                    }
                ),
                json.dumps(
                    {
                        "id": "no-target",
                        "site": "demo-office",
                        "start_room": "r-lab",
                        "target": "unicorn",
                    }
                ),
                json.dumps(
                    {
                        "id": "no-site",
                        "site": "atlantis",
                        "start_room": "r-lab",
                        "target": "coffee mug",
                    }
                ),
                json.dumps(
                    {"id": "ok", "site": "demo-office", "start_room": "r-lab", "target": "printer"}
                ),
                json.dumps({"id": "half", "site": "demo-office"}),
                "{broken",
            ]
        )
    )
    eps, problems = read_episodes(f)
    assert [e.id for e in eps] == ["ok", "by-name", "no-room", "no-target", "no-site"]
    assert {p.id for p in problems} == {"ok", "half", "eps.jsonl:8"}
    ok, bad = check_episodes(eps, sites)
    assert [e.id for _, e in ok] == ["ok", "by-name"]
    msgs = {p.id: p.message for p in bad}
    assert "start room 'r-x'" in msgs["no-room"]
    assert "'unicorn'" in msgs["no-target"]
    assert "unknown site" in msgs["no-site"]


def _run(site_dir: Path, workers: int) -> tuple[list[dict], dict]:
    sites, problems = load_sites(site_files(site_dir))
    eps = []
    for key, (_, s) in sites.items():
        eps += sample_episodes(key, s, 4, seed=1)
    pairs, bad = check_episodes(eps, sites)
    cfg = BenchConfig(
        methods=("seek", "room_coverage", "random", "oracle"),
        perception="geometric",
        prior="table",
        seed=1,
        workers=workers,
        chunk_size=3,
    )
    res = run_bench(sites, pairs, cfg, make_prior_fn("table", "geometric"), problems=problems + bad)
    return res.rows, res.summary


def _no_time(x: object) -> object:
    if isinstance(x, dict):
        return {k: _no_time(v) for k, v in x.items() if k not in ("plan_ms", "plan_ms_mean")}
    if isinstance(x, list):
        return [_no_time(v) for v in x]
    return x


def test_same_seed_same_numbers_with_or_without_a_pool(site_dir: Path) -> None:
    rows1, summary1 = _run(site_dir, workers=1)
    rows2, summary2 = _run(site_dir, workers=2)
    # everything but the measured planning time is reproducible
    assert _no_time(rows1) == _no_time(rows2)
    assert _no_time(summary1["methods"]) == _no_time(summary2["methods"])
    assert len(rows1) == 12 * 4
    for r in rows1:
        assert set(r) == CONTRACT_KEYS
        assert r["rooms_visited"][0] == r["start_room"]
        assert 0.0 <= r["spl"] <= 1.0
    oracle = summary1["methods"]["oracle"]
    assert oracle["spl"]["mean"] == 1.0 and oracle["successes"] == oracle["runs"] == 12
    assert summary1["problems"][0]["kind"] == "site"


def test_outputs_and_table_layout(site_dir: Path, tmp_path: Path) -> None:
    rows, summary = _run(site_dir, workers=1)
    from server.bench.runner import BenchResult

    out = tmp_path / "out"
    paths = write_outputs(BenchResult(rows, [], summary), out, [Episode("a", "b", "c", "d")])
    assert {p.name for p in paths} == {
        "episodes.jsonl",
        "summary.json",
        "summary.md",
        "episodes_input.jsonl",
    }
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert [json.loads(x) for x in lines] == rows
    s = json.loads((out / "summary.json").read_text())
    assert set(s["methods"]) == {"seek", "room_coverage", "random", "oracle"}
    for v in s["methods"].values():
        assert set(v) >= {"spl", "spl_fixed", "spl_movable", "runs", "successes"}
    md = summary_markdown(summary)
    assert "| Method | Fixed objects | Movable objects |" in md
    assert "| SEEK (ours) |" in md and "| Oracle (reference) | 1.00 (0.00)" in md
    assert "broken.json" in md


def test_fixed_and_movable() -> None:
    assert object_category("Fire Extinguisher") == "fixed"
    assert object_category("coffee mug") == "movable"
    assert object_category("never heard of it") == "movable"


def test_cli_run_end_to_end(site_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "bench"
    args = [
        "bench",
        "run",
        "--sites",
        str(site_dir),
        "--methods",
        "seek,room_coverage,oracle",
        "--perception",
        "reveal-on-entry",
        "--prior",
        "table",
        "--samples-per-site",
        "3",
        "--seed",
        "2",
        "--workers",
        "2",
        "--out",
        str(out),
    ]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "skipped site" in res.output and "broken.json" in res.output
    rows = [json.loads(x) for x in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(rows) == 9 * 3
    first = (out / "episodes.jsonl").read_text()
    # replay the sampled episodes from the file: same numbers
    out2 = tmp_path / "bench2"
    args2 = args[:-1] + [str(out2), "--episodes", str(out / "episodes_input.jsonl")]
    res2 = runner.invoke(app, args2)
    assert res2.exit_code == 0, res2.output
    second = (out2 / "episodes.jsonl").read_text()
    assert _no_time([json.loads(x) for x in second.splitlines()]) == _no_time(
        [json.loads(x) for x in first.splitlines()]
    )


def test_cli_errors(site_dir: Path, tmp_path: Path) -> None:
    base = [
        "bench",
        "run",
        "--sites",
        str(site_dir),
        "--out",
        str(tmp_path / "o"),
        "--prior",
        "table",
    ]
    assert runner.invoke(app, base + ["--methods", "seek,teleport"]).exit_code == 2
    assert runner.invoke(app, base + ["--perception", "x-ray"]).exit_code == 2
    assert runner.invoke(app, base + ["--prior", "magic"]).exit_code == 2
    r = runner.invoke(app, ["bench", "run", "--sites", str(tmp_path / "none"), "--out", "o"])
    assert r.exit_code == 2 and "no such file" in r.output


def test_cli_generate(tmp_path: Path) -> None:
    res = runner.invoke(
        app,
        [
            "bench",
            "generate",
            "--out",
            str(tmp_path / "g"),
            "--count",
            "4",
            "--max-rooms",
            "12",
            "--seed",
            "3",
        ],
    )
    assert res.exit_code == 0, res.output
    files = sorted((tmp_path / "g").glob("*.json"))
    assert len(files) == 4
    sites, problems = load_sites(files)
    assert len(sites) == 4 and not problems


def test_cli_run_with_a_prior_file(site_dir: Path, tmp_path: Path) -> None:
    """Contract 3: --prior FILE; the file's pairs are used, the rest fall back and are counted."""
    from mission.generate import table_prior

    sites, _ = load_sites(site_files(site_dir))
    _, gen = sites["gen-0"]
    table = table_prior(p_visible=1.0)
    # a complete table for gen-0's classes and rooms, the generator's own numbers
    lines = []
    for o in {o.label for o in gen.objects}:
        for r in {r.label for r in gen.rooms}:
            p, q = table(o, r)
            lines.append(json.dumps({"object": o.upper(), "room": r, "p": p, "p_visible": q}))
    f = tmp_path / "prior.jsonl"
    f.write_text("\n".join(lines) + "\n")
    base = ["bench", "run", "--methods", "seek,seek_paper,room_coverage", "--perception",
            "reveal-on-entry", "--samples-per-site", "4", "--seed", "1",
            "--workers", "1"]  # fmt: skip
    one = tmp_path / "gen0.json"
    one.write_text((site_dir / "gen-0.json").read_text())
    res = runner.invoke(
        app, [*base, "--sites", str(one), "--prior", str(f), "--out", str(tmp_path / "a")]
    )
    assert res.exit_code == 0, res.output
    summ = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summ["prior"] == "file:prior.jsonl"
    assert summ["prior_table"]["pairs_fallback"] == 0
    assert summ["prior_table"]["pairs_from_table"] > 0
    # the same numbers as the built-in table prior: the file is what the planner used
    ref = runner.invoke(
        app, [*base, "--sites", str(one), "--prior", "table", "--out", str(tmp_path / "b")]
    )
    assert ref.exit_code == 0, ref.output
    rows_a = (tmp_path / "a" / "episodes.jsonl").read_text().splitlines()
    rows_b = (tmp_path / "b" / "episodes.jsonl").read_text().splitlines()
    assert _no_time([json.loads(x) for x in rows_a]) == _no_time([json.loads(x) for x in rows_b])
    # a file missing one room label: its pairs fall back to the RSN and are counted
    missing = next(iter({r.label for r in gen.rooms}))
    part = [x for x in lines if json.loads(x)["room"] != missing]
    f2 = tmp_path / "partial.jsonl"
    f2.write_text("\n".join(part) + "\n")
    res = runner.invoke(
        app, [*base, "--sites", str(one), "--prior", str(f2), "--out", str(tmp_path / "c")]
    )
    assert res.exit_code == 0, res.output
    rep = json.loads((tmp_path / "c" / "summary.json").read_text())["prior_table"]
    n_classes = len({o.label for o in gen.objects})
    assert 0 < rep["pairs_fallback"] <= n_classes
    assert all(ex[1] == missing.lower() or ex[1] == " ".join(missing.lower().split())
               for ex in rep["fallback_examples"])  # fmt: skip
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"object": "mug"}\n')
    res = runner.invoke(
        app, [*base, "--sites", str(one), "--prior", str(bad), "--out", str(tmp_path / "d")]
    )
    assert res.exit_code == 2 and "line 1" in res.output
    assert not (tmp_path / "d").exists()  # refused before any work


def _two_demo_copies(tmp_path: Path) -> Path:
    """The demo office twice: once as an office, once without a building type."""
    d = tmp_path / "bt-sites"
    d.mkdir()
    doc = json.loads((SITES_DIR / "demo-office.json").read_text())
    assert doc["building_type"] == "office"
    (d / "typed.json").write_text(json.dumps({**doc, "name": "typed"}))
    untyped = {k: v for k, v in doc.items() if k != "building_type"}
    (d / "untyped.json").write_text(json.dumps({**untyped, "name": "untyped"}))
    return d


def test_each_site_gets_the_prior_of_its_building_type(tmp_path: Path) -> None:
    """With `prior_for_building`, a site's table comes from its own building type (None
    when it has none); the planners see it: a prior that knows the target's rooms gives
    the office copy a better SPL than the same episodes on the untyped copy."""
    sites, problems = load_sites(site_files(_two_demo_copies(tmp_path)))
    assert not problems
    site = sites["typed"][1]
    truth: dict[str, set[str]] = {}
    label_of = {r.id: r.label for r in site.rooms}
    for o in site.objects:
        truth.setdefault(normalize_label(o.label), set()).add(label_of[o.room])
    eps = sample_episodes("typed", site, 8, seed=3)
    pairs = [(k, Episode(f"{k}-{e.id}", k, e.start_room, e.target)) for e in eps for k in sites]
    asked: dict[str | None, set[str]] = {}

    def prior_for_building(bt: str | None):  # type: ignore[no-untyped-def]
        asked[bt] = set()

        def prior(obj: str, room: str) -> tuple[float, float]:
            asked[bt].add(room)
            knows = room in truth.get(obj, set())
            # the office prior knows where the targets are; the unknown one is backwards
            good = knows if bt == "office" else not knows
            return (0.95 if good else 0.02), 1.0

        return prior

    cfg = BenchConfig(methods=("seek",), perception="reveal-on-entry", prior="rsn", seed=3)

    def one_prior_for_all(obj: str, room: str) -> tuple[float, float]:
        raise AssertionError("prior_fn must not be used when prior_for_building is given")

    res = run_bench(sites, pairs, cfg, one_prior_for_all, prior_for_building=prior_for_building)
    assert set(asked) == {"office", None}
    assert asked["office"] == asked[None] == {r.label for r in site.rooms}
    assert res.summary["prior_building_types"] == {"office": 1, "unknown": 1}
    spl = {k: [r["spl"] for r in res.rows if r["site"] == k] for k in sites}
    assert len(spl["typed"]) == len(spl["untyped"]) == len(eps)
    assert sum(spl["typed"]) / len(eps) > sum(spl["untyped"]) / len(eps) + 0.1


def test_without_prior_for_building_one_prior_serves_every_site(tmp_path: Path) -> None:
    sites, _ = load_sites(site_files(_two_demo_copies(tmp_path)))
    eps = [(k, e) for k, (_, s) in sites.items() for e in sample_episodes(k, s, 2, seed=1)]
    cfg = BenchConfig(methods=("oracle",), perception="geometric", prior="table", seed=1)
    res = run_bench(sites, eps, cfg, make_prior_fn("table", "geometric"))
    assert res.summary["prior_building_types"] == "one prior for every site"


def test_make_prior_for_building() -> None:
    from types import SimpleNamespace

    from server.bench.runner import make_prior_for_building

    assert make_prior_for_building("table") is None
    assert make_prior_for_building("uniform") is None
    with pytest.raises(ValueError, match="needs a loaded RSN"):
        make_prior_for_building("rsn")

    def factory(bt: str | None):  # type: ignore[no-untyped-def]
        return lambda o, r: (0.5, 0.5)

    assert make_prior_for_building("rsn", SimpleNamespace(prior_factory=factory)) is factory


def test_cli_rsn_prior_per_building_type(tmp_path: Path) -> None:
    """`seek bench run --prior rsn`: every site's table from the shipped RSN for its
    building type; the untyped copy gets the unknown-building mix (`prior_fn`)."""
    from storage.rsn_store import load_rsn

    d = _two_demo_copies(tmp_path)
    out = tmp_path / "bench-rsn"
    args = ["bench", "run", "--sites", str(d), "--methods", "oracle", "--prior", "rsn"]
    args += ["--samples-per-site", "2", "--seed", "4", "--workers", "1", "--out", str(out)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    summ = json.loads((out / "summary.json").read_text())
    assert summ["prior"] == "rsn"
    assert summ["prior_building_types"] == {"office": 1, "unknown": 1}
    # what the two tables hold differs where the office and the unknown mix differ
    rsn = load_rsn()
    office, mix = rsn.prior_factory("office"), rsn.prior_fn
    assert office("fire extinguisher", "Kitchen") != mix("fire extinguisher", "Kitchen")
