"""RelationalSemanticNetwork.predict, prior_fn, semantic_distance and input checks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.belief import prior_belief
from mission.rsn.network import RelationalSemanticNetwork, RsnInputError
from mission.rsn.room_types import ROOM_TYPES

LABELS = ["Kitchenette 3.12", "living_room", "PPE storage", "staricase", "Corridor 2.01"]


def test_predict_keys_and_contract(trigram_rsn: RelationalSemanticNetwork) -> None:
    pred = trigram_rsn.predict("coffee mug", LABELS)
    assert list(pred.rooms) == LABELS
    assert all(0.0 <= p <= 1.0 for p in pred.rooms.values())
    assert 0.0 <= pred.p_visible <= 1.0
    assert not pred.out_of_vocabulary and pred.nearest == ()
    d = pred.to_dict()
    assert set(d) >= {"object", "rooms", "p_visible"}
    assert list(d["rooms"]) == LABELS
    for lbl in LABELS:
        assert set(d["room_types"][lbl]) <= set(ROOM_TYPES)


def test_duplicate_labels_keep_one_key_each(trigram_rsn: RelationalSemanticNetwork) -> None:
    pred = trigram_rsn.predict("toilet", ["restroom", "restroom", "kitchen"])
    assert list(pred.rooms) == ["restroom", "kitchen"]


def test_out_of_vocabulary_has_nearest(trigram_rsn: RelationalSemanticNetwork) -> None:
    pred = trigram_rsn.predict("fire extinguisher cabinet", ["corridor"])
    assert pred.out_of_vocabulary
    assert len(pred.nearest) == 3
    assert pred.nearest[0][0] == "fire extinguisher"
    sims = [s for _, s in pred.nearest]
    assert sims == sorted(sims, reverse=True)


def test_known_object_case_insensitive(trigram_rsn: RelationalSemanticNetwork) -> None:
    assert not trigram_rsn.predict("  Fire   Extinguisher ", ["lobby"]).out_of_vocabulary


@pytest.mark.parametrize(
    ("obj", "msg"),
    [
        ("", "empty"),
        ("   ", "empty"),
        ("x" * 201, "over the 200"),
        (42, "must be text"),
        ("1234", "no letters"),
    ],
)
def test_bad_object_names(trigram_rsn: RelationalSemanticNetwork, obj: object, msg: str) -> None:
    with pytest.raises(RsnInputError, match=msg):
        trigram_rsn.predict(obj, ["kitchen"])  # type: ignore[arg-type]


def test_bad_room_label(trigram_rsn: RelationalSemanticNetwork) -> None:
    with pytest.raises(RsnInputError, match="room label is empty"):
        trigram_rsn.predict("mug", ["kitchen", ""])


def test_prior_fn_matches_predict_and_feeds_belief(trigram_rsn: RelationalSemanticNetwork) -> None:
    pred = trigram_rsn.predict("toilet", LABELS)
    for lbl in LABELS:
        p, v = trigram_rsn.prior_fn("toilet", lbl)
        assert p == pytest.approx(pred.rooms[lbl], abs=1e-6)
        assert v == pytest.approx(pred.p_visible, abs=1e-6)
    b = prior_belief("toilet", [f"r{i}" for i in range(len(LABELS))], LABELS, trigram_rsn.prior_fn)
    assert len(b.p) == len(LABELS)


def test_label_mapping_cached(trigram_rsn: RelationalSemanticNetwork) -> None:
    m1 = trigram_rsn.label_mapping(["Corridor 2.01"])
    assert pytest.approx(sum(m1["Corridor 2.01"].values()), abs=1e-5) == 1.0
    assert "corridor" in trigram_rsn._labels  # noqa: SLF001
    assert trigram_rsn.label_mapping(["Corridor 9.99"])["Corridor 9.99"] == m1["Corridor 2.01"]


@settings(max_examples=30, deadline=None)
@given(st.text(min_size=1, max_size=40), st.text(min_size=1, max_size=40))
def test_semantic_distance_range(trigram_rsn: RelationalSemanticNetwork, a: str, b: str) -> None:
    try:
        d = trigram_rsn.semantic_distance(a, b)
    except RsnInputError:
        return
    assert 0.0 <= d <= 2.0


def test_semantic_distance_orders(trigram_rsn: RelationalSemanticNetwork) -> None:
    assert trigram_rsn.semantic_distance("kitchen", "kitchen") == pytest.approx(0.0, abs=1e-5)
    assert trigram_rsn.semantic_distance("kitchen sink", "kitchen") < trigram_rsn.semantic_distance(
        "kitchen sink", "garage"
    )


def test_shape_checks(trigram_rsn: RelationalSemanticNetwork) -> None:
    from mission.rsn.encoder import CharTrigramEncoder

    with pytest.raises(ValueError, match="expects 384-d input"):
        RelationalSemanticNetwork(
            CharTrigramEncoder(64), trigram_rsn.mlp, trigram_rsn.mapper, (), np.zeros((0, 64))
        )


def test_warm_gives_the_same_answers(trigram_fit) -> None:  # type: ignore[no-untyped-def]
    from mission.rsn.encoder import CharTrigramEncoder

    names = ["spare valve", "blue crate", "", "spare valve", "old sign"]
    cold = trigram_fit.network(CharTrigramEncoder(), "similarity")
    warm = trigram_fit.network(CharTrigramEncoder(), "similarity")
    warm.warm(names)
    for n in ("spare valve", "blue crate", "old sign"):
        a, b = cold.predict(n, ["kitchen", "lab"]), warm.predict(n, ["kitchen", "lab"])
        assert a.rooms == pytest.approx(b.rooms, abs=1e-5)
