"""The HTML page: summary, learned vs true domain, evaluation, belief curves, timeline.

Every piece of text from the run goes through :func:`html.escape`. The stylesheet and the
script are package files inlined into the page, so it opens anywhere, offline, as one file.
"""

from __future__ import annotations

from collections.abc import Iterable
from html import escape
from importlib import resources
from string import Template

from psalm_core.compare import domain_differences
from psalm_core.metrics import undecided_items
from psalm_plugins.report.charts import belief_curves, render_chart
from psalm_plugins.report.comparison import (
    KIND_NAMES,
    ActionComparison,
    LiteralMark,
    compare_actions,
)
from psalm_plugins.report.run import EVALUATION_FILE, RunData
from psalm_plugins.report.timeline import (
    BeliefChange,
    IterationEntry,
    QuietSpan,
    build_timeline,
    visible_steps,
)

# Page-size caps, so that a 1000-iteration run stays a page a browser opens at once.
DETAILED_HEAD, DETAILED_TAIL = 150, 50  # eventful iterations rendered with their details
PLAN_STEPS_SHOWN = 40
QUIET_LINES_SHOWN = 25  # one-line iterations listed inside a folded quiet span
CHANGES_SHOWN = 60  # belief changes listed per iteration


def _asset(name: str) -> str:
    return resources.files("psalm_plugins.report").joinpath(name).read_text(encoding="utf-8")


def _number(value: float | None, digits: int = 3) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _badge(text: str, css: str) -> str:
    return f'<span class="badge {css}">{escape(text)}</span>'


# ---------------------------------------------------------------------------- summary


def _summary_section(run: RunData) -> str:
    s, e = run.summary, run.evaluation
    outcome = (_badge("goal reached", "good") if s["success"]
               else _badge("model learned, goal not sought", "good")
               if s["stop_reason"] == "model_learned"
               else _badge(f"stopped: {s['stop_reason']}", "bad"))
    measures = [
        ("iterations", s["iterations"]),
        ("NES (executed steps)", s["executed_steps"]),
        ("NR (resets)", s["resets"]),
        ("recall", _number(s["recall"])),
        ("precision", _number(s["precision"])),
        ("F1", _number(s["f1"])),
        ("literals learned / true", f"{s['learned_literals']} / {_number(s['true_literals'], 0)}"),
        *([("tasks solved (learned / true)", f"{e['tasks_solved_learned']} / "
            f"{e['tasks_solved_true']} of {e['tasks_total']}")] if e is not None else []),
        ("LLM calls (cached)", f"{s['llm_calls']} ({s['cached_calls']})"),
        ("LLM tokens", f"{s['prompt_tokens']} + {s['completion_tokens']}"),
        ("LLM cost", f"${s['llm_cost_usd']:.4f}"),
        ("planner calls", s["planner_calls"]),
        ("backend errors", s["backend_errors"]),
        ("wall time", f"{s['wall_seconds']:.1f} s"),
    ]
    grid = (f'<div class="card wide"><div class="label">outcome</div><div class="value">'
            f'{outcome}</div></div>'
            + "".join(f'<div class="card"><div class="label">{escape(label)}</div>'
                      f'<div class="value">{escape(str(value))}</div></div>'
                      for label, value in measures))
    notes = ""
    if not run.finished:
        notes = ('<p class="note">The run has not finished (no summary.json): the measures are '
                 'those of its last saved iteration.</p>')
    config = run.state.config.describe()
    config_rows = "".join(f"<tr><th>{escape(str(k))}</th><td><code>{escape(str(v))}</code></td>"
                          "</tr>" for k, v in config.items())
    return (f'<section id="summary"><div class="cards">{grid}</div>{notes}'
            f'{_undecided(s.get("undecided") or {})}'
            f'<details class="config"><summary>configuration <code>'
            f'{escape(str(config["name"]))}</code></summary><table class="kv">{config_rows}'
            f'</table></details></section>')


def _undecided(undecided: dict) -> str:
    """Literals a component could not settle: ``{action: {literal: reason}}``."""
    if not undecided:
        return ""
    items = []
    for action, open_items in sorted(undecided.items()):
        for literal, reason in undecided_items(open_items).items():
            items.append(f"<li><b>{escape(action)}</b> <code>{escape(str(literal))}</code>: "
                         f"{escape(str(reason))}</li>")
    return (f'<div class="undecided"><h3>Undecided literals ({len(items)})</h3>'
            f'<ul>{"".join(items)}</ul></div>')


# ---------------------------------------------------------------------------- domains


def _marks_list(marks: tuple[LiteralMark, ...]) -> str:
    if not marks:
        return '<p class="none">none</p>'
    items = []
    for mark in marks:
        flagged = mark.status in ("missed", "extra")
        belief = "–" if mark.belief is None else f"{mark.belief:.3g}"
        title = "never predicted" if mark.belief is None else f"final belief {belief}"
        items.append(f'<li class="lit {mark.status}" title="{title}">'
                     f'<code>{escape(mark.text)}</code>'
                     f'{_badge(mark.status, mark.status) if flagged else ""}'
                     f'<span class="p">{belief}</span></li>')
    return f'<ul class="lits">{"".join(items)}</ul>'


def _action_card(comparison: ActionComparison) -> str:
    badges = ""
    if comparison.true is not None:
        missed, extra = comparison.count("missed"), comparison.count("extra")
        if missed:
            badges += _badge(f"{missed} missed", "missed")
        if extra:
            badges += _badge(f"{extra} extra", "extra")
        badges = badges or _badge("matches", "good")
    columns = [("learned", comparison.learned)]
    if comparison.true is not None:
        columns.append(("true", comparison.true))
    cells = []
    for title, marks in columns:
        body = "".join(f"<h4>{KIND_NAMES[kind]}</h4>{_marks_list(marks[kind])}"
                       for kind in ("pre", "eff"))
        cells.append(f'<div class="column {title}"><h4 class="column-title">{title}</h4>'
                     f'{body}</div>')
    return (f'<div class="action" id="action-{escape(comparison.name)}"><h3><code>'
            f'{escape(comparison.signature)}</code>{badges}</h3>'
            f'<div class="columns">{"".join(cells)}</div></div>')


def _domain_section(run: RunData) -> str:
    learned, true = run.learned_domain, run.true_domain
    beliefs = run.records[-1]["beliefs"] if run.records else {}
    comparisons = compare_actions(learned, true, beliefs)
    if true is None:
        intro = ('<p class="note">This run has no true domain: the learned domain is shown '
                 'alone.</p>')
        differences = ""
    else:
        lines = domain_differences(true, learned)
        intro = ('<p class="legend-line"><span class="lit match"><code>matching</code></span> '
                 '<span class="lit missed"><code>missed</code></span> in the true domain, not '
                 'learned; <span class="lit extra"><code>extra</code></span> learned, not in '
                 "the true domain. The number is the memory's final belief (– never "
                 "predicted).</p>")
        verdict = (_badge("learned domain equals the true one", "good") if not lines
                   else _badge(_count(len(lines), "difference"), "bad"))
        listing = "".join(f"<li><code>{escape(line)}</code></li>" for line in lines)
        differences = (f'<details class="differences"><summary>{verdict} '
                       f'(as <code>psalm_core.compare</code> lists them)</summary>'
                       f'<ul>{listing}</ul></details>' if lines else f"<p>{verdict}</p>")
    cards = "".join(_action_card(c) for c in comparisons)
    return (f'<section id="domain"><h2>Learned domain{" vs true domain" if true else ""}</h2>'
            f'{intro}{differences}<div class="actions">{cards}</div></section>')


# ---------------------------------------------------------------------------- evaluation


def _evaluation_section(run: RunData) -> str:
    e = run.evaluation
    if e is None:
        return (f'<section id="evaluation"><h2>Evaluation</h2><p class="note">No '
                f'{EVALUATION_FILE} in the run directory; make one with <code>psalm report '
                f'{escape(str(run.path))} --evaluate</code>.</p></section>')
    rows = []
    for task in e["tasks"]:
        cells = []
        for side in ("learned", "true"):
            outcome = task[side]
            css = "good" if outcome["solved"] else "bad"
            length = outcome["plan_length"] if outcome["plan_length"] is not None else "–"
            cells.append(f'<td>{_badge(outcome["status"], css)}</td><td class="num">{length}'
                         f'</td><td class="num">{outcome["seconds"]:.2f}</td>'
                         f'<td class="message">{escape(outcome.get("message") or "")}</td>')
        rows.append(f"<tr><th>{escape(task['task'])}</th>{''.join(cells)}</tr>")
    head = ("<tr><th rowspan=2>task</th><th colspan=4>learned domain</th>"
            "<th colspan=4>true domain</th></tr><tr>"
            + "<th>status</th><th>plan</th><th>s</th><th>message</th>" * 2 + "</tr>")
    return (f'<section id="evaluation"><h2>Evaluation</h2><p>Solved with the learned domain: '
            f'<b>{e["tasks_solved_learned"]}/{e["tasks_total"]}</b>; with the true domain: '
            f'<b>{e["tasks_solved_true"]}/{e["tasks_total"]}</b> (same planner, '
            f'{e["time_limit"]:g} s per task; plans validated in the true domain).</p>'
            f'<table class="evaluation"><thead>{head}</thead><tbody>{"".join(rows)}</tbody>'
            f'</table></section>')


# ---------------------------------------------------------------------------- beliefs


def _beliefs_section(run: RunData) -> str:
    curves = belief_curves(run.records, run.final_literals())
    last = run.records[-1]["iteration"] if run.records else 0
    charts = "".join(
        f'<figure class="belief-chart"><figcaption><code>{escape(action)}</code></figcaption>'
        f'{render_chart(action, action_curves, last, run.threshold)}</figure>'
        for action, action_curves in curves.items())
    if not charts:
        charts = '<p class="note">No literal was ever predicted.</p>'
    return (f'<section id="beliefs"><h2>Belief curves</h2><p class="legend-line">The belief '
            f'of each literal after each iteration. <b>Solid</b>: ends in the learned domain; '
            f'<b>dashed and faded</b>: does not. The dashed grey line is the threshold '
            f'({run.threshold:g}); a dot marks where a literal was first predicted; '
            f'<i>dropped</i>: the memory ruled the literal out.</p>'
            f'<div class="charts">{charts}</div></section>')


# ---------------------------------------------------------------------------- timeline


def _plan(execution: dict) -> str:
    failure = execution.get("failure")
    failed_step = failure["step"] if failure else None
    plan = execution["plan"]
    items = []
    for index in visible_steps(len(plan), failed_step, PLAN_STEPS_SHOWN):
        if index is None:
            items.append('<li class="elided">…</li>')
            continue
        if failed_step is not None and index == failed_step:
            css = "failed"
        elif index < execution["executed_steps"]:
            css = "ok"
        else:
            css = "skipped"
        unsatisfied = ""
        if css == "failed":
            unsatisfied = ('<div class="unsatisfied">unsatisfied preconditions: '
                           + ", ".join(f"<code>{escape(lit)}</code>"
                                       for lit in failure["unsatisfied"]) + "</div>")
        items.append(f'<li value="{index + 1}" class="{css}"><code>{escape(plan[index])}</code>'
                     f'{unsatisfied}</li>')
    return f'<ol class="plan">{"".join(items)}</ol>' if items else '<p class="none">empty plan</p>'


def _execution_outcome(execution: dict) -> str:
    failure = execution.get("failure")
    if execution["goal_reached"]:
        return _badge("goal reached", "good")
    if failure:
        return _badge(f"failed at step {failure['step'] + 1}: {failure['action']}", "bad")
    return _badge("goal not reached", "warn")


def _execution(execution: dict) -> str:
    goals = ""
    if execution["unsatisfied_goals"] and not execution.get("failure"):
        goals = ('<p>unsatisfied goals: ' + ", ".join(
            f"<code>{escape(g)}</code>" for g in execution["unsatisfied_goals"]) + "</p>")
    learned = "".join(f"<li><b>{escape(action)}</b>: " + ", ".join(
        f"<code>{escape(lit)}</code>" for lit in literals) + "</li>"
        for action, literals in sorted(execution["learned"].items()))
    learned = f'<div class="learned">new literals: <ul>{learned}</ul></div>' if learned else ""
    return (f'<div class="execution"><div class="execution-head">'
            f'{_badge(execution["source"] or "unknown source", "source")} '
            f'{_count(len(execution["plan"]), "step")}, {execution["executed_steps"]} executed '
            f'{_execution_outcome(execution)}</div>{_plan(execution)}{goals}{learned}</div>')


def _planner_text(planner: dict) -> str:
    status = planner.get("status", "not called")
    details = []
    if planner.get("plan_length") is not None:
        details.append(f"plan of {planner['plan_length']} steps")
    if planner.get("candidates"):
        details.append(f"{planner['candidates']} candidates")
    if planner.get("seconds") is not None:
        details.append(f"{planner['seconds']:g} s")
    for key in ("reason", "error"):
        if planner.get(key):
            details.append(str(planner[key]))
    return escape(status + (f" ({', '.join(details)})" if details else ""))


def _changes_table(changes: Iterable[BeliefChange], threshold: float) -> str:
    changes = list(changes)
    if not changes:
        return ""
    rows = []
    for change in changes[:CHANGES_SHOWN]:
        before = "new" if change.before is None else f"{change.before:.3g}"
        after = "ruled out" if change.after is None else f"{change.after:.3g}"
        if change.before is None or change.after is None:
            css = "added" if change.before is None else "dropped"
        elif change.changes_membership(threshold):
            css = "entered" if change.after > change.before else "left"
        else:
            css = "drift"
        rows.append(f'<tr class="{css}"><td>{escape(change.action)}</td><td>{change.kind}</td>'
                    f'<td><code>{escape(change.literal)}</code></td>'
                    f'<td class="num">{before} → {after}</td></tr>')
    more = (f'<tr><td colspan=4 class="none">… {len(changes) - CHANGES_SHOWN} more</td></tr>'
            if len(changes) > CHANGES_SHOWN else "")
    return (f'<table class="changes"><thead><tr><th>action</th><th>part</th><th>literal</th>'
            f'<th>belief</th></tr></thead><tbody>{"".join(rows)}{more}</tbody></table>')


def _entry_summary(entry: IterationEntry, threshold: float) -> str:
    record = entry.record
    outcomes = " ".join(f'{_badge(ex["source"] or "?", "source")}{_execution_outcome(ex)}'
                        for ex in record["executions"]) or _badge("nothing executed", "warn")
    added = sum(change.before is None for change in entry.changes)
    dropped = sum(change.after is None for change in entry.changes)
    crossed = sum(change.before is not None and change.after is not None
                  and change.changes_membership(threshold) for change in entry.changes)
    moved = len(entry.changes) - added - dropped - crossed
    learned = [text for count, text in ((added, f"+{_count(added, 'literal')}"),
                                        (dropped, f"{dropped} ruled out"),
                                        (crossed, f"{crossed} crossed the threshold"),
                                        (moved, f"{_count(moved, 'belief')} moved")) if count]
    learned_text = escape(", ".join(learned) or "nothing learned")
    return (f'<span class="it-number">#{record["iteration"]}</span> {outcomes} '
            f'<span class="planner">planner: {escape(record["planner"].get("status", "–"))}'
            f'</span> <span class="learned-count">{learned_text}</span>')


def _entry(entry: IterationEntry, detailed: bool, threshold: float) -> str:
    record = entry.record
    css = "iteration success" if record["success"] else "iteration"
    summary = _entry_summary(entry, threshold)
    if not detailed:
        return (f'<div class="{css} brief" id="it-{record["iteration"]}">{summary} '
                f'<span class="none">(details left out to keep the page small)</span></div>')
    executions = "".join(_execution(ex) for ex in record["executions"])
    body = (f'{executions}<p class="planner-line">planner: {_planner_text(record["planner"])}'
            f'; NES so far {record["executed_steps"]}, NR so far {record["resets"]}, '
            f'{record["learned_literals"]} literals in memory, {record["seconds"]:g} s</p>'
            f'{_changes_table(entry.changes, threshold)}')
    opened = " open" if record["success"] else ""
    return (f'<details class="{css}" id="it-{record["iteration"]}"{opened}><summary>{summary}'
            f'</summary><div class="body">{body}</div></details>')


def _quiet_line(entry: IterationEntry) -> str:
    record = entry.record
    outcomes = "; ".join(
        f"{ex['source']}: " + (f"failed at step {ex['failure']['step'] + 1} "
                               f"{ex['failure']['action']}" if ex.get("failure")
                               else "goal not reached")
        for ex in record["executions"]) or "nothing executed"
    return (f"<li><b>#{record['iteration']}</b> {escape(outcomes)}; planner "
            f"{escape(record['planner'].get('status', '–'))}</li>")


def _span(span: QuietSpan) -> str:
    count = len(span.entries)
    which = (f"iteration {span.first}" if count == 1
             else f"iterations {span.first}–{span.last}")
    statuses = ", ".join(f"{status} ×{n}" for status, n in span.planner_statuses().most_common())
    drift = f", {span.drifted} belief moves, none across the threshold" if span.drifted else ""
    lines = "".join(_quiet_line(e) for e in span.entries[:QUIET_LINES_SHOWN])
    if count > QUIET_LINES_SHOWN:
        lines += f'<li class="none">… {count - QUIET_LINES_SHOWN} more</li>'
    return (f'<details class="quiet"><summary>{escape(which)}: '
            f'{_count(count, "quiet iteration")}, nothing learned, no plan '
            f'(NES +{span.executed_steps}, NR +{span.resets}; planner {escape(statuses)}'
            f'{escape(drift)})</summary><ul>{lines}</ul></details>')


def _timeline_section(run: RunData) -> str:
    timeline = build_timeline(run.records, run.threshold)
    eventful = [item for item in timeline if isinstance(item, IterationEntry)]
    detailed = {id(e) for e in eventful[:DETAILED_HEAD] + eventful[-DETAILED_TAIL:]}
    items = [_entry(item, id(item) in detailed, run.threshold)
             if isinstance(item, IterationEntry) else _span(item) for item in timeline]
    quiet = sum(len(item.entries) for item in timeline if isinstance(item, QuietSpan))
    left_out = len(eventful) - len(detailed)
    note = (f" The details of {left_out} eventful iterations in the middle are left out to keep "
            f"the page small." if left_out > 0 else "")
    return (f'<section id="timeline"><h2>Timeline</h2><p class="legend-line">'
            f'{len(run.records)} iterations: {len(eventful)} shown one by one, {quiet} quiet '
            f'ones folded. Open an iteration to see its plans (<span class="step failed">'
            f'failing step</span>, <span class="step skipped">not executed</span>) and its '
            f'belief changes.{note}</p><div id="timeline-tools" class="tools"></div>'
            f'<div class="timeline">{"".join(items)}</div></section>')


# ---------------------------------------------------------------------------- page


def render_page(run: RunData) -> str:
    s = run.summary
    title = f"psalm report: {s['domain']} {s['task']}"
    subtitle = (f"configuration {s['config']}, seed {s['seed']}, stop rule {s['stop_when']}; "
                f"run directory {run.path}")
    if s.get("continued_from"):
        subtitle += f"; continued from {s['continued_from']}"
    template = Template(_asset("report.html"))
    return template.substitute(
        title=escape(title), subtitle=escape(subtitle), css=_asset("report.css"),
        script=_asset("report.js"), summary=_summary_section(run),
        domain=_domain_section(run), evaluation=_evaluation_section(run),
        beliefs=_beliefs_section(run), timeline=_timeline_section(run))
