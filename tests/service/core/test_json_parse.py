"""Bodies parsed in parts give exactly what one orjson call gives, refuse what it refuses, and
never hand orjson more than a part."""

from __future__ import annotations

import json
import random

import orjson
import pytest

from service.core import json_parse

TRICKY = ['a', '"', '\\', '\\\\', '[', ']', '{', '}', ',', ':', 'é', '\n', ' ', '\\"', '日']


def document(rng: random.Random, depth: int = 0):
    """A random JSON value: nested arrays and objects, strings full of JSON's own signs."""
    r = rng.random()
    if depth > 4 or r < 0.3:
        return rng.choice([1, -2.5, 1e10, True, False, None, 0.1,
                           "".join(rng.choices(TRICKY, k=rng.randint(0, 6)))])
    if r < 0.65:
        return [document(rng, depth + 1) for _ in range(rng.randint(0, 6))]
    return {"".join(rng.choices(TRICKY, k=rng.randint(0, 4))): document(rng, depth + 1)
            for _ in range(rng.randint(0, 6))}


@pytest.fixture
def small_parts(monkeypatch):
    """Parts of 16 bytes: every container of the tests is taken apart."""
    monkeypatch.setattr(json_parse, "PART_BYTES", 16)
    seen: list[int] = []
    original = json_parse._part

    def part(body, lo, hi, wrap=b""):
        seen.append(hi - lo)
        return original(body, lo, hi, wrap)

    monkeypatch.setattr(json_parse, "_part", part)
    return seen


def test_parts_give_what_one_call_gives(small_parts):
    rng = random.Random(0)
    for _ in range(2000):
        value = document(rng)
        for text in (json.dumps(value).encode(), json.dumps(value, indent=2).encode(),
                     orjson.dumps(value)):
            assert json_parse.loads(text) == orjson.loads(text), text
    assert max(small_parts) > 16  # strings and numbers are one call, whatever their length


def test_a_large_body_is_parsed_in_parts_no_larger_than_a_part(monkeypatch):
    seen: list[int] = []
    original = json_parse._part
    monkeypatch.setattr(json_parse, "_part", lambda body, lo, hi, wrap=b"": (
        seen.append(hi - lo), original(body, lo, hi, wrap))[1])
    body = orjson.dumps({"agents": [{"id": str(i), "history": [[0.1 * k, 1.0, 2.0]
                                                                for k in range(50)]}
                                    for i in range(2000)], "timestamp": 4.0})
    assert len(body) > 25 * json_parse.PART_BYTES
    assert json_parse.loads(body) == orjson.loads(body)
    assert max(seen) <= json_parse.PART_BYTES and len(seen) > 25


@pytest.mark.parametrize("text", [b'[1,2}', b'{"a":1,}', b'[1,,2]', b'[1 2]', b'{"a" 1}',
                                  b'{"a":1 "b":2}', b'[1,2]]', b'[[1,2]', b'{1:2}',
                                  b'[1,2,]', b'{"a":1}{', b'["abc]', b'[1, \xff]'])
def test_what_is_not_json_is_refused(small_parts, text):
    with pytest.raises(json.JSONDecodeError):
        json_parse.loads(text)


def test_nan_and_infinity_reach_validation(small_parts):
    text = b'{"agents": [{"position": [NaN, 1.0]}, {"position": [Infinity, -Infinity]}]}'
    assert str(json_parse.loads(text)) == str(json.loads(text))
