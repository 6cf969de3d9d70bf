"""What the studio's plots are sent: the data columns that changed, ranges fitted on the server, lines.

An update sends only what the page does not have (:func:`set_data`), the plots' ranges with the data
(:func:`fit_range`: the page then draws each plot once), and the step and disturbance responses as
``multi_line`` data (:func:`line_data`). docs/studio.md, "Speed", says what each saves.
"""

from __future__ import annotations

import math

import numpy as np
from bokeh.models import ColumnDataSource, Range1d
from bokeh.palettes import Category10_10

__all__ = ["set_data", "fit_range", "line_data"]


def _same(a, b) -> bool:
    """Whether two columns of a data source hold the same values (arrays, or lists of arrays for multi_line);
    NaN, the value of a point not drawn, equals NaN."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        nan_ok = a.dtype.kind in "fc" and b.dtype.kind in "fc"
        return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=nan_ok))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def set_data(source: ColumnDataSource, data: dict) -> None:
    """Send only what changed: the columns whose values differ, or the whole data when its shape changed.

    A weight change moves sigma(S) but not the frequency grid, nor usually the other maps' bounds or the
    steps' time axis: sending the unchanged columns again would be most of each update's bytes, and BokehJS
    redraws a plot only when one of its sources changes.
    """
    old = source.data
    lengths = {len(v) for v in data.values()}
    if set(old) != set(data) or len(lengths) > 1 or {len(v) for v in old.values()} != lengths:
        source.data = data
        return
    changed = {k: v for k, v in data.items() if not _same(old[k], v)}
    if changed:
        source.data.update(changed)


def fit_range(rng: Range1d, arrays, log: bool = False, pad: float = 0.05) -> None:
    """Fit a plot's range to the finite values of ``arrays``, from the server, in the update's own message.

    Bokeh's automatic range would draw the plot, fit the range, draw it again and send the new ends back. The
    range kept while the data stay inside it and fill most of it (a slider dragged moves the curves a little), so
    the tick labels keep their width: a changed label width makes BokehJS lay the plot out again, which costs
    more than drawing it. A new range has ``pad`` of the data's span either side (of its decades on a log axis),
    rounded outward to a step of a tenth of the span's power of ten (half decades on a log axis).
    """
    vals = np.concatenate([np.ravel(np.asarray(a, dtype=float)) for a in arrays]) if len(arrays) else np.zeros(0)
    vals = vals[np.isfinite(vals) & (vals > 0)] if log else vals[np.isfinite(vals)]
    if vals.size == 0:
        return
    lo, hi = float(vals.min()), float(vals.max())
    if log:
        lo, hi = math.log10(lo), math.log10(hi)
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    lo, hi = lo - pad * span, hi + pad * span
    if rng.start is not None and rng.end is not None:
        cur = (math.log10(rng.start), math.log10(rng.end)) if log and rng.start > 0 else (rng.start, rng.end)
        if cur[0] <= lo and hi <= cur[1] and cur[1] - cur[0] <= 1.5 * (hi - lo) + (0.5 if log else 0.0):
            return
    step = 0.5 if log else 10.0 ** math.floor(math.log10(hi - lo)) / 10.0
    lo, hi = step * math.floor(lo / step), step * math.ceil(hi / step)
    rng.start, rng.end = (10.0 ** lo, 10.0 ** hi) if log else (lo, hi)


def line_data(t: np.ndarray, runs: dict, prefix: str) -> dict:
    """multi_line data: one line per (run, output); the run's own channel solid, the others dashed."""
    xs, ys, label, color, dash = [], [], [], [], []
    for i, (run, outs) in enumerate(runs.items()):
        for j, (out, y) in enumerate(outs.items()):
            xs.append(np.asarray(t))
            ys.append(np.asarray(y))
            label.append(f"{prefix} {run}: {out}".strip())
            color.append(Category10_10[(i * 3 + j) % 10])
            dash.append("solid" if out == run or len(outs) == 1 or prefix in ("nonlinear",) else "dashed")
    return dict(xs=xs, ys=ys, label=label, color=color, dash=dash)
