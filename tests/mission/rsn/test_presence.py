"""RSN v2 in the pure core: parsing, the held-out split rule, the models, building types."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.building_type import UNKNOWN_MIX
from mission.rsn.dataset import DatasetError
from mission.rsn.encoder import CharTrigramEncoder
from mission.rsn.labels import build_plan_mapper
from mission.rsn.metrics import auc, expected_brier, spearman
from mission.rsn.presence import (
    N_BUILDING,
    N_ROOMS,
    PRESENCE_BUILDING_TYPES,
    parse_presence_jsonl,
    presence_record,
    split_heldout,
    targets_v2,
)
from mission.rsn.presence_network import PresenceNetwork, building_weights
from mission.rsn.prior_model import N_PRESENCE, PriorModel, fit_temperature, logit
from mission.rsn.room_types import EXTENDED_ROOM_TYPES
from mission.rsn.training_v2 import GridV2, choose_and_fit_v2


def _line(name: str, cat: str = "c", office: float = 0.1, **extra: float) -> dict:
    home = dict.fromkeys(EXTENDED_ROOM_TYPES, 0.01)
    home.update({k.replace("_", " "): v for k, v in extra.items()})
    return {
        "object": name,
        "category": cat,
        "aliases": [],
        "p_visible": 0.5,
        "presence": {"home": home, "office": dict.fromkeys(EXTENDED_ROOM_TYPES, office)},
    }


def test_missing_building_types_are_the_office_values() -> None:
    rec = presence_record(_line("lamp", office=0.3))
    assert rec.presence.shape == (N_BUILDING, N_ROOMS)
    office = PRESENCE_BUILDING_TYPES.index("office")
    for b, name in enumerate(PRESENCE_BUILDING_TYPES):
        if name != "home":
            assert np.array_equal(rec.presence[b], rec.presence[office])
    assert rec.listed == ("home", "office")


@pytest.mark.parametrize(
    ("mutate", "msg"),
    [
        (lambda d: d["presence"].pop("office"), "missing ['office']"),
        (lambda d: d["presence"].update(castle={}), "unknown ['castle']"),
        (lambda d: d["presence"]["home"].pop("kitchen"), "missing ['kitchen']"),
        (lambda d: d["presence"]["home"].update(kitchen=2.0), "outside [0, 1]"),
        (lambda d: d.update(category=""), "'category'"),
    ],
)
def test_bad_lines_are_named(mutate, msg: str) -> None:  # type: ignore[no-untyped-def]
    d = _line("x")
    mutate(d)
    with pytest.raises(DatasetError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        parse_presence_jsonl(json.dumps(d), "f.jsonl")


def test_split_moves_near_duplicates_until_none_is_left() -> None:
    recs = [
        presence_record(_line("a", "train")),
        presence_record(_line("b", "held")),  # near a
        presence_record(_line("c", "held")),  # near b only: moves once b is training
        presence_record(_line("d", "held")),  # far from all
    ]
    e = {
        "a": np.array([1.0, 0.0, 0.0]),
        "b": np.array([0.9, 0.436, 0.0]),
        "c": np.array([0.6, 0.8, 0.0]),
        "d": np.array([0.0, 0.0, 1.0]),
    }
    emb = {k: (v / np.linalg.norm(v)).astype(np.float32) for k, v in e.items()}
    sp = split_heldout(recs, emb, 0.8, ("held",))
    assert [r.name for r in sp.heldout] == ["d"]
    assert [m[0] for m in sp.moved] == ["b", "c"]
    assert all(m[2] >= 0.8 for m in sp.moved)


def test_knn_averages_logits_so_rare_neighbours_stay_rare() -> None:
    emb = np.eye(3, dtype=np.float32)
    y = np.full((3, N_PRESENCE + 1), 0.01, dtype=np.float32)
    y[1] = 0.3
    m = PriorModel("knn", emb, y, k=2)
    q = np.array([[0.7, 0.7, 0.0]], dtype=np.float32)
    q /= np.linalg.norm(q)
    p = m.predict(q)[0, 0]
    # the probability mean would be 0.155; the logit mean is about 0.06
    assert 0.03 < p < 0.08


def test_knn_answers_a_training_object_from_its_own_values() -> None:
    emb = np.eye(3, dtype=np.float32)
    y = np.random.default_rng(1).random((3, N_PRESENCE + 1)).astype(np.float32)
    m = PriorModel("knn", emb, y, k=3, temperature=1.5)
    assert np.array_equal(m.predict(emb[1:2])[0], y[1])
    q = np.array([[0.6, 0.8, 0.0]], dtype=np.float32)
    assert not np.allclose(m.predict(q)[0], y[1])


def test_mlp_answers_a_training_object_from_its_own_values() -> None:
    from mission.rsn.mlp import MlpWeights

    rng = np.random.default_rng(2)
    emb = np.eye(3, dtype=np.float32)
    y = rng.random((3, N_PRESENCE + 1)).astype(np.float32)
    w = MlpWeights(
        (
            (rng.normal(size=(3, 4)).astype(np.float32), np.zeros(4, np.float32)),
            (
                rng.normal(size=(4, N_PRESENCE + 2)).astype(np.float32),
                np.zeros(N_PRESENCE + 2, np.float32),
            ),
        )
    )
    m = PriorModel("mlp", emb, y, temperature=1.2, mlp=w)
    assert np.array_equal(m.predict(emb[2:3])[0], y[2])  # seen: its data, not the fit
    q = np.array([[0.6, 0.8, 0.0]], dtype=np.float32)
    zp, zv = m.raw_logits(q)
    fit = np.concatenate([1 / (1 + np.exp(-zp[0] / 1.2)), 1 / (1 + np.exp(-zv))])
    assert np.allclose(m.predict(q)[0], fit, atol=1e-6)  # unseen: the MLP


def test_temperature_fit_recovers_a_known_temperature() -> None:
    rng = np.random.default_rng(0)
    z = rng.normal(0, 3, size=(200, 20)).astype(np.float32)
    y = 1.0 / (1.0 + np.exp(-z / 2.0))
    t = fit_temperature(z, y.astype(np.float32), grid=tuple(np.linspace(0.5, 3.0, 26)))
    assert abs(t - 2.0) < 0.11


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=4, max_size=40), st.integers(0, 10_000))
def test_auc_is_rank_based_and_spearman_bounded(scores: list[float], seed: int) -> None:
    rng = np.random.default_rng(seed)
    y = rng.random(len(scores)) < 0.5
    a = auc(scores, y)
    if y.all() or not y.any():
        assert np.isnan(a)
    else:
        assert 0.0 <= a <= 1.0
        assert abs(auc(np.asarray(scores) * 3, y) - a) < 1e-12  # monotone invariance
        assert abs(auc([-s for s in scores], y) - (1 - a)) < 1e-9
    r = spearman(scores, rng.random(len(scores)))
    assert np.isnan(r) or -1.0 - 1e-9 <= r <= 1.0 + 1e-9


def test_expected_brier_is_mse_plus_outcome_noise() -> None:
    p, t = np.array([0.2, 0.5]), np.array([0.1, 0.5])
    assert expected_brier(p, t) == pytest.approx(np.mean((p - t) ** 2 + t * (1 - t)))


def test_unknown_building_is_the_stated_mix() -> None:
    w = building_weights(None)
    assert w == pytest.approx([UNKNOWN_MIX[b] for b in PRESENCE_BUILDING_TYPES])
    assert building_weights("Warehouse").tolist() == [
        float(b == "industrial") for b in PRESENCE_BUILDING_TYPES
    ]


@pytest.fixture(scope="module")
def small_net() -> PresenceNetwork:
    """Trigram encoder, 60 synthetic objects: 'x ...' objects live in kitchens (more in
    offices), 'y ...' ones in bathrooms; the model is chosen on validation."""
    enc = CharTrigramEncoder()
    recs = []
    for i in range(30):
        kit = _line(f"x kitchen thing {i}", kitchen=0.6)
        kit["presence"]["office"] = dict(kit["presence"]["home"], kitchen=0.9)
        recs.append(presence_record(kit))
        recs.append(presence_record(_line(f"y bath item {i}", bathroom=0.7)))
    fitted = choose_and_fit_v2(
        enc, recs, GridV2(max_epochs=60, epoch_step=20, validation="objects")
    )
    return PresenceNetwork(enc, fitted.model, build_plan_mapper(enc), fitted.train_objects)


def test_building_type_changes_the_prior(small_net: PresenceNetwork) -> None:
    home = small_net.prior_factory("home")("x kitchen thing 99", "kitchen")[0]
    office = small_net.prior_factory("office building")("x kitchen thing 99", "kitchen")[0]
    unknown = small_net.prior_fn("x kitchen thing 99", "kitchen")[0]
    assert office > home
    assert min(home, office) <= unknown <= max(home, office)
    pred = small_net.predict("y bath item 99", ["kitchen", "bathroom"], "home")
    assert pred.rooms["bathroom"] > 3 * pred.rooms["kitchen"]


def test_batch_matrix_equals_single_predictions(small_net: PresenceNetwork) -> None:
    objs, rooms = ["x kitchen thing 7", "y bath item 3", "unseen gizmo"], ["kitchen", "bathroom"]
    mat, vis = small_net.predict_matrix(objs, rooms, "office")
    for i, o in enumerate(objs):
        p = small_net.predict(o, rooms, "office")
        assert [p.rooms[r] for r in rooms] == pytest.approx(mat[i].tolist(), abs=1e-6)
        assert p.p_visible == pytest.approx(float(vis[i]), abs=1e-6)


def test_known_and_nearest_objects_as_the_v1_network(small_net: PresenceNetwork) -> None:
    """`is_known` / `nearest_objects` come from `KnownObjects`, shared with v1."""
    from mission.rsn.network import KnownObjects, RelationalSemanticNetwork

    assert PresenceNetwork.is_known is RelationalSemanticNetwork.is_known
    assert isinstance(small_net, KnownObjects)
    assert small_net.is_known("  X Kitchen   Thing 3 ") and not small_net.is_known("gizmo")
    near = small_net.nearest_objects("y bath item 4", k=4)
    assert near[0] == ("y bath item 4", pytest.approx(1.0, abs=1e-5))
    assert [s for _, s in near] == sorted((s for _, s in near), reverse=True)
    assert all(n.startswith("y bath") for n, _ in near)
    pred = small_net.predict("y bath gizmo", ["bathroom"])
    assert pred.out_of_vocabulary and pred.nearest == small_net.nearest_objects("y bath gizmo")


def test_targets_are_building_major() -> None:
    rec = presence_record(_line("z", office=0.4, kitchen=0.8))
    y = targets_v2([rec])
    assert y.shape == (1, N_PRESENCE + 1)
    assert y[0, EXTENDED_ROOM_TYPES.index("kitchen")] == pytest.approx(0.8)
    assert y[0, N_ROOMS] == pytest.approx(0.4)
    assert float(logit(np.array([0.0]))[0]) < -5


def test_category_folds_deal_whole_categories() -> None:
    from mission.rsn.splits import category_folds

    counts = {f"cat{i}": 5 + 3 * i for i in range(12)} | {"leisure": 9}
    folds = category_folds(counts, 4, seed=0, exclude=("leisure",))
    assert folds == category_folds(dict(reversed(counts.items())), 4, seed=0, exclude=("leisure",))
    flat = [c for f in folds for c in f]
    assert sorted(flat) == sorted(c for c in counts if c != "leisure")  # each exactly once
    sizes = [sum(counts[c] for c in f) for f in folds]
    assert max(sizes) - min(sizes) <= max(counts.values())
    assert category_folds(counts, 4, seed=1, exclude=("leisure",)) != folds
    with pytest.raises(ValueError, match="cannot make 20 validation folds"):
        category_folds(counts, 20)


def test_validation_folds_hold_out_whole_categories_minus_near_duplicates() -> None:
    from mission.rsn.training_v2 import validation_folds

    enc = CharTrigramEncoder()
    recs = []
    for c in ("alpha", "beta", "gamma", "delta"):
        for i in range(6):
            recs.append(presence_record(_line(f"{c} widget {i} {c}{i}", cat=c, kitchen=0.3)))
    # a 'beta' object that is an 'alpha' object by another name: it must stay in the fit part
    recs.append(presence_record(_line("widget alpha0 0 alpha", cat="beta")))
    recs.append(presence_record(_line("tools thing", cat="tools")))
    grid = GridV2(folds=4, near_duplicate_cosine=0.95)
    folds = validation_folds(enc, recs, grid)
    assert len(folds) == 4
    assert sorted(c for f in folds for c in f.categories) == ["alpha", "beta", "delta", "gamma"]
    seen: list[int] = []
    for f in folds:
        assert set(f.fit.tolist()).isdisjoint(f.val.tolist())
        assert len(f.fit) + len(f.val) == len(recs)
        assert all(recs[i].category in f.categories for i in f.val)
        kept = {recs[i].name for i in f.fit if recs[i].category in f.categories}
        assert kept == {m[0] for m in f.moved}
        seen += f.val.tolist()
    assert len(seen) == len(set(seen))  # every object validated at most once
    beta = next(f for f in folds if "beta" in f.categories)
    assert [m[0] for m in beta.moved] == ["widget alpha0 0 alpha"]
    assert not any(recs[i].category == "tools" for i in seen)  # excluded category


def test_choices_are_made_on_category_folds() -> None:
    enc = CharTrigramEncoder()
    recs = []
    for c, room in (("a", "kitchen"), ("b", "bathroom"), ("c", "kitchen"), ("d", "bathroom")):
        for i in range(8):
            recs.append(presence_record(_line(f"{c}{c} item {i}", cat=c, **{room: 0.6})))
    grid = GridV2(max_epochs=40, epoch_step=20, folds=2)
    fitted = choose_and_fit_v2(enc, recs, grid)
    ch = fitted.choices
    assert "validation by category: 2 folds" in ch.chosen_on
    assert [f["validation_objects"] for f in ch.folds] == [16, 16]
    assert len(ch.validation_objects) == len(set(ch.validation_objects)) == 32
    assert [e for e, _ in ch.mlp_curve] == [20, 40]
    kinds = ("mean", "knn", "shrink", "mlp")
    assert ch.kind in kinds and ch.scores[ch.kind] == min(ch.scores[k] for k in kinds)
    # the shrunk k-NN's grid holds the k-NN (weight 1) and the mean (weight 0)
    assert ch.scores["shrink"] <= min(ch.scores["knn"], ch.scores["mean"]) + 1e-9
    assert set(ch.shrink) == {"k", "temperature", "score", "weight", "floor", "space"}
    objs = choose_and_fit_v2(enc, recs, GridV2(max_epochs=40, epoch_step=20, validation="objects"))
    assert objs.choices.folds == () and "validation split" in objs.choices.chosen_on


# ---- the shrunk k-NN (k-NN blended with the training mean) ---------------------------
def _unit_rows(rng: np.random.Generator, n: int, dim: int = 6) -> np.ndarray:
    x = rng.normal(size=(n, dim)).astype(np.float32)
    return x / np.linalg.norm(x, axis=1, keepdims=True)


_spaces = st.sampled_from(["probability", "logit"])
_floors = st.one_of(st.none(), st.floats(-0.9, 0.9))


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    weight=st.floats(0.0, 1.0),
    floor=_floors,
    space=_spaces,
    k=st.integers(1, 6),
    temperature=st.floats(0.5, 3.0),
)
def test_shrunk_knn_outputs_are_probabilities(
    seed: int, weight: float, floor: float | None, space: str, k: int, temperature: float
) -> None:
    from mission.rsn.prior_model import Shrinkage

    rng = np.random.default_rng(seed)
    emb = _unit_rows(rng, 8)
    y = rng.random((8, N_PRESENCE + 1)).astype(np.float32) ** 3  # many near-zero values
    sh = Shrinkage(weight=weight, floor=floor, space=space)  # type: ignore[arg-type]
    m = PriorModel("shrink", emb, y, k=k, temperature=temperature, shrink=sh)
    p = m.predict(_unit_rows(rng, 5))
    assert p.shape == (5, N_PRESENCE + 1)
    assert np.all(np.isfinite(p)) and p.min() >= 0.0 and p.max() <= 1.0


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), space=_spaces, k=st.integers(1, 6))
def test_shrinkage_one_is_the_knn_and_zero_is_the_mean(seed: int, space: str, k: int) -> None:
    from mission.rsn.prior_model import LOGIT_EPS, Shrinkage

    rng = np.random.default_rng(seed)
    emb = _unit_rows(rng, 8)
    y = rng.random((8, N_PRESENCE + 1)).astype(np.float32)
    q = _unit_rows(rng, 4)
    knn = PriorModel("knn", emb, y, k=k, temperature=1.3).predict(q)
    one = Shrinkage(weight=1.0, space=space)  # type: ignore[arg-type]
    p1 = PriorModel("shrink", emb, y, k=k, temperature=1.3, shrink=one).predict(q)
    assert np.allclose(
        p1, np.clip(knn, LOGIT_EPS, 1 - LOGIT_EPS) if space == "logit" else knn, atol=2e-6
    )
    zero = Shrinkage(weight=0.0, floor=0.3, space=space)  # type: ignore[arg-type]
    p0 = PriorModel("shrink", emb, y, k=k, temperature=1.3, shrink=zero).predict(q)
    mean = PriorModel("mean", emb, y).predict(q)
    want = np.clip(mean, LOGIT_EPS, 1 - LOGIT_EPS) if space == "logit" else mean
    assert np.allclose(p0, want, atol=2e-6)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    weight=st.floats(0.0, 1.0),
    floor=_floors,
    space=_spaces,
    i=st.integers(0, 7),
)
def test_shrunk_knn_answers_a_training_object_from_its_own_values(
    seed: int, weight: float, floor: float | None, space: str, i: int
) -> None:
    from mission.rsn.prior_model import Shrinkage

    rng = np.random.default_rng(seed)
    emb = _unit_rows(rng, 8)
    y = rng.random((8, N_PRESENCE + 1)).astype(np.float32)
    sh = Shrinkage(weight=weight, floor=floor, space=space)  # type: ignore[arg-type]
    m = PriorModel("shrink", emb, y, k=3, temperature=1.5, shrink=sh)
    assert np.array_equal(m.predict(emb[i : i + 1])[0], y[i])


def test_far_objects_shrink_more_toward_the_mean() -> None:
    from mission.rsn.prior_model import Shrinkage

    sh = Shrinkage(weight=0.8, floor=0.2)
    a = sh.trust(np.array([-0.5, 0.2, 0.6, 1.0], dtype=np.float32))
    assert np.allclose(a, [0.0, 0.0, 0.4, 0.8], atol=1e-6)
    assert np.allclose(Shrinkage(weight=0.8).trust(np.array([-0.5, 0.9])), 0.8)
    for bad in ({"weight": 1.5}, {"floor": 1.0}, {"space": "odds"}):
        with pytest.raises(ValueError):
            Shrinkage(**bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="needs its Shrinkage"):
        PriorModel("shrink", np.eye(2, dtype=np.float32), np.zeros((2, N_PRESENCE + 1)))


def test_shrinkage_is_chosen_on_validation_folds() -> None:
    """The chosen blend is the grid's best pooled validation MSE, scored as `predict`
    scores each fold's validation objects (model fitted on the fit part only)."""
    from mission.rsn.prior_model import Shrinkage
    from mission.rsn.training_v2 import choose_shrinkage, mse

    rng = np.random.default_rng(4)
    parts = []
    for _ in range(2):
        xf, xv = _unit_rows(rng, 12), _unit_rows(rng, 5)
        yf = rng.random((12, N_PRESENCE + 1)).astype(np.float32) ** 2
        yv = rng.random((5, N_PRESENCE + 1)).astype(np.float32) ** 2
        parts.append((xf, yf, xv, yv))
    grid = GridV2(
        ks=(1, 3),
        temperatures=(1.0, 2.0),
        shrink_weights=(0.0, 0.5, 1.0),
        shrink_floors=(None, 0.0),
    )
    ch = choose_shrinkage(parts, grid)
    y = np.concatenate([p[3] for p in parts])

    def score(k: int, t: float, sh: Shrinkage) -> float:
        ms = [PriorModel("shrink", xf, yf, k=k, temperature=t, shrink=sh) for xf, yf, _, _ in parts]
        return mse(np.concatenate([m.predict(p[2]) for m, p in zip(ms, parts, strict=True)]), y)

    assert abs(score(ch.k, ch.temperature, ch.shrinkage) - ch.score) < 1e-6
    every = [
        score(k, t, Shrinkage(w, f, s))  # type: ignore[arg-type]
        for k in (1, 3)
        for t in (1.0, 2.0)
        for w in (0.0, 0.5, 1.0)
        for f in (None, 0.0)
        for s in ("probability", "logit")
    ]
    assert ch.score <= min(every) + 1e-7
