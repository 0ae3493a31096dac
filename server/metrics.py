"""Prometheus metrics of one server: missions by status, planning time, event queue depth,
request latency.

Each app gets its own `CollectorRegistry` (no process globals), so several apps in one test
process do not clash. Mission counts are read from storage at scrape time, so they are right
across restarts and for missions started by another server on the same database.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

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


class ServerMetrics:
    """The metric objects of one app and the text exposition."""

    def __init__(
        self,
        count_by_status: Callable[[], dict[str, int]],
        queue_depth: Callable[[], int],
        running: Callable[[], int],
        published_total: Callable[[], int] = lambda: 0,
    ) -> None:
        self.registry = CollectorRegistry(auto_describe=True)
        self.registry.register(_MissionStatusCollector(count_by_status))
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
                self.metrics.request_seconds.labels(
                    scope.get("method", "?"), template, str(status["code"])
                ).observe(time.perf_counter() - start)
            await send(message)

        await self.app(scope, receive, send_wrapper)
