"""`seek serve`'s worker processes: one that exits on its own is replaced."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from server.cli.serve import WorkerProcesses
from server.settings import Settings


def test_a_worker_that_exits_is_replaced_until_stop(tmp_path: Path) -> None:
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'x.db'}", data_dir=tmp_path, workers=2)
    procs = WorkerProcesses(settings).start(cmd=[sys.executable, "-c", "raise SystemExit(3)"])
    try:
        deadline = time.monotonic() + 30
        while procs.restarts < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert procs.restarts >= 2
        assert len(procs.procs) == 2
    finally:
        procs.stop()
    n = procs.restarts
    time.sleep(1.5)
    assert procs.restarts == n and procs.procs == []  # nothing started after stop
