"""OpenAI-compatible chat-completions client (httpx) for the LLM baselines and `seek rsn distill`.

Configured by `SEEK_LLM_URL` (base URL such as `http://host:8000/v1`, or the full
`.../chat/completions` URL), `SEEK_LLM_MODEL` and optionally `SEEK_LLM_API_KEY`, or the same
fields of a settings object (`llm_url`, `llm_model`, `llm_api_key`). `llm_config()` returns
None when no endpoint is configured, so callers can list the LLM methods as unavailable.
A `ChatClient` is a plain callable `messages -> reply text`, the shape the pure planners
take.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import httpx

log = logging.getLogger(__name__)


class LlmError(RuntimeError):
    """The endpoint failed or answered something that is not a chat completion."""


@dataclass(frozen=True)
class LlmConfig:
    url: str
    model: str
    api_key: str | None = None
    timeout_s: float = 120.0
    retries: int = 2
    temperature: float = 0.0
    backoff_s: float = 0.5

    @property
    def endpoint(self) -> str:
        u = self.url.rstrip("/")
        return u if u.endswith("/chat/completions") else u + "/chat/completions"


def llm_config(settings: Any = None, env: Mapping[str, str] | None = None) -> LlmConfig | None:
    """The endpoint from settings (if it has the fields) or the environment; None if unset."""
    env = os.environ if env is None else env

    def pick(field: str, var: str) -> str | None:
        v = getattr(settings, field, None) if settings is not None else None
        if v is not None and hasattr(v, "get_secret_value"):
            v = v.get_secret_value()
        return (str(v) if v else None) or (env.get(var) or None)

    url = pick("llm_url", "SEEK_LLM_URL")
    if not url:
        return None
    model = pick("llm_model", "SEEK_LLM_MODEL")
    if not model:
        raise LlmError("SEEK_LLM_URL is set but SEEK_LLM_MODEL is not: name the model to use")
    if not url.startswith(("http://", "https://")):
        raise LlmError(f"SEEK_LLM_URL must be an http(s) URL, got {url!r}")
    return LlmConfig(url=url, model=model, api_key=pick("llm_api_key", "SEEK_LLM_API_KEY"))


class ChatClient:
    """`ChatClient(config)(messages) -> str`: one chat completion, retried on transient errors."""

    def __init__(self, config: LlmConfig, client: httpx.Client | None = None) -> None:
        self.config = config
        headers = {"Content-Type": "application/json"}
        if config.api_key:
            headers["Authorization"] = f"Bearer {config.api_key}"
        self._client = client or httpx.Client(timeout=config.timeout_s, headers=headers)
        self._headers = headers
        self.calls = 0

    def close(self) -> None:
        self._client.close()

    def __enter__(self) -> ChatClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __call__(self, messages: list[dict[str, str]]) -> str:
        return self.complete(messages)

    def complete(self, messages: list[dict[str, str]], max_tokens: int | None = None) -> str:
        body: dict[str, Any] = {
            "model": self.config.model,
            "messages": messages,
            "temperature": self.config.temperature,
        }
        if max_tokens is not None:
            body["max_tokens"] = max_tokens
        last: Exception | None = None
        for attempt in range(self.config.retries + 1):
            if attempt:
                time.sleep(min(4.0, self.config.backoff_s * 2 ** (attempt - 1)))
            self.calls += 1
            try:
                r = self._client.post(self.config.endpoint, json=body, headers=self._headers)
            except httpx.HTTPError as exc:
                last = exc
                log.warning("LLM request failed (%s), attempt %d", exc, attempt + 1)
                continue
            if r.status_code == 429 or r.status_code >= 500:
                last = LlmError(f"{self.config.endpoint} answered {r.status_code}: {r.text[:200]}")
                log.warning("%s, attempt %d", last, attempt + 1)
                continue
            if r.status_code >= 400:
                raise LlmError(f"{self.config.endpoint} answered {r.status_code}: {r.text[:300]}")
            return _content(r)
        raise LlmError(f"no answer from {self.config.endpoint}: {last}")


def _content(r: httpx.Response) -> str:
    try:
        data = r.json()
        content = data["choices"][0]["message"]["content"]
    except (ValueError, KeyError, IndexError, TypeError) as exc:
        raise LlmError(f"not a chat completion: {r.text[:200]!r}") from exc
    if not isinstance(content, str):
        raise LlmError("chat completion content is not text")
    return content


def default_chat(settings: Any = None) -> ChatClient | None:
    """A `ChatClient` for the configured endpoint, or None when none is configured.

    What a caller passes as `PlannerContext(chat=...)` for planner `llm`.
    """
    cfg = llm_config(settings)
    return ChatClient(cfg) if cfg is not None else None
