"""storage.rsn_store: the real all-MiniLM-L6-v2 encoder and the shipped checkpoint, offline."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mission.rsn.room_types import ROOM_TYPES
from storage.rsn_store import (
    Checkpoint,
    RsnUnavailable,
    load_checkpoint,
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
    return load_rsn()


def test_cached_per_process(rsn) -> None:  # type: ignore[no-untyped-def]
    assert load_rsn() is rsn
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
    assert toilet["Restroom (M)"] > 0.8 and toilet["Kitchen"] < 0.1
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
    assert ck.info["seed"] == 0 and ck.info["heldout_mse"] < 0.05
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


def test_checkpoint_type_is_frozen() -> None:
    assert Checkpoint.__dataclass_params__.frozen  # type: ignore[attr-defined]
