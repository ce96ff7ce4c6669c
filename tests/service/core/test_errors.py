"""The error catalogue: every kind once, with a status both transports can answer, and each
transport's answer read from it."""

from __future__ import annotations

import json

import grpc
import pytest

from service.api.problems import PROBLEM_MEDIA_TYPE, problem_response
from service.core.errors import (
    KINDS,
    PROBLEM_TYPE_BASE,
    ServiceError,
    validation_error,
)
from service.grpc.server import grpc_code


def test_every_kind_has_one_slug_a_client_error_or_server_status_and_a_grpc_code():
    slugs = [kind.slug for kind in KINDS.values()]
    assert len(set(slugs)) == len(slugs) == len(KINDS)
    for kind in KINDS.values():
        assert 400 <= kind.http_status < 600, kind
        assert kind.grpc_code in grpc.StatusCode.__members__, kind
        assert kind.example and kind.meaning and kind.title, kind


@pytest.mark.parametrize("slug", sorted(KINDS))
def test_both_transports_answer_a_kind_as_the_catalogue_says(slug):
    kind = KINDS[slug]
    error = ServiceError(kind, kind.example)
    response = problem_response(error, "/v1/x")
    body = json.loads(response.body)
    assert response.status_code == kind.http_status
    assert response.media_type == PROBLEM_MEDIA_TYPE
    assert body["type"] == PROBLEM_TYPE_BASE + slug and body["title"] == kind.title
    assert body["detail"] == kind.example
    assert ("retry-after" in response.headers) == (kind.retry_after_s is not None)
    assert grpc_code(error) == grpc.StatusCode[kind.grpc_code]


def test_validation_errors_name_each_field_and_a_rules_own_field():
    error = validation_error([
        {"loc": ("body", "agents", 0, "position"), "msg": "Input should be finite"},
        {"loc": ("body", "scenes", 1), "msg": "Value error, 3 positions",
         "ctx": {"field": "plans[0].trajectory"}},
        {"loc": ("body",), "msg": "unknown agent id 'x'", "ctx": {"field": "groups[2]"}},
        {"loc": ("path", "session_id"), "msg": "String should match pattern"},
        {"loc": ("body", 7), "msg": "JSON decode error", "type": "json_invalid"},
    ])
    assert [(e.field, e.reason) for e in error.errors] == [
        ("agents[0].position", "Input should be finite"),
        ("scenes[1].plans[0].trajectory", "3 positions"),
        ("groups[2]", "unknown agent id 'x'"),
        ("session_id", "String should match pattern"),
        ("body", "not valid JSON (json decode error)"),
    ]
    assert error.kind is KINDS["invalid-request"]
