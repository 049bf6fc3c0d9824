"""The grids that ship with psalm (``psalm bench NAME``): the paper's tables, figure 4, its
appendix ablations and its continual-learning run, with and without an LLM, and the default
configuration over two benchmark sets.

Entries with ``needs_model`` run only when ``psalm bench`` is given ``--llm MODEL``.
"""

from __future__ import annotations

from psalm_core.config import DEFAULT_CONFIG
from psalm_core.problems import PAPER_TRAINING_TASK
from psalm_plugins.bench.spec import ConfigEntry, Grid

PAPER_DOMAINS = ("barman", "blocksworld", "floortile", "grippers", "storage", "termes",
                 "tyreworld")
# The ipc-dev set: classical domains, most from the IPC, ten tasks each, learned from task 1.
# With the paper's set they make the ``generality`` grid, whose entries name their set.
IPC_DEV_DOMAINS = ("blocks-3op", "driverlog", "freecell", "hanoi", "movie", "mprime",
                   "pipesworld-notankage", "thoughtful-sat14-strips", "tpp", "tsp")
GENERALITY_TASKS = {**{f"llmp/{name}": PAPER_TRAINING_TASK[name] for name in PAPER_DOMAINS},
                    **{f"ipc-dev/{name}": 1 for name in IPC_DEV_DOMAINS}}
# The lowest executed-step counts published that we know of: OLAM
# (Lamanna et al., IJCAI 2021) and, for storage, PSALM with GPT-4.
BEST_PUBLISHED_NES = {"barman": 781, "blocksworld": 20, "floortile": 85, "grippers": 11,
                      "storage": 14}


def _llm(label: str, base: str, **overrides) -> ConfigEntry:
    return ConfigEntry(label=label, base=base, overrides=overrides, needs_model=True)


def _ablation(parameter: str, field: str, values: tuple[int, ...], random: bool = True
              ) -> tuple[ConfigEntry, ...]:
    """One entry per value, for the random sampler (when the parameter concerns it) and for
    PSALM with an LLM."""
    entries = []
    if random:
        entries += [ConfigEntry(label=f"random {parameter}={v}", base="paper-random",
                                overrides={field: v}, series="random", x=v) for v in values]
    entries += [ConfigEntry(label=f"psalm {parameter}={v}", base="paper-llm",
                            overrides={field: v}, needs_model=True, series="psalm", x=v)
                for v in values]
    return tuple(entries)


SHIPPED_GRIDS: dict[str, Grid] = {
    grid.name: grid for grid in (
        Grid(name="default", domains=PAPER_DOMAINS, configs=(DEFAULT_CONFIG,),
             anchors=BEST_PUBLISHED_NES,
             description=f"the default configuration of psalm learn ({DEFAULT_CONFIG}) on "
                         "the seven reference domains"),
        Grid(name="explore", domains=PAPER_DOMAINS,
             configs=("explore", "explore-lean", _llm("explore-llm", "explore-llm"),
                      _llm("explore-llm-prior", "explore-llm-prior")),
             anchors=BEST_PUBLISHED_NES,
             description="active exploration on the seven reference domains"),
        Grid(name="nollm", domains=PAPER_DOMAINS,
             configs=("explore", "explore-lean", "paper-random"),
             anchors=BEST_PUBLISHED_NES,
             description="exploration beside the paper's random baseline"),
        Grid(name="table2", domains=PAPER_DOMAINS,
             configs=(_llm("PSALM", "paper-llm"), ConfigEntry("random", "paper-random"),
                      ConfigEntry("explore", "explore")),
             description="paper tables 2 and 3: plan success rate and action-semantics "
                         "accuracy over the 20 tasks"),
        Grid(name="figure4", domains=PAPER_DOMAINS,
             configs=(_llm("PSALM", "paper-llm"), _llm("w/o LLM TS", "llm-random-sampler"),
                      _llm("w/o LLM ASG", "llm-no-llm-asg"),
                      _llm("w/o rule ASG", "llm-no-rules"),
                      _llm("w/o prospection", "llm-no-prospection"),
                      ConfigEntry("random", "paper-random")),
             description="paper figure 4: executed steps of PSALM and its ablations"),
        Grid(name="no-errors", domains=PAPER_DOMAINS,
             configs=(ConfigEntry("explore", "explore"),
                      ConfigEntry("explore errors=first", "explore", {"errors": "first"}),
                      ConfigEntry("explore errors=none", "explore", {"errors": "none"}),
                      _llm("PSALM w/o errors", "llm-no-errors")),
             anchors=BEST_PUBLISHED_NES,
             description="paper 5.4: learning when failures say less (the first reason, or "
                         "none), with and without a model"),
        Grid(name="ablation-v", domains=PAPER_DOMAINS,
             configs=_ablation("v", "prospection_steps", (0, 1, 5, 10)),
             description="appendix: prospection steps v"),
        Grid(name="ablation-l", domains=PAPER_DOMAINS,
             configs=_ablation("l", "trajectories_per_iteration", (1, 3, 5)),
             description="appendix: sampled trajectories per iteration l"),
        Grid(name="ablation-k", domains=PAPER_DOMAINS,
             configs=_ablation("k", "candidate_trajectories", (0, 1, 3), random=False),
             description="appendix: candidate trajectories k shown to the LLM sampler "
                         "(the random sampler ignores k)"),
        Grid(name="ablation-g", domains=PAPER_DOMAINS,
             configs=_ablation("g", "failed_trajectories", (0, 1, 5), random=False),
             description="appendix: failed trajectories g shown to the LLM sampler "
                         "(the random sampler ignores g)"),
        Grid(name="generality", domains=tuple(GENERALITY_TASKS), configs=(DEFAULT_CONFIG,),
             tasks=GENERALITY_TASKS, anchors=BEST_PUBLISHED_NES,
             description=f"the default configuration ({DEFAULT_CONFIG}) on the 17 domains "
                         "of shared/benchmarks/llmp and ipc-dev, with time and peak memory "
                         "per learn run"),
        Grid(name="continual-storage", domains=("storage",),
             configs=(ConfigEntry("random", "paper-random"), ConfigEntry("explore", "explore"),
                      ConfigEntry("explore-lean", "explore-lean"),
                      _llm("PSALM", "paper-llm")),
             chain=(1, 2, 3),
             description="appendix A.1: storage learned from task 1, then 2, then 3"),
    )
}
