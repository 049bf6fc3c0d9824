"""Models that answer from a script, served through litellm itself, for tests without a network.

``script_provider({"name": model})`` registers the provider ``psalm-script`` in litellm
(``litellm.custom_provider_map``), so that ``LLMClient(model="psalm-script/name")`` goes
through ``litellm.completion`` exactly as it would for a hosted or local model: the same
exceptions, the same usage and cost accounting. Two kinds of model:

- :class:`ScriptedModel`: a queue of answers, and the history of prompts;
- :class:`OracleModel`: answers with a true domain's semantics for the action a prompt asks
  about, and with a true plan for a plan prompt, under configurable :class:`OracleNoise`
  (literals dropped, wrong literals added, malformed replies, server errors, timeouts).

Importing this module does not import litellm; entering ``script_provider`` does.
"""

from __future__ import annotations

import collections
import contextlib
import hashlib
import random
import re
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import attrs

from psalm_core.pddl_io import render_domain
from psalm_core.registry import Registry, get_plugin_manager
from psalm_core.types import (
    ActionSchema,
    ActionSemantics,
    Atom,
    Domain,
    GroundAction,
    Literal,
    Semantics,
    Task,
)
from psalm_plugins.llm.client import import_litellm

PROVIDER = "psalm-script"

# Queue items that raise instead of answering (litellm's own exception classes).
RATE_LIMIT = "<<rate_limit>>"
TIMEOUT = "<<timeout>>"
SERVER_ERROR = "<<server_error>>"
AUTH_ERROR = "<<auth_error>>"
SPECIAL = (RATE_LIMIT, TIMEOUT, SERVER_ERROR, AUTH_ERROR)

_ASKED_PART = re.compile(r"Predict the (preconditions|effects) of the action `([^`]+)`")


def raise_special(item: str, model: str) -> None:
    litellm = import_litellm()
    if item == RATE_LIMIT:
        raise litellm.RateLimitError("scripted rate limit", llm_provider=PROVIDER, model=model)
    if item == TIMEOUT:
        raise litellm.Timeout("scripted timeout", model=model, llm_provider=PROVIDER)
    if item == SERVER_ERROR:
        raise litellm.InternalServerError("scripted server error", llm_provider=PROVIDER,
                                          model=model)
    if item == AUTH_ERROR:
        raise litellm.AuthenticationError("scripted bad key", llm_provider=PROVIDER, model=model)


@attrs.define
class ScriptedModel:
    """Answers with the next item of ``answers`` (then ``default``); keeps every prompt.

    An item may be one of ``RATE_LIMIT``, ``TIMEOUT``, ``SERVER_ERROR``, ``AUTH_ERROR`` (raised
    as litellm's exception) or a callable ``item(prompt) -> str``.
    """

    answers: list[Any] = attrs.field(factory=list, converter=list)
    default: str = ""
    prompts: list[str] = attrs.field(factory=list)

    def answer(self, messages: Sequence[Mapping[str, str]], model: str = "") -> str:
        prompt = messages[-1]["content"]
        self.prompts.append(prompt)
        item = self.answers.pop(0) if self.answers else self.default
        if callable(item):
            item = item(prompt)
        if item in SPECIAL:
            raise_special(item, model)
        return item


@attrs.frozen
class OracleNoise:
    """Probabilities of each kind of mistake, per literal (drop, add) or per answer."""

    drop: float = 0.0
    add: float = 0.0
    malformed: float = 0.0
    error: float = 0.0
    timeout: float = 0.0

    @classmethod
    def level(cls, noise: float) -> OracleNoise:
        """One knob for benchmarks: literals dropped and added with probability ``noise``,
        malformed answers half as often, errors and timeouts a quarter as often each."""
        return cls(drop=noise, add=noise, malformed=noise / 2, error=noise / 4,
                   timeout=noise / 4)


_MALFORMED = (
    "",
    "I am not sure what you mean. Could you rephrase the question?",
    "```pddl\n(and (clear ?x\n(on ?x ?y)\n",
    "(:precondition (and (is-free ?a) (exists (?b) (on ?a ?b)))))",
    "The answer is: ((( )))",
)


@attrs.define
class OracleModel:
    """Answers from the true domain: the asked action's preconditions or effects, or a plan.

    Which action and part a prompt asks for is read from the sentence the bundled templates
    end with ("Predict the preconditions of the action `pickup`"). Plan prompts are answered
    with a plan of the true domain found by ``planner`` (breadth first by default), from the
    initial state ("Candidate: 0"). Every random choice is seeded by the prompt and how often it
    was asked, so a run is repeatable and a retried prompt gets a fresh draw.
    """

    domain: Domain
    task: Task | None = None
    noise: OracleNoise = OracleNoise()
    seed: int = 0
    planner: Any = None
    prompts: list[str] = attrs.field(factory=list)
    asked: collections.Counter = attrs.field(factory=collections.Counter)
    answered: collections.Counter = attrs.field(factory=collections.Counter)
    _plan: tuple[GroundAction, ...] | None = None

    def _rng(self, prompt: str) -> random.Random:
        key = hashlib.sha256(prompt.encode()).hexdigest()
        self.asked[key] += 1
        return random.Random(f"{self.seed}|{key}|{self.asked[key]}")

    def answer(self, messages: Sequence[Mapping[str, str]], model: str = "") -> str:
        prompt = messages[-1]["content"]
        self.prompts.append(prompt)
        rng = self._rng(prompt)
        noise = self.noise
        if rng.random() < noise.error:
            self.answered["error"] += 1
            raise_special(rng.choice((SERVER_ERROR, RATE_LIMIT)), model)
        if rng.random() < noise.timeout:
            self.answered["timeout"] += 1
            raise_special(TIMEOUT, model)
        if rng.random() < noise.malformed:
            self.answered["malformed"] += 1
            return rng.choice(_MALFORMED)
        asked = _ASKED_PART.search(prompt)
        if asked:
            self.answered[asked.group(1)] += 1
            return self._semantics_answer(asked.group(2), asked.group(1), rng)
        if "Write the PDDL domain file" in prompt:
            self.answered["domain"] += 1
            return self._domain_answer(rng)
        if "a plan that reaches the goal" in prompt.lower():
            self.answered["plan"] += 1
            return self._plan_answer(rng)
        self.answered["unknown"] += 1
        return "I cannot tell what is asked."

    # ------------------------------------------------------------------ answers

    def _noisy(self, schema: ActionSchema, true: frozenset[Literal], rng: random.Random,
               negative_ok: bool) -> list[Literal]:
        kept = [lit for lit in sorted(true) if rng.random() >= self.noise.drop]
        if rng.random() < self.noise.add:
            wrong = self._wrong_literal(schema, true, rng, negative_ok)
            if wrong is not None:
                kept.append(wrong)
        return kept

    def _wrong_literal(self, schema: ActionSchema, true: frozenset[Literal],
                       rng: random.Random, negative_ok: bool) -> Literal | None:
        """A well-formed literal over the action's parameters that is not a true one."""
        options = []
        names = [(p.name, p.type) for p in schema.parameters] + \
                [(c.name, c.type) for c in self.domain.constants]
        for pred in self.domain.predicates:
            pools = [[n for n, t in names if self.domain.is_subtype(t, p.type)]
                     for p in pred.parameters]
            if any(not pool for pool in pools):
                continue
            for _ in range(3):
                atom = Atom(pred.name, tuple(rng.choice(pool) for pool in pools))
                for positive in ((True, False) if negative_ok else (True,)):
                    literal = Literal(atom, positive)
                    if literal not in true and literal.negate() not in true:
                        options.append(literal)
        return rng.choice(sorted(set(options))) if options else None

    def _semantics_answer(self, action: str, part: str, rng: random.Random) -> str:
        try:
            schema = self.domain.action(action)
        except KeyError:
            return "There is no such action."
        true = (schema.semantics.preconditions if part == "preconditions"
                else schema.semantics.effects)
        literals = self._noisy(schema, true, rng, negative_ok=part == "effects")
        body = "\n".join(str(lit) for lit in literals)
        return f"The {part} of {action} are:\n```pddl\n{body}\n```\n"

    def true_plan(self) -> tuple[GroundAction, ...]:
        if self._plan is None:
            if self.task is None:
                self._plan = ()
            else:
                from psalm_core.testing import BreadthFirstPlanner

                planner = self.planner or BreadthFirstPlanner()
                result = planner.plan(self.domain, self.task, 60.0)
                self._plan = tuple(result.plan or ())
        return self._plan

    def _plan_answer(self, rng: random.Random) -> str:
        plan = list(self.true_plan())
        if plan and rng.random() < self.noise.drop:
            plan = plan[:rng.randrange(len(plan))]
        if rng.random() < self.noise.add:
            plan.insert(rng.randrange(len(plan) + 1) if plan else 0,
                        GroundAction("teleport", ("everything",)))
        body = "\n".join(str(a) for a in plan)
        return f"Starting from the initial state.\nCandidate: 0\n```pddl\n{body}\n```\n"

    def _domain_answer(self, rng: random.Random) -> str:
        semantics = {}
        for schema in self.domain.actions:
            semantics[schema.name] = ActionSemantics(
                self._noisy(schema, schema.semantics.preconditions, rng, negative_ok=False),
                self._noisy(schema, schema.semantics.effects, rng, negative_ok=True))
        domain = self.domain.with_semantics(Semantics(semantics))
        return f"Here is the domain.\n```pddl\n{render_domain(domain)}```\n"


@contextlib.contextmanager
def script_provider(models: Mapping[str, Any],
                    price_per_token: float | None = None) -> Iterator[dict[str, Any]]:
    """Serve ``models`` as ``psalm-script/<name>`` through litellm while the block runs.

    A model is any object with ``answer(messages, model) -> str``. With ``price_per_token``
    each model is registered in litellm's price map, so ``completion_cost`` (and budgets in
    dollars) work as for a hosted model.
    """
    litellm = import_litellm()
    from litellm import CustomLLM

    table = dict(models)

    class ScriptProvider(CustomLLM):
        def _answer(self, model: str, messages: list) -> str:
            name = model.split("/", 1)[-1]
            if name not in table:
                raise litellm.NotFoundError(f"no scripted model {name!r}; known: "
                                            f"{', '.join(sorted(table))}",
                                            model=model, llm_provider=PROVIDER)
            return table[name].answer(messages, model=model)

        def completion(self, model, messages, api_base, custom_prompt_dict, model_response,
                       *args: Any, **kwargs: Any):
            text = self._answer(model, messages)
            model_response.choices[0].message.content = text
            model_response.model = f"{PROVIDER}/{model.split('/', 1)[-1]}"
            prompt_tokens = sum(len(m.get("content") or "") for m in messages) // 4 + 1
            usage = litellm.Usage(prompt_tokens=prompt_tokens,
                                  completion_tokens=len(text) // 4 + 1,
                                  total_tokens=prompt_tokens + len(text) // 4 + 1)
            model_response.usage = usage
            return model_response

        async def acompletion(self, model, messages, api_base, custom_prompt_dict,
                              model_response, *args: Any, **kwargs: Any):
            return self.completion(model, messages, api_base, custom_prompt_dict,
                                   model_response, *args, **kwargs)

    if price_per_token is not None:
        litellm.register_model({f"{PROVIDER}/{name}": {
            "input_cost_per_token": price_per_token, "output_cost_per_token": price_per_token,
            "litellm_provider": PROVIDER, "mode": "chat"} for name in table})
    entry = {"provider": PROVIDER, "custom_handler": ScriptProvider()}
    previous = list(litellm.custom_provider_map)
    litellm.custom_provider_map = [e for e in previous if e.get("provider") != PROVIDER] + [entry]
    try:
        yield table
    finally:
        litellm.custom_provider_map = previous


def registry_with_llm() -> Registry:
    """The installed plugins' registry with this plugin in it, also where its entry point is
    not installed (a checkout run from its folder)."""
    import psalm_plugins.llm as llm

    pm = get_plugin_manager()
    if pm.get_plugin("llm") is None:
        pm.register(llm, name="llm")
    return Registry.from_plugin_manager(pm)
