"""storage.rsn_store: the real all-MiniLM-L6-v2 encoder and the shipped checkpoint, offline."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

from mission.rsn.dataset import normalize_object
from mission.rsn.room_types import ROOM_TYPES
from mission.rsn.splits import NEAR_DUPLICATE_COSINE, near_duplicates
from storage.rsn_store import (
    HeldoutChanged,
    RsnUnavailable,
    default_checkpoint,
    load_checkpoint,
    load_dataset,
    load_heldout,
    load_rsn,
    save_checkpoint,
)

DEMO_LABELS = {
    "kitchen": {"kitchen"},
    "reception": {"lobby"},
    "battery charging room": {"utility room", "garage"},
    "PPE storage room": {"closet", "utility room"},
    "office": {"office"},
    "meeting room": {"conference room"},
    "restroom": {"bathroom"},
    "corridor": {"hallway"},
    "server room": {"utility room"},
    "printer room": {"office", "utility room"},
    "lobby": {"lobby"},
    "storage room": {"closet", "utility room", "garage"},
    "copy room": {"office", "utility room"},
    "break room": {"lounge", "kitchen"},
    "lab": {"office", "classroom", "utility room"},
    "electrical room": {"utility room"},
    "stairwell": {"staircase"},
    # the examples and the demo office's own spellings
    "Kitchenette 3.12": {"kitchen"},
    "living_room": {"living room"},
    "PPE storage": {"closet", "utility room"},
    "staricase": {"staircase"},
    "Corridor 2.01": {"hallway"},
    "Restroom (W)": {"bathroom"},
    "Meeting Room 1.13": {"conference room"},
    "Open Office 1.12": {"office"},
    "Robotics Lab": {"office", "classroom", "utility room"},
}


@pytest.fixture(scope="module")
def rsn():  # type: ignore[no-untyped-def]
    """The v1 (27 Matterport types) checkpoint; the shipped v2 one: test_rsn_v2.py."""
    return load_rsn(default_checkpoint())


def test_cached_per_process(rsn) -> None:  # type: ignore[no-untyped-def]
    assert load_rsn(default_checkpoint()) is rsn
    assert rsn.encoder.name == "all-MiniLM-L6-v2"
    assert rsn.encoder.n_params > 20_000_000


def test_demo_labels_map_sensibly(rsn) -> None:  # type: ignore[no-untyped-def]
    mapping = rsn.label_mapping(list(DEMO_LABELS))
    wrong = {
        lbl: next(iter(mapping[lbl]))
        for lbl, ok in DEMO_LABELS.items()
        if next(iter(mapping[lbl])) not in ok
    }
    assert not wrong


def test_common_sense_predictions(rsn) -> None:  # type: ignore[no-untyped-def]
    labels = ["Kitchen", "Restroom (M)", "Corridor 1.01", "Server Room", "Office 1.03"]
    toilet = rsn.predict("toilet", labels).rooms
    assert max(toilet, key=toilet.get) == "Restroom (M)"
    assert toilet["Restroom (M)"] > 0.7 and toilet["Restroom (M)"] > 5 * toilet["Kitchen"]
    mug = rsn.predict("coffee mug", labels)
    assert mug.rooms["Kitchen"] > 0.6 > mug.rooms["Server Room"]
    fe = rsn.predict("fire extinguisher", labels)
    assert fe.rooms["Corridor 1.01"] > fe.rooms["Office 1.03"]
    assert fe.p_visible > mug.p_visible


def test_new_object_is_flagged_with_neighbours(rsn) -> None:  # type: ignore[no-untyped-def]
    pred = rsn.predict("espresso cup", ["kitchen", "garage"])
    assert pred.out_of_vocabulary
    assert "coffee mug" in [n for n, _ in pred.nearest] or "teacup" in [n for n, _ in pred.nearest]
    assert pred.rooms["kitchen"] > pred.rooms["garage"]


def test_checkpoint_round_trip_and_info(tmp_path: Path) -> None:
    ck = load_checkpoint(Path(__file__).resolve().parents[2] / "mission/rsn/data/rsn-minilm.pt")
    assert ck.encoder == "all-MiniLM-L6-v2"
    assert ck.info["seed"] == 0 and ck.info["validation_mse"] < 0.05
    assert "heldout_mse" not in ck.info  # training never scores the held-out set
    assert ck.info["choices"]["chosen_on"].startswith("validation split")
    assert ck.info["choices"]["epochs"] == ck.info["epochs"]
    assert ck.mlp.out_dim == len(ROOM_TYPES) + 1 and len(ck.mlp.layers) == 4
    out = tmp_path / "copy.pt"
    save_checkpoint(out, ck)
    again = load_checkpoint(out)
    for (wa, _), (wb, _) in zip(ck.mlp.layers, again.mlp.layers, strict=True):
        assert np.array_equal(wa, wb)
    assert again.train_objects == ck.train_objects and again.mapper == ck.mapper
    assert not (tmp_path / "copy.pt.tmp").exists()


def test_missing_and_corrupt_checkpoints(tmp_path: Path) -> None:
    with pytest.raises(RsnUnavailable, match="seek rsn train"):
        load_rsn(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(RsnUnavailable, match="cannot read"):
        load_checkpoint(bad)


def test_loaded_checkpoint_cannot_be_changed(rsn) -> None:  # type: ignore[no-untyped-def]
    """One loaded RSN serves every request: nothing a caller does may change its answers."""
    ck = load_checkpoint(Path(__file__).resolve().parents[2] / "mission/rsn/data/rsn-minilm.pt")
    with pytest.raises(dataclasses.FrozenInstanceError):
        ck.mapper = "learned"  # type: ignore[misc]
    arrays = [a for layer in ck.mlp.layers for a in layer]
    arrays += [ck.train_embeddings, ck.prototypes, ck.prototype_type, ck.label_head.w]
    for a in arrays:
        with pytest.raises(ValueError, match="read-only"):
            a[...] = 0
    with pytest.raises(TypeError):
        ck.info["seed"] = 1  # type: ignore[index]
    before = rsn.predict("toilet", ["Restroom (M)", "Kitchen"]).rooms
    w, _ = rsn.mlp.layers[0]
    with pytest.raises(ValueError, match="read-only"):
        w *= 0.0
    with pytest.raises(ValueError, match="read-only"):
        rsn.train_embeddings[0] = 0.0
    assert rsn.predict("toilet", ["Restroom (M)", "Kitchen"]).rooms == before


def test_no_heldout_object_is_a_near_duplicate(rsn) -> None:  # type: ignore[no-untyped-def]
    """No held-out object has a training object (fit or validation part) at cosine
    >= NEAR_DUPLICATE_COSINE under all-MiniLM-L6-v2; near-duplicates belong to training."""
    train, held = load_dataset("train"), load_heldout()
    enc = rsn.encoder
    tn, hn = [normalize_object(r.name) for r in train], [normalize_object(r.name) for r in held]
    found = near_duplicates(hn, enc.encode(hn), tn, enc.encode(tn))
    assert found == [], [(d.heldout, d.train, round(d.cosine, 3)) for d in found]
    # the rule does catch the pairs issue 12 named (they are in training now)
    named = ["wine bottle", "kettlebell", "desk lamp"]
    rest = [n for n in tn if n not in named]
    caught = near_duplicates(named, enc.encode(named), rest, enc.encode(rest))
    assert {d.heldout for d in caught} == set(named)
    assert NEAR_DUPLICATE_COSINE <= 0.8


def test_changed_heldout_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import storage.rsn_store as store

    for f in ("train.jsonl", "heldout.jsonl"):
        shutil.copy(store.data_dir() / f, tmp_path / f)
    monkeypatch.setattr(store, "data_dir", lambda: tmp_path)
    assert len(load_heldout()) >= 40
    lines = (tmp_path / "heldout.jsonl").read_text().splitlines()
    (tmp_path / "heldout.jsonl").write_text("\n".join(lines[1:]) + "\n")
    with pytest.raises(HeldoutChanged, match="new release"):
        load_heldout()
