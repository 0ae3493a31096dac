"""Site limits: each cap refuses the site before any work, with a 422 naming limit and value."""

from __future__ import annotations

import math
import time
from typing import Any

import pytest

from server.site_limits import SiteLimitError, SiteLimits, check_site_limits
from tests.support import three_room_dict

LIMITS = SiteLimits(
    max_rooms=10, max_polygon_vertices=8, max_extent_m=100.0, max_location_nodes=500,
    max_objects=5,
)  # fmt: skip


def _square(i: int, side: float, x0: float = 0.0) -> dict[str, Any]:
    x = x0 + i * side
    return {
        "id": f"r{i}",
        "label": "office",
        "polygon": [[x, 0], [x + side, 0], [x + side, side], [x, side]],
    }


def _site(rooms: list[dict[str, Any]], objects: int = 0) -> dict[str, Any]:
    return {
        "schema": "seek.site/v1",
        "name": "limits",
        "rooms": rooms,
        "objects": [
            {"id": f"o{k}", "label": "mug", "room": "r0", "position": [0.5, 0.5, 0.5]}
            for k in range(objects)
        ],
    }


def test_the_demo_sized_site_passes() -> None:
    check_site_limits(three_room_dict(), LIMITS)
    check_site_limits(three_room_dict(), SiteLimits())


@pytest.mark.parametrize(
    ("doc", "limit", "value"),
    [
        (_site([_square(i, 2.0) for i in range(11)]), "max_rooms", 11),
        (_site([_square(0, 2.0)], objects=6), "max_objects", 6),
        (
            _site(
                [
                    {
                        "id": "r0",
                        "label": "x",
                        "polygon": [
                            [math.cos(a / 9 * 6.28), math.sin(a / 9 * 6.28)] for a in range(9)
                        ],
                    }
                ]
            ),  # noqa: E501
            "max_polygon_vertices",
            9,
        ),
        (_site([_square(0, 2.0), _square(0, 2.0, x0=1e300)]), "max_extent_m", 1e300),
        (_site([_square(0, 30.0)]), "max_location_nodes", 901),
    ],
)
def test_each_cap_names_limit_and_value(doc: dict[str, Any], limit: str, value: float) -> None:
    with pytest.raises(SiteLimitError) as err:
        check_site_limits(doc, LIMITS)
    assert err.value.limit == limit
    assert err.value.value == pytest.approx(value, rel=1e-6)
    assert limit in str(err.value)


def test_infinite_and_nan_coordinates_are_unbounded() -> None:
    doc = _site([_square(0, 2.0)])
    doc["rooms"][0]["polygon"][1] = [float("inf"), 0.0]
    with pytest.raises(SiteLimitError, match="max_extent_m"):
        check_site_limits(doc, LIMITS)
    doc["rooms"][0]["polygon"][1] = [float("nan"), 0.0]
    with pytest.raises(SiteLimitError, match="max_extent_m"):
        check_site_limits(doc, LIMITS)


def test_malformed_parts_are_left_to_the_parser() -> None:
    check_site_limits({"rooms": [None, {"polygon": [["a", 1]]}, {"center": "x"}]}, LIMITS)
    check_site_limits([], LIMITS)


def _corridor(name: str = "corridor") -> dict[str, Any]:
    """A 0.6 x 100 m corridor: its area estimates 61 location nodes, its sampled grid has
    101 (one centred row along its length), so only the exact count after the scene graph
    is built (`check_location_nodes`) can refuse it under a cap between the two."""
    room = {"id": "r0", "label": "corridor", "polygon": [[0, 0], [100, 0], [100, 0.6], [0, 0.6]]}
    return {**_site([room]), "name": name}


def test_location_nodes_are_counted_again_after_sampling() -> None:
    from mission.site import site_from_dict
    from server.sites import dsg_of

    limits = SiteLimits(max_location_nodes=80)
    check_site_limits(_corridor(), limits)  # the estimate (61) passes
    with pytest.raises(SiteLimitError) as err:
        dsg_of(site_from_dict(_corridor()), limits)
    assert (err.value.limit, err.value.value, err.value.maximum) == ("max_location_nodes", 101, 80)
    dsg_of(site_from_dict(_corridor()), SiteLimits(max_location_nodes=101))


def test_upload_refusals_are_422_naming_the_limit_and_fast(db_url: str, live: Any) -> None:
    """Every cap over real HTTP, on both databases: a 422 whose one item names the limit,
    the exact offending value and the cap, and nothing stored (no site, no revision)."""
    srv = live(db_url=db_url, site_max_rooms=20, site_max_objects=5, site_max_location_nodes=80)
    cases = [  # (limit, document, value, cap)
        ("max_rooms", _site([_square(i, 1.0) for i in range(21)]), 21, 20),
        ("max_objects", _site([_square(0, 2.0)], objects=6), 6, 5),
        (
            "max_polygon_vertices",
            _site([{"id": "r0", "label": "hall", "polygon": [[k, k * k] for k in range(100_000)]}]),
            100_000,
            500,
        ),
        ("max_extent_m", _site([_square(0, 2.0), _square(1, 1e300)]), 1e300, 1000.0),
        ("max_location_nodes", _site([_square(0, 400.0)]), 160_001, 80),  # the estimate
        ("max_location_nodes", _corridor(), 101, 80),  # counted after sampling
    ]
    store = srv.app.state.seek.store
    with srv.client("admin") as c:
        for limit, doc, value, cap in cases:
            t0 = time.perf_counter()
            r = c.post("/api/sites", json=doc)
            took = time.perf_counter() - t0
            assert r.status_code == 422, (limit, r.text)
            (item,) = r.json()["detail"]
            assert (item["limit"], item["value"], item["max"]) == (limit, value, cap), item
            assert limit in item["msg"]
            assert took < 10, f"{limit}: refused after {took:.1f} s"
        assert c.get("/api/sites").json() == []
        assert store.list_sites() == []
        # A new revision over a cap is refused too, and the site keeps its revision.
        ok = c.post("/api/sites", json={**_site([_square(0, 2.0)]), "name": "corridor"})
        assert ok.status_code == 201, ok.text
        site_id = ok.json()["id"]
        r = c.post("/api/sites", json=_corridor("corridor"))
        assert r.status_code == 422, r.text
        (item,) = r.json()["detail"]
        assert (item["limit"], item["value"], item["max"]) == ("max_location_nodes", 101, 80)
        assert [s["revision"] for s in c.get("/api/sites").json()] == [1]
        assert len(store.list_revisions(site_id)) == 1
