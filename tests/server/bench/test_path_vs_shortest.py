"""On every benchmark episode the robot's path is at least the shortest path (issue 14).

Both come from the same graph (`EpisodeWorld`'s location layer): the walk sums its edges,
the reference is the graph distance to the nearest instance. Checked on generated dev
buildings and on the demo office with one door drawn 20 m from its rooms (a site the
validator warns about), for every planner and both perception models.
"""

from __future__ import annotations

import copy
import json

import pytest

from mission.episode import EpisodeError, EpisodeWorld, planner_context, run_episode
from mission.generate import generate_sites, table_prior
from mission.perception import make_perception
from mission.planners import make_planner
from mission.site import check_site, site_from_dict
from server.bench.runner import sample_episodes
from storage.files import load_site_named

METHODS = ("seek", "seek_paper", "room_coverage", "random", "oracle")


def _far_door_demo():  # noqa: ANN202
    doc = json.loads(load_site_named("demo").to_json())
    doc = copy.deepcopy(doc)
    x, y = doc["connections"][0]["position"]
    doc["connections"][0]["position"] = [x + 20.0, y]
    site = site_from_dict(doc)
    assert any("m from room" in i.message for i in check_site(site) if i.level == "warning")
    return site


@pytest.mark.parametrize("perception", ["reveal-on-entry", "geometric"])
def test_path_is_never_shorter_than_the_shortest_path(perception: str) -> None:
    sites = [*generate_sites(3, seed=777, min_rooms=6, max_rooms=20), _far_door_demo()]
    prior = table_prior()
    percept = make_perception(perception)
    checked = 0
    for k, site in enumerate(sites):
        world = EpisodeWorld(site)
        for e in sample_episodes(f"s{k}", site, 6, seed=3):
            for m in METHODS:
                ctx = planner_context(world, e.start_room, e.target, 0, None, perception)
                try:
                    res = run_episode(
                        world, e.start_room, e.target, make_planner(m, ctx), prior, percept,
                        keep_trace=False,
                    )  # fmt: skip
                except EpisodeError:
                    continue
                checked += 1
                assert res.path_length >= res.shortest_path_length - 1e-6, (site.name, e, m, res)
                assert 0.0 <= res.spl <= 1.0
    assert checked >= 100
