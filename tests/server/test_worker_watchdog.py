"""A `seek worker` whose interpreter stops (a C call holding the GIL) ends itself."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = str(Path(__file__).resolve().parents[2])


def test_a_worker_holding_the_gil_exits_with_every_threads_traceback() -> None:
    """The stall watchdog's timer runs in faulthandler's C thread: a regular expression
    that backtracks for ages (sre holds the GIL) stops every Python thread, the re-arming
    one too, and the process exits 1 within the stall time instead of running on with its
    database locks. Without the watchdog the child runs until the timeout kills it."""
    code = (
        "import re, time\n"
        "from server.worker import StallWatchdog\n"
        "StallWatchdog(1.0)\n"
        "time.sleep(1.5)\n"  # idle but responsive: the watchdog keeps re-arming
        "print('alive', flush=True)\n"
        "re.match(r'(a|aa)+$', 'a' * 80 + 'b')\n"
        "print('never', flush=True)\n"
    )
    env = {**os.environ, "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
    t0 = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 1, (done.returncode, done.stderr[-2000:])
    assert done.stdout.strip() == "alive"
    assert "Timeout" in done.stderr and "<module>" in done.stderr
    assert time.monotonic() - t0 < 30
