"""Who is calling: API keys as bearer tokens, and the owner identity sessions are kept under.

With keys configured every /v1 call needs ``Authorization: Bearer <key>`` (REST) or the same
``authorization`` metadata (gRPC). A session belongs to the key that created it: the store
keeps it under :func:`owner_of` the key, a digest (never the key itself), so another key finds
no such session (404) on every route and transport. With no keys configured everyone is the
same owner, "".
"""

from __future__ import annotations

import hashlib
import hmac
from collections.abc import Sequence

from service.core.errors import UNAUTHORIZED, ServiceError

#: Hex digits of the key's SHA-256 kept as its owner identity (128 bits).
OWNER_DIGEST_HEX = 32


def owner_of(api_key: str) -> str:
    """The owner identity of ``api_key``: its SHA-256, hex, shortened."""
    return hashlib.sha256(api_key.encode()).hexdigest()[:OWNER_DIGEST_HEX]


class ApiKeys:
    """The configured keys (none: auth off)."""

    def __init__(self, keys: Sequence[str]) -> None:
        self._keys = tuple(k.encode() for k in keys)

    def owner(self, authorization: str | None) -> str:
        """The caller's owner identity from its ``Authorization`` value.

        Raises:
            ServiceError: UNAUTHORIZED when keys are configured and the header carries none of them.
        """
        if not self._keys:
            return ""
        scheme, _, token = (authorization or "").partition(" ")
        token_bytes = token.strip().encode()
        # Compare with every key, so the time taken does not tell which one nearly matched.
        matches = [hmac.compare_digest(token_bytes, key) for key in self._keys]
        if scheme.lower() != "bearer" or not any(matches):
            raise ServiceError(UNAUTHORIZED, UNAUTHORIZED.example)
        return owner_of(token.strip())
