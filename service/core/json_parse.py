"""Request bodies parsed from JSON in pieces, so that no single call holds the GIL for long.

Parsing builds Python objects and holds the GIL the whole time: orjson took 130-200 ms for a
4 MiB body of histories on this machine, and for that long the event loop's thread could not
answer even ``/healthz``. Here a large body is parsed in parts of at most ``PART_BYTES``
(about 2 ms each) with Python between them, where the loop's thread gets its turn:

1. a structural index of the body, vectorised with numpy (whose loops release the GIL): every
   bracket, comma and colon outside a string, with its nesting depth;
2. the value of the body taken apart along that index: a large array into groups of
   consecutive elements, a large object into its members, each group or member value parsed by
   orjson alone (a value larger than a part is taken apart the same way, recursively).

The result is what ``orjson.loads`` gives for the whole body. Every byte is parsed by orjson
in some part or is a separator of the index, so invalid JSON is refused just the same (the
error's offset is in the whole body). A part orjson refuses goes through the stdlib parser,
which takes NaN and Infinity literals (validation then names the field).
"""

from __future__ import annotations

import itertools
import json
from typing import Any

import numpy as np
import orjson

#: Bytes parsed in one call at most (where the body allows: a single string is one call).
PART_BYTES = 64 * 1024

_OPEN = np.frombuffer(b"[{", np.uint8)
_CLOSE = np.frombuffer(b"]}", np.uint8)
_STRUCTURAL = np.frombuffer(b"[]{},:", np.uint8)
_WHITESPACE = b" \t\r\n"


def loads(body: bytes) -> Any:
    """``body`` parsed as JSON, in parts (see the module docstring).

    Raises:
        json.JSONDecodeError: not JSON (or not UTF-8), at an offset in ``body``.
    """
    if len(body) <= PART_BYTES:
        return _part(body, 0, len(body))
    lo, hi = _strip(body, 0, len(body))
    return _Parser(body).value(lo, hi)


def _part(body: bytes, lo: int, hi: int, wrap: bytes = b"") -> Any:
    """``body[lo:hi]`` parsed by orjson (wrapped in ``wrap``'s brackets if given), through
    the stdlib parser where orjson refuses it."""
    text = wrap[:1] + body[lo:hi] + wrap[1:]
    try:
        return orjson.loads(text)
    except orjson.JSONDecodeError:
        try:
            return json.loads(text)
        except json.JSONDecodeError as error:
            raise json.JSONDecodeError(error.msg, "", lo + max(0, error.pos - len(wrap[:1]))
                                       ) from None
        except UnicodeDecodeError as error:
            raise json.JSONDecodeError(f"not UTF-8 ({error.reason})", "",
                                       lo + error.start) from None


def _strip(body: bytes, lo: int, hi: int) -> tuple[int, int]:
    while lo < hi and body[lo] in _WHITESPACE:
        lo += 1
    while hi > lo and body[hi - 1] in _WHITESPACE:
        hi -= 1
    return lo, hi


class _Parser:
    """The structural index of one body and the parsing of its values along it."""

    def __init__(self, body: bytes) -> None:
        self.body = body
        b = np.frombuffer(body, np.uint8)
        # A quote ends a string unless an odd run of backslashes comes before it.
        escaped = np.zeros(len(b) + 1, bool)
        slashes = np.flatnonzero(b == ord("\\"))
        if slashes.size:
            breaks = np.flatnonzero(np.diff(slashes) != 1)
            starts = np.r_[slashes[0], slashes[breaks + 1]]
            ends = np.r_[slashes[breaks], slashes[-1]]
            escaped[ends[(ends - starts) % 2 == 0] + 1] = True  # odd runs: length - 1 even
        quotes = np.flatnonzero((b == ord('"')) & ~escaped[:-1])
        marks = np.flatnonzero(np.isin(b, _STRUCTURAL))
        marks = marks[np.searchsorted(quotes, marks) % 2 == 0]  # outside every string
        chars = b[marks]
        step = np.isin(chars, _OPEN).astype(np.int64) - np.isin(chars, _CLOSE)
        #: Position and depth (after it) of every structural character.
        self.positions, self.depths, self.chars = marks, np.cumsum(step), chars

    def _at(self, position: int) -> int:
        """The index of the structural character at ``position``."""
        return int(np.searchsorted(self.positions, position))

    def value(self, lo: int, hi: int) -> Any:
        """The value at ``body[lo:hi]`` (whitespace stripped)."""
        body = self.body
        if hi - lo <= PART_BYTES or body[lo] not in b"[{":
            return _part(body, lo, hi)
        first, last = self._at(lo), self._at(hi - 1)
        depth = int(self.depths[first])
        inside = slice(first + 1, last)
        closer = b"]" if body[lo] == ord("[") else b"}"
        if (last >= len(self.positions) or self.positions[last] != hi - 1
                or body[hi - 1:hi] != closer or (self.depths[inside] < depth).any()):
            return _part(body, lo, hi)  # not one container: orjson says what is wrong
        commas = self.positions[inside][(self.depths[inside] == depth)
                                        & (self.chars[inside] == ord(","))]
        bounds = [lo + 1, *(int(c) + 1 for c in commas), hi]
        if body[lo] == ord("["):
            return self._array(bounds)
        return self._object(bounds, depth)

    def _array(self, bounds: list[int]) -> list[Any]:
        """The elements between ``bounds`` (each a comma, or the brackets, plus one), parsed
        in groups of consecutive elements up to ``PART_BYTES``."""
        out: list[Any] = []
        start = 0
        while start < len(bounds) - 1:  # element k is body[bounds[k]:bounds[k + 1] - 1]
            stop = start + 1
            while stop < len(bounds) - 1 and bounds[stop + 1] - bounds[start] <= PART_BYTES:
                stop += 1
            lo, hi = bounds[start], bounds[stop] - 1
            if stop == start + 1 and hi - lo > PART_BYTES:
                out.append(self.value(*_strip(self.body, lo, hi)))
            else:
                out.extend(_part(self.body, lo, hi, b"[]"))
            start = stop
        return out

    def _object(self, bounds: list[int], depth: int) -> dict[str, Any]:
        out: dict[str, Any] = {}
        whole = (bounds[0] - 1, bounds[-1])
        for lo, end in itertools.pairwise(bounds):
            hi = end - 1  # member k is body[bounds[k]:bounds[k + 1] - 1]
            first, last = self._at(lo), self._at(hi)
            colons = self.positions[first:last][(self.depths[first:last] == depth)
                                                & (self.chars[first:last] == ord(":"))]
            if colons.size != 1:
                return _part(self.body, *whole)  # orjson names the error
            key = _part(self.body, lo, int(colons[0]))
            if not isinstance(key, str):
                return _part(self.body, *whole)
            out[key] = self.value(*_strip(self.body, int(colons[0]) + 1, hi))
        return out
