"""`seek site validate|schema` and `seek plan` through the real typer app."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from server.cli.main import app
from tests.support import three_room_dict

runner = CliRunner()


def write(tmp_path: Path, data: dict, name: str = "site.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(data))
    return p


def test_validate_ok(tmp_path: Path) -> None:
    res = runner.invoke(app, ["site", "validate", str(write(tmp_path, three_room_dict()))])
    assert res.exit_code == 0, res.output
    assert "valid (3 rooms" in res.output


def test_validate_reports_every_error_and_exits_1(tmp_path: Path) -> None:
    d = three_room_dict()
    d["rooms"][1]["id"] = "r-kitchen"
    d["objects"][1]["room"] = "r-void"
    res = runner.invoke(app, ["site", "validate", "--json", str(write(tmp_path, d))])
    assert res.exit_code == 1
    out = json.loads(res.stdout)
    msgs = " | ".join(i["where"] + " " + i["message"] for i in out["issues"])
    assert "duplicate id" in msgs and "r-void" in msgs


def test_validate_missing_file(tmp_path: Path) -> None:
    res = runner.invoke(app, ["site", "validate", str(tmp_path / "nope.json")])
    assert res.exit_code == 1
    assert "no such file" in res.output


def test_schema_prints_json() -> None:
    res = runner.invoke(app, ["site", "schema"])
    assert res.exit_code == 0
    assert json.loads(res.stdout)["title"] == "seek.site/v1"


def test_plan_json_with_table_prior(tmp_path: Path) -> None:
    site = write(tmp_path, three_room_dict())
    table = write(
        tmp_path,
        {
            "fire extinguisher": {
                "kitchen": [0.9, 0.7],
                "corridor 2.01": [0.02, 0.7],
                "office": [0.05, 0.5],
            }
        },
        "prior.json",
    )
    res = runner.invoke(
        app,
        [
            "plan",
            "--site",
            str(site),
            "--target",
            "fire extinguisher",
            "--start-room",
            "r-office",
            "--prior",
            "table",
            "--prior-table",
            str(table),
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["belief"]["r-kitchen"] == 0.9
    assert set(out["policy"]) == {"r-kitchen", "r-hall", "r-office"}
    # straight for the kitchen (p = 0.9) through the hall (p = 0.02)
    assert out["next_action"] == {"kind": "move", "room": "r-kitchen"}
    assert out["route"] == ["r-office", "r-kitchen"]
    assert out["policy"]["r-kitchen"]["kind"] == "search"


def test_plan_with_a_prior_file_counts_fallbacks(tmp_path: Path) -> None:
    """Contract 3: --prior FILE (JSON lines); pairs it lacks fall back to the RSN."""
    site = write(tmp_path, three_room_dict())
    f = tmp_path / "prior.jsonl"
    f.write_text(
        '{"object": "Fire_Extinguisher", "room": "KITCHEN", "p": 0.9, "p_visible": 0.7}\n'
        '{"object": "fire extinguisher", "room": "corridor  2.01", "p": 0.02}\n'
    )
    res = runner.invoke(
        app,
        ["plan", "--site", str(site), "--target", "fire extinguisher", "--start-room",
         "r-office", "--method", "seek_paper", "--prior", str(f), "--json"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["belief"]["r-kitchen"] == 0.9 and out["belief"]["r-hall"] == 0.02
    assert out["p_visible"]["r-hall"] == 1.0  # left out: 1.0
    assert out["method"] == "seek_paper"
    rep = out["prior_table"]
    assert rep["pairs_from_table"] == 2 and rep["pairs_fallback"] == 1
    assert rep["fallback_examples"] == [["fire extinguisher", "office"]]
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"object": "mug", "room": "kitchen", "p": 0.5}\n{"object": "mug", "p": 2}\n')
    res = runner.invoke(
        app, ["plan", "--site", str(site), "--target", "coffee mug", "--prior", str(bad)]
    )
    assert res.exit_code == 2
    assert "line 2" in res.output and "room" in res.output


def test_plan_rejects_bad_input(tmp_path: Path) -> None:
    site = write(tmp_path, three_room_dict())
    res = runner.invoke(app, ["plan", "--site", str(site), "--target", "  ", "--prior", "uniform"])
    assert res.exit_code == 2
    res = runner.invoke(
        app,
        [
            "plan",
            "--site",
            str(site),
            "--target",
            "mug",
            "--start-room",
            "r-x",
            "--prior",
            "uniform",
        ],
    )
    assert res.exit_code == 2 and "r-x" in res.output
    res = runner.invoke(app, ["plan", "--site", str(site), "--target", "mug", "--method", "magic"])
    assert res.exit_code == 2 and "magic" in res.output


def test_plan_llm_needs_an_endpoint(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv("SEEK_LLM_URL", raising=False)
    site = write(tmp_path, three_room_dict())
    res = runner.invoke(
        app,
        ["plan", "--site", str(site), "--target", "mug", "--method", "llm", "--prior", "uniform"],
    )
    assert res.exit_code == 1
    assert "SEEK_LLM_URL" in res.output


def test_plan_llm_over_a_real_local_endpoint(tmp_path: Path, monkeypatch) -> None:
    from tests.llm_fake import FakeChatServer

    site = write(tmp_path, three_room_dict())
    with FakeChatServer(
        lambda body: "Kitchens hold mugs.\nACTIONS: go r-kitchen; search r-kitchen"
    ) as srv:
        monkeypatch.setenv("SEEK_LLM_URL", srv.url)
        monkeypatch.setenv("SEEK_LLM_MODEL", "gpt-fake")
        res = runner.invoke(
            app,
            [
                "plan",
                "--site",
                str(site),
                "--target",
                "coffee mug",
                "--start-room",
                "r-office",
                "--method",
                "llm",
                "--prior",
                "uniform",
                "--json",
            ],
        )
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["next_action"] == {"kind": "move", "room": "r-kitchen"}


def test_plan_prints_a_readable_table_on_stdout(tmp_path: Path) -> None:
    site = write(tmp_path, three_room_dict())
    res = runner.invoke(
        app,
        [
            "plan",
            *("--site", str(site), "--target", "fire extinguisher"),
            *("--start-room", "r-office", "--prior", "uniform"),
        ],
    )
    assert res.exit_code == 0, res.output
    text = res.stdout
    lines = text.splitlines()
    header = next(ln for ln in lines if "room" in ln and "label" in ln)
    assert "P(target here)" in header and "policy from this room" in header
    # One row per room, the start room marked; the next action in words, not a dict.
    assert sum(("r-kitchen" in ln or "r-hall" in ln or "r-office" in ln) for ln in lines) >= 3
    assert "r-office (robot)" in text
    nxt = next(ln for ln in lines if ln.startswith("Next action: "))
    assert nxt.startswith(("Next action: go to ", "Next action: search")), nxt
    assert "{" not in text and "'kind'" not in text
