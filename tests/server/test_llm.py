"""server.llm: configuration and the chat-completions client, against a real local server."""

from __future__ import annotations

import pytest

from server.llm import ChatClient, LlmConfig, LlmError, llm_config
from tests.llm_fake import FakeChatServer


def test_config_from_env() -> None:
    assert llm_config(env={}) is None
    cfg = llm_config(env={"SEEK_LLM_URL": "http://h:1/v1/", "SEEK_LLM_MODEL": "m"})
    assert cfg is not None and cfg.endpoint == "http://h:1/v1/chat/completions"
    full = LlmConfig("http://h/v1/chat/completions", "m")
    assert full.endpoint == "http://h/v1/chat/completions"
    with pytest.raises(LlmError, match="SEEK_LLM_MODEL"):
        llm_config(env={"SEEK_LLM_URL": "http://h/v1"})
    with pytest.raises(LlmError, match="http"):
        llm_config(env={"SEEK_LLM_URL": "ftp://h", "SEEK_LLM_MODEL": "m"})


def test_config_from_settings_object() -> None:
    class S:
        llm_url = "http://x/v1"
        llm_model = "mm"
        llm_api_key = None

    cfg = llm_config(S(), env={"SEEK_LLM_API_KEY": "k"})
    assert cfg is not None and (cfg.model, cfg.api_key) == ("mm", "k")


def test_round_trip_with_key() -> None:
    with FakeChatServer(lambda body: "hello " + body["messages"][-1]["content"]) as srv:
        with ChatClient(LlmConfig(srv.url, "m1", api_key="sekret")) as chat:
            assert chat([{"role": "user", "content": "robot"}]) == "hello robot"
        assert srv.requests[0]["model"] == "m1"
        assert srv.requests[0]["temperature"] == 0.0
        assert srv.headers[0]["Authorization"] == "Bearer sekret"


def test_retries_server_errors_then_succeeds() -> None:
    answers = iter([503, 500, "ok"])
    with FakeChatServer(lambda body: next(answers)) as srv:
        chat = ChatClient(LlmConfig(srv.url, "m", retries=2, backoff_s=0.01))
        assert chat([{"role": "user", "content": "x"}]) == "ok"
        assert chat.calls == 3


def test_client_errors_are_not_retried() -> None:
    with FakeChatServer(lambda body: 401) as srv:
        chat = ChatClient(LlmConfig(srv.url, "m", retries=2))
        with pytest.raises(LlmError, match="401"):
            chat([{"role": "user", "content": "x"}])
        assert len(srv.requests) == 1


def test_unreachable_endpoint() -> None:
    with FakeChatServer(lambda body: "x") as srv:
        url = srv.url
    chat = ChatClient(LlmConfig(url, "m", retries=1, timeout_s=2.0, backoff_s=0.01))
    with pytest.raises(LlmError, match="no answer"):
        chat([{"role": "user", "content": "x"}])


def test_default_chat(monkeypatch: pytest.MonkeyPatch) -> None:
    from server.llm import default_chat

    monkeypatch.delenv("SEEK_LLM_URL", raising=False)
    assert default_chat() is None
    with FakeChatServer(lambda body: "hi") as srv:
        monkeypatch.setenv("SEEK_LLM_URL", srv.url)
        monkeypatch.setenv("SEEK_LLM_MODEL", "m")
        chat = default_chat()
        assert chat is not None and chat([{"role": "user", "content": "x"}]) == "hi"
