"""The seeded building generator and its placement table."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mission.generate import (
    PLACEMENT_TABLE,
    TABLE_FLOOR_P,
    GeneratorParams,
    generate_site,
    generate_sites,
    room_type_of,
    table_prior,
)
from mission.scene_graph import SceneGraph
from mission.site import check_site


def test_same_seed_same_building() -> None:
    a = generate_site(GeneratorParams(kind="office", n_rooms=21, seed=4))
    b = generate_site(GeneratorParams(kind="office", n_rooms=21, seed=4))
    c = generate_site(GeneratorParams(kind="office", n_rooms=21, seed=5))
    assert a.to_json() == b.to_json()
    assert a.to_json() != c.to_json()


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["house", "office"]),
    n=st.integers(5, 60),
    floors=st.integers(1, 3),
    seed=st.integers(0, 10_000),
)
def test_generated_sites_are_valid_and_connected(kind: str, n: int, floors: int, seed: int) -> None:
    floors = max(1, min(floors, n // 5))
    site = generate_site(GeneratorParams(kind=kind, n_rooms=n, floors=floors, seed=seed))  # type: ignore[arg-type]
    assert len(site.rooms) == n
    assert len(site.floors) == floors
    assert check_site(site) == []  # no errors, and no object outside its room
    for r in site.rooms:
        assert r.polygon is not None
    g = SceneGraph.from_site(site)
    assert np.isfinite(g.room_costs().travel).all()
    # doors lie on both rooms' walls
    for c in site.connections:
        if c.position is not None:
            from shapely.geometry import Point

            for rid in c.rooms:
                assert site.room(rid).footprint().boundary.distance(Point(c.position)) < 1e-3
    if floors > 1:
        assert sum(c.kind == "stairs" for c in site.connections) == floors - 1


def test_office_has_required_rooms_and_table_objects() -> None:
    site = generate_site(GeneratorParams(kind="office", n_rooms=30, seed=1))
    types = Counter(room_type_of(r.label) for r in site.rooms)
    assert types["reception"] == 1 and types["kitchen"] >= 1 and types["restroom"] >= 2
    assert types["corridor"] >= 1
    assert None not in types
    for o in site.objects:
        rt = room_type_of(site.room(o.room).label)
        assert rt is not None
        assert o.label in {p.label for p in PLACEMENT_TABLE[rt]}


def test_house_rooms() -> None:
    site = generate_site(GeneratorParams(kind="house", n_rooms=8, seed=2))
    types = {room_type_of(r.label) for r in site.rooms}
    assert {"living room", "kitchen", "bathroom", "bedroom", "hallway"} <= types


def test_placement_frequencies_follow_table() -> None:
    """Over many kitchens the share holding a fire extinguisher approaches p_present."""
    held = total = 0
    for seed in range(40):
        site = generate_site(GeneratorParams(kind="office", n_rooms=12, seed=seed))
        for r in site.rooms:
            if room_type_of(r.label) == "kitchen":
                total += 1
                held += any(o.room == r.id and o.label == "fire extinguisher" for o in site.objects)
    p = next(x.p_present for x in PLACEMENT_TABLE["kitchen"] if x.label == "fire extinguisher")
    assert total >= 40
    assert abs(held / total - p) < 0.15


def test_room_type_of_labels() -> None:
    assert room_type_of("Office 2.14") == "office"
    assert room_type_of("Restroom (W)") == "restroom"
    assert room_type_of("Open Office 1.12") == "office"
    assert room_type_of("LivingRoom") == "living room"
    assert room_type_of("Corridor 1.01") == "corridor"
    assert room_type_of("Battery Charging Room") == "battery charging room"
    assert room_type_of("Zzz") is None


def test_table_prior() -> None:
    prior = table_prior()
    p, q = prior("fire extinguisher", "Battery Charging Room")
    assert p == pytest.approx(0.9) and 0 < q <= 1
    assert prior("fire extinguisher", "Office 1.01")[0] == TABLE_FLOOR_P
    assert prior("unicorn", "Kitchen")[0] == TABLE_FLOOR_P
    assert table_prior(p_visible=1.0)("coffee mug", "Kitchen") == (pytest.approx(0.9), 1.0)


def test_bad_params() -> None:
    with pytest.raises(ValueError, match="5..60"):
        GeneratorParams(n_rooms=4)
    with pytest.raises(ValueError, match="5..60"):
        GeneratorParams(n_rooms=61)
    with pytest.raises(ValueError, match="floors"):
        GeneratorParams(n_rooms=9, floors=2)


def test_generate_sites_mixed() -> None:
    sites = generate_sites(6, seed=3, min_rooms=5, max_rooms=25, max_floors=2)
    assert len({s.name for s in sites}) == 6
    assert {s.name.split("-")[0] for s in sites} == {"office", "house"}
    assert all(5 <= len(s.rooms) <= 25 for s in sites)
    again = generate_sites(6, seed=3, min_rooms=5, max_rooms=25, max_floors=2)
    assert [s.to_json() for s in sites] == [s.to_json() for s in again]


@pytest.mark.parametrize(("kind", "building"), [("house", "home"), ("office", "office")])
def test_generated_sites_say_their_building_type(kind: str, building: str) -> None:
    site = generate_site(GeneratorParams(kind=kind, n_rooms=8, seed=1))  # type: ignore[arg-type]
    assert site.building_type == building and site.building_kind() == building
