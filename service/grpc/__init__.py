"""gRPC: ``sfmgnet.v1`` (proto/), its generated code (gen/, committed; codegen.py), the
conversions to and from the REST shape and a thin servicer over the same core as REST."""
