"""PNG plots of a grid's rows (matplotlib, imported only here): NES and NR per domain per
configuration with the spread over seeds, and ablation curves for entries with an ``x``."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path

from psalm_core.errors import ConfigError
from psalm_plugins.bench.tables import _cells


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise ConfigError("plots need matplotlib: pip install 'psalm-planning[plots]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _spread(rows: list[dict], column: str) -> tuple[float, float, float] | None:
    values = sorted(row[column] for row in rows if row["status"] == "ok")
    if not values:
        return None
    return statistics.median(values), values[0], values[-1]


def bar_plot(rows: Sequence[dict], column: str, label: str, path: Path) -> Path:
    """Median ``column`` per domain (groups) and configuration (bars), whiskers min to max;
    hatched bars had a seed that did not reach the goal."""
    plt = _pyplot()
    labels, domains, groups, _ = _cells(rows)
    width = 0.8 / max(1, len(labels))
    figure, axes = plt.subplots(figsize=(max(6.0, 1.3 * len(domains) + 2), 4.2))
    for index, config in enumerate(labels):
        xs, heights, low, high, hatches = [], [], [], [], []
        for position, domain in enumerate(domains):
            cell_rows = groups.get((config, domain), [])
            spread = _spread(cell_rows, column)
            if spread is None:
                continue
            median, lowest, highest = spread
            xs.append(position - 0.4 + width * (index + 0.5))
            heights.append(max(median, 0.5))
            low.append(max(median, 0.5) - max(lowest, 0.5))
            high.append(max(highest, 0.5) - max(median, 0.5))
            hatches.append("//" if any(not r["success"] for r in cell_rows
                                       if r["status"] == "ok") else "")
        bars = axes.bar(xs, heights, width * 0.95, yerr=[low, high], capsize=2, label=config)
        for bar, hatch in zip(bars, hatches):
            bar.set_hatch(hatch)
    axes.set_xticks(range(len(domains)), domains, rotation=20)
    axes.set_yscale("log")
    axes.set_ylim(bottom=0.5)
    axes.set_ylabel(f"{label} (log scale)")
    axes.set_title(f"{label}: median over seeds, whiskers min to max\n"
                   "hatched: a seed did not reach the goal", fontsize=9)
    axes.legend(fontsize=8)
    axes.grid(axis="y", alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


PARAMETER_NAMES = {"prospection_steps": "v, prospection steps",
                   "trajectories_per_iteration": "l, sampled trajectories",
                   "candidate_trajectories": "k, candidate trajectories",
                   "failed_trajectories": "g, failed trajectories"}


def _varied_parameter(rows: Sequence[dict]) -> str:
    """The name of the parameter that the rows' ``x`` stands for, when one matches it."""
    for column, name in PARAMETER_NAMES.items():
        if all(row.get(column) == row["x"] for row in rows):
            return name
    return "x"


def ablation_plot(rows: Sequence[dict], column: str, label: str, path: Path) -> Path:
    """One panel per domain: ``column`` against the entries' ``x``, one line per series; a
    red cross marks a point where a seed did not reach the goal."""
    plt = _pyplot()
    domains = sorted({row["domain"] for row in rows}, key=[r["domain"] for r in rows].index)
    series = sorted({row["series"] for row in rows})
    columns = min(4, len(domains))
    lines = (len(domains) + columns - 1) // columns
    figure, panels = plt.subplots(lines, columns, figsize=(3.2 * columns, 2.8 * lines),
                                  squeeze=False)
    for panel, domain in zip(panels.flat, domains):
        for name in series:
            points = {}
            for row in rows:
                if row["domain"] == domain and row["series"] == name:
                    points.setdefault(row["x"], []).append(row)
            xs = sorted(points)
            spreads = [_spread(points[x], column) for x in xs]
            kept = [(x, s) for x, s in zip(xs, spreads) if s is not None]
            if not kept:
                continue
            panel.plot([x for x, _ in kept], [s[0] for _, s in kept], marker="o", label=name)
            panel.fill_between([x for x, _ in kept], [s[1] for _, s in kept],
                               [s[2] for _, s in kept], alpha=0.2)
            missed = [(x, s[0]) for x, s in kept
                      if any(not r["success"] for r in points[x] if r["status"] == "ok")]
            if missed:
                panel.plot([x for x, _ in missed], [y for _, y in missed], "x", color="red",
                           markersize=9)
        panel.set_title(domain, fontsize=9)
        panel.set_yscale("log")
        panel.set_ylim(bottom=0.5)
        panel.grid(alpha=0.3)
    for panel in list(panels.flat)[len(domains):]:
        panel.set_visible(False)
    panels.flat[0].legend(fontsize=8)
    figure.supylabel(label)
    figure.supxlabel(f"{_varied_parameter(rows)} (red cross: a seed did not reach the goal)",
                     fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def write_plots(rows: Sequence[dict], out: Path) -> list[Path]:
    """``nes.png`` and ``nr.png``, and ``ablation-nes.png`` when the grid is an ablation."""
    rows = list(rows)
    if not any(row["status"] == "ok" for row in rows):
        return []
    written = [bar_plot(rows, "nes", "executed steps (NES)", out / "nes.png"),
               bar_plot(rows, "nr", "resets (NR)", out / "nr.png")]
    if any(row.get("x") is not None for row in rows):
        ablation_rows = [row for row in rows if row.get("x") is not None]
        written.append(ablation_plot(ablation_rows, "nes", "executed steps (NES)",
                                     out / "ablation-nes.png"))
    return written
