"""Fixtures of the simulator tests: small worlds built from sites in code."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

from mission.site import Site, site_from_dict
from sim.world import SimWorld, WorldParams
from tests.support import two_room_dict


@pytest.fixture
def three_room_world(three_room_site: Site) -> Iterator[SimWorld]:
    world = SimWorld.from_site(three_room_site, WorldParams(robot_model="box"))
    yield world
    world.close()


@pytest.fixture
def two_rooms() -> Callable[..., dict[str, Any]]:
    """A factory of two-room site dicts (see `two_room_dict`)."""
    return two_room_dict


@pytest.fixture
def make_world() -> Iterator[Callable[..., SimWorld]]:
    """A factory of worlds from site dicts; every world made is closed after the test."""
    made: list[SimWorld] = []

    def make(d: dict[str, Any], **params: Any) -> SimWorld:
        world = SimWorld.from_site(site_from_dict(d), WorldParams(**params))
        made.append(world)
        return world

    yield make
    for w in made:
        w.close()
