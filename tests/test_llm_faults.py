"""The llm plugin under provider faults, against a local OpenAI-compatible HTTP server: what is
retried and what fails at once, Retry-After, timeouts, the counters, and a learning loop whose
model fails while the rules go on learning."""

from __future__ import annotations

import importlib.util
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import attrs
import pytest

# NOTE: litellm is looked for here, not imported: imported, it holds 250 MB in the test
# process, and every later fork of a backend is slower (see conftest.py).
if importlib.util.find_spec("litellm") is None:
    pytest.skip("the llm extra is not installed (pip install -e '.[llm]')",
                allow_module_level=True)
pytestmark = pytest.mark.litellm

import psalm_plugins.llm as llm
from psalm_core.cli import main
from psalm_core.components import BuildContext
from psalm_core.config import ComponentSpec, LearnConfig, named_config
from psalm_core.errors import BackendError, BackendUnusableError, ConfigError
from psalm_core.loop import Learner
from psalm_core.problems import open_domain
from psalm_core.registry import Registry
from psalm_core.testing import ScriptedPlanner
from psalm_core.types import PlanResult
from psalm_plugins.llm import client as client_module
from psalm_plugins.llm.client import LLMClient
from psalm_plugins.llm.testing import (
    OracleModel,
    OracleNoise,
    registry_with_llm,
    script_provider,
)

MODEL = "openai/whatever"


def _completion(content: str | None) -> dict:
    return {"id": "x", "object": "chat.completion", "created": 1, "model": "whatever",
            "choices": [{"index": 0, "message": {"role": "assistant", "content": content},
                         "finish_reason": "stop"}],
            "usage": {"prompt_tokens": 3, "completion_tokens": 2, "total_tokens": 5}}


@attrs.define
class Reply:
    """One scripted HTTP answer: a status, headers and a body; ``hang`` never answers."""

    status: int = 200
    body: bytes = b""
    headers: dict = attrs.field(factory=dict)
    hang: bool = False

    @classmethod
    def ok(cls, content: str | None = "(arm-empty)") -> Reply:
        return cls(200, json.dumps(_completion(content)).encode())

    @classmethod
    def error(cls, status: int, message: str = "scripted", **headers: str) -> Reply:
        body = json.dumps({"error": {"message": message, "type": "scripted"}}).encode()
        return cls(status, body, {k.replace("_", "-"): v for k, v in headers.items()})


@attrs.define
class FakeProvider:
    """An OpenAI-compatible ``/chat/completions`` on 127.0.0.1 that answers from a queue of
    replies (then ``default``) and counts the requests it got."""

    replies: list[Reply] = attrs.field(factory=list)
    default: Reply = attrs.field(factory=Reply.ok)
    requests: list[dict] = attrs.field(factory=list)
    released: threading.Event = attrs.field(factory=threading.Event)
    server: ThreadingHTTPServer | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_port}"

    def script(self, *replies: Reply, default: Reply | None = None) -> None:
        self.replies[:] = list(replies)
        if default is not None:
            self.default = default

    def next_reply(self, body: bytes) -> Reply:
        self.requests.append(json.loads(body or b"{}"))
        return self.replies.pop(0) if self.replies else self.default


@pytest.fixture
def provider(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-dummy")
    fake = FakeProvider()

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass

        def do_POST(self):
            length = int(self.headers.get("content-length") or 0)
            reply = fake.next_reply(self.rfile.read(length))
            if reply.hang:
                fake.released.wait(10)
                return
            self.send_response(reply.status)
            self.send_header("content-type", "application/json")
            for key, value in reply.headers.items():
                self.send_header(key, value)
            self.send_header("content-length", str(len(reply.body)))
            self.end_headers()
            self.wfile.write(reply.body)

    fake.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    fake.server.daemon_threads = True
    # NOTE: shutdown() waits for serve_forever to look at its flag, every poll_interval
    # (0.5 s by default): a short one ends each test at once.
    thread = threading.Thread(target=fake.server.serve_forever, kwargs={"poll_interval": 0.01},
                              daemon=True)
    thread.start()
    try:
        yield fake
    finally:
        fake.released.set()
        fake.server.shutdown()
        fake.server.server_close()


@pytest.fixture
def sleeps(monkeypatch) -> list[float]:
    """The client's backoff waits, recorded instead of slept."""
    waited: list[float] = []
    monkeypatch.setattr(client_module.time, "sleep", waited.append)
    return waited


def _client(provider: FakeProvider, **params) -> LLMClient:
    return LLMClient(MODEL, api_base=provider.url, cache_dir=None, **params)


# --------------------------------------------------------------------------- the client


def test_server_errors_are_retried_then_fail_as_a_backend_error(provider, sleeps):
    client = _client(provider, retries=2, backoff=0.5)
    provider.script(default=Reply.error(500, "boom"))
    # A provider that has not answered one request of the run stops it.
    with pytest.raises(BackendUnusableError, match=r"failed after 3 attempts: Internal"
                                                   r"ServerError.*boom.*succeeded yet"):
        client.complete("first")
    assert len(provider.requests) == 3 and sleeps == [0.5, 1.0]
    assert client.usage() == {**client.usage(), "llm_calls": 0, "llm_requests": 3,
                              "llm_retries": 2, "llm_failed_calls": 1}

    # Once it has answered, an outage is an ordinary BackendError; while it lasts every call
    # makes one attempt, and the first answer brings the retries back.
    provider.script(Reply.ok("fine"), default=Reply.error(500))
    assert client.complete("second") == "fine"
    del sleeps[:]
    with pytest.raises(BackendError) as failed:
        client.complete("third")
    assert not isinstance(failed.value, BackendUnusableError)
    assert len(provider.requests) == 7 and sleeps == [0.5, 1.0] and client.down
    with pytest.raises(BackendError, match="failed after 1 attempt: "):
        client.complete("fourth")
    assert len(provider.requests) == 8 and sleeps == [0.5, 1.0]
    provider.script(default=Reply.ok("back"))
    assert client.complete("fifth") == "back" and not client.down
    assert client.usage()["llm_calls"] == 2 and client.usage()["llm_failed_calls"] == 3
    assert client.usage()["llm_requests"] == 9


def test_a_rejected_key_fails_at_once_in_one_line(provider, sleeps):
    client = _client(provider, retries=4)
    provider.script(Reply.ok("fine"), default=Reply.error(401, "Incorrect API key provided"))
    assert client.complete("first") == "fine"
    with pytest.raises(BackendUnusableError) as failed:
        client.complete("second")
    message = str(failed.value)
    assert "\n" not in message and message.startswith(f"LLM {MODEL} rejected the credentials")
    assert "AuthenticationError" in message and "Incorrect API key provided" in message
    assert len(provider.requests) == 2 and sleeps == []
    assert client.retried == 0 and client.failures == 1


@pytest.mark.parametrize("status, unusable", [(400, False), (403, True), (404, True),
                                              (422, False)])
def test_other_client_errors_are_not_retried(provider, sleeps, status, unusable):
    client = _client(provider, retries=4)
    provider.script(Reply.ok("fine"), default=Reply.error(status, "not like this"))
    client.complete("first")
    with pytest.raises(BackendError) as failed:
        client.complete("second")
    assert isinstance(failed.value, BackendUnusableError) == unusable
    assert "not like this" in str(failed.value)
    assert len(provider.requests) == 2 and sleeps == [] and not client.down


def test_missing_credentials_name_the_variable_and_stop_at_once(provider, sleeps,
                                                                monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY")
    client = _client(provider, retries=4)
    with pytest.raises(BackendUnusableError) as failed:
        client.complete("hello")
    assert str(failed.value) == (f"LLM {MODEL} has no credentials: set OPENAI_API_KEY (any "
                                 "value will do for a server that checks none)")
    assert provider.requests == [] and sleeps == [] and client.retried == 0


def test_a_rate_limit_waits_as_long_as_retry_after_says(provider, sleeps):
    client = _client(provider, retries=3, backoff=2, max_backoff=30)
    provider.script(Reply.error(429, retry_after="7"), Reply.error(429, retry_after="300"),
                    Reply.error(429, retry_after_ms="1500"), Reply.ok("at last"))
    assert client.complete("hello") == "at last"
    # The header's wait, bounded by max_backoff; the backoff (2, 4, 8) is not used.
    assert sleeps == [7.0, 30.0, 1.5]
    assert len(provider.requests) == 4 and client.retried == 3
    provider.script(Reply.error(429), default=Reply.ok())
    client.complete("without a header")
    assert sleeps[3:] == [2.0]


@pytest.mark.parametrize("body", [b'{"id": "x", "choices": [{"mess', b"not json at all", b"{}"])
def test_truncated_and_invalid_bodies_are_retried(provider, sleeps, body):
    client = _client(provider, retries=1, backoff=0.25)
    provider.script(Reply(200, body), default=Reply.ok("whole"))
    assert client.complete("hello") == "whole"
    assert len(provider.requests) == 2 and sleeps == [0.25]
    provider.script(default=Reply(200, body))
    with pytest.raises(BackendError, match="failed after 2 attempts"):
        client.complete("again")


def test_a_server_that_never_answers_times_out(provider, sleeps):
    client = _client(provider, timeout=0.2, retries=1, backoff=0, max_backoff=0)
    provider.script(default=Reply(hang=True))
    with pytest.raises(BackendUnusableError, match="failed after 2 attempts: Timeout"):
        client.complete("hello?")
    assert len(provider.requests) == 2 and client.retried == 1
    assert client.worst_case_seconds() == 0.2 * 2
    assert LLMClient(MODEL).worst_case_seconds() == 120 * 5 + 60 * 4


def test_timeout_and_retries_in_params_are_the_clients_own(provider, sleeps):
    client = _client(provider, params={"timeout": 5, "num_retries": 1, "top_p": 0.5})
    assert client.timeout == 5.0 and client.retries == 1 and client.params == {"top_p": 0.5}
    assert client.complete("hello") == "(arm-empty)"
    assert provider.requests[0]["top_p"] == 0.5
    with pytest.raises(ConfigError, match="timeout must be positive"):
        LLMClient(MODEL, timeout=0)
    with pytest.raises(ConfigError, match="retries must not be negative"):
        LLMClient(MODEL, retries=-1)


def test_llm_flags_reach_the_clients(tmp_path):
    from psalm_core.cli import build_parser
    from psalm_plugins.llm.cli import apply_llm_arguments

    folder = open_domain("grippers")
    context = BuildContext(skeleton=folder.domain.skeleton(), task=folder.task(1))

    def built(*flags):
        args = build_parser().parse_args(["learn", "grippers", "--llm", MODEL, *flags])
        config = apply_llm_arguments(named_config("paper-llm"), args)
        return (llm.build_llm_sampler(context, **config.sampler.params).client,
                llm.build_llm_generator(context, **config.generators[1].params).client)

    for client in built("--llm-timeout", "7.5", "--llm-retries", "0"):
        assert (client.timeout, client.retries) == (7.5, 0)
    for client in built("--llm-param", "timeout=5"):
        assert (client.timeout, client.retries, client.params) == (5.0, 4, {})
    with pytest.raises(ConfigError, match="timeout given twice"):
        built("--llm-timeout", "3", "--llm-param", "timeout=5")
    assert main(["learn", "grippers", "--llm-retries", "-1"]) == 1
    assert main(["learn", "grippers", "--llm-timeout", "3"]) == 1  # needs --llm


def test_an_old_client_state_loads_with_the_new_counters(provider):
    client = _client(provider)
    state = client.__getstate__()
    assert "down" not in state
    del state["requests"]  # a state saved before the client counted requests
    old = LLMClient.__new__(LLMClient)
    old.__setstate__(state)
    assert old.requests == 0 and not old.down and old.usage()["llm_requests"] == 0


# --------------------------------------------------------------------------- the loop


@attrs.define
class FailingGenerator:
    """A semantics generator whose backend is down: every call fails."""

    calls: int = 0

    def generate(self, feedback, view):
        self.calls += 1
        raise BackendError("scripted outage")


def _rules_config(*generators, max_iterations=3) -> LearnConfig:
    # No plan, so every execution is the random sampler's: the same in every run of a seed.
    return LearnConfig(name="test", generators=("rules", *generators),
                       memory=ComponentSpec("forgetting", {"gamma": 0.8}),
                       planner=ScriptedPlanner([PlanResult("timeout")]),
                       max_iterations=max_iterations)


def _run(config, tmp_path, name, registry=None):
    folder = open_domain("grippers")
    learner = Learner.create(config, folder.domain.skeleton(), folder.task(2),
                             true_domain=folder.domain, run_dir=tmp_path / name,
                             registry=registry)
    return learner, learner.run()


def _log(tmp_path, name):
    return [json.loads(line) for line in (tmp_path / name / "log.jsonl").read_text().splitlines()]


def test_a_failing_generator_costs_only_its_own_predictions(tmp_path):
    failing = FailingGenerator()
    learner, summary = _run(_rules_config(failing), tmp_path, "failing")
    rules_only, expected = _run(_rules_config(max_iterations=3), tmp_path, "rules")
    assert summary.stop_reason == "backend_error" and summary.backend_errors == 3
    assert summary.stop_detail == "scripted outage"
    assert summary.iterations == expected.iterations == 3
    assert summary.executed_steps == expected.executed_steps > 0
    assert learner.state.components.memory.beliefs() == \
        rules_only.state.components.memory.beliefs()
    assert summary.learned_literals == expected.learned_literals > 0
    records = _log(tmp_path, "failing")
    assert [len(r["executions"]) for r in records] == [1, 1, 1]
    for record, other in zip(records, _log(tmp_path, "rules")):
        (execution,) = record["executions"]
        assert execution["errors"] == [{"generator": "FailingGenerator",
                                        "error": "scripted outage"}]
        assert execution["learned"] == other["executions"][0]["learned"]
        assert record["planner"]["status"] == "timeout"  # the iteration went on
    assert failing.calls == 3


@pytest.fixture(scope="module")
def registry() -> Registry:
    return registry_with_llm()


def test_a_dead_provider_stops_the_run_and_keeps_the_rules_learning(provider, sleeps,
                                                                    registry, tmp_path):
    provider.script(default=Reply.error(500, "down"))
    spec = ComponentSpec("llm", {"model": MODEL, "api_base": provider.url, "cache": "off",
                                 "retries": 2})
    learner, summary = _run(_rules_config(spec), tmp_path, "dead", registry)
    rules_only, _ = _run(_rules_config(max_iterations=1), tmp_path, "rules", registry)
    assert summary.stop_reason == "backend_error" and not summary.success
    assert summary.iterations == 1 and summary.backend_errors == 1
    assert "failed after 3 attempts" in summary.stop_detail
    assert learner.state.components.memory.beliefs() == \
        rules_only.state.components.memory.beliefs() != {}
    (record,) = _log(tmp_path, "dead")
    assert record["executions"][0]["learned"] and record["planner"]["status"] == "backend_error"
    assert (summary.llm_calls, summary.llm_requests, summary.llm_retries,
            summary.llm_failed_calls) == (0, 3, 2, 1)
    written = json.loads((tmp_path / "dead" / "summary.json").read_text())
    assert written["llm_requests"] == 3 and written["llm_failed_calls"] == 1
    assert written["stop_detail"] == summary.stop_detail


def test_a_sampler_whose_provider_stays_down_stops_the_run(provider, sleeps, registry,
                                                           tmp_path):
    # The provider answers the first proposal, then fails: two fallbacks to random proposals,
    # then every failure reaches the loop, and three failing iterations stop the run.
    provider.script(Reply.ok("Candidate: 0\n(pick robot1 ball1 room1 left1)"),
                    default=Reply.error(500, "down"))
    config = llm.with_model(named_config("llm-no-llm-asg"), MODEL, api_base=provider.url,
                            cache="off", retries=0)
    _learner, summary = _run(config.evolve(planner=ScriptedPlanner([PlanResult("timeout")])),
                            tmp_path, "down", registry)
    records = _log(tmp_path, "down")
    assert summary.stop_reason == "backend_error" and summary.iterations == 6
    assert [[e["source"].split("+")[0] for e in r["executions"]] for r in records] == \
        [["llm"], ["llm-fallback"], ["llm-fallback"], [], [], []]
    assert [r["planner"]["status"] for r in records] == ["timeout"] * 3 + ["backend_error"] * 3
    assert summary.backend_errors == 3 and summary.learned_literals > 0
    assert (summary.llm_calls, summary.llm_requests, summary.llm_failed_calls) == (1, 6, 5)
    assert len(provider.requests) == 6 and sleeps == []


def test_the_cli_exits_3_naming_what_is_missing(provider, sleeps, tmp_path, capsys,
                                                monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY")
    out = tmp_path / "nokey"
    code = main(["learn", "grippers", "--config", "llm-random-sampler", "--llm", MODEL,
                 "--api-base", provider.url, "--llm-cache", "off", "--out", str(out),
                 "--quiet"])
    assert code == 3
    err = capsys.readouterr().err
    assert f"psalm: error: LLM {MODEL} has no credentials: set OPENAI_API_KEY" in err
    assert provider.requests == [] and sleeps == []
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "backend_error" and summary["iterations"] == 1
    assert summary["learned_literals"] > 0 and summary["executed_steps"] > 0
    assert (out / "learned-domain.pddl").exists()

    # A provider that answers nothing: the default configuration's sampler stops the run
    # after its first call's retries, before anything is executed.
    monkeypatch.setenv("OPENAI_API_KEY", "sk-dummy")
    provider.script(default=Reply.error(503, "overloaded"))
    out = tmp_path / "dead"
    code = main(["learn", "grippers", "--llm", MODEL, "--api-base", provider.url,
                 "--llm-cache", "off", "--llm-retries", "1", "--out", str(out), "--quiet"])
    assert code == 3
    assert len(provider.requests) == 2 and len(sleeps) == 1
    err = capsys.readouterr().err
    assert "failed after 2 attempts" in err and f"psalm learn --resume {out}" in err
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["llm_requests"], summary["llm_failed_calls"]) == (2, 1)
    # --resume takes new retries: one attempt now.
    assert main(["learn", "--resume", str(out), "--llm-retries", "0", "--quiet"]) == 3
    assert len(provider.requests) == 3 and len(sleeps) == 1


# --------------------------------------------------------------------------- the goal rule


def test_paper_llm_stops_at_the_first_execution_that_reaches_the_goal(registry, tmp_path):
    folder = open_domain("grippers")
    task = folder.task(folder.training_task)
    oracle = OracleModel(folder.domain, task)
    planner = ScriptedPlanner([PlanResult("timeout")])
    config = llm.with_model(named_config("paper-llm"), "psalm-script/oracle", cache="off")
    with script_provider({"oracle": oracle}):
        learner = Learner.create(config.evolve(planner=planner), folder.domain.skeleton(),
                                 task, true_domain=folder.domain, run_dir=tmp_path / "run",
                                 registry=registry)
        summary = learner.run()
    plan = oracle.true_plan()
    assert summary.success and summary.stop_reason == "goal_reached"
    assert summary.iterations == 1 and summary.executed_steps == len(plan) == 6
    assert summary.planner_calls == 0 and planner.seen == []
    (record,) = _log(tmp_path, "run")
    assert record["planner"] == {"status": "skipped", "reason": "goal reached"}
    assert [e["source"] for e in record["executions"]] == ["llm"]
    # The execution was learned from by both generators before the run ended.
    actions = len(folder.domain.actions)
    assert summary.llm_calls == 1 + 2 * actions and summary.recall == 1.0


def test_dropped_answer_items_are_counted_in_the_summary(registry, tmp_path):
    folder = open_domain("grippers")
    task = folder.task(folder.training_task)
    oracle = OracleModel(folder.domain, task, OracleNoise(malformed=0.5), seed=1)
    config = llm.with_model(named_config("llm-random-sampler"), "psalm-script/oracle",
                            cache="off").evolve(max_iterations=2)
    with script_provider({"oracle": oracle}):
        learner = Learner.create(config, folder.domain.skeleton(), task,
                                 true_domain=folder.domain, registry=registry)
        summary = learner.run()
    generator = learner.state.components.generators[1]
    assert summary.llm_dropped_items == sum(generator.report.dropped.values()) > 0
    assert oracle.answered["malformed"] > 0
