"""`seek bench ifc`: how long an IFC building takes to import, and whether it comes out whole.

For each seed a generated `dev` office (`mission.generate`, `spaces` rooms on `storeys`
floors) is written as an IFC model (`server.bench.bim_model`: walls between spaces, doors
with space boundaries, stairs, objects, millimetres, a rotated building placement) to a
real file; the timed part is what `seek site import --from ifc` does: open the file
(`storage.bim.open_ifc_model`) and convert it (`mission.importers.ifc.site_from_ifc`).
Each import is checked: every space a room, the site valid and connected (the importer
validates it), every door and stair found.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class IfcBenchParams:
    spaces: int = 100
    storeys: int = 2
    seeds: int = 3
    unit: str = "millimetre"
    schema: str = "IFC4"
    boundaries: bool = True
    walls: bool = False
    space_body: str = "extrusion"


def run_ifc_bench(params: IfcBenchParams) -> dict[str, Any]:
    """Time the import of `seeds` written models; raises AssertionError if one comes out wrong."""
    from mission.generate import GeneratorParams, generate_site
    from mission.importers.ifc import site_from_ifc
    from server.bench.bim_model import BimWriteParams, write_bim_model
    from storage.bim import open_ifc_model

    rows = []
    with tempfile.TemporaryDirectory(prefix="seek-ifc-bench-") as tmp:
        for seed in range(params.seeds):
            truth = generate_site(
                GeneratorParams(
                    kind="office", n_rooms=params.spaces, floors=params.storeys, seed=seed
                )
            )
            path = Path(tmp) / f"office-{seed}.ifc"
            write_bim_model(
                truth,
                BimWriteParams(
                    schema=params.schema,  # type: ignore[arg-type]
                    unit=params.unit,  # type: ignore[arg-type]
                    boundaries=params.boundaries,
                    walls=params.walls,
                    space_body=params.space_body,  # type: ignore[arg-type]
                    rotation_deg=17.0,
                    offset=(250.0, -80.0, 0.0),
                ),
            ).write(str(path))
            t0 = time.perf_counter()
            model = open_ifc_model(path)
            t1 = time.perf_counter()
            res = site_from_ifc(model, truth.name)
            t2 = time.perf_counter()
            site = res.site
            assert len(site.rooms) == params.spaces, f"seed {seed}: {len(site.rooms)} rooms"
            assert len(site.connections) == len(truth.connections), f"seed {seed}: connections"
            assert not res.left_out, f"seed {seed}: spaces left out {res.left_out}"
            rows.append(
                {
                    "seed": seed,
                    "file_bytes": path.stat().st_size,
                    "spaces": res.spaces,
                    "storeys": res.storeys,
                    "doors": res.door_connections,
                    "openings": res.openings,
                    "stairs": res.vertical_connections,
                    "objects": res.objects,
                    "open_s": round(t1 - t0, 3),
                    "convert_s": round(t2 - t1, 3),
                    "total_s": round(t2 - t0, 3),
                }
            )
    totals = [r["total_s"] for r in rows]
    return {
        "params": params.__dict__,
        "runs": rows,
        "total_s_median": round(statistics.median(totals), 3),
        "total_s_max": round(max(totals), 3),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "cpus": os.cpu_count(),
    }
