"""The REST routes, one router per area: sessions, stateless prediction, operations. Routes
only arrange data; the work is :class:`service.core.dataplane.DataPlane`'s."""
