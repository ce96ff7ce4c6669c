"""The prediction service: REST (FastAPI) and gRPC on one transport-neutral data plane
(prediction_service.py). It imports the library's numpy layers (``sfmgnet.engine``,
``sfmgnet.goals``, ``sfmgnet.tracks``, ``sfmgnet.evaluate.metrics``), never torch: a test
follows every import (tests/test_layers.py)."""
