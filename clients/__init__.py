"""Clients of the service: HTTP (sync and async), gRPC (on the service's own converters),
the recording replay and the load generator. No torch."""
