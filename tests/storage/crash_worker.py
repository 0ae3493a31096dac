"""A mission writer for the crash test: records global steps forever until it is killed.

Usage: python crash_worker.py DB_URL SITE_ID MISSION_ID ROOMS(comma separated) [FIRST_STEP [STEPS]]
With STEPS it stops after that many steps (the two-process writer test).
Each step writes one `searched` miss for every room, two events and an object sighting in
one `record_step` transaction, then prints `step N` (after the commit) on stdout.
"""

from __future__ import annotations

import sys

from storage.models import MissionEventCreate
from storage.repo import ObjectSighting, PosteriorEvidence, StepRecord, Store

P_PRIOR, P_VISIBLE, P_DETECT = 0.6, 0.3, 0.5


def main() -> None:
    url, _site_id, mission_id, rooms_arg = sys.argv[1:5]
    rooms = rooms_arg.split(",")
    store = Store.open(url, migrate=False)
    step = int(sys.argv[5]) if len(sys.argv) > 5 else 0
    stop = step + int(sys.argv[6]) if len(sys.argv) > 6 else None
    while stop is None or step < stop:
        record = StepRecord(
            step=step,
            action={"kind": "search", "room": rooms[step % len(rooms)]},
            room_id=rooms[step % len(rooms)],
            evidence=[
                PosteriorEvidence("coffee mug", r, "searched", P_PRIOR, P_VISIBLE, P_DETECT)
                for r in rooms
            ],
            objects=[ObjectSighting(f"chair-{step}", "chair", rooms[0], (1.0, 1.0, 0.0), 0.8)],
            events=[
                MissionEventCreate(type="controller", t=float(step), payload={"step": step}),
                MissionEventCreate(type="belief", t=float(step), payload={"step": step}),
            ],
        )
        store.record_step(mission_id, record)
        print(f"step {step}", flush=True)
        step += 1


if __name__ == "__main__":
    main()
