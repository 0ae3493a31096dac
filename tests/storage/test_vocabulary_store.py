"""The shipped vocabulary: alias table, validation and test lists, the real resolver.

The threshold and margin in `ResolverParams` must be what the validation list chooses;
the test list (demo office) is reported by `seek bench resolve` and guarded here.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mission.generate import PLACEMENT_TABLE
from mission.vocabulary import ResolverParams, accuracy, fit_params
from sim.camera import CameraParams, detector_vocabulary
from storage.files import load_site_named
from storage.vocabulary_store import (
    load_alias_groups,
    load_cases,
    load_resolver,
    object_file_aliases,
    resolver_for,
)


@pytest.fixture(scope="module")
def dev():  # noqa: ANN201 - the development vocabulary: generated buildings' labels
    labels = sorted({p.label for rows in PLACEMENT_TABLE.values() for p in rows})
    return resolver_for(detector_vocabulary(labels, CameraParams()))


@pytest.fixture(scope="module")
def demo():  # noqa: ANN201
    site = load_site_named("demo")
    return resolver_for(detector_vocabulary((o.label for o in site.objects), CameraParams()))


def test_alias_table_names_its_source_and_has_the_issues_synonyms() -> None:
    groups = load_alias_groups()
    assert all(g.source for g in groups)
    aed = next(g for g in groups if "AED" in g.names)
    assert aed.names[0] == "defibrillator" and "automated external defibrillator" in aed.names
    assert "ISO 7010" in aed.source


def test_object_file_aliases_are_read_when_present(tmp_path: Path) -> None:
    (tmp_path / "a.jsonl").write_text(
        json.dumps({"object": "fire blanket", "aliases": ["blanket box"]}) + "\n\nnot json\n"
    )
    groups = object_file_aliases(tmp_path)
    assert [g.names for g in groups] == [("fire blanket", "blanket box")]
    assert object_file_aliases(tmp_path / "missing") == []


def test_lists_are_disjoint_and_well_formed() -> None:
    val, test = load_cases("validation"), load_cases("test")
    assert len(val) >= 90 and len(test) >= 50
    assert not {c.text.lower() for c in val} & {c.text.lower() for c in test}


def test_defaults_are_what_the_validation_list_chooses(dev) -> None:
    """The defaults were chosen by `fit_params` on the validation list; the vocabulary grows
    (the RSN data's aliases), so they must stay within one case of the best setting
    (`seek bench resolve --fit` says when to re-choose them)."""
    cases = load_cases("validation")
    chosen, best = fit_params(dev, cases)
    acc, _ = accuracy(dev, cases, ResolverParams())
    assert acc >= best - 1.0 / len(cases) - 1e-9, (chosen, best, acc)
    assert best >= 0.95


def test_test_list_accuracy(demo) -> None:
    acc, rows = accuracy(demo, load_cases("test"))
    assert acc >= 0.9, [(c.text, r.cls) for c, r in rows if not c.correct(r)]


@pytest.mark.parametrize(
    ("text", "label"),
    [
        ("AED", "defibrillator"),
        ("AED defibrillator", "defibrillator"),
        ("defib", "defibrillator"),
        ("fire extinguishers", "fire extinguisher"),
        ("First-Aid kit", "first aid kit"),
        ("smoke alarm", "smoke detector"),
        ("extinguisher", "fire extinguisher"),
        ("first-aid box", "first aid kit"),
    ],
)
def test_issue_phrases_resolve_to_the_demo_offices_labels(demo, text, label) -> None:
    r = demo.require(text)
    assert r.known and label in r.matches, r.to_dict()


def test_the_base_resolver_is_built_once() -> None:
    assert load_resolver() is load_resolver()


def test_demo_rooms_by_name_with_the_encoder() -> None:
    from mission.vocabulary import resolve_room
    from storage.vocabulary_store import load_embed

    rooms = [(r.id, r.label) for r in load_site_named("demo").rooms]
    embed = load_embed()
    assert resolve_room("WC", rooms, embed).method == "ambiguous"  # two restrooms
    for text, rid in [
        ("reception", "r-reception"),
        ("Robotics Lab", "r-lab"),
        ("kitchn", "r-kitchen"),
        ("server room", "r-server"),
        ("r-office-116", "r-office-116"),
    ]:
        assert resolve_room(text, rooms, embed).room == rid, text
    assert resolve_room("swimming pool", rooms, embed).room is None
