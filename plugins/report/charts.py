"""Belief curves as inline SVG: per action, the probability of each literal over iterations.

A belief changes only during an iteration, so a curve is a step line: flat between iterations,
one vertical move where it changed. Only the changes are kept as points, so a 1000-iteration
run costs no more than its number of belief changes. Literals that end in the learned domain
are solid; the others are dashed and faded. Curves are
drawn a pixel or two apart, so that literals with equal beliefs (all those the rules settle at
1) stay visible as a bundle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from html import escape

import attrs

# Colour-blind-safe categorical palette (Okabe-Ito, then Tol's muted colours).
PALETTE = ("#0072b2", "#e69f00", "#009e73", "#cc79a7", "#56b4e9", "#d55e00", "#332288",
           "#117733", "#882255", "#999933", "#44aa99", "#aa4499")
WIDTH, HEIGHT = 600, 210
MARGIN_LEFT, MARGIN_RIGHT, MARGIN_TOP, MARGIN_BOTTOM = 40, 14, 14, 28
MAX_OFFSET = 6.0  # pixels between the outermost curves of a bundle


@attrs.frozen
class Curve:
    kind: str  # "pre" or "eff"
    literal: str
    points: tuple[tuple[int, float], ...]  # (iteration, belief after it), at changes only
    last_iteration: int  # the last iteration the literal was in memory
    ends_true: bool  # in the learned domain
    dropped: bool  # left the memory before the end

    @property
    def label(self) -> str:
        return f"{self.kind} {self.literal}"

    @property
    def final(self) -> float:
        return self.points[-1][1]


def belief_curves(records: Sequence[dict], final: set[tuple[str, str, str]]
                  ) -> dict[str, list[Curve]]:
    """Per action, one curve per literal that was ever in memory, in order of appearance.

    :param final: ``(action, kind, literal)`` of the literals in the learned domain.
    """
    points: dict[tuple[str, str, str], list[tuple[int, float]]] = {}
    seen_at: dict[tuple[str, str, str], int] = {}
    for record in records:
        number = record["iteration"]
        for action, kinds in record["beliefs"].items():
            for kind in ("pre", "eff"):
                for literal, p in kinds.get(kind, {}).items():
                    key = (action, kind, literal)
                    series = points.setdefault(key, [])
                    if not series or series[-1][1] != p:
                        series.append((number, p))
                    seen_at[key] = number
    last = records[-1]["iteration"] if records else 0
    curves: dict[str, list[Curve]] = {}
    for key, series in points.items():
        action, kind, literal = key
        curves.setdefault(action, []).append(Curve(
            kind, literal, tuple(series), seen_at[key], ends_true=key in final,
            dropped=seen_at[key] < last))
    return dict(sorted(curves.items()))


def _ticks(last: int) -> list[int]:
    """About six round iteration numbers from 0 to ``last``."""
    if last <= 0:
        return [0]
    raw = last / 6
    magnitude = 10 ** math.floor(math.log10(raw)) if raw >= 1 else 1
    step = next(m * magnitude for m in (1, 2, 5, 10) if m * magnitude >= raw)
    return list(range(0, last + 1, max(1, int(step))))


def render_chart(action: str, curves: Sequence[Curve], last_iteration: int,
                 threshold: float) -> str:
    """One SVG chart with a legend of the action's literals."""
    span = max(1, last_iteration)
    plot_w = WIDTH - MARGIN_LEFT - MARGIN_RIGHT
    plot_h = HEIGHT - MARGIN_TOP - MARGIN_BOTTOM

    def x(iteration: float) -> float:
        return round(MARGIN_LEFT + plot_w * iteration / span, 1)

    def y(p: float) -> float:
        return round(MARGIN_TOP + plot_h * (1 - p), 1)

    parts = [f'<svg class="chart" viewBox="0 0 {WIDTH} {HEIGHT}" width="{WIDTH}" '
             f'height="{HEIGHT}" role="img" aria-label="beliefs of {escape(action)}">']
    for p in (0.0, 0.25, 0.5, 0.75, 1.0):
        parts.append(f'<line class="grid" x1="{MARGIN_LEFT}" x2="{WIDTH - MARGIN_RIGHT}" '
                     f'y1="{y(p)}" y2="{y(p)}"/>')
        parts.append(f'<text class="tick" x="{MARGIN_LEFT - 6}" y="{y(p) + 4}" '
                     f'text-anchor="end">{p:g}</text>')
    parts.append(f'<line class="threshold" x1="{MARGIN_LEFT}" x2="{WIDTH - MARGIN_RIGHT}" '
                 f'y1="{y(threshold)}" y2="{y(threshold)}"><title>threshold {threshold:g}: '
                 'literals at or above it are in the learned domain</title></line>')
    for tick in _ticks(last_iteration):
        parts.append(f'<text class="tick" x="{x(tick)}" y="{HEIGHT - MARGIN_BOTTOM + 16}" '
                     f'text-anchor="middle">{tick}</text>')
    parts.append(f'<text class="axis-label" x="{WIDTH - MARGIN_RIGHT}" y="{HEIGHT - 2}" '
                 'text-anchor="end">iteration</text>')
    spacing = min(1.5, MAX_OFFSET / max(1, len(curves) - 1))
    for index, curve in enumerate(curves):
        colour = PALETTE[index % len(PALETTE)]
        offset = (index - (len(curves) - 1) / 2) * spacing
        coords = []
        for (iteration, p), following in zip(curve.points, (*curve.points[1:], None)):
            end = following[0] if following else curve.last_iteration
            coords.append(f"{x(iteration)},{round(y(p) + offset, 1)}")
            coords.append(f"{x(end)},{round(y(p) + offset, 1)}")
        style = "ends-true" if curve.ends_true else "ends-false"
        label = escape(f"{curve.label}: {curve.final:g}")
        start_x, start_y = x(curve.points[0][0]), round(y(curve.points[0][1]) + offset, 1)
        parts.append(f'<g class="curve {style}" data-curve="{index}"><title>{label}</title>'
                     f'<polyline points="{" ".join(coords)}" stroke="{colour}"/>'
                     f'<circle cx="{start_x}" cy="{start_y}" r="3" fill="{colour}"/></g>')
    parts.append("</svg>")
    legend = ['<ul class="legend">']
    for index, curve in enumerate(curves):
        colour = PALETTE[index % len(PALETTE)]
        dash = "" if curve.ends_true else ' stroke-dasharray="4 3"'
        verdict = "in the learned domain" if curve.ends_true else "not learned"
        final = "dropped" if curve.dropped else f"{curve.final:.2f}"
        legend.append(
            f'<li class="{"ends-true" if curve.ends_true else "ends-false"}" '
            f'data-curve="{index}"><svg width="26" height="10" aria-hidden="true">'
            f'<line x1="1" y1="5" x2="25" y2="5" stroke="{colour}" stroke-width="2.5"{dash}/>'
            f'</svg><code>{escape(curve.label)}</code> <span class="final" '
            f'title="{verdict}">{final}</span></li>')
    legend.append("</ul>")
    return "".join(parts) + "".join(legend)
