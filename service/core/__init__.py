"""The service's core, transport-neutral: REST (``service.api``) and gRPC (``service.grpc``)
both call :class:`service.core.dataplane.DataPlane`; nothing here imports either."""
