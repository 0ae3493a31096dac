"""The shipped RSN v2: frozen split, near-duplicates, checkpoint, building types (real MiniLM)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mission.rsn.dataset import normalize_object
from mission.rsn.presence import HELDOUT_CATEGORIES, split_heldout
from mission.rsn.presence_network import PresenceNetwork
from mission.rsn.splits import NEAR_DUPLICATE_COSINE_V2
from storage.rsn_store import (
    HeldoutChanged,
    default_checkpoint_v2,
    load_checkpoint_v2,
    load_encoder,
    load_objects_v2,
    load_rsn,
    load_splits_v2,
    shipped_checkpoint,
    v2_train_heldout,
)


@pytest.fixture(scope="module")
def records():  # type: ignore[no-untyped-def]
    return load_objects_v2()


@pytest.fixture(scope="module")
def rsn() -> PresenceNetwork:
    net = load_rsn()
    assert isinstance(net, PresenceNetwork)
    return net


def test_shipped_model_is_v2(rsn: PresenceNetwork) -> None:
    assert shipped_checkpoint() == default_checkpoint_v2()
    assert load_rsn() is rsn and rsn.encoder.name == "all-MiniLM-L6-v2"


def test_frozen_split_is_the_rule_applied_to_the_data(records) -> None:  # type: ignore[no-untyped-def]
    """Held-out = the held-out categories minus near-duplicates (names and aliases, cosine
    >= NEAR_DUPLICATE_COSINE_V2 to any training name or alias); recomputed here from the
    data with the real encoder, it must equal the frozen file."""
    frozen = load_splits_v2()
    assert frozen["heldout_categories"] == list(HELDOUT_CATEGORIES)
    assert frozen["near_duplicate_cosine"] == NEAR_DUPLICATE_COSINE_V2
    enc = load_encoder()
    names = sorted({normalize_object(n) for r in records for n in r.names})
    emb = dict(zip(names, enc.encode(names), strict=True))
    sp = split_heldout(records, emb, NEAR_DUPLICATE_COSINE_V2, HELDOUT_CATEGORIES)
    assert sorted(r.name for r in sp.heldout) == frozen["heldout"]
    assert len(frozen["heldout"]) >= 50
    # no held-out name or alias is a near-duplicate of a training name or alias
    train, held = v2_train_heldout(records)
    tv = np.stack([emb[normalize_object(n)] for r in train for n in r.names])
    worst = max(float((emb[normalize_object(n)] @ tv.T).max()) for r in held for n in r.names)
    assert worst < NEAR_DUPLICATE_COSINE_V2
    assert not {r.name for r in train} & {r.name for r in held}


def test_a_changed_heldout_category_is_refused(records) -> None:  # type: ignore[no-untyped-def]
    frozen = load_splits_v2()
    gone = [r for r in records if r.name != frozen["heldout"][0]]
    with pytest.raises(HeldoutChanged, match="new release"):
        v2_train_heldout(gone)


def test_checkpoint_records_choices_on_validation_only() -> None:
    ck = load_checkpoint_v2(default_checkpoint_v2())
    ch = ck.info["choices"]
    assert ch["chosen_on"].startswith("validation split")
    assert ch["kind"] == min(("mean", "knn", "mlp"), key=lambda k: ch["scores"][k])
    held = set(load_splits_v2()["heldout"])
    assert not held & set(ck.train_objects)  # held-out objects are not in the model
    assert not held & set(ch["validation_objects"])
    with pytest.raises(ValueError, match="read-only"):
        ck.model.train_targets[0, 0] = 1.0


def test_building_type_and_common_sense(rsn: PresenceNetwork) -> None:
    labels = ["Kitchen", "Restroom (M)", "Corridor 1.01", "Server Room", "Office 1.03"]
    toilet = rsn.predict("toilet", labels, "office").rooms
    assert max(toilet, key=toilet.get) == "Restroom (M)"
    fe = rsn.prior_factory
    home, office = (
        fe("home")("fire extinguisher", "kitchen")[0],
        fe("office")("fire extinguisher", "kitchen")[0],
    )
    assert office > home  # the data say office kitchens hold more than home ones
    bed = rsn.predict("hospital bed", ["ward", "office"], "hospital").rooms
    assert bed["ward"] > 5 * bed["office"]


def test_unseen_rare_objects_come_out_rare(rsn: PresenceNetwork) -> None:
    """An unseen name whose neighbours are rare gets a rare prior (not a flat 0.15)."""
    labels = ["kitchen", "living room", "bedroom", "office", "hallway", "bathroom"]
    for name in ("kumquat", "bow tie clip", "squash ball"):
        assert rsn.is_known(name) is False
        p = rsn.predict(name, labels, "home").rooms
        assert np.median(list(p.values())) < 0.08, (name, p)


def test_predict_cli_accepts_building_type(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from server.cli.main import app

    q = tmp_path / "q.jsonl"
    q.write_text(
        json.dumps({"object": "fire extinguisher", "rooms": ["kitchen"], "building_type": "home"})
        + "\n"
        + json.dumps(
            {"object": "fire extinguisher", "rooms": ["kitchen"], "building_type": "office"}
        )
        + "\n"
    )
    out = tmp_path / "p.jsonl"
    r = CliRunner().invoke(app, ["rsn", "predict", "--input", str(q), "--output", str(out)])
    assert r.exit_code == 0, r.output
    home, office = [json.loads(x) for x in out.read_text().splitlines()]
    assert office["rooms"]["kitchen"] > home["rooms"]["kitchen"]
    assert home["building_type"] == "home"


def test_shrunk_knn_checkpoint_round_trips(tmp_path: Path) -> None:
    """A `shrink` model is written with its Shrinkage and read back to the same answers
    (float16 storage noise aside); an older checkpoint without the key loads with none."""
    from mission.rsn.prior_model import N_PRESENCE, PriorModel, Shrinkage
    from storage.rsn_store import CheckpointV2, save_checkpoint_v2

    shipped = load_checkpoint_v2(default_checkpoint_v2())
    rng = np.random.default_rng(0)
    emb = rng.normal(size=(6, shipped.model.train_embeddings.shape[1])).astype(np.float32)
    emb /= np.linalg.norm(emb, axis=1, keepdims=True)
    y = rng.random((6, N_PRESENCE + 1)).astype(np.float32)
    sh = Shrinkage(weight=0.7, floor=0.2, space="logit")
    model = PriorModel("shrink", emb, y, k=2, temperature=1.3, shrink=sh)
    out = tmp_path / "shrink.pt"
    save_checkpoint_v2(
        out, CheckpointV2(shipped.encoder, model, tuple("abcdef"), shipped.mapper, {})
    )
    back = load_checkpoint_v2(out).model
    assert back.kind == "shrink" and back.shrink == sh and back.k == 2
    q = rng.normal(size=(3, emb.shape[1])).astype(np.float32)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    assert np.allclose(back.predict(q), model.predict(q), atol=5e-3)
    if shipped.model.kind != "shrink":
        assert shipped.model.shrink is None
