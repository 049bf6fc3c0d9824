"""Markdown tables of a grid's rows, in the layout of the paper's tables 2 and 3 (one row per
configuration, one column per domain), and of figure 4 and the ablations (executed steps); one
table per domain and configuration says what a run missed and what learning cost."""

from __future__ import annotations

import statistics
from collections.abc import Callable, Sequence


def group_label(row: dict, chained: bool) -> str:
    return f"{row['config']} (task {row['task']})" if chained else row["config"]


def _ordered(values) -> list:
    seen: list = []
    for value in values:
        if value not in seen:
            seen.append(value)
    return seen


def _cells(rows: Sequence[dict]) -> tuple[list[str], list[str], dict, bool]:
    chained = any(row.get("continued_from") for row in rows)
    labels = _ordered(group_label(row, chained) for row in rows)
    domains = _ordered(row["domain"] for row in rows)
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        groups.setdefault((group_label(row, chained), row["domain"]), []).append(row)
    return labels, domains, groups, chained


def _table(rows: Sequence[dict], value: Callable[[list[dict]], str], first: str = "config",
           extra: Sequence[tuple[str, Callable[[list[dict]], str]]] = ()) -> str:
    labels, domains, groups, _ = _cells(rows)
    lines = [f"| {first} | " + " | ".join(domains) + " |",
             "|---" + "|---:" * len(domains) + "|"]
    for label in labels:
        lines.append(f"| {label} | " + " | ".join(
            value(groups.get((label, domain), [])) for domain in domains) + " |")
    for label, function in extra:
        lines.append(f"| {label} | " + " | ".join(
            function([r for (_, d), rs in groups.items() if d == domain for r in rs])
            for domain in domains) + " |")
    return "\n".join(lines)


def _ok(rows: list[dict]) -> list[dict]:
    return [row for row in rows if row["status"] == "ok"]


def _missing(rows: list[dict]) -> str | None:
    if not rows:
        return "-"
    if not _ok(rows):
        return "error"
    return None


def success_rate(rows: list[dict], which: str = "solved_learned") -> str:
    """Mean over seeds of the share of tasks solved, in percent (paper table 2)."""
    missing = _missing(rows)
    if missing:
        return missing
    rates = [100 * row[which] / row["tasks_total"] for row in _ok(rows) if row["tasks_total"]]
    return f"{statistics.mean(rates):.0f}" if rates else "-"


def percent(column: str) -> Callable[[list[dict]], str]:
    def cell(rows: list[dict]) -> str:
        missing = _missing(rows)
        if missing:
            return missing
        values = [row[column] for row in _ok(rows) if row[column] is not None]
        return f"{100 * statistics.mean(values):.1f}" if values else "-"
    return cell


def median_range(column: str, stars: bool = True) -> Callable[[list[dict]], str]:
    """Median over seeds, with the range when the seeds differ; with ``stars``, a star marks
    each seed that did not reach the goal."""
    def cell(rows: list[dict]) -> str:
        missing = _missing(rows)
        if missing:
            return missing
        ok = _ok(rows)
        values = sorted(row[column] for row in ok)
        text = f"{statistics.median(values):g}"
        if values[0] != values[-1]:
            text += f" ({values[0]}-{values[-1]})"
        failed = sum(not row["success"] for row in ok) if stars else 0
        return text + ("*" * failed)
    return cell


def total(column: str) -> Callable[[list[dict]], str]:
    """Sum over seeds; "-" when no row has the column (rows written before it existed)."""
    def cell(rows: list[dict]) -> str:
        missing = _missing(rows)
        if missing:
            return missing
        values = [row[column] for row in _ok(rows) if row.get(column) is not None]
        return str(sum(values)) if values else "-"
    return cell


def largest(column: str) -> Callable[[list[dict]], str]:
    """Maximum over seeds, one decimal."""
    def cell(rows: list[dict]) -> str:
        missing = _missing(rows)
        if missing:
            return missing
        values = [row[column] for row in _ok(rows) if row.get(column) is not None]
        return f"{max(values):.1f}" if values else "-"
    return cell


def solved(rows: list[dict]) -> str:
    """Tasks solved with the learned domain / with the true domain / all (medians)."""
    ok = _ok(rows)
    if not ok or not ok[0].get("tasks_total"):
        return "-"
    return (f"{median_range('solved_learned', False)(rows)}/"
            f"{median_range('solved_true', False)(rows)}/{ok[0]['tasks_total']}")


def goal_reached(rows: list[dict]) -> str:
    missing = _missing(rows)
    if missing:
        return missing
    ok = _ok(rows)
    return f"{sum(row['success'] for row in ok)}/{len(ok)}"


def overview(rows: Sequence[dict], anchors: dict | None = None) -> str:
    """One line per domain and configuration with every measure (medians over seeds)."""
    labels, domains, groups, _ = _cells(rows)
    head = ("| domain | config | seeds | goal | NES | best published NES | NR | recall | "
            "precision | undecided | solved learned/true/all |")
    lines = [head, "|---|---|---:" + "|---:" * 8 + "|"]
    for domain in domains:
        for label in labels:
            cell_rows = groups.get((label, domain), [])
            if not cell_rows:
                continue
            lines.append(
                f"| {domain} | {label} | {len(cell_rows)} | {goal_reached(cell_rows)} | "
                f"{median_range('nes')(cell_rows)} | {(anchors or {}).get(domain, '-')} | "
                f"{median_range('nr')(cell_rows)} | {percent('recall')(cell_rows)} | "
                f"{percent('precision')(cell_rows)} | "
                f"{median_range('undecided', False)(cell_rows)} | "
                f"{solved(cell_rows)} |")
    return "\n".join(lines)


GAPS_AND_COST_NOTE = (
    "Missed unproven: true literals a run missed without a proof that no execution of its task "
    "decides them, summed over seeds. Learn seconds and peak memory are the largest over seeds: "
    "the peak resident memory of the process while it learned, and of the largest planner or "
    "VAL run it waited for (known only when a cell has a process of its own, as with the local "
    "engine). Time limits hit: wall-clock safety nets that fired, summed over seeds; where not "
    "zero, a less loaded machine may give other counts.")


def gaps_and_cost(rows: Sequence[dict]) -> str:
    """One line per domain and configuration: the goal, the steps, the true literals missed
    without a proof that the task cannot decide them, the tasks solved, and what learning
    cost in time and memory."""
    labels, domains, groups, _ = _cells(rows)
    head = ("| domain | config | goal | NES | missed unproven | solved learned/true/all | "
            "learn s (max) | peak MB (max) | subprocess peak MB (max) | time limits hit |")
    lines = [head, "|---|---" + "|---:" * 8 + "|"]
    columns = (goal_reached, median_range("nes"), total("missed_unproven"), solved,
               largest("learn_seconds"), largest("learn_peak_mb"),
               largest("learn_subprocess_peak_mb"), total("time_limits_hit"))
    for domain in domains:
        for label in labels:
            cell_rows = groups.get((label, domain), [])
            if cell_rows:
                lines.append(f"| {domain} | {label} | "
                             + " | ".join(column(cell_rows) for column in columns) + " |")
    return "\n".join(lines)


def notes(rows: Sequence[dict]) -> str:
    """A line per seed that missed the goal or learned a literal wrong."""
    found = []
    for row in _ok(list(rows)):
        if not row["success"]:
            found.append(f"- {row['cell']}: stopped ({row['stop_reason']}) after "
                         f"{row['iterations']} iterations without reaching the goal")
        if row.get("missed_detail") or row.get("extra_detail"):
            found.append(f"- {row['cell']}: missed {row.get('missed_detail') or 'nothing'}; "
                         f"extra {row.get('extra_detail') or 'nothing'}")
    return "\n".join(found)


def grid_tables(rows: Sequence[dict], title: str = "", anchors: dict | None = None) -> str:
    """All tables of a grid as one Markdown document; ``anchors`` (published NES per domain)
    make a last row of the NES table."""
    if not rows:
        return f"# {title}\n\nNo cells have finished.\n"
    seeds = sorted({row["seed"] for row in rows})
    parts = [f"# {title}" if title else "", f"{len(rows)} cells; seeds "
             f"{', '.join(map(str, seeds))}; values are over seeds (mean for rates, median and "
             "range for counts; each * is a seed that did not reach the goal)."]
    parts += ["## Overview (percent for recall and precision)", overview(rows, anchors),
              f"## Gaps and cost of learning\n\n{GAPS_AND_COST_NOTE}", gaps_and_cost(rows)]
    evaluated = [row for row in _ok(list(rows)) if row.get("tasks_total")]
    if evaluated:
        limit = evaluated[0]["time_limit"]
        parts += [f"## Plan success rate (%) over each domain's tasks (paper table 2)\n\n"
                  f"The learned domain plans every task (Fast Downward, {limit:g} s); VAL checks "
                  "each plan on the true domain. The last row is the true domain with the same "
                  "planner and limit.",
                  _table(rows, success_rate,
                         extra=[("true domain", lambda rs: success_rate(rs, "solved_true"))])]
    parts += ["## Action-semantics accuracy: recall (%) (paper table 3)",
              _table(rows, percent("recall")),
              "## Precision (%)", _table(rows, percent("precision")),
              "## Executed steps NES (paper figure 4)",
              _table(rows, median_range("nes"), extra=[
                  ("best published", lambda rs: str((anchors or {}).get(rs[0]["domain"], "-"))
                   if rs else "-")] if anchors else ()),
              "## Resets NR", _table(rows, median_range("nr")),
              "## Goal reached on the training task (seeds)", _table(rows, goal_reached),
              "## Undecided literals when the run ended",
              _table(rows, median_range("undecided", False))]
    if any(row.get("llm_calls") for row in rows):
        parts += ["## LLM calls", _table(rows, median_range("llm_calls")),
                  "## LLM cost (USD, median)", _table(rows, median_range("llm_cost_usd"))]
    remarks = notes(rows)
    if remarks:
        parts += ["## Seeds that missed the goal or a literal", remarks]
    failed = [row for row in rows if row["status"] != "ok"]
    if failed:
        parts += ["## Failed cells", "\n".join(f"- {row['cell']}: {row['error']}"
                                               for row in failed)]
    return "\n\n".join(part for part in parts if part) + "\n"
