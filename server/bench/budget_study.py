"""Distance budget study: how far SEEK walks to search every room for an absent object.

On generated `dev` buildings (`mission.generate.generate_sites`, seeds never used for
evaluation), a target no building holds is searched from a few start rooms with no
distance budget; the distance at which the mission ends `exhausted`, divided by the
building's coverage tour from the start (`mission.progress.coverage_tour_length`), is the
ratio the default budget factor (`MissionParams.budget_factor`) must cover.

    python -m server.bench.budget_study --sites 6 --out out/budget.json
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import logging
from pathlib import Path
from typing import Any

DEV_SEED = 4242
ABSENT = ("unicorn", "submarine", "tractor tyre")


def run(
    n_sites: int,
    starts: int,
    targets: tuple[str, ...],
    cover: bool = True,
    max_steps: int = 1000,
) -> list[dict[str, Any]]:
    """One unbudgeted mission per site x start x target; `cover` False turns the executor's
    collapsed-belief cover off (`MissionParams.cover_below_p`)."""
    from mission.executor import MissionParams
    from mission.generate import generate_sites
    from mission.progress import coverage_tour_length
    from mission.scene_graph import SceneGraph
    from sim.session import SimSettings, run_sim_mission
    from storage.rsn_store import load_rsn

    rsn = load_rsn()
    rows = []
    settings = SimSettings(
        mission=dataclasses.replace(
            MissionParams(),
            max_distance_m=1e9,
            max_steps=max_steps,
            **({} if cover else {"cover_below_p": None}),
        )
    )
    for k, site in enumerate(generate_sites(n_sites, seed=DEV_SEED, min_rooms=8, max_rooms=30)):
        graph = SceneGraph.from_site(site)
        rooms = graph.room_ids()
        for j in range(starts):
            start = rooms[(j * 7919) % len(rooms)]
            tour = coverage_tour_length(graph.room_costs(), start)
            for target in targets:
                tr = run_sim_mission(
                    site, target, rsn.prior_fn, start_room=start, settings=settings, graph=graph
                )
                r = tr.result
                assert r is not None
                rows.append(
                    {
                        "site": k,
                        "rooms": len(rooms),
                        "start": start,
                        "target": target,
                        "status": r.status,
                        "reason": r.reason,
                        "distance": r.path_length,
                        "tour": tour,
                        "ratio": r.path_length / tour if tour > 0 else None,
                        "most_searches_of_one_room": max(
                            collections.Counter(
                                a["room"] for a in tr.actions if a.get("kind") == "search"
                            ).values(),
                            default=0,
                        ),
                    }
                )
                logging.info("%s", rows[-1])
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sites", type=int, default=6)
    ap.add_argument("--starts", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("budget-study.json"))
    ap.add_argument("--no-cover", action="store_true", help="cover_below_p=None")
    ap.add_argument("--max-steps", type=int, default=1000)
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rows = run(a.sites, a.starts, ABSENT, cover=not a.no_cover, max_steps=a.max_steps)
    ratios = sorted(r["ratio"] for r in rows if r["ratio"] is not None)
    summary = {
        "missions": len(rows),
        "exhausted": sum(r["status"] == "not_found" for r in rows),
        "ratio_max": ratios[-1] if ratios else None,
        "ratio_median": ratios[len(ratios) // 2] if ratios else None,
        "most_searches_of_one_room": max((r["most_searches_of_one_room"] for r in rows), default=0),
        "rows": rows,
    }
    a.out.write_text(json.dumps(summary, indent=1))
    logging.info("%s", {k: v for k, v in summary.items() if k != "rows"})


if __name__ == "__main__":
    main()
