"""Schemathesis against the running server: generated requests for every operation (bounded
examples), none may get a 5xx, and every refusal is problem+json."""

from __future__ import annotations

import schemathesis
from hypothesis import HealthCheck, given, settings

EXAMPLES_PER_OPERATION = int(__import__("os").environ.get("SFMGNET_FUZZ_EXAMPLES", "25"))


def test_no_request_gets_a_server_error(server):
    schema = schemathesis.openapi.from_url(f"{server}/openapi.json")
    checked = []
    for result in schema.get_all_operations():
        operation = result.ok()

        @given(case=operation.as_strategy())
        @settings(max_examples=EXAMPLES_PER_OPERATION, deadline=None, database=None,
                  suppress_health_check=list(HealthCheck))
        def check(case) -> None:
            response = case.call(timeout=30)
            assert response.status_code < 500, (case.method, case.formatted_path,
                                                 case.body, response.text[:500])
            if response.status_code >= 400:
                media = response.headers["content-type"]
                media = media[0] if isinstance(media, list) else media
                assert media.startswith("application/problem+json"), response.headers

        check()
        checked.append(f"{operation.method.upper()} {operation.path}")
    assert "POST /v1/sessions/{session_id}/snapshots" in checked and len(checked) >= 9
