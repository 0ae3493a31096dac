"""Bearer-token authentication with three ordered roles: viewer < operator < admin.

A token is a random string handed out once (`seek token create`); storage keeps only its
hash. `TokenVerifier` turns a presented token into a role, caching verified tokens for a few
seconds so a burst of requests does not hit the database for each one.
"""

from __future__ import annotations

import hmac
import secrets
import threading
import time
from collections.abc import Callable
from typing import Literal, get_args

Role = Literal["viewer", "operator", "admin"]
ROLES: tuple[Role, ...] = get_args(Role)
ROLE_RANK: dict[str, int] = {r: k for k, r in enumerate(ROLES)}
TOKEN_PREFIX = "seek_"


def new_token() -> str:
    """A fresh bearer token: a recognisable prefix and 256 bits of randomness."""
    return TOKEN_PREFIX + secrets.token_urlsafe(32)


def role_allows(have: str, need: Role) -> bool:
    """True when a token of role `have` may do what needs role `need`."""
    return ROLE_RANK.get(have, -1) >= ROLE_RANK[need]


def parse_bearer(header: str | None) -> str | None:
    """The token in an `Authorization: Bearer <token>` header, else None."""
    if not header:
        return None
    scheme, _, value = header.partition(" ")
    if scheme.lower() != "bearer":
        return None
    value = value.strip()
    return value or None


class TokenVerifier:
    """Maps a presented token to its role (or None), with a short positive cache.

    `lookup(token)` asks storage (which compares hashes); `static` holds tokens given in the
    settings (the admin token from the environment), compared in constant time.
    """

    def __init__(
        self,
        lookup: Callable[[str], str | None],
        static: dict[str, Role] | None = None,
        cache_seconds: float = 5.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._lookup = lookup
        self._static = dict(static or {})
        self._cache_seconds = cache_seconds
        self._clock = clock
        self._cache: dict[str, tuple[str, float]] = {}
        self._lock = threading.Lock()

    def role_of(self, token: str | None) -> str | None:
        if not token or len(token) > 512:
            return None
        for known, static_role in self._static.items():
            if hmac.compare_digest(known.encode(), token.encode()):
                return static_role
        now = self._clock()
        with self._lock:
            hit = self._cache.get(token)
            if hit is not None and hit[1] > now:
                return hit[0]
        role = self._lookup(token)
        if role is not None and self._cache_seconds > 0:
            with self._lock:
                if len(self._cache) > 10_000:
                    self._cache.clear()
                self._cache[token] = (role, now + self._cache_seconds)
        return role

    def cached_role(self, token: str | None) -> tuple[bool, str | None]:
        """`(known, role)` without asking storage: `known` False means `role_of` must look
        the token up (a database read), so async callers run it in a thread."""
        if not token or len(token) > 512:
            return True, None
        for known, static_role in self._static.items():
            if hmac.compare_digest(known.encode(), token.encode()):
                return True, static_role
        with self._lock:
            hit = self._cache.get(token)
        if hit is not None and hit[1] > self._clock():
            return True, hit[0]
        return False, None

    def forget(self) -> None:
        """Drop cached verifications (after a token is revoked)."""
        with self._lock:
            self._cache.clear()
