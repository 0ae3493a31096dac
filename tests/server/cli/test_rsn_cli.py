"""`seek rsn`: predict (single and batch), train, eval, distill, bench."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from mission.rsn.dataset import parse_jsonl
from mission.rsn.distill import parse_distill_answer
from mission.rsn.room_types import ROOM_TYPES
from server.cli.main import app
from storage.rsn_store import load_checkpoint
from tests.llm_fake import FakeChatServer

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[3]


def test_predict_single_json() -> None:
    r = runner.invoke(
        app,
        ["rsn", "predict", "--object", "coffee mug", "--rooms", "kitchen,Corridor 2.01", "--json"],
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["object"] == "coffee mug"
    assert list(out["rooms"]) == ["kitchen", "Corridor 2.01"]
    assert 0 <= out["p_visible"] <= 1
    assert out["rooms"]["kitchen"] > out["rooms"]["Corridor 2.01"]


def test_predict_table_shows_oov() -> None:
    r = runner.invoke(app, ["rsn", "predict", "--object", "espresso cup", "--rooms", "kitchen"])
    assert r.exit_code == 0, r.output
    assert "nearest training objects" in r.output


def test_predict_batch(tmp_path: Path) -> None:
    q = tmp_path / "q.jsonl"
    queries = [
        {"object": "toilet", "rooms": ["Restroom (W)", "Kitchen"]},
        {"object": "AED", "rooms": ["Reception"]},
        {"object": "forklift", "rooms": ["Loading dock", "office", "office"]},
    ]
    q.write_text("\n".join(json.dumps(x) for x in queries) + "\n\n")
    out = tmp_path / "p.jsonl"
    r = runner.invoke(app, ["rsn", "predict", "--input", str(q), "--output", str(out)])
    assert r.exit_code == 0, r.output
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert [x["object"] for x in lines] == ["toilet", "AED", "forklift"]
    assert list(lines[0]["rooms"]) == ["Restroom (W)", "Kitchen"]
    assert lines[0]["rooms"]["Restroom (W)"] > 0.7


@pytest.mark.parametrize(
    ("line", "msg"),
    [
        ("{not json", "q.jsonl:2: not JSON"),
        ('{"object": 3, "rooms": []}', "'object' must be text"),
        ('{"object": "x", "rooms": "kitchen"}', "'rooms' must be a list"),
        ('{"object": "", "rooms": ["kitchen"]}', "query 2: object is empty"),
        (json.dumps({"object": "y" * 201, "rooms": ["k"]}), "over the 200"),
    ],
)
def test_predict_batch_bad_line_writes_nothing(tmp_path: Path, line: str, msg: str) -> None:
    q = tmp_path / "q.jsonl"
    q.write_text(json.dumps({"object": "mug", "rooms": ["kitchen"]}) + "\n" + line + "\n")
    out = tmp_path / "p.jsonl"
    r = runner.invoke(app, ["rsn", "predict", "--input", str(q), "--output", str(out)])
    assert r.exit_code == 2
    assert msg in r.output
    assert not out.exists()


def test_predict_usage_errors() -> None:
    r = runner.invoke(app, ["rsn", "predict", "--object", "mug"])
    assert r.exit_code == 2 and "--rooms" in r.output
    r = runner.invoke(app, ["rsn", "predict", "--object", "  ", "--rooms", "kitchen"])
    assert r.exit_code == 2 and "object is empty" in r.output
    r = runner.invoke(app, ["rsn", "predict", "--object", "mug", "--rooms", "k", "--source", "llm"])
    assert r.exit_code == 2 and "SEEK_LLM_URL" in r.output


@pytest.mark.slow
def test_predict_thousand_queries_one_process(tmp_path: Path) -> None:
    q = tmp_path / "q.jsonl"
    labels = ["kitchen", "Corridor 2.01", "office", "Server Room", "PPE storage"]
    q.write_text(
        "".join(json.dumps({"object": f"thing {i}", "rooms": labels}) + "\n" for i in range(1000))
    )
    out = tmp_path / "p.jsonl"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "server.cli.main",
            "rsn",
            "predict",
            "--input",
            str(q),
            "--output",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert len(out.read_text().splitlines()) == 1000


FAST_TRAIN = [
    "--data",
    "v1",
    "--epochs",
    "30",
    "--epoch-step",
    "10",
    "--lrs",
    "2e-3,4e-3",
    "--label-l2",
    "1e-3",
]


def test_train_is_seeded_and_reproducible(tmp_path: Path) -> None:
    a, b = tmp_path / "a.pt", tmp_path / "b.pt"
    for p in (a, b):
        r = runner.invoke(app, ["rsn", "train", *FAST_TRAIN, "--seed", "3", "--out", str(p)])
        assert r.exit_code == 0, r.output
    ca, cb = load_checkpoint(a), load_checkpoint(b)
    assert ca.info["seed"] == 3
    for (wa, ba), (wb, bb) in zip(ca.mlp.layers, cb.mlp.layers, strict=True):
        assert np.array_equal(wa, wb) and np.array_equal(ba, bb)


def test_train_chooses_on_validation_and_never_reads_heldout(tmp_path: Path) -> None:
    """`seek rsn train` in a fresh process with an audit hook on every file open: the
    held-out file is never opened, and every choice is recorded with the validation
    scores it was made on."""
    out = tmp_path / "c.pt"
    script = (
        "import sys\n"
        "opened = []\n"
        "sys.addaudithook(lambda ev, args: opened.append(str(args[0]))"
        " if ev == 'open' and args and isinstance(args[0], (str, bytes)) else None)\n"
        "from server.cli.main import app\n"
        "try:\n"
        f"    app(['rsn', 'train', *{FAST_TRAIN!r}, '--out', {str(out)!r}])\n"
        "except SystemExit as e:\n"
        "    assert not e.code, e.code\n"
        "assert any(p.endswith('train.jsonl') for p in opened), 'train.jsonl not read'\n"
        "bad = [p for p in opened if 'heldout' in p]\n"
        "assert not bad, bad\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    info = load_checkpoint(out).info
    ch = info["choices"]
    assert ch["chosen_on"].startswith("validation split")
    assert ch["lr"] in (2e-3, 4e-3) and ch["epochs"] % 10 == 0
    # the chosen (lr, epochs) is the minimum of the recorded validation curves
    best = min((m, float(lr), e) for lr, c in ch["mlp_curve"].items() for e, m in c)
    assert (best[1], best[2]) == (ch["lr"], ch["epochs"])
    assert ch["validation_mse"] == best[0]
    assert ch["mapper_scores"][
        "similarity" if ch["mapper"] == "similarity" else f"learned l2={ch['label_l2']:g}"
    ] == min(ch["mapper_scores"].values())
    val = set(info["validation_objects"])
    assert val and len(val) < info["train_objects"]


def test_train_bad_grid_is_refused(tmp_path: Path) -> None:
    r = runner.invoke(app, ["rsn", "train", "--lrs", "fast", "--out", str(tmp_path / "x.pt")])
    assert r.exit_code == 2 and "--lrs" in r.output
    r = runner.invoke(
        app, ["rsn", "train", "--data", "v1", "--lrs", "fast", "--out", str(tmp_path / "x.pt")]
    )
    assert r.exit_code == 2 and "--lrs" in r.output
    assert not (tmp_path / "x.pt").exists()


@pytest.mark.slow
def test_eval_table() -> None:
    r = runner.invoke(app, ["rsn", "eval", "--data", "v1", "--json"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    rows = {row["model"]: row for row in data["rows"]}
    mlp = rows["all-MiniLM-L6-v2 (checkpoint)"]
    assert mlp["mse"] < rows["training mean (baseline)"]["mse"]
    assert mlp["encoder_params"] > 20e6 and mlp["mlp_params"] > 0
    assert data["heldout_objects"] >= 40
    assert data["knn_k"] in (1, 3, 5, 10)
    assert {m["mapper"] for m in data["label_mapping"]} == {"similarity", "learned"}


def _distill_reply(bad_first: set[str]):  # type: ignore[no-untyped-def]
    def reply(body: dict[str, Any]) -> str:
        user = body["messages"][1]["content"]
        names = user.split("Objects: ", 1)[1].split("; ")
        key = ",".join(names)
        if key in bad_first and len(body["messages"]) == 2:
            return '[{"object": "oops"}]'
        return json.dumps(
            [
                {
                    "object": n,
                    "rooms": {t: 0.5 if t == "garage" else 0.05 for t in ROOM_TYPES},
                    "p_visible": 0.6,
                }
                for n in names
            ]
        )

    return reply


def test_distill_batches_validates_and_extends(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    names = ["jack stand", "tire iron", "oil can", "socket set", "car jack", "tow rope"]
    out = tmp_path / "new.jsonl"
    with FakeChatServer(_distill_reply({",".join(names[:5])})) as srv:
        monkeypatch.setenv("SEEK_LLM_URL", srv.url)
        monkeypatch.setenv("SEEK_LLM_MODEL", "fake-gpt")
        r = runner.invoke(app, ["rsn", "distill", "--objects", ",".join(names), "--out", str(out)])
        assert r.exit_code == 0, r.output
        # 5 + 1 objects; the first batch answered badly once and was retried
        assert len(srv.requests) == 3
        assert "Invalid answer" in srv.requests[1]["messages"][-1]["content"]
        recs = parse_jsonl(out.read_text())
        assert [x.name for x in recs] == names
        r = runner.invoke(
            app, ["rsn", "distill", "--objects", "tow rope,ratchet strap", "--out", str(out)]
        )
        assert r.exit_code == 0, r.output
        assert len(srv.requests) == 4 and "1 already present" in r.output
        assert len(parse_jsonl(out.read_text())) == 7


def test_distill_reports_objects_without_valid_answer(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "new.jsonl"
    with FakeChatServer(lambda body: "no idea") as srv:
        monkeypatch.setenv("SEEK_LLM_URL", srv.url)
        monkeypatch.setenv("SEEK_LLM_MODEL", "m")
        r = runner.invoke(
            app, ["rsn", "distill", "--objects", "a thing", "--out", str(out), "--retries", "1"]
        )
    assert r.exit_code == 1
    assert "no valid answer for" in r.output and "a thing" in r.output
    assert parse_jsonl(out.read_text()) == []


def test_distill_needs_endpoint(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("SEEK_LLM_URL", raising=False)
    r = runner.invoke(app, ["rsn", "distill", "--objects", "x", "--out", str(tmp_path / "o.jsonl")])
    assert r.exit_code == 2 and "SEEK_LLM_URL" in r.output


def test_bench_json() -> None:
    r = runner.invoke(app, ["rsn", "bench", "--n", "20", "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.output)
    assert res["rooms"] == 21
    assert res["predict_ms_new_object"]["p50"] > 0
    assert res["rss_mb_after_bench"] > 0
    assert res["batch_1000x40"]["shape"] == [1000, 40]
    assert res["model"] == "PresenceNetwork"


def test_train_v2_and_eval_v2(tmp_path: Path) -> None:
    """`seek rsn train` (v2) writes a checkpoint whose choices are on validation and which
    holds no held-out object; `seek rsn eval --json` scores it: held-out MSE / Brier beside
    the training mean and nearest neighbours, the room-label table, the AI2-THOR checks."""
    from storage.rsn_store import load_checkpoint_v2, load_splits_v2

    out = tmp_path / "v2.pt"
    r = runner.invoke(
        app, ["rsn", "train", "--epochs", "20", "--epoch-step", "10", "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    ck = load_checkpoint_v2(out)
    ch = ck.info["choices"]
    assert ch["chosen_on"].startswith("validation by category: 5 folds")
    held_cats = set(load_splits_v2()["heldout_categories"])
    fold_cats = [c for f in ch["folds"] for c in f["categories"]]
    assert len(fold_cats) == len(set(fold_cats)) and not held_cats & set(fold_cats)
    assert set(ch["mlp_curves"]) == {"0.001", "0.002", "0.004"}  # every --lrs rate tried
    assert {"mean", "knn", "shrink", "mlp"} <= set(ch["scores"])  # every candidate
    assert ch["shrink"]["score"] == ch["scores"]["shrink"]
    assert not set(load_splits_v2()["heldout"]) & set(ck.train_objects)
    r = runner.invoke(app, ["rsn", "eval", "--checkpoint", str(out), "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.output)
    models = [row["model"] for row in res["heldout"]["rows"]]
    assert models[1:3] == ["training mean", "nearest neighbour (k=1)"]
    assert all(row["brier"] >= row["mse_presence"] for row in res["heldout"]["rows"])
    assert {row["split"] for row in res["room_labels"]} == {"validation", "test"}
    assert "procthor_houses" in res["checks"]


def test_train_refuses_unknown_kinds(tmp_path: Path) -> None:
    r = runner.invoke(
        app, ["rsn", "train", "--kinds", "knn,forest", "--out", str(tmp_path / "x.pt")]
    )
    assert r.exit_code == 2 and "--kinds" in r.output
    assert not (tmp_path / "x.pt").exists()


def test_parse_distill_used_by_cli_is_strict() -> None:
    with pytest.raises(ValueError):
        parse_distill_answer("[]", ["x"])


@pytest.fixture
def eval_without_procthor(monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    """`seek rsn eval` on a machine without the procthor package or its wheel (the held-out
    table, the model and the room labels stubbed: only the checks' path is under test)."""
    import server.bench.rsn_checks as checks
    import server.bench.rsn_v2 as v2
    import storage.rsn_labels as labels
    import storage.rsn_store as store

    def missing(name: str) -> Any:
        raise checks.ChecksUnavailable(
            f"the AI2-THOR annotations come from the PyPI package {checks.PROCTHOR_REQUIREMENT}"
        )

    class Labels:
        def rows(self) -> list[dict[str, Any]]:
            return [{"split": "test", "mapper": "m", "n": 1, "top1": 1.0, "top3": 1.0}]

    row = {"model": "m", "mse": 0.1, "mse_presence": 0.1, "mse_visible": 0.1, "brier": 0.2}
    monkeypatch.setattr(checks, "_read_db", missing)
    monkeypatch.setattr(
        v2, "heldout_table", lambda *a, **k: {"heldout_objects": 1, "kind": "knn", "rows": [row]}
    )
    monkeypatch.setattr(store, "load_rsn", lambda *a, **k: object())
    monkeypatch.setattr(store, "load_encoder", lambda *a, **k: object())
    monkeypatch.setattr(labels, "room_label_table", lambda enc: Labels())
    return ["rsn", "eval", "--procthor-dir", "/nonexistent-procthor-houses"]


def test_eval_skips_the_annotation_checks_outside_ci(
    eval_without_procthor: list[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("CI", raising=False)
    for extra in ([], ["--json"]):
        r = runner.invoke(app, eval_without_procthor + extra)
        assert r.exit_code == 0, r.output
        assert "not checked (skipped: outside CI" in r.stderr
        assert "procthor==0.0.1.dev2" in r.stderr
    res = json.loads(r.stdout)
    assert "placement_annotations" not in res["checks"]
    assert "procthor==0.0.1.dev2" in res["checks"]["unavailable"]


def test_eval_fails_without_the_annotations_in_ci(
    eval_without_procthor: list[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CI", "true")
    for extra in ([], ["--json"]):
        r = runner.invoke(app, eval_without_procthor + extra)
        assert r.exit_code == 1
        assert "CI=true: the AI2-THOR annotation checks must run" in r.stderr
        assert "procthor==0.0.1.dev2" in r.stderr
        assert r.stdout == ""
