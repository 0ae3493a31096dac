"""Target resolver and room names (pure: a character-trigram encoder stands in for MiniLM).

The real encoder's accuracy on the shipped validation and test lists is measured in
tests/storage/test_vocabulary_store.py and by `seek bench resolve`.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission.rsn.encoder import CharTrigramEncoder
from mission.vocabulary import (
    AliasGroup,
    AmbiguousTarget,
    ResolveCase,
    ResolverParams,
    TargetResolution,
    TargetResolver,
    UnknownClass,
    accuracy,
    canonical,
    canonical_words,
    fit_params,
    resolve_room,
)

RSN = ["fire extinguisher", "first aid kit", "AED defibrillator", "smoke detector", "spill kit"]
RSN += ["laptop", "coffee mug", "trash can", "kitchen sink", "bathroom sink", "refrigerator"]
ALIASES = [
    AliasGroup(("defibrillator", "AED", "automated external defibrillator", "AED defibrillator")),
    AliasGroup(("refrigerator", "fridge")),
]
SITE = ["Defibrillator", "fire extinguisher", "first aid kit", "coffee mug", "robot dock"]


@pytest.fixture(scope="module")
def resolver() -> TargetResolver:
    enc = CharTrigramEncoder()
    # margin 0.05: "kit" scores 0.82 (first aid kit) and 0.85 (spill kit) by the word rule
    params = ResolverParams(threshold=0.6, margin=0.05)
    base = TargetResolver.build(RSN, ALIASES, enc.encode, params)
    return base.with_detector(SITE)


def test_canonical_ignores_case_punctuation_articles_and_plurals() -> None:
    assert canonical("The Fire-Extinguishers!") == "fire extinguisher"
    assert canonical("an AED") == "aed"
    assert canonical_words("batteries boxes glasses") == ("battery", "box", "glass")
    assert canonical("First_Aid kit") == canonical("first aid kits")


def test_typed_target_rsn_class_and_site_label_are_three_strings(resolver) -> None:
    r = resolver.require("AED")
    assert (r.query, r.prior_class, r.matches) == ("AED", "AED defibrillator", ("defibrillator",))
    assert r.cls == "defibrillator" and r.method == "alias" and r.known
    assert r.is_match("Defibrillator") and r.is_match("defibrillators")
    assert not r.is_match("AED") and not r.is_match("first aid kit")
    assert resolver.require("automated external defibrillator").cls == "defibrillator"
    assert resolver.require("AED defibrillator").cls == "defibrillator"


@pytest.mark.parametrize(
    ("text", "cls", "method"),
    [
        ("FIRE EXTINGUISHERS", "fire extinguisher", "exact"),
        ("the first-aid kits", "first aid kit", "exact"),
        ("kit first aid", "first aid kit", "exact"),  # word order
        ("fire extingusher", "fire extinguisher", "typo"),
        ("extinguisher", "fire extinguisher", "partial"),
        ("defib", "defibrillator", "partial"),  # an abbreviation of a longer word
        ("fridge", "refrigerator", "alias"),
        ("robot dock", "robot dock", "exact"),  # a class only the site's detector has
    ],
)
def test_resolves_case_plurals_order_typos_abbreviations_aliases(resolver, text, cls, method):
    r = resolver.require(text)
    assert r.cls == cls, r.to_dict()
    # an embedding may score a partial name or a typo as high as the word rules do
    soft = method in ("partial", "typo") and r.method == "embedding"
    assert r.method == method or soft, r.to_dict()
    assert 0.0 < r.confidence <= 1.0


def test_ambiguous_text_lists_candidates_and_choose_settles_it(resolver) -> None:
    with pytest.raises(AmbiguousTarget) as err:
        resolver.require("kit")
    names = {c.cls for c in err.value.candidates}
    assert names == {"first aid kit", "spill kit"}
    assert "first aid kit" in str(err.value)
    r = resolver.require("kit", choose="first aid kit")
    assert r.cls == "first aid kit" and r.method == "chosen" and r.matches == ("first aid kit",)
    with pytest.raises(UnknownClass):
        resolver.require("kit", choose="hammer")


def test_unknown_target_still_resolves_and_is_flagged(resolver) -> None:
    r = resolver.require("giraffe")
    assert r.method == "unknown" and not r.known and not r.known_class
    assert r.cls == "giraffe" and r.matches == ("giraffe",)
    assert "unknown to this site's detector" in r.describe()


def test_known_class_absent_from_the_site_is_not_known_here(resolver) -> None:
    r = resolver.require("laptops")
    assert r.cls == "laptop" and r.known_class and not r.known


def test_generic_detector_label_does_not_join_a_specific_class() -> None:
    enc = CharTrigramEncoder()
    base = TargetResolver.build(["office chair"], [], enc.encode, ResolverParams(threshold=0.6))
    r = base.with_detector(["chair"]).require("chair")
    assert r.cls == "chair" and r.matches == ("chair",)


def test_resolution_round_trips_through_its_dict(resolver) -> None:
    r = resolver.require("AED")
    assert TargetResolution.from_dict(r.to_dict()) == r
    assert r.describe() == "defibrillator (from 'AED', 1.00)"


def test_fit_params_chooses_threshold_on_the_cases_given(resolver) -> None:
    cases = [
        ResolveCase("extinguisher", ("fire extinguisher",)),
        ResolveCase("giraffe", ("unknown",)),
        ResolveCase("AED", ("defibrillator",)),
        ResolveCase("kit", ("ambiguous",)),
    ]
    params, acc = fit_params(resolver, cases)
    assert acc == 1.0
    assert accuracy(resolver, cases, params)[0] == 1.0
    best_unknown = resolver.scores("giraffe")[0].score
    assert best_unknown < params.threshold <= 0.85  # below the partial match's score


ROOMS = [
    ("r-reception", "Reception"),
    ("r-wc-women", "Restroom (W)"),
    ("r-wc-men", "Restroom (M)"),
    ("r-kitchen", "Kitchen"),
    ("r-office-103", "Office 1.03"),
]


@pytest.mark.parametrize(
    ("text", "room"),
    [
        ("r-reception", "r-reception"),
        ("R-RECEPTION", "r-reception"),
        ("reception", "r-reception"),
        ("Office 1.03", "r-office-103"),
        ("kitchenette", "r-kitchen"),  # a curated room synonym
        ("Recepton", "r-reception"),  # a typo
    ],
)
def test_rooms_by_id_or_name(text: str, room: str) -> None:
    assert resolve_room(text, ROOMS).room == room


def test_rooms_ambiguous_and_unknown_say_what_they_may_mean() -> None:
    wc = resolve_room("WC", ROOMS)
    assert wc.room is None and wc.method == "ambiguous"
    assert {r for r, _, _ in wc.candidates} == {"r-wc-women", "r-wc-men"}
    bad = resolve_room("Basement", ROOMS)
    assert bad.room is None and bad.method == "unknown"
    assert "did you mean" in bad.did_you_mean()


def test_room_embedding_is_used_when_given() -> None:
    enc = CharTrigramEncoder()
    r = resolve_room("Reception area", ROOMS, enc.encode)
    assert r.room == "r-reception"


@given(st.text(min_size=0, max_size=30))
def test_canonical_is_idempotent(text: str) -> None:
    assert canonical(canonical(text)) == canonical(text)


@given(st.lists(st.sampled_from(["kit", "fire", "aid", "first", "extinguisher", "a"]), max_size=4))
def test_scores_are_sorted_and_bounded(resolver, words) -> None:
    scores = [c.score for c in resolver.scores(" ".join(words))]
    assert scores == sorted(scores, reverse=True)
    assert all(-1.0 - 1e-6 <= s <= 1.0 + 1e-6 for s in scores)
    assert np.all(np.isfinite(scores))


def test_exact_names_never_ask_the_encoder() -> None:
    calls: list[int] = []
    enc = CharTrigramEncoder()

    def embed(texts):  # noqa: ANN001, ANN202
        calls.append(len(texts))
        return enc.encode(texts)

    base = TargetResolver.build(RSN, ALIASES, embed, ResolverParams(threshold=0.6))
    site = base.with_detector(["fire extinguisher", "Defibrillator"])
    assert site.require("Fire Extinguishers").cls == "fire extinguisher"
    assert site.require("AED").matches == ("defibrillator",)
    assert calls == []  # nothing embedded: no encoder needed for exact names and aliases
    assert site.require("extinguisher").cls == "fire extinguisher"
    assert calls  # a partial name is scored with embeddings too
