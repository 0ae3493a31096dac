"""A world build polls the mission's stop flag (issue 16): `SimWorld.from_site` checks it
while cutting the walls and every `STOP_CHECK_WALLS` bodies, and a stop closes the half-built
world's pybullet client and raises `PlanningStopped`. A generated office (dev building of the
generator, seed 0) of 60 rooms; the timing on the largest site is `seek bench cancel`'s."""

from __future__ import annotations

from typing import Any

import pytest

from mission.generate import GeneratorParams, generate_site
from mission.scene_graph import PlanningStopped
from mission.site import Site
from sim.world import STOP_CHECK_WALLS, SimWorld, WorldParams
from tests.support import StopAt


@pytest.fixture(scope="module")
def office() -> Site:
    return generate_site(GeneratorParams(kind="office", n_rooms=60, floors=2, seed=0))


def test_a_world_build_polls_the_stop_flag(office: Site) -> None:
    stop = StopAt()
    world = SimWorld.from_site(office, WorldParams(robot_model="box"), should_stop=stop)
    try:
        bodies = len(world.walls) + len(world.object_bodies)
        assert bodies > 4 * STOP_CHECK_WALLS
        assert stop.calls >= bodies / STOP_CHECK_WALLS
        plain = SimWorld.from_site(office, WorldParams(robot_model="box"))
        try:
            assert plain.walls == world.walls
            assert len(plain.wall_bodies) == len(world.wall_bodies)
        finally:
            plain.close()
    finally:
        world.close()


def test_a_stop_during_the_build_closes_the_client(
    office: Site, monkeypatch: pytest.MonkeyPatch
) -> None:
    closed: list[Any] = []
    close = SimWorld.close

    def spy(self: SimWorld) -> None:
        closed.append(self)
        close(self)

    monkeypatch.setattr(SimWorld, "close", spy)
    count = StopAt()
    SimWorld.from_site(office, WorldParams(robot_model="box"), should_stop=count).close()
    closed.clear()
    for at in (1, count.calls // 2, count.calls):  # cutting walls, building, placing objects
        with pytest.raises(PlanningStopped):
            SimWorld.from_site(office, WorldParams(robot_model="box"), should_stop=StopAt(at))
    assert len(closed) == 2  # the first stop came before the client was made
    assert all(w._closed and w.client._client == -1 for w in closed)
