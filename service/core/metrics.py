"""The service's Prometheus metrics, in a registry of its own (one per app)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from prometheus_client import (
    CONTENT_TYPE_LATEST,
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    generate_latest,
)
from prometheus_client.core import CounterMetricFamily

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


class _EnginePathCollector:
    """``sfmgnet_engine_calls_total`` by the path that served them (compiled, onnxruntime)."""

    def __init__(self, engine_of: Callable[[], Any]) -> None:
        self.engine_of = engine_of

    def collect(self) -> Iterator[CounterMetricFamily]:
        family = CounterMetricFamily("sfmgnet_engine_calls", "engine calls by the path that "
                                     "served them", labels=["path"])
        engine = self.engine_of()
        for path, count in (getattr(engine, "path_calls", None) or {}).items():
            family.add_metric([path], count)
        yield family


class ServiceMetrics:
    """Requests by route and status, their latency, engine time and batching, live
    sessions and evictions."""

    def __init__(self, store: SessionStore, engine_of: Callable[[], Any]) -> None:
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
        self.registry.register(_EnginePathCollector(engine_of))

    def engine_call_done(self, seconds: float, _scenes: int, n_requests: int) -> None:
        self.inference.observe(seconds)
        self.batched_requests.observe(n_requests)

    def exposition(self, live_sessions: int) -> bytes:
        """The text format of every metric, with the live session count just read."""
        self.sessions.set(live_sessions)
        return generate_latest(self.registry)
