"""The prediction service, in three parts that import one way:

- ``service.core``: transport-neutral: settings, the data plane both transports call, the
  engine scheduler, sessions and their stores, the error catalogue;
- ``service.api``: REST (FastAPI): the app, thin routers, problem+json;
- ``service.grpc``: gRPC: the proto, its generated code and a thin servicer.

``service.schemas`` holds the request and response bodies both transports validate. The service
imports the library's numpy layers (``sfmgnet.engine``, ``sfmgnet.goals``, ``sfmgnet.tracks``),
never torch: tests/test_layers.py follows every import, tests/test_cli.py imports the app and
the servicer in a fresh process.
"""
