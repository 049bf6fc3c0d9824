"""One way to talk to a language model: litellm, with retries, a disk cache, counters and budgets.

litellm is imported on the first real call, never when this module is imported: every
``psalm`` command loads the plugin through its entry point, and litellm takes seconds to
import. ``LITELLM_LOCAL_MODEL_COST_MAP`` is set first so that litellm never fetches its price
list over the network.

Counters: ``calls`` counts the calls a component made that were answered, ``cached_calls`` those
answered from the disk cache; tokens and cost count only the answers from the provider.
``requests`` counts every attempt to reach the provider, ``retried`` the attempts repeated and
``failures`` the calls given up. The budgets (``max_calls``, ``max_usd``) bound what reached the
provider: a cached answer is free, so a rerun or a resumed run repeats its earlier calls at no
cost.

Failures: rate limits (429, honouring ``Retry-After``), timeouts (408), server errors (5xx) and
lost connections are retried ``retries`` times with exponential backoff; every other error is
not. A call therefore takes at most ``timeout * (retries + 1)`` seconds plus the waits between
attempts, each at most ``max_backoff``. A missing or rejected key, a forbidden or unknown
model, and any failure of a client that has not had a single answer from its provider yet
raise :class:`BackendUnusableError`, which stops the run at once. Once a call has failed for good,
later calls make one attempt each until one is answered, so an outage costs one timeout per
call, not the whole backoff.
"""

from __future__ import annotations

import email.utils
import hashlib
import json
import os
import re
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import attrs
import structlog

from psalm_core.cache import DiskCache
from psalm_core.config import cache_root
from psalm_core.errors import (
    BackendError,
    BackendUnusableError,
    BudgetExhaustedError,
    ConfigError,
)
from psalm_core.types import restore_state, saved_state

log = structlog.get_logger(__name__)

CACHE_FORMAT = 1
LEDGER_FILE = "llm-spend.json"

# Names in litellm's exception module that are worth another try, most specific first; an
# exception with an HTTP status is retried for 408, 429 and 5xx only.
RETRYABLE = ("RateLimitError", "Timeout", "InternalServerError", "ServiceUnavailableError",
             "BadGatewayError", "APIConnectionError")
RETRYABLE_STATUS = (408, 429)
# What litellm (or the provider's SDK) says when no key is set; it comes as a server error.
_MISSING_CREDENTIALS = re.compile(r"missing credentials|api_key client option must be set|"
                                  r"no api key|api key (is )?(missing|not (set|found|provided))",
                                  re.IGNORECASE)
_KEY_NAME = re.compile(r"\b[A-Z][A-Z0-9_]*(?:_API_KEY|_KEY|_TOKEN)\b")


def import_litellm() -> Any:
    """litellm, imported now, offline, and quiet."""
    os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
    import litellm

    litellm.suppress_debug_info = True
    return litellm


def default_cache_dir() -> Path:
    """``llm/`` in psalm's cache folder (:func:`psalm_core.config.cache_root`)."""
    return cache_root() / "llm"


def resolve_cache_dir(cache: str | os.PathLike | None, run_dir: Path | None) -> Path | None:
    """``cache``: ``"user"`` (default folder), ``"run"`` (the run directory's ``llm-cache/``),
    ``"off"``, or a folder path."""
    if cache is None or cache == "user":
        return default_cache_dir()
    if cache == "off":
        return None
    if cache == "run":
        if run_dir is None:
            return default_cache_dir()
        return Path(run_dir) / "llm-cache"
    return Path(cache)


def _check_budget(value: Any, name: str) -> None:
    if value is not None and value < 0:
        raise ConfigError(f"{name} must not be negative; got {value}")


@attrs.define(getstate_setstate=False)
class LLMClient:
    """``litellm.completion`` with the things a long, paid, repeatable run needs.

    ``params`` go to litellm as they are (``top_p``, ``max_tokens``, ...); ``temperature`` is 0
    unless given. ``timeout``, ``num_retries`` and ``api_base`` among ``params`` set the
    client's own ``timeout``, ``retries`` and ``api_base``. ``api_base`` points at a local
    server (ollama, vLLM). API keys are read by litellm from the provider's usual environment
    variables; they are never stored here, so never in the pickled run state or the cache.
    """

    model: str
    temperature: float = 0.0
    params: Mapping[str, Any] = attrs.field(factory=dict, converter=dict)
    api_base: str | None = None
    timeout: float = 120.0
    retries: int = 4
    backoff: float = 2.0
    max_backoff: float = 60.0
    cache_dir: Path | None = attrs.field(default=None, converter=lambda p: None if p is None
                                         else Path(p))
    max_calls: int | None = attrs.field(default=None)
    max_usd: float | None = attrs.field(default=None)
    # The run directory keeps a spend ledger: a budget stop rolls the run back to its last
    # finished iteration (and these counters with it), yet the calls of the dropped iteration
    # were paid for.
    ledger_dir: Path | None = attrs.field(default=None, converter=lambda p: None if p is None
                                          else Path(p))
    calls: int = 0
    cached_calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    cost_usd: float = 0.0
    retried: int = 0
    failures: int = 0
    requests: int = 0
    # The last call failed for good: the next ones try once until one is answered.
    down: bool = False

    def __attrs_post_init__(self) -> None:
        if not self.model or not isinstance(self.model, str):
            raise ConfigError("an LLM component needs a model, a litellm model string such as "
                              "'openai/gpt-4o-mini' (psalm learn --llm MODEL)")
        _check_budget(self.max_calls, "max_calls")
        _check_budget(self.max_usd, "max_usd")
        if "api_key" in self.params:
            raise ConfigError("pass API keys through the provider's environment variable "
                              "(e.g. OPENAI_API_KEY), never as a parameter: parameters are "
                              "saved in the run directory")
        for name in ("model", "messages"):
            if name in self.params:
                raise ConfigError(f"{name} is not a litellm parameter to pass in params")
        # NOTE: the client passes these to litellm itself on every attempt; given twice,
        # litellm.completion fails with "got multiple values for keyword argument".
        if "timeout" in self.params:
            self.timeout = self.params.pop("timeout")
        for name in ("num_retries", "max_retries"):
            if name in self.params:
                self.retries = self.params.pop(name)
        if "api_base" in self.params:
            self.api_base = self.params.pop("api_base")
        try:
            self.timeout = float(self.timeout)
            self.retries = int(self.retries)
        except (TypeError, ValueError):
            raise ConfigError(f"timeout must be a number of seconds and retries a whole "
                              f"number; got {self.timeout!r} and {self.retries!r}") from None
        if self.timeout <= 0:
            raise ConfigError(f"timeout must be positive; got {self.timeout}")
        if self.retries < 0:
            raise ConfigError(f"retries must not be negative; got {self.retries}")

    def __getstate__(self) -> dict:
        # A resumed run gives its provider the full retries again.
        return saved_state(self, leave_out=("down",))

    def __setstate__(self, state: dict) -> None:
        restore_state(self, state)

    # ------------------------------------------------------------------ accounting

    def usage(self) -> dict[str, float]:
        return {"llm_calls": self.calls, "cached_calls": self.cached_calls,
                "prompt_tokens": self.prompt_tokens,
                "completion_tokens": self.completion_tokens, "llm_cost_usd": self.cost_usd,
                "llm_requests": self.requests, "llm_retries": self.retried,
                "llm_failed_calls": self.failures}

    def worst_case_seconds(self) -> float:
        """The longest one call can take: every attempt timing out, and every wait between
        attempts as long as ``max_backoff`` allows (a ``Retry-After`` may ask for that)."""
        return self.timeout * (self.retries + 1) + self.max_backoff * self.retries

    def _spent(self) -> tuple[int, float]:
        """Provider calls and dollars spent in this run so far (the ledger when there is one)."""
        own = (self.calls - self.cached_calls, self.cost_usd)
        ledger = self._read_ledger()
        if ledger is None:
            return own
        return max(own[0], ledger["calls"]), max(own[1], ledger["usd"])

    def _ledger_path(self) -> Path | None:
        return None if self.ledger_dir is None else self.ledger_dir / LEDGER_FILE

    def _read_ledger(self) -> dict | None:
        path = self._ledger_path()
        if path is None or not path.exists():
            return None
        try:
            data = json.loads(path.read_text())
            return {"calls": int(data["calls"]), "usd": float(data["usd"])}
        except (ValueError, KeyError, TypeError):
            return None

    def _record_spend(self, usd: float) -> None:
        path = self._ledger_path()
        if path is None:
            return
        ledger = self._read_ledger() or {"calls": 0, "usd": 0.0}
        # NOTE: several LLM components of one run share the ledger; each adds its own call.
        ledger = {"calls": ledger["calls"] + 1, "usd": ledger["usd"] + usd}
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(ledger))
        os.replace(tmp, path)

    def _ensure_budget(self) -> None:
        calls, usd = self._spent()
        if self.max_calls is not None and calls >= self.max_calls:
            raise BudgetExhaustedError(f"LLM call budget used up: {calls} of max_calls="
                                       f"{self.max_calls} (raise it with --max-llm-calls)")
        if self.max_usd is not None and usd >= self.max_usd:
            raise BudgetExhaustedError(f"LLM cost budget used up: ${usd:.4f} of max_usd="
                                       f"{self.max_usd} (raise it with --max-usd)")

    def set_budget(self, max_calls: int | None = None, max_usd: float | None = None) -> None:
        """Change the budgets (e.g. on resume); ``None`` leaves one as it is."""
        _check_budget(max_calls, "max_calls")
        _check_budget(max_usd, "max_usd")
        if max_calls is not None:
            self.max_calls = max_calls
        if max_usd is not None:
            self.max_usd = max_usd

    def set_failure_handling(self, timeout: float | None = None,
                             retries: int | None = None) -> None:
        """Change the request timeout and retries (e.g. on resume); ``None`` leaves one as
        it is."""
        if timeout is not None:
            if not timeout > 0:
                raise ConfigError(f"timeout must be positive; got {timeout}")
            self.timeout = float(timeout)
        if retries is not None:
            if retries < 0:
                raise ConfigError(f"retries must not be negative; got {retries}")
            self.retries = int(retries)

    # ------------------------------------------------------------------ cache

    def _request_params(self) -> dict[str, Any]:
        return {"temperature": self.temperature, **self.params}

    def cache_key(self, messages: Sequence[Mapping[str, str]]) -> str:
        payload = json.dumps({"format": CACHE_FORMAT, "model": self.model,
                              "messages": [dict(m) for m in messages],
                              "params": self._request_params()}, sort_keys=True, default=str)
        return hashlib.sha256(payload.encode()).hexdigest()

    def _cache_path(self, key: str) -> Path | None:
        return None if self.cache_dir is None else self.cache_dir / key[:2] / f"{key}.json"

    def _cached(self, key: str) -> str | None:
        # An entry that cannot be read, or holds no text, is a miss (psalm_core.cache).
        path = self._cache_path(key)
        if path is None:
            return None
        entry = DiskCache(self.cache_dir, "LLM cache").read(f"{key[:2]}/{key}.json")
        content = entry.get("content") if isinstance(entry, dict) else None
        if not isinstance(content, str):
            if os.path.lexists(path):
                log.warning("llm_cache_entry_unreadable", path=str(path))
            return None
        return content

    def _store(self, key: str, content: str, usage: dict) -> None:
        # A cache folder that cannot be written turns the cache off with one warning.
        if self._cache_path(key) is not None:
            DiskCache(self.cache_dir, "LLM cache").write(
                f"{key[:2]}/{key}.json", {"model": self.model, "content": content, "usage": usage})

    # ------------------------------------------------------------------ calls

    def complete(self, prompt: str | Sequence[Mapping[str, str]], purpose: str = "") -> str:
        """The model's answer to ``prompt`` (a user message, or a list of messages).

        Raises :class:`BudgetExhaustedError` before a provider call the budget does not allow,
        and :class:`BackendError` when the provider fails for good.
        """
        messages = ([{"role": "user", "content": prompt}] if isinstance(prompt, str)
                    else [dict(m) for m in prompt])
        key = self.cache_key(messages)
        cached = self._cached(key)
        if cached is not None:
            self.calls += 1
            self.cached_calls += 1
            log.debug("llm_cached", model=self.model, purpose=purpose, key=key[:12])
            return cached
        self._ensure_budget()
        log.debug("llm_prompt", model=self.model, purpose=purpose, prompt=messages[-1]["content"])
        response = self._call_with_retries(messages, purpose)
        content, usage = self._read_response(response)
        self.calls += 1
        self.prompt_tokens += usage["prompt_tokens"]
        self.completion_tokens += usage["completion_tokens"]
        self.cost_usd += usage["cost_usd"]
        self._record_spend(usage["cost_usd"])
        self._store(key, content, usage)
        log.debug("llm_answer", model=self.model, purpose=purpose, answer=content)
        return content

    def _call_with_retries(self, messages: list[dict], purpose: str) -> Any:
        litellm = import_litellm()
        retryable = tuple(getattr(litellm, name) for name in RETRYABLE if hasattr(litellm, name))
        kwargs = dict(self._request_params())
        if self.api_base:
            kwargs["api_base"] = self.api_base
        attempts = 1 if self.down else self.retries + 1
        attempt = 0
        while True:
            attempt += 1
            self.requests += 1
            try:
                response = litellm.completion(model=self.model, messages=messages,
                                              timeout=self.timeout, num_retries=0, **kwargs)
            except Exception as exc:
                refusal = self._refusal(exc, litellm)
                again = refusal is None and _is_retryable(exc, retryable)
                if not again or attempt == attempts:
                    raise self._failed(exc, refusal, again, attempt) from exc
                delay = _retry_after(exc)
                delay = min(self.max_backoff, self.backoff * 2 ** (attempt - 1)
                            if delay is None else delay)
                log.warning("llm_retry", model=self.model, purpose=purpose, attempt=attempt,
                            error=type(exc).__name__, delay=delay)
                self.retried += 1
                if delay > 0:
                    time.sleep(delay)
            else:
                self.down = False
                return response

    def _refusal(self, exc: Exception, litellm: Any) -> str | None:
        """One line saying why no request of this client can succeed, or None."""
        kind = type(exc).__name__
        status = getattr(exc, "status_code", None)
        if _MISSING_CREDENTIALS.search(str(exc)):
            names = self._key_names(str(exc))
            hint = f"set {' or '.join(names)}" if names else "set the provider's API key variable"
            if self.api_base:
                hint += " (any value will do for a server that checks none)"
            return f"LLM {self.model} has no credentials: {hint}"
        if isinstance(exc, getattr(litellm, "AuthenticationError", ())) or status == 401:
            names = self._key_names("")
            hint = f"; not set: {', '.join(names)}" if names else \
                "; check the provider's API key variable"
            return f"LLM {self.model} rejected the credentials ({kind}: {_short(exc, 160)}){hint}"
        if isinstance(exc, getattr(litellm, "PermissionDeniedError", ())) or status == 403:
            return f"LLM {self.model} is not permitted with these credentials ({kind}: " \
                   f"{_short(exc, 160)})"
        if isinstance(exc, getattr(litellm, "NotFoundError", ())) or status == 404:
            return f"LLM {self.model} is not known to the provider ({kind}: {_short(exc, 160)})"
        return None

    def _key_names(self, message: str) -> list[str]:
        """The unset key variables litellm expects for this model, else those the message
        names."""
        try:
            found = import_litellm().validate_environment(model=self.model)
            names = [name for name in found.get("missing_keys", ())
                     if "KEY" in name or "TOKEN" in name]
        except Exception:
            names = []
        if not names:
            names = [name for name in _KEY_NAME.findall(message) if not os.environ.get(name)]
        return list(dict.fromkeys(names))

    def _failed(self, exc: Exception, refusal: str | None, retryable: bool,
                attempts: int) -> BackendError:
        self.failures += 1
        if refusal is not None:
            return BackendUnusableError(refusal)
        if retryable:
            self.down = True
            what = f"failed after {attempts} attempt{'s' if attempts > 1 else ''}"
        else:
            what = "refused the request"
        message = f"LLM {self.model} {what}: {type(exc).__name__}: {_short(exc)}"
        if self.calls == self.cached_calls:
            where = f" at {self.api_base}" if self.api_base else ""
            return BackendUnusableError(f"{message}; no request of this run to the "
                                        f"provider{where} has succeeded yet")
        return BackendError(message)

    def _read_response(self, response: Any) -> tuple[str, dict]:
        try:
            content = response.choices[0].message.content or ""
        except (AttributeError, IndexError, KeyError, TypeError):
            content = ""
        usage = getattr(response, "usage", None)
        prompt_tokens = int(getattr(usage, "prompt_tokens", 0) or 0)
        completion_tokens = int(getattr(usage, "completion_tokens", 0) or 0)
        cost = 0.0
        try:
            cost = float(import_litellm().completion_cost(completion_response=response) or 0.0)
        except Exception:
            cost = 0.0
        return str(content), {"prompt_tokens": prompt_tokens,
                              "completion_tokens": completion_tokens, "cost_usd": cost}


def _short(exc: BaseException, limit: int = 300) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[:limit] + "..."


def _is_retryable(exc: Exception, retryable: tuple[type, ...]) -> bool:
    status = getattr(exc, "status_code", None)
    if isinstance(status, int):
        return status in RETRYABLE_STATUS or status >= 500
    return isinstance(exc, retryable)


def _retry_after(exc: Exception) -> float | None:
    """Seconds the provider asked to wait (``Retry-After``, ``retry-after-ms``), or None."""
    headers = getattr(exc, "litellm_response_headers", None)
    if not headers:
        try:
            headers = exc.response.headers  # type: ignore[attr-defined]
        except Exception:
            return None
    try:
        millis = headers.get("retry-after-ms")
        value = headers.get("retry-after")
    except AttributeError:
        return None
    try:
        if millis is not None:
            return max(0.0, float(millis) / 1000)
        if value is None:
            return None
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    return max(0.0, when.timestamp() - time.time())


CLIENT_PARAMETERS = ("model", "temperature", "api_base", "timeout", "retries", "backoff",
                     "max_backoff", "max_calls", "max_usd", "cache", "params")


def client_from_params(context_run_dir: Path | None, params: dict[str, Any]) -> LLMClient:
    """Build a client from a component's parameters, removing the ones it uses from ``params``.

    Unknown litellm parameters go in ``params={"top_p": 0.9}``.
    """
    cache = params.pop("cache", None)
    extra = params.pop("params", None) or {}
    if not isinstance(extra, Mapping):
        raise ConfigError(f"params must be a mapping of litellm parameters; got {extra!r}")
    kwargs = {name: params.pop(name) for name in ("model", "temperature", "api_base", "timeout",
                                                 "retries", "backoff", "max_backoff",
                                                 "max_calls", "max_usd")
              if name in params}
    for name, field in (("timeout", "timeout"), ("num_retries", "retries"),
                        ("max_retries", "retries"), ("api_base", "api_base")):
        if name in extra and field in kwargs and extra[name] != kwargs[field]:
            raise ConfigError(f"{field} given twice: {kwargs[field]!r}, and {extra[name]!r} "
                              f"in params")
    if "model" not in kwargs:
        raise ConfigError("an LLM component needs a model, a litellm model string such as "
                          "'openai/gpt-4o-mini' (psalm learn --llm MODEL)")
    return LLMClient(params=extra, cache_dir=resolve_cache_dir(cache, context_run_dir),
                     ledger_dir=context_run_dir, **kwargs)
