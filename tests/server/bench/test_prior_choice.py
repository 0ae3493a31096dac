"""server.bench.prior_choice: paired statistics, the generated report, the mean predictor."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from server.bench import prior_choice as pc


def _rows(prior: str, spl: list[float], path: list[float], **kw: Any) -> list[dict[str, Any]]:
    return [
        {
            "perception": "reveal-on-entry",
            "set": "dev",
            "seed": 7,
            "id": f"e{i}",
            "site": "s",
            "target": "chair",
            "prior": prior,
            "success": True,
            "spl": s,
            "path_length": p,
            "shortest_path_length": 1.0,
            **kw,
        }
        for i, (s, p) in enumerate(zip(spl, path, strict=True))
    ]


def test_paired_difference_on_a_constructed_case() -> None:
    # knn is exactly 0.1 SPL ahead and 5 m shorter on every episode: the paired interval
    # has zero width however spread the episodes are; mean vs uniform is a tie
    base = [0.2, 0.9, 0.4, 0.6, 0.3]
    paths = [40.0, 10.0, 25.0, 15.0, 30.0]
    rows = (
        _rows("knn", [b + 0.1 for b in base], [p - 5 for p in paths])
        + _rows("mean", base, paths)
        + _rows("uniform", base, paths)
    )
    s = pc.summarize(rows, ("knn", "mean", "uniform"), pc.DEV_PAIRS)
    assert list(s) == ["reveal-on-entry / dev", "all"]  # one set: no pooled copy
    d = s["all"]["paired"]["knn - mean"]
    assert d["spl"]["diff"]["mean"] == pytest.approx(0.1)
    assert d["spl"]["diff"]["lo"] == pytest.approx(0.1)
    assert d["spl"]["diff"]["hi"] == pytest.approx(0.1)
    assert (d["spl"]["wins"], d["spl"]["losses"], d["spl"]["verdict"]) == (5, 0, "ahead")
    assert d["path_length"]["diff"]["mean"] == pytest.approx(-5.0)
    assert d["path_length"]["verdict"] == "behind"  # shorter paths: a negative difference
    tie = s["all"]["paired"]["mean - uniform"]["spl"]
    assert (tie["ties"], tie["verdict"]) == (5, "level")
    assert s["all"]["priors"]["mean"]["spl"]["mean"] == pytest.approx(np.mean(base))
    assert pc.dev_verdict(s) == "knn"


def test_episodes_pair_by_seed_perception_set_and_id() -> None:
    a = _rows("knn", [1.0, 0.0], [1.0, 1.0]) + _rows("knn", [0.5], [1.0], set="other")
    b = _rows("mean", [0.0, 0.0], [1.0, 1.0]) + _rows("mean", [0.5], [1.0], set="other")
    s = pc.summarize(a + b, ("knn", "mean"), (("knn", "mean"),))
    assert list(s) == [
        "reveal-on-entry / dev",
        "reveal-on-entry / other",
        "reveal-on-entry / all",
        "all",
    ]
    assert s["all"]["paired"]["knn - mean"]["spl"]["diff"]["n"] == 3  # e0 of both sets
    assert s["all"]["paired"]["knn - mean"]["spl"]["diff"]["mean"] == pytest.approx(1 / 3)


def test_unseen_targets_get_their_own_groups() -> None:
    rows = _rows("knn", [0.9, 0.8], [1.0, 1.0], target_known=True) + _rows(
        "mean", [0.1, 0.2], [1.0, 1.0], target_known=True
    )
    rows += [dict(r, id="u" + r["id"], target_known=False) for r in rows]
    s = pc.summarize(rows, ("knn", "mean"), (("knn", "mean"),))
    unseen = f"reveal-on-entry / dev, {pc.UNSEEN}"
    assert list(s) == ["reveal-on-entry / dev", "all", unseen, f"all, {pc.UNSEEN}"]
    assert s[unseen]["priors"]["knn"]["episodes"] == 2
    assert s["all"]["priors"]["knn"]["episodes"] == 4


@pytest.mark.parametrize(
    ("lo", "hi", "verdict"),
    [(0.01, 0.2, "knn"), (-0.2, -0.01, "mean"), (-0.1, 0.1, "mean (tie rule)")],
)
def test_the_stated_rule(lo: float, hi: float, verdict: str) -> None:
    s = {"all": {"paired": {"knn - mean": {"spl": {"diff": {"mean": 0, "lo": lo, "hi": hi}}}}}}
    assert pc.dev_verdict(s) == verdict


def _doc() -> dict[str, Any]:
    rows = _rows("knn", [0.75, 0.25], [10.0, 30.0]) + _rows("mean", [0.5, 0.25], [20.0, 30.0])
    return {
        "command": "python -m server.bench.prior_choice dev",
        "commit": "abc1234",
        "description": "dev buildings",
        "method": "seek",
        "seeds": [7],
        "episodes": 2,
        "priors": ["knn", "mean"],
        "runs": 4,
        "seconds": 1.0,
        "load": [1.25, 2.5],
        "rule": "the rule.",
        "summary": pc.summarize(rows, ("knn", "mean"), (("knn", "mean"),)),
    }


def test_report_renders_the_json() -> None:
    md = pc.report_markdown(_doc())
    lines = md.splitlines()
    assert lines[0].startswith(
        "`python -m server.bench.prior_choice dev` at abc1234: dev buildings"
    )
    assert "seeds 7, 2 episodes per set and seed, 4 runs in 1 s" in lines[0]
    assert "load average 1.2 at the start, 2.5 at the end" in lines[0]
    assert (
        "| reveal-on-entry / dev | shipped k-NN (fad5498) | 2 | 0.500 [0.250, 0.750] | "
        "20.0 [10.0, 30.0] | 1.00 [1.00, 1.00] |"
    ) in lines
    assert (
        "| all | knn - mean | +0.125 [+0.000, +0.250] | 1 / 0 / 1 | level | -5.0 [-10.0, +0.0] |"
    ) in lines
    assert lines[-1] == "Rule: the rule. Result: **mean (tie rule)**."


def test_paper_check_compares_with_table_one() -> None:
    doc = _doc()
    paper = {
        "provenance": {"commit": "8d10504", "rsn_sha256": "f4917d"},
        "parts": {
            "table1": {
                "tables": {
                    "reveal-on-entry": {"dev": {"methods": {"seek": {"spl": {"mean": 0.49}}}}}
                }
            }
        },
    }
    text = pc.paper_check(doc, paper)
    assert "at 8d10504 (checkpoint sha256 f4917d) in 1 cells, largest difference 0.010000" in text


def test_generated_block_is_appended_then_replaced() -> None:
    text = "# Doc\n\nprose\n"
    once = pc.replace_block(text, "x.json", "table 1\n")
    assert once.startswith(text + "\n" + pc.BEGIN.format(name="x.json"))
    twice = pc.replace_block(once + "\nafter\n", "x.json", "table 2\n")
    assert "table 1" not in twice and "table 2\n" in twice and twice.endswith("after\n")
    assert pc.replace_block(twice, "x.json", "table 2\n") == twice


def test_mean_network_gives_every_object_the_training_mean() -> None:
    from mission.rsn.encoder import CharTrigramEncoder
    from mission.rsn.labels import build_plan_mapper
    from mission.rsn.presence_network import PresenceNetwork
    from mission.rsn.prior_model import N_PRESENCE, PriorModel

    enc = CharTrigramEncoder()
    names = ["kitchen kettle", "bath towel", "office stapler"]
    rng = np.random.default_rng(0)
    y = rng.uniform(0.01, 0.99, (3, N_PRESENCE + 1)).astype(np.float32)
    knn = PresenceNetwork(
        enc, PriorModel("knn", enc.encode(names), y, k=2), build_plan_mapper(enc), names
    )
    mean = pc.mean_network(knn)
    assert mean.model.kind == "mean" and knn.model.kind == "knn"
    a, b = mean.outputs(["kitchen kettle", "a gizmo nobody wrote"])
    np.testing.assert_allclose(a, y.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(b, y.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(knn.outputs(["kitchen kettle"])[0], y[0])  # its own values
    assert mean.prior_fn("kitchen kettle", "kitchen") == mean.prior_fn("bath towel", "kitchen")


def test_every_prior_runs_the_same_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    from mission.generate import table_prior
    from server.bench.runner import make_prior_fn
    from server.bench.sets import dev_sites

    def fake_priors(names: Any, perception: str, old: Any = None) -> dict[str, Any]:
        return {
            "uniform": (make_prior_fn("uniform", perception), None),  # type: ignore[arg-type]
            "table": (table_prior(p_visible=1.0), None),
        }

    monkeypatch.setattr(pc, "load_priors", fake_priors)
    sites = dev_sites(2)
    rows = pc.run_priors(
        lambda seed: {"dev": sites},
        (90_002, 90_003),
        3,
        ("reveal-on-entry",),
        ("uniform", "table"),
        progress=lambda _: None,
        known=lambda t: t == "chair",
    )
    keys = {
        p: sorted((r["seed"], r["id"], r["target"]) for r in rows if r["prior"] == p)
        for p in ("uniform", "table")
    }
    assert keys["uniform"] == keys["table"] and len(keys["table"]) == 6
    assert all(r["target_known"] == (r["target"] == "chair") for r in rows)


def test_dumps_round_trips() -> None:
    import json

    doc = {**_doc(), "rows": _rows("knn", [0.5, 1.0], [2.0, 3.0])}
    text = pc.dumps(doc)
    assert pc.loads(text) == doc
    assert json.loads(text)["rows"][1][:4] == ["reveal-on-entry", "dev", 7, "e1"]


def test_heldout_gate_from_an_eval_json() -> None:
    def row(model: str, mse: float) -> dict[str, Any]:
        return {"model": model, "mse": mse, "brier": mse + 0.006}

    ev = {
        "command": "seek rsn eval --json",
        "commit": "abc1234",
        "load": [3.0, 3.0],
        "heldout": {
            "heldout_objects": 79,
            "train_objects": 967,
            "rows": [row("shipped (knn)", 0.0045), row("training mean", 0.0043), row("nn", 0.07)],
        },
    }
    md = pc.heldout_markdown(ev)
    assert "| shipped (knn) | 0.00450 | 0.01050 |" in md.splitlines()
    assert md.splitlines()[-1].startswith("By the letter of the rule the training mean ships")
    assert "(-0.00020; Brier -0.00020)" in md
    ev["heldout"]["rows"][1] = row("training mean", 0.005)
    assert "the shipped model ships" in pc.heldout_markdown(ev)
