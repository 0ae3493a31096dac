"""Tokens aggregate: API bearer tokens (only a SHA-256 of each token is stored).

create_token(name, role) -> tuple[str, ApiTokenPublic]  (the plaintext is returned once)
verify_token(plaintext) -> ApiTokenPublic | None  (None: unknown or revoked)
list_tokens();  revoke_token(token_id);  touch_token(token_id)  (last use)
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import secrets

from sqlmodel import Session, col, select

from storage.database import Database, NotFoundError
from storage.models import (
    ROLES,
    ApiToken,
    ApiTokenPublic,
    utcnow,
)

log = logging.getLogger(__name__)


TOKEN_PREFIX = "seek_"


def hash_token(plaintext: str) -> str:
    return hashlib.sha256(plaintext.encode("utf-8")).hexdigest()


class TokenRepo(Database):
    """API tokens."""

    # -- tokens --------------------------------------------------------------------
    def create_token(self, name: str, role: str) -> tuple[str, ApiTokenPublic]:
        """A new bearer token; returns `(plaintext, public record)`. Only the hash is kept."""
        if role not in ROLES:
            raise ValueError(f"role must be one of {'|'.join(ROLES)}, got {role!r}")
        plaintext = TOKEN_PREFIX + secrets.token_urlsafe(32)

        def tx(s: Session) -> ApiTokenPublic:
            tok = ApiToken(
                name=name, role=role, token_hash=hash_token(plaintext), prefix=plaintext[:12]
            )
            s.add(tok)
            s.flush()
            return ApiTokenPublic.model_validate(tok)

        return plaintext, self._write(tx)

    def verify_token(self, plaintext: str) -> ApiTokenPublic | None:
        """The token's record when `plaintext` is a live token, else None."""
        if not plaintext or len(plaintext) > 512:
            return None
        digest = hash_token(plaintext)
        with self._read() as s:
            tok = s.exec(select(ApiToken).where(ApiToken.token_hash == digest)).first()
            if tok is None or tok.revoked_at is not None:
                return None
            if not hmac.compare_digest(tok.token_hash, digest):
                return None
            return ApiTokenPublic.model_validate(tok)

    def touch_token(self, token_id: int) -> None:
        """Record a use of the token (best effort; callers may skip it on hot paths)."""

        def tx(s: Session) -> None:
            tok = s.get(ApiToken, token_id)
            if tok is not None:
                tok.last_used_at = utcnow()
                s.add(tok)

        self._write(tx)

    def list_tokens(self) -> list[ApiTokenPublic]:
        with self._read() as s:
            rows = s.exec(select(ApiToken).order_by(col(ApiToken.id)))
            return [ApiTokenPublic.model_validate(t) for t in rows]

    def revoke_token(self, token_id: int) -> ApiTokenPublic:
        def tx(s: Session) -> ApiTokenPublic:
            tok = s.get(ApiToken, token_id)
            if tok is None:
                raise NotFoundError(f"token {token_id} not found")
            if tok.revoked_at is None:
                tok.revoked_at = utcnow()
                s.add(tok)
                s.flush()
            return ApiTokenPublic.model_validate(tok)

        return self._write(tx)
