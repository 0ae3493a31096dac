"""Prometheus metrics of one server: missions by status, planning time, event queue depth,
request latency, and each mission worker's figures (from its heartbeat row).

Each app gets its own `CollectorRegistry` (no process globals), so several apps in one test
process do not clash. Mission counts are read from storage at scrape time, so they are right
across restarts and for missions started by another server on the same database.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from typing import Any

from prometheus_client import CollectorRegistry, Gauge, Histogram, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily
from prometheus_client.registry import Collector
from starlette.types import ASGIApp, Message, Receive, Scope, Send

CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"
MISSION_STATUSES = (
    "queued",
    "running",
    "succeeded",
    "not_found",
    "failed",
    "cancelled",
    "interrupted",
)


class _MissionStatusCollector(Collector):
    def __init__(self, count_by_status: Callable[[], dict[str, int]]) -> None:
        self._count = count_by_status

    def collect(self) -> Iterable[GaugeMetricFamily]:
        fam = GaugeMetricFamily(
            "seek_missions", "Missions in storage by status.", labels=["status"]
        )
        try:
            counts = self._count()
        except Exception:  # a scrape must not fail because the database is busy
            counts = {}
        for status in MISSION_STATUSES:
            fam.add_metric([status], float(counts.get(status, 0)))
        yield fam


class _PublishedCollector(Collector):
    def __init__(self, total: Callable[[], int]) -> None:
        self._total = total

    def collect(self) -> Iterable[CounterMetricFamily]:
        fam = CounterMetricFamily(
            "seek_events_published", "Events published by the missions of this process."
        )
        fam.add_metric([], float(self._total()))
        yield fam


class _WorkerCollector(Collector):
    """`seek_worker_*{worker=id}` from the `worker_status` rows (every worker of the
    database, whichever process runs it), read at scrape time."""

    def __init__(self, workers: Callable[[], list[Any]]) -> None:
        self._workers = workers

    def collect(self) -> Iterable[GaugeMetricFamily | CounterMetricFamily]:
        from datetime import UTC, datetime

        try:
            rows = self._workers()
        except Exception:  # a scrape must not fail because the database is busy
            rows = []
        labels = ["worker"]
        running = GaugeMetricFamily(
            "seek_worker_missions_running", "Missions the worker runs now.", labels=labels
        )
        slots = GaugeMetricFamily(
            "seek_worker_slots", "Missions the worker runs at once at most.", labels=labels
        )
        rate = GaugeMetricFamily(
            "seek_worker_steps_per_second",
            "Global steps the worker's missions wrote per second (last interval).",
            labels=labels,
        )
        steps = CounterMetricFamily(
            "seek_worker_steps", "Global steps the worker's missions wrote.", labels=labels
        )
        rtf = GaugeMetricFamily(
            "seek_worker_real_time_factor_mean",
            "Mean mission time / wall time of the worker's running missions (1 = real time).",
            labels=labels,
        )
        age = GaugeMetricFamily(
            "seek_worker_heartbeat_age_seconds",
            "Seconds since the worker's last report.",
            labels=labels,
        )
        now = datetime.now(UTC)
        for w in rows:
            key = [str(w.id)]
            running.add_metric(key, float(w.missions_running))
            slots.add_metric(key, float(w.slots))
            rate.add_metric(key, float(w.steps_per_s))
            steps.add_metric(key, float(w.steps_total))
            if w.real_time_factor_mean is not None:
                rtf.add_metric(key, float(w.real_time_factor_mean))
            age.add_metric(key, max(0.0, (now - w.heartbeat_at).total_seconds()))
        yield from (running, slots, rate, steps, rtf, age)


class ServerMetrics:
    """The metric objects of one app and the text exposition."""

    def __init__(
        self,
        count_by_status: Callable[[], dict[str, int]],
        queue_depth: Callable[[], int],
        running: Callable[[], int],
        published_total: Callable[[], int] = lambda: 0,
        workers: Callable[[], list[Any]] = lambda: [],
    ) -> None:
        """`workers()`: the `worker_status` rows to expose (`MissionRepo.list_workers`)."""
        self.registry = CollectorRegistry(auto_describe=True)
        self.registry.register(_MissionStatusCollector(count_by_status))
        self.registry.register(_WorkerCollector(workers))
        self.planning_seconds = Histogram(
            "seek_planning_seconds",
            "Time to compute one global plan (value iteration and policy).",
            buckets=(0.001, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0),
            registry=self.registry,
        )
        self.event_queue_depth = Gauge(
            "seek_event_queue_depth",
            "Events published but not yet delivered to subscribers or written to storage.",
            registry=self.registry,
        )
        self.event_queue_depth.set_function(queue_depth)
        self.missions_running = Gauge(
            "seek_missions_executing",
            "Missions executing in this server process now.",
            registry=self.registry,
        )
        self.missions_running.set_function(running)
        self.registry.register(_PublishedCollector(published_total))
        self.request_seconds = Histogram(
            "seek_http_request_duration_seconds",
            "HTTP request latency by method, route template and status code.",
            labelnames=["method", "route", "status"],
            buckets=(0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5),
            registry=self.registry,
        )

    def exposition(self) -> bytes:
        return generate_latest(self.registry)


class RequestLatencyMiddleware:
    """Pure ASGI middleware timing every HTTP request (not WebSockets, not streams' lifetime:
    the time to the response start is recorded)."""

    def __init__(self, app: ASGIApp, metrics: ServerMetrics) -> None:
        self.app = app
        self.metrics = metrics
        self._children: dict[tuple[str, str, int], Any] = {}

    def _observe(self, method: str, template: str, status: int, seconds: float) -> None:
        """The histogram child of (method, route, status) looked up once, then kept (the
        client's `labels()` checks and joins the labels on every call)."""
        key = (method, template, status)
        child = self._children.get(key)
        if child is None:
            child = self.metrics.request_seconds.labels(method, template, str(status))
            if len(self._children) < 4096:  # bounded: methods x route templates x statuses
                self._children[key] = child
        child.observe(seconds)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = {"code": 500}

        async def send_wrapper(message: Message) -> None:
            if message["type"] == "http.response.start":
                status["code"] = int(message["status"])
                route = scope.get("route")
                template = getattr(route, "path", None) or "unmatched"
                self._observe(
                    scope.get("method", "?"), template, status["code"], time.perf_counter() - start
                )
            await send(message)

        await self.app(scope, receive, send_wrapper)
