"""The service's Prometheus metrics, in a registry of its own (one per app)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from prometheus_client import (
    CONTENT_TYPE_LATEST,
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    generate_latest,
)
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily

from service.core.sessions import SessionStore

__all__ = ["CONTENT_TYPE_LATEST", "ServiceMetrics"]


class _EvictionCollector:
    """``sfmgnet_sessions_evicted_total`` by reason, read from the store when scraped."""

    def __init__(self, store: SessionStore) -> None:
        self.store = store

    def collect(self) -> Iterator[CounterMetricFamily]:
        family = CounterMetricFamily("sfmgnet_sessions_evicted", "sessions dropped",
                                     labels=["reason"])
        for reason, count in self.store.evicted.items():
            family.add_metric([reason], count)
        yield family


class _PlaneCollector:
    """What the data plane counts, read when scraped: ``sfmgnet_engine_calls_total`` by the
    path that served them (compiled, onnxruntime), ``sfmgnet_engine_dropped_scenes_total``
    (of requests cancelled before their engine calls ran) and ``sfmgnet_event_streams``."""

    def __init__(self, plane: Any) -> None:
        self.plane = plane

    def collect(self) -> Iterator[CounterMetricFamily | GaugeMetricFamily]:
        family = CounterMetricFamily("sfmgnet_engine_calls", "engine calls by the path that "
                                     "served them", labels=["path"])
        for path, count in (getattr(self.plane.loaded, "path_calls", None) or {}).items():
            family.add_metric([path], count)
        yield family
        yield CounterMetricFamily("sfmgnet_engine_dropped_scenes", "engine scenes of "
                                  "cancelled requests never run",
                                  value=self.plane.dropped_scenes)
        yield GaugeMetricFamily("sfmgnet_event_streams", "viewer event streams open",
                                value=self.plane.events.open_streams)


class ServiceMetrics:
    """Requests by route and status, their latency, engine time and batching, dropped engine
    work, live sessions and evictions, open event streams (``plane``: the data plane)."""

    def __init__(self, store: SessionStore, plane: Any) -> None:
        self.registry = CollectorRegistry()
        self.requests = Counter("sfmgnet_requests", "HTTP requests",
                                ["route", "method", "status"], registry=self.registry)
        self.latency = Histogram("sfmgnet_request_seconds", "request latency", ["route"],
                                 registry=self.registry,
                                 buckets=(0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5))
        self.inference = Histogram("sfmgnet_inference_seconds", "engine time per call",
                                   registry=self.registry,
                                   buckets=(0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 1, 5))
        self.batched_requests = Histogram("sfmgnet_engine_call_requests",
                                          "requests whose scenes shared one engine call",
                                          registry=self.registry,
                                          buckets=(1, 2, 4, 8, 16, 32, 64, 128))
        self.sessions = Gauge("sfmgnet_sessions", "live sessions (-1: the store did not "
                              "answer)", registry=self.registry)
        self.registry.register(_EvictionCollector(store))
        self.registry.register(_PlaneCollector(plane))

    def engine_call_done(self, seconds: float, _scenes: int, n_requests: int) -> None:
        self.inference.observe(seconds)
        self.batched_requests.observe(n_requests)

    def exposition(self, live_sessions: int) -> bytes:
        """The text format of every metric, with the live session count just read."""
        self.sessions.set(live_sessions)
        return generate_latest(self.registry)
