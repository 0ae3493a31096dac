"""Issue 14 on the demo office: say it your way, and stop when every room was searched.

Simulated pybullet missions with the real resolver (MiniLM + aliases) and the RSN prior:
synonyms, abbreviations, plurals and case of the site's objects are found; a target no
vocabulary knows runs and ends `exhausted` within the distance budget.
"""

from __future__ import annotations

import pytest

from sim.camera import CameraParams, detector_vocabulary
from sim.session import run_sim_mission

pytestmark = pytest.mark.slow

START = "r-lab"  # the start room: the far end of the office


@pytest.fixture(scope="module")
def demo():  # noqa: ANN201
    from storage.files import load_site_named

    return load_site_named("demo")


@pytest.fixture(scope="module")
def resolver(demo):  # noqa: ANN001, ANN201
    from storage.vocabulary_store import resolver_for

    return resolver_for(detector_vocabulary((o.label for o in demo.objects), CameraParams()))


@pytest.fixture(scope="module")
def rsn():  # noqa: ANN201
    from storage.rsn_store import load_rsn

    return load_rsn()


@pytest.mark.parametrize(
    ("text", "label"),
    [
        ("AED", "defibrillator"),
        ("AED defibrillator", "defibrillator"),
        ("defib", "defibrillator"),
        ("fire extinguishers", "fire extinguisher"),
        ("First-Aid kit", "first aid kit"),
        ("smoke alarm", "smoke detector"),
    ],
)
def test_synonyms_of_the_sites_objects_are_found(demo, resolver, rsn, text, label) -> None:
    res = resolver.require(text)
    assert res.known and label in res.matches, res.to_dict()
    tr = run_sim_mission(demo, text, rsn.prior_fn, start_room=START, resolution=res)
    r = tr.result
    assert r is not None and r.success, (r.reason if r else None, res.to_dict())
    assert r.target_resolved is not None and r.target_resolved["class"] == res.cls
    # the robot ends next to an object the site calls `label`
    near = [o for o in demo.objects if o.label == label]
    x, y = tr.poses[-1][1], tr.poses[-1][2]
    assert min(((o.position[0] - x) ** 2 + (o.position[1] - y) ** 2) ** 0.5 for o in near) <= 1.0


def test_a_target_nobody_knows_ends_exhausted_within_the_budget(demo, resolver, rsn) -> None:
    res = resolver.require("giraffe")
    assert not res.known
    tr = run_sim_mission(demo, "giraffe", rsn.prior_fn, start_room=START, resolution=res)
    r = tr.result
    assert r is not None and not r.success
    assert (r.status, r.outcome) == ("not_found", "exhausted"), r.reason
    assert r.max_distance_m is not None and r.path_length <= r.max_distance_m
    assert r.progress is not None
    assert len(r.progress["rooms_searched"]) == r.progress["rooms_total"] == len(demo.rooms)
    assert r.progress["mass_left"] == 0.0
    assert "searched all 21 rooms" in r.reason
