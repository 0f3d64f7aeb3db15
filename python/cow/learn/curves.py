"""The training curves: a self-contained HTML page of SVG line charts (the eval report's look)
drawn from a training log (log.jsonl, a JSON object per update)."""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Mapping, Optional, Sequence

STYLE = """
body{font:14px/1.45 "DejaVu Sans",Arial,sans-serif;color:#1d2433;margin:0;background:#f4f6f9}
main{max-width:1220px;margin:0 auto;padding:20px 28px 40px}
h1{font-size:24px;margin:8px 0 4px}p.note{color:#5a6474;margin:4px 0 10px}
.charts{display:flex;flex-wrap:wrap;gap:10px;align-items:flex-start}
svg.chart{background:#fff;border:1px solid #e1e5ec;border-radius:4px}
svg text{font:12px "DejaVu Sans",Arial,sans-serif;fill:#1d2433}
svg text.title{font-weight:bold;font-size:13px}svg text.tick{fill:#5a6474;font-size:11px}
svg .grid{stroke:#e6e9ef}svg .axis{stroke:#5a6474}
svg .curve{fill:none;stroke:#2f6db5;stroke-width:1.6}
pre{background:#fff;border:1px solid #d8dde6;padding:8px;font-size:12px;overflow:auto}
"""

# (log key, chart title)
CHARTS = (("coverage_m2", "Episode coverage (m\u00b2 visited)"),
          ("episode_return", "Episode return"),
          ("mean_reward", "Mean reward per step"),
          ("steps_per_s", "Training steps/s (env + learner)"),
          ("entropy", "Policy entropy"),
          ("value_loss", "Value loss"),
          ("approx_kl", "Approximate KL"),
          ("clip_fraction", "Clipped fraction"))
# A navigator's log (ObjectNav) has these too, drawn first.
NAVIGATOR_CHARTS = (("success", "Success (episodes that ended)"),
                    ("spl", "SPL (episodes that ended)"))


def read_log(path) -> list:
    lines = []
    for number, text in enumerate(Path(path).read_text().splitlines(), 1):
        if text.strip():
            try:
                lines.append(json.loads(text))
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}:{number}: not a JSON line ({e.msg})") from None
    return lines


def _ticks(lo: float, hi: float, count: int = 5) -> list:
    if not hi > lo:
        return [lo]
    raw = (hi - lo) / count
    step = 10 ** math.floor(math.log10(raw))
    step *= next(m for m in (1, 2, 5, 10) if raw <= step * m)
    first = math.ceil(lo / step) * step
    return [first + i * step for i in range(int((hi - first) / step + 1e-9) + 1)]


def _number(v: float) -> str:
    """Tick text: 250k and 1.5M for step counts, 4 significant digits otherwise."""
    for scale, suffix in ((1e6, "M"), (1e4, "k")):
        if abs(v) >= scale:
            return f"{v / (scale if suffix == 'M' else 1e3):.4g}{suffix}"
    return f"{v:.4g}"


def line_chart(xs: Sequence[float], ys: Sequence[float], title: str, x_label: str,
               width: int = 380, height: int = 250) -> str:
    left, right, top, bottom = 58, 14, 30, height - 42
    s = (f'<svg class="chart" width="{width}" height="{height}" role="img" '
         f'aria-label="{html.escape(title)}"><text x="{width / 2}" y="18" text-anchor="middle" '
         f'class="title">{html.escape(title)}</text>')
    points = [(x, y) for x, y in zip(xs, ys) if y is not None and math.isfinite(y)]
    if not points:
        return s + (f'<text x="{width / 2}" y="{height / 2}" text-anchor="middle">no data'
                    '</text></svg>')
    x_lo, x_hi = min(p[0] for p in points), max(p[0] for p in points)
    y_lo, y_hi = min(p[1] for p in points), max(p[1] for p in points)
    if y_hi == y_lo:
        y_lo, y_hi = y_lo - 0.5 * (abs(y_lo) or 1), y_hi + 0.5 * (abs(y_hi) or 1)
    if x_hi == x_lo:
        x_hi = x_lo + 1

    def px(x):
        return left + (x - x_lo) / (x_hi - x_lo) * (width - left - right)

    def py(y):
        return bottom - (y - y_lo) / (y_hi - y_lo) * (bottom - top)

    for t in _ticks(y_lo, y_hi):
        s += (f'<line x1="{left}" y1="{py(t):.1f}" x2="{width - right}" y2="{py(t):.1f}" '
              f'class="grid"/><text x="{left - 6}" y="{py(t) + 4:.1f}" text-anchor="end" '
              f'class="tick">{_number(t)}</text>')
    for t in _ticks(x_lo, x_hi, 4):
        s += (f'<text x="{px(t):.1f}" y="{bottom + 14}" text-anchor="middle" class="tick">'
              f'{_number(t)}</text>')
    path = " ".join(f"{'M' if i == 0 else 'L'}{px(x):.1f},{py(y):.1f}"
                    for i, (x, y) in enumerate(points))
    s += f'<path d="{path}" class="curve"/>'
    s += (f'<line x1="{left}" y1="{bottom}" x2="{width - right}" y2="{bottom}" class="axis"/>'
          f'<line x1="{left}" y1="{top}" x2="{left}" y2="{bottom}" class="axis"/>'
          f'<text x="{(left + width - right) / 2}" y="{bottom + 32}" text-anchor="middle">'
          f'{html.escape(x_label)}</text>')
    return s + "</svg>"


def write_page(log_path, out_path, config: Optional[Mapping] = None) -> None:
    lines = read_log(log_path)
    xs = [line["env_steps"] for line in lines]
    shown = (NAVIGATOR_CHARTS if lines and "success" in lines[0] else ()) + CHARTS
    charts = "".join(line_chart(xs, [line.get(key) for line in lines], title, "env steps")
                     for key, title in shown)
    last = lines[-1] if lines else {}
    summary = (f"{len(lines)} updates, {last.get('env_steps', 0)} env steps; last coverage "
               f"{last.get('coverage_m2', float('nan')):.2f} m\u00b2" if lines else "no updates")
    settings = (f"<h2>Config</h2><pre>{html.escape(json.dumps(config, indent=2))}</pre>"
                if config else "")
    page = (f'<!doctype html><html lang="en"><head><meta charset="utf-8"><title>Explorer '
            f'training</title><style>{STYLE}</style></head><body><main><h1>Explorer training'
            f'</h1><p class="note">{html.escape(summary)}</p><div class="charts">{charts}</div>'
            f"{settings}</main></body></html>\n")
    Path(out_path).write_text(page)
