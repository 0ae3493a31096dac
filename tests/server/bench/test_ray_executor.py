"""`seek bench run --executor ray`: same rows as the process pool for the same seed."""

from __future__ import annotations

import pytest
import ray  # the dev extra includes `cluster`, so CI always runs this

from mission.generate import GeneratorParams, generate_site, table_prior
from server.bench.runner import BenchConfig, run_bench, sample_episodes


def _bench(executor: str) -> list[dict]:
    sites = {}
    eps = []
    for k in range(2):
        s = generate_site(GeneratorParams(kind="office", n_rooms=12, seed=k))
        sites[s.name] = (None, s)
        eps += [(s.name, e) for e in sample_episodes(s.name, s, 4, seed=3)]
    cfg = BenchConfig(
        methods=("seek", "room_coverage", "random"),
        perception="geometric",
        prior="table",
        seed=3,
        workers=2,
        chunk_size=2,
        executor=executor,  # type: ignore[arg-type]
    )
    res = run_bench(sites, eps, cfg, table_prior())
    return sorted(res.rows, key=lambda r: (r["id"], r["method"]))


@pytest.mark.slow
def test_ray_matches_process_pool() -> None:
    """A local Ray instance started for the run gives exactly the pool's numbers."""
    local = _bench("process")
    on_ray = _bench("ray")
    assert len(local) == len(on_ray) == 24
    for a, b in zip(local, on_ray, strict=True):
        a.pop("plan_ms"), b.pop("plan_ms")  # wall-clock planning time differs run to run
        assert a == b
    assert not ray.is_initialized()  # the run shut down the instance it started


def test_unreachable_cluster_is_a_clear_error() -> None:
    from server.bench.ray_executor import RayUnavailable, run_chunks_on_ray

    with pytest.raises(RayUnavailable, match="cannot start or reach Ray"):
        run_chunks_on_ray([1], lambda c: [c], address="ray://127.0.0.1:1")
