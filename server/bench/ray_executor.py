"""Episodes over a Ray cluster: `seek bench run --executor ray [--address ...]`.

The bench splits its episodes into `Chunk`s (a site's JSON, its episodes, the methods and a
prior table: plain picklable values) and `run_chunk` is a pure function of one chunk, so
the same chunks give the same rows wherever they run. Here each chunk becomes a Ray task;
results are gathered in chunk order, exactly as the local process pool does. Ray is the
optional extra `cluster` (`pip install -e '.[cluster]'`); without `--address` a local
Ray instance is started for the run and shut down after it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from typing import Any

log = logging.getLogger(__name__)


class RayUnavailable(RuntimeError):
    """Ray is not installed, or the cluster cannot be reached."""


def run_chunks_on_ray(
    chunks: Sequence[Any],
    run_chunk: Callable[[Any], list[Any]],
    address: str | None = None,
    num_cpus: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict[int, list[Any]]:
    """Run every chunk as a Ray task; returns {chunk index: its results}.

    `progress(k)` is called with the index of each finished chunk, in completion order.
    """
    try:
        import ray
    except ImportError as exc:  # the `cluster` extra is optional
        raise RayUnavailable(
            "the ray executor needs the 'cluster' extra: pip install -e '.[cluster]'"
        ) from exc
    started_here = not ray.is_initialized()
    if started_here:
        try:
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
        except Exception as exc:  # connection refused, bad address, ...
            raise RayUnavailable(
                f"cannot start or reach Ray at {address or 'local'}: {exc}"
            ) from exc
    try:
        task = ray.remote(run_chunk)
        refs = {task.remote(c): i for i, c in enumerate(chunks)}
        out: dict[int, list[Any]] = {}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                i = refs[ref]
                out[i] = ray.get(ref)
                if progress:
                    progress(i)
        return out
    finally:
        if started_here:
            ray.shutdown()
