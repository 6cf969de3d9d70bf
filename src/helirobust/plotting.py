"""Figures of the study: singular values, time histories, mu, margins, campaigns, reduction.

This is the only module that imports matplotlib. It draws plain arrays handed to it by the pipeline (or by a
user); it computes nothing about the control problem itself, so it depends on no compute module. Every
function returns a :class:`matplotlib.figure.Figure` built directly on the Agg canvas (no pyplot, no global
figure registry, no interactive backend); :func:`save_figure` writes it atomically as PNG and SVG.

Style
-----
One style for every figure (:data:`STYLE`): DejaVu Sans (shipped with matplotlib, so a figure looks the
same on every machine), 9 pt text, a colour-blind-safe palette (Okabe & Ito, "Color Universal Design",
2008), a light major and minor grid, constrained layout, 200 dpi PNG and vector SVG with text as paths
(identical rendering everywhere) and without a time stamp (the same input gives the same bytes). The style
is applied with :func:`matplotlib.rc_context` only while a figure is drawn or saved, so importing this
module changes no global matplotlib setting.

Conventions
-----------
* Frequencies are in rad/s and must be positive; singular values and mu are absolute gains (not dB) and
  are converted to dB here (``20 log10``); a zero gain is drawn as a gap.
* Times are in seconds. Each signal carries its own unit through :class:`Channel`.
* Bound curves (``1/W1``, ``gamma/W1``) are dashed and dotted; a "family" is many thin curves coloured by the
  uncertain parameter with a colour bar, with the nominal member drawn thick and black on top.

Sources of the figure types: the paper's Figs 2-4 and 7-9 (singular values, with the weight inverses of
Eqs 29 and 32), Figs 10-21 (time histories, uncertainty families, unit steps); mu plots as in Skogestad &
Postlethwaite, *Multivariable Feedback Control*, 2nd ed., 2005, Ch. 8 (upper and lower bounds over
frequency, robust stability iff mu < 1).
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np
from matplotlib import colormaps, rc_context
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap, Normalize
from matplotlib.cm import ScalarMappable
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.ticker import LogLocator, NullFormatter

from .errors import InputError
from .fileio import atomic_write_with

__all__ = [
    "PlotError",
    "FIGURE_FORMATS",
    "STYLE",
    "PALETTE",
    "FIG_WIDTH_IN",
    "FIGURE_WIDTHS",
    "fit_width",
    "Channel",
    "SigmaCurve",
    "FrequencyMarker",
    "Trace",
    "TimeEvent",
    "TimeSpan",
    "StepPanel",
    "LoopResponse",
    "SpecLimit",
    "tex_symbol",
    "to_db",
    "plot_singular_values",
    "plot_sigma_family",
    "plot_time_histories",
    "plot_time_family",
    "plot_step_responses",
    "plot_mu",
    "plot_bode",
    "plot_histogram",
    "plot_scatter",
    "plot_pareto",
    "plot_reduction",
    "plot_bars",
    "plot_disk_margins",
    "save_figure",
]


class PlotError(InputError):
    """The data handed to a plotting function cannot be drawn (wrong shape, non-positive frequency, ...)."""


# ----------------------------------------------------------------------------------------------------------
# Style
# ----------------------------------------------------------------------------------------------------------

#: Okabe & Ito colour-blind-safe palette (2008), black first removed: blue, vermillion, bluish green,
#: orange, reddish purple, sky blue, yellow.
PALETTE: tuple[str, ...] = ("#0072B2", "#D55E00", "#009E73", "#E69F00", "#CC79A7", "#56B4E9", "#F0E442")

_BOUND_COLOR = "#222222"
_EVENT_COLORS = {"disturbance": "#8a5a9e", "step": "#555555", "generic": "#888888"}
_PASS_COLOR = "#009E73"
_FAIL_COLOR = "#D55E00"

#: Full width of a report figure, inches (about the text width of an A4 page or a two-column paper).
FIG_WIDTH_IN = 7.0
#: Named figure widths (inches): a journal's single column and its full (double-column) text width.
FIGURE_WIDTHS: dict[str, float] = {"single": 3.5, "double": 7.16}

#: The matplotlib settings every figure is drawn and saved with (applied through ``rc_context``).
STYLE: dict[str, object] = {
    "font.family": "DejaVu Sans",
    "font.size": 9.0,
    "axes.titlesize": 9.5,
    "axes.titleweight": "normal",
    "axes.labelsize": 9.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "legend.fontsize": 8.0,
    "legend.title_fontsize": 8.0,
    "figure.titlesize": 10.5,
    "figure.titleweight": "bold",
    "mathtext.fontset": "dejavusans",
    "axes.linewidth": 0.8,
    "axes.edgecolor": "#333333",
    "axes.labelcolor": "#111111",
    "axes.grid": True,
    "axes.axisbelow": True,
    "grid.color": "#c8c8c8",
    "grid.linewidth": 0.6,
    "grid.alpha": 0.8,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.top": True,
    "ytick.right": True,
    "xtick.minor.visible": False,
    "lines.linewidth": 1.4,
    "lines.markersize": 4.5,
    "legend.frameon": True,
    "legend.framealpha": 0.92,
    "legend.edgecolor": "#bbbbbb",
    "legend.fancybox": False,
    "figure.dpi": 100,
    "figure.facecolor": "white",
    "savefig.facecolor": "white",
    "savefig.dpi": 200,
    "svg.fonttype": "path",
    "svg.hashsalt": "helirobust",
    "pdf.fonttype": 42,
    "image.cmap": "viridis",
}

#: The file formats :func:`save_figure` writes.
FIGURE_FORMATS = ("png", "svg", "pdf")
_FORMATS = FIGURE_FORMATS


def _styled(func: Callable[..., Figure]) -> Callable[..., Figure]:
    """Run a drawing function under :data:`STYLE` (restored afterwards) and attach an Agg canvas."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with rc_context(STYLE):
            return func(*args, **kwargs)

    return wrapper


def _new_figure(height_in: float, width_in: float = FIG_WIDTH_IN) -> Figure:
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _single_axes(height_in: float) -> tuple[Figure, Axes]:
    """A full-width figure ``height_in`` inches high with one axes."""
    fig = _new_figure(height_in)
    return fig, fig.add_subplot()


_GREEK = {
    "alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "iota", "kappa", "lambda", "mu",
    "nu", "xi", "pi", "rho", "sigma", "tau", "upsilon", "phi", "chi", "psi", "omega",
    "Gamma", "Delta", "Theta", "Lambda", "Xi", "Pi", "Sigma", "Upsilon", "Phi", "Psi", "Omega",
}


def tex_symbol(name: str) -> str:
    """Typeset a signal name as mathtext: ``theta`` -> ``$\\theta$``, ``delta_a`` -> ``$\\delta_{a}$``.

    Greek letter names become Greek letters and one underscore starts a subscript; other names are returned
    unchanged (a name that already contains ``$`` is taken as mathtext).
    """
    if "$" in name or not name:
        return name
    base, _, sub = name.partition("_")
    if not re.fullmatch(r"[A-Za-z]+", base) or (sub and not re.fullmatch(r"[A-Za-z0-9]+", sub)):
        return name
    head = f"\\{base}" if base in _GREEK else (base if len(base) == 1 else rf"\mathrm{{{base}}}")
    if sub:
        subtex = f"\\{sub}" if sub in _GREEK else (sub if len(sub) == 1 or sub.isdigit() else rf"\mathrm{{{sub}}}")
        return f"${head}_{{{subtex}}}$"
    if base in _GREEK or len(base) == 1:
        return f"${head}$"
    return name


def to_db(gain: np.ndarray) -> np.ndarray:
    """``20 log10(|gain|)`` in dB; zero or non-finite gains become NaN (drawn as gaps)."""
    g = np.abs(np.asarray(gain)).astype(float)
    out = np.full(g.shape, np.nan)
    ok = np.isfinite(g) & (g > 0)
    out[ok] = 20.0 * np.log10(g[ok])
    return out


# ----------------------------------------------------------------------------------------------------------
# Data handed to the plotting functions
# ----------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Channel:
    """A named signal to plot in its own panel.

    Parameters
    ----------
    name : str
        Key of the signal in :attr:`Trace.values`, e.g. ``"theta"``.
    unit : str
        SI unit shown on the axis, e.g. ``"rad"``, ``"m/s"``; empty for a dimensionless signal.
    symbol : str, optional
        Axis symbol (mathtext allowed); defaults to :func:`tex_symbol` of ``name``.
    description : str
        Panel title, e.g. ``"pitch angle"``.
    limits : (float, float), optional
        Lower and upper limit of the signal in the plotted coordinates (e.g. an actuator's travel), drawn as
        dashed lines; an infinite one is not drawn.
    """

    name: str
    unit: str = ""
    symbol: str | None = None
    description: str = ""
    limits: tuple[float, float] | None = None

    def axis_label(self) -> str:
        sym = self.symbol if self.symbol is not None else tex_symbol(self.name)
        return f"{sym} ({self.unit})" if self.unit else sym


@dataclass(frozen=True, eq=False)
class SigmaCurve:
    """Singular values of one system (or one bound) over frequency.

    Parameters
    ----------
    frequency : ndarray, shape (n,)
        Angular frequency, rad/s, positive.
    sigma : ndarray, shape (n,) or (n, k)
        Singular values (absolute gain, not dB). With ``k`` columns every singular value is drawn: the largest
        as a solid line, the others thinner in the same colour.
    label : str
        Legend entry (mathtext allowed), e.g. ``r"$\\bar\\sigma(S)$"``.
    kind : {"response", "bound", "scaled_bound", "nominal"}
        ``"bound"`` is dashed (e.g. ``1/W1``), ``"scaled_bound"`` dotted (e.g. ``gamma/W1``), ``"nominal"``
        thick black; ``"response"`` takes the next palette colour.
    color : str, optional
        Overrides the colour given by ``kind``.
    """

    frequency: np.ndarray
    sigma: np.ndarray
    label: str
    kind: str = "response"
    color: str | None = None


@dataclass(frozen=True)
class FrequencyMarker:
    """A frequency of interest drawn as a vertical line, with an optional point at ``level``.

    Parameters
    ----------
    frequency : float
        rad/s, positive.
    label : str
        Legend text, e.g. ``"crossover"`` or ``"tightest margin"``; the frequency is appended.
    level : float, optional
        Absolute gain of the point to mark (e.g. sigma_max(S) where the margin is tightest).
    """

    frequency: float
    label: str
    level: float | None = None


@dataclass(frozen=True, eq=False)
class Trace:
    """One run's time histories.

    Parameters
    ----------
    label : str
        Legend entry, e.g. ``"linear"``, ``"nonlinear (diverged at 12.3 s)"``, ``"delta = -1"``.
    time : ndarray, shape (n,)
        Time, s, non-decreasing.
    values : mapping of str to ndarray, shape (n,)
        Signal histories by name, in the units of the matching :class:`Channel`. A trace may lack some of the
        plotted channels (it is then left out of those panels).
    """

    label: str
    time: np.ndarray
    values: Mapping[str, np.ndarray]


@dataclass(frozen=True)
class TimeSpan:
    """A stretch of time shaded in every panel, e.g. where a run leaves its model's validity.

    Parameters
    ----------
    start, end : float
        s.
    label : str
        Legend entry (spans of one label share one entry).
    kind : {"validity", "stopped"}
        ``"validity"``: filled in a light colour (one per label); ``"stopped"``: grey hatching, for the
        stretch a run did not fly because it stopped early.
    """

    start: float
    end: float
    label: str
    kind: str = "validity"


@dataclass(frozen=True)
class TimeEvent:
    """A moment marked in every panel: a reference step or a disturbance onset.

    Parameters
    ----------
    time : float
        s.
    label : str
        Legend entry for this kind of event, e.g. ``"output disturbance"``.
    kind : {"disturbance", "step", "generic"}
        Disturbances are vermillion dotted lines, reference steps grey dash-dot lines.
    """

    time: float
    label: str
    kind: str = "generic"


@dataclass(frozen=True, eq=False)
class StepPanel:
    """One channel's unit-step (or any step) response with its transient metrics.

    Parameters
    ----------
    channel : Channel
        The output.
    time : ndarray, shape (n,)
        s.
    response : ndarray, shape (n,)
        Output, in ``channel.unit``.
    final_value : float
        The level the output should reach (the reference), in ``channel.unit``; 1 for a unit step.
    step_time : float
        When the step is applied, s; the metric times are measured from it.
    rise_time_s, overshoot_pct, peak_time_s, settling_time_s : float, optional
        Metrics to show (10-90 % rise time, percent overshoot, time of the peak, 2 % settling time). The peak
        and the settling instant are marked on the curve; all given metrics are listed in a box.
    settling_band : float
        Relative half-width of the settling band drawn around ``final_value`` (0.02 for 2 %).
    note : str
        Extra lines for the box, e.g. the paper's Table 1 values for comparison.
    """

    channel: Channel
    time: np.ndarray
    response: np.ndarray
    final_value: float = 1.0
    step_time: float = 0.0
    rise_time_s: float | None = None
    overshoot_pct: float | None = None
    peak_time_s: float | None = None
    settling_time_s: float | None = None
    settling_band: float = 0.02
    note: str = ""


@dataclass(frozen=True, eq=False)
class LoopResponse:
    """Frequency response of one loop transfer function, for a Bode margin plot.

    Parameters
    ----------
    label : str
        Legend entry, e.g. ``"L at input delta_a"``.
    response : ndarray of complex, shape (n,)
        L(j omega) on the shared frequency grid.
    gain_crossover_rad_s, phase_margin_deg : float, optional
        Where |L| = 1, and 180 deg plus the phase there.
    phase_crossover_rad_s, gain_margin_db : float, optional
        Where the phase is -180 deg, and -20 log10 |L| there.
    """

    label: str
    response: np.ndarray
    gain_crossover_rad_s: float | None = None
    phase_margin_deg: float | None = None
    phase_crossover_rad_s: float | None = None
    gain_margin_db: float | None = None


@dataclass(frozen=True)
class SpecLimit:
    """A specification limit on a metric: pass when ``value <= limit`` (``"<="``) or ``>= limit``.

    Parameters
    ----------
    limit : float
        In the metric's unit.
    direction : {"<=", ">="}
    label : str
        Legend text, e.g. ``"spec: overshoot <= 10 %"``.
    """

    limit: float
    direction: str = "<="
    label: str = "spec"

    def __post_init__(self):
        if self.direction not in ("<=", ">="):
            raise PlotError("direction", f"must be '<=' or '>=', got {self.direction!r}")
        if not math.isfinite(self.limit):
            raise PlotError("limit", f"must be finite, got {self.limit!r}")

    def passes(self, values: np.ndarray) -> np.ndarray:
        v = np.asarray(values, dtype=float)
        return v <= self.limit if self.direction == "<=" else v >= self.limit


# ----------------------------------------------------------------------------------------------------------
# Validation helpers
# ----------------------------------------------------------------------------------------------------------

def _vector(field_name: str, data, *, positive: bool = False, finite: bool = True) -> np.ndarray:
    arr = np.asarray(data, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise PlotError(field_name, f"expected a non-empty 1-D array, got shape {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise PlotError(field_name, "contains NaN or infinite values; pass finite samples only")
    if positive and not np.all(arr > 0):
        raise PlotError(field_name, f"must be positive (rad/s on a log axis), got minimum {arr.min():.4g}")
    return arr


def _frequency(field_name: str, data) -> np.ndarray:
    w = _vector(field_name, data, positive=True)
    if w.size > 1 and not np.all(np.diff(w) > 0):
        raise PlotError(field_name, "frequencies must be strictly increasing")
    return w


def _columns(field_name: str, data, n: int) -> np.ndarray:
    """A (n,) or (n, k) array as (n, k), columns sorted largest first per row."""
    arr = np.asarray(data, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] != n:
        raise PlotError(field_name, f"expected shape ({n},) or ({n}, k) to match the frequency grid, "
                                    f"got {np.asarray(data).shape}")
    if np.any(np.isnan(arr)):
        raise PlotError(field_name, "contains NaN; singular values must be computed at every frequency")
    return -np.sort(-arr, axis=1)


def _check_kind(field_name: str, kind: str, allowed: Sequence[str]) -> None:
    if kind not in allowed:
        raise PlotError(field_name, f"unknown kind {kind!r}; expected one of {', '.join(map(repr, allowed))}")


def _fmt(x: float, digits: int = 3) -> str:
    """Format a number with ``digits`` significant digits, without scientific notation where reasonable."""
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    mag = math.floor(math.log10(abs(x)))
    if -3 <= mag < 5:
        decimals = max(digits - 1 - mag, 0)
        return f"{x:.{decimals}f}"
    return f"{x:.{digits - 1}e}"


def _log_grid(ax: Axes, x: bool = True, y: bool = False) -> None:
    """Major and faint minor grid lines on log axes."""
    if x:
        ax.set_xscale("log")
        ax.xaxis.set_minor_locator(LogLocator(base=10, subs=np.arange(2, 10), numticks=100))
        ax.xaxis.set_minor_formatter(NullFormatter())
    if y:
        ax.set_yscale("log")
        ax.yaxis.set_minor_locator(LogLocator(base=10, subs=np.arange(2, 10), numticks=100))
        ax.yaxis.set_minor_formatter(NullFormatter())
    ax.grid(True, which="major")
    ax.grid(True, which="minor", alpha=0.35, linewidth=0.4)


def _legend(ax_or_fig, handles: list, labels: list, **kwargs) -> None:
    """A legend without duplicate labels (first handle of each label wins)."""
    seen: dict[str, object] = {}
    for h, lab in zip(handles, labels):
        if lab and not lab.startswith("_") and lab not in seen:
            seen[lab] = h
    if seen:
        ax_or_fig.legend(list(seen.values()), list(seen.keys()), **kwargs)


def _title_and_legend(ax: Axes, title: str | None, loc: str) -> None:
    """Set the axes title (when given), then the legend of the axes' labelled artists at ``loc``."""
    if title:
        ax.set_title(title)
    h, lab = ax.get_legend_handles_labels()
    _legend(ax, h, lab, loc=loc)


def _freq_text(w: float) -> str:
    return rf"$\omega$ = {_fmt(w)} rad/s"


def _draw_markers(ax: Axes, markers: Sequence[FrequencyMarker], *, db: bool) -> None:
    styles = ("-.", (0, (1, 1.5)), "--")
    for i, mk in enumerate(markers):
        if not (math.isfinite(mk.frequency) and mk.frequency > 0):
            raise PlotError(f"markers[{i}].frequency", f"must be positive and finite, got {mk.frequency}")
        color = "#444444" if i == 0 else PALETTE[(i + 3) % len(PALETTE)]
        ax.axvline(mk.frequency, color=color, linestyle=styles[i % len(styles)], linewidth=1.1,
                   label=f"{mk.label}: {_freq_text(mk.frequency)}", zorder=1.5)
        if mk.level is not None:
            y = to_db(np.array([mk.level]))[0] if db else mk.level
            if math.isfinite(y):
                ax.plot([mk.frequency], [y], marker="o", markersize=5.5, markerfacecolor="white",
                        markeredgecolor=color, markeredgewidth=1.4, linestyle="none", zorder=5)


# ----------------------------------------------------------------------------------------------------------
# Singular values (paper Figs 2-4, 7-9)
# ----------------------------------------------------------------------------------------------------------

_SIGMA_KINDS = ("response", "bound", "scaled_bound", "nominal")
_SIGMA_YLABEL = "singular value (dB)"
_FREQ_XLABEL = r"frequency $\omega$ (rad/s)"


def _sigma_axes(ax: Axes, curves: Sequence[SigmaCurve], field_name: str, markers: Sequence[FrequencyMarker],
                ylabel: str, grids: Sequence[np.ndarray], ylim: tuple[float, float] | None, title: str | None) -> None:
    """Draw ``curves`` and ``markers``, then the log frequency axis, labels, limits (from ``grids`` and the
    curves' frequencies) and title of a singular-value plot."""
    counter = [0]
    for i, c in enumerate(curves):
        _draw_sigma_curve(ax, c, counter, f"{field_name}[{i}]")
    _draw_markers(ax, markers, db=True)
    _log_grid(ax)
    ax.set_xlabel(_FREQ_XLABEL)
    ax.set_ylabel(ylabel)
    _set_xlim_from(ax, list(grids) + [np.asarray(c.frequency, float) for c in curves])
    if ylim is not None:
        ax.set_ylim(*ylim)
    if title:
        ax.set_title(title)


def _draw_sigma_curve(ax: Axes, curve: SigmaCurve, color_iter: list[int], field_name: str) -> None:
    _check_kind(f"{field_name}.kind", curve.kind, _SIGMA_KINDS)
    w = _frequency(f"{field_name}.frequency", curve.frequency)
    sv = _columns(f"{field_name}.sigma", curve.sigma, w.size)
    db = to_db(sv)
    if curve.kind == "response":
        color = curve.color or PALETTE[color_iter[0] % len(PALETTE)]
        color_iter[0] += 1
        style, width, z = "-", 1.6, 3
    elif curve.kind == "nominal":
        color, style, width, z = curve.color or "black", "-", 2.0, 4
    elif curve.kind == "bound":
        color, style, width, z = curve.color or _BOUND_COLOR, "--", 1.4, 2.5
    else:
        color, style, width, z = curve.color or _BOUND_COLOR, ":", 1.6, 2.5
    many = db.shape[1] > 1
    for j in range(db.shape[1]):
        # The largest singular value solid and full width; the others thinner and lighter, with their own legend
        # entry (one entry for both would not say which line is the largest).
        label = "_" if j > 1 else (curve.label + (r" ($\bar\sigma$, thick)" if many and j == 0 else "")
                                   if j == 0 else curve.label + r" (other $\sigma_i$, thin)")
        ax.plot(w, db[:, j], color=color, linestyle=style, linewidth=width if j == 0 else 0.65 * width,
                alpha=1.0 if j == 0 else 0.75, label=label, zorder=z)


@_styled
def plot_singular_values(curves: Sequence[SigmaCurve], *, markers: Sequence[FrequencyMarker] = (),
                         title: str | None = None, ylabel: str = _SIGMA_YLABEL, ylim: tuple[float, float] | None = None,
                         height_in: float = 3.4, legend_loc: str = "best") -> Figure:
    """Singular values of one or more systems over frequency, log frequency against dB (paper Figs 2, 7-9).

    Parameters
    ----------
    curves : sequence of SigmaCurve
        Systems and bounds to draw, in legend order; e.g. ``sigma(S)`` as ``"response"``, ``1/W1`` as
        ``"bound"`` and ``gamma/W1`` as ``"scaled_bound"`` for the check of the paper's Eq. 29.
    markers : sequence of FrequencyMarker
        Frequencies to mark (crossover, the point where a margin is tightest).
    title : str, optional
    ylabel : str
        Y-axis label; gains are drawn in dB.
    ylim : (float, float), optional
        Y limits in dB.
    height_in : float
        Figure height, inches (the width is :data:`FIG_WIDTH_IN`).
    legend_loc : str
        matplotlib legend location.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not curves:
        raise PlotError("curves", "nothing to plot: pass at least one SigmaCurve")
    fig, ax = _single_axes(height_in)
    _sigma_axes(ax, curves, "curves", markers, ylabel, [], ylim, None)
    _title_and_legend(ax, title, legend_loc)
    return fig


def _set_xlim_from(ax: Axes, grids: Sequence[np.ndarray]) -> None:
    lo = min(float(g.min()) for g in grids)
    hi = max(float(g.max()) for g in grids)
    if hi > lo:
        ax.set_xlim(lo, hi)


def _family_colors(parameter: np.ndarray | None, n: int, cmap: str, field_name: str):
    """Per-member colours and the ScalarMappable for a colour bar (None for an unlabelled sample set)."""
    if parameter is None:
        return ["#7a8fa6"] * n, None
    p = _vector(field_name, parameter)
    if p.size != n:
        raise PlotError(field_name, f"has {p.size} values but the family has {n} members")
    lo, hi = float(p.min()), float(p.max())
    if hi == lo:
        lo, hi = lo - 0.5, hi + 0.5
    if cmap not in colormaps:
        raise PlotError("cmap", f"unknown colour map {cmap!r}")
    norm = Normalize(vmin=lo, vmax=hi)
    base = colormaps[cmap]
    # Use 5-90 % of the colour map: its palest end would vanish on white.
    trimmed = ListedColormap([base(0.05 + 0.85 * t) for t in np.linspace(0.0, 1.0, 256)], name=f"{cmap}_trim")
    colors = [trimmed(float(norm(v))) for v in p]
    return colors, ScalarMappable(norm=norm, cmap=trimmed)


@_styled
def plot_sigma_family(frequency, family, *, parameter=None, parameter_label: str = r"$\delta$",
                      nominal=None, nominal_label: str = r"nominal ($\delta$ = 0)", family_label: str = "family",
                      bounds: Sequence[SigmaCurve] = (), markers: Sequence[FrequencyMarker] = (),
                      title: str | None = None, ylabel: str = _SIGMA_YLABEL, cmap: str = "viridis",
                      ylim: tuple[float, float] | None = None, height_in: float = 3.6) -> Figure:
    """Singular values of an uncertainty family: many thin curves and the nominal on top (paper Figs 3-4).

    Parameters
    ----------
    frequency : ndarray, shape (n,)
        rad/s.
    family : ndarray, shape (m, n) or (m, n, k)
        Singular values (absolute gain) of ``m`` members; with ``k`` columns all are drawn.
    parameter : ndarray, shape (m,), optional
        The uncertain parameter of each member (e.g. the normalized mass deviation delta in [-1, 1]): the
        members are coloured by it and a colour bar is added. Without it (random samples) the members are grey.
    parameter_label : str
        Colour-bar label.
    nominal : ndarray, shape (n,) or (n, k), optional
        The nominal model's singular values, drawn thick and black.
    nominal_label, family_label : str
        Legend entries.
    bounds : sequence of SigmaCurve
        Extra curves (e.g. weight inverses) drawn with their own style.
    markers : sequence of FrequencyMarker
    title, ylabel : str
    cmap : str
        Colour map for ``parameter``.
    ylim : (float, float), optional
        dB.
    height_in : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    w = _frequency("frequency", frequency)
    fam = np.asarray(family, dtype=float)
    if fam.ndim == 2:
        fam = fam[:, :, None]
    if fam.ndim != 3 or fam.shape[1] != w.size or fam.shape[0] == 0:
        raise PlotError("family", f"expected shape (m, {w.size}) or (m, {w.size}, k), got {np.asarray(family).shape}")
    if np.any(np.isnan(fam)):
        raise PlotError("family", "contains NaN; every member needs singular values at every frequency")
    m = fam.shape[0]
    colors, sm = _family_colors(parameter, m, cmap, "parameter")
    fig, ax = _single_axes(height_in)
    db = to_db(-np.sort(-fam, axis=2))
    thin = 0.8 if m <= 25 else 0.55
    for i in range(m):
        for j in range(db.shape[2]):
            ax.plot(w, db[i, :, j], color=colors[i], linewidth=thin if j == 0 else thin * 0.8,
                    alpha=0.9 if sm is not None else 0.6, zorder=2,
                    label=(f"{family_label} ({m} members)" if (i == 0 and j == 0) else "_"))
    if nominal is not None:
        nom = _columns("nominal", nominal, w.size)
        ndb = to_db(nom)
        for j in range(ndb.shape[1]):
            ax.plot(w, ndb[:, j], color="black", linewidth=1.9 if j == 0 else 1.3, zorder=4,
                    label=nominal_label if j == 0 else "_")
    _sigma_axes(ax, bounds, "bounds", markers, ylabel, [w], ylim, title)
    h, lab = ax.get_legend_handles_labels()
    if sm is not None:
        # The legend shows the family with a colour that stands for the whole colour map.
        h = [Line2D([], [], color=colors[len(colors) // 2], linewidth=1.2) if lb.startswith(family_label) else hh
             for hh, lb in zip(h, lab)]
        cb = fig.colorbar(sm, ax=ax, pad=0.01, fraction=0.04, aspect=30)
        cb.set_label(parameter_label)
        cb.ax.tick_params(labelsize=8)
    _legend(ax, h, lab, loc="best")
    return fig


# ----------------------------------------------------------------------------------------------------------
# Time histories (paper Figs 10-21)
# ----------------------------------------------------------------------------------------------------------

_EVENT_KINDS = ("disturbance", "step", "generic")
_SPAN_KINDS = ("validity", "stopped")
_EVENT_STYLES = {"disturbance": (0, (1.2, 1.6)), "step": (0, (5, 2, 1, 2)), "generic": (0, (3, 2))}


def _grid_axes(fig: Figure, n: int, ncols: int) -> list[Axes]:
    ncols = max(1, min(ncols, n))
    nrows = math.ceil(n / ncols)
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    # Time labels on the bottom visible panel of each column.
    for c in range(ncols):
        col = [flat[r * ncols + c] for r in range(nrows) if r * ncols + c < n]
        for ax in col[:-1]:
            ax.tick_params(labelbottom=False)
        if col:
            col[-1].set_xlabel("time (s)")
            col[-1].tick_params(labelbottom=True)
    return flat[:n]


def _check_trace(trace: Trace, field_name: str) -> np.ndarray:
    t = _vector(f"{field_name}.time", trace.time)
    if t.size > 1 and np.any(np.diff(t) < 0):
        raise PlotError(f"{field_name}.time", "must be non-decreasing")
    for key, vals in trace.values.items():
        arr = np.asarray(vals, dtype=float)
        if arr.shape != t.shape:
            raise PlotError(f"{field_name}.values[{key!r}]",
                            f"has shape {arr.shape} but the time vector has {t.shape}")
    return t


def _draw_events(axes: Sequence[Axes], events: Sequence[TimeEvent]) -> None:
    for i, ev in enumerate(events):
        _check_kind(f"events[{i}].kind", ev.kind, _EVENT_KINDS)
        if not math.isfinite(ev.time):
            raise PlotError(f"events[{i}].time", f"must be finite, got {ev.time}")
        for ax in axes:
            ax.axvline(ev.time, color=_EVENT_COLORS[ev.kind], linestyle=_EVENT_STYLES[ev.kind],
                       linewidth=1.2 if ev.kind == "disturbance" else 0.9, alpha=0.9, zorder=1.5, label=ev.label)


def _checked_traces(traces: Sequence[Trace]) -> list[np.ndarray]:
    """The checked time vector of each trace (at least one)."""
    if not traces:
        raise PlotError("traces", "nothing to plot: pass at least one Trace")
    return [_check_trace(tr, f"traces[{i}]") for i, tr in enumerate(traces)]


def _label_panel(ax: Axes, channel: Channel) -> None:
    """Y label (symbol and unit) and, when the channel has one, the description as the panel title."""
    ax.set_ylabel(channel.axis_label())
    if channel.description:
        ax.set_title(channel.description, loc="left")


def _channel_axes(fig: Figure, channels: Sequence[Channel], ncols: int) -> list[Axes]:
    if not channels:
        raise PlotError("channels", "nothing to plot: pass at least one Channel")
    names = [c.name for c in channels]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise PlotError("channels", f"duplicate channel names {dup}")
    axes = _grid_axes(fig, len(channels), ncols)
    for ax, ch in zip(axes, channels):
        _label_panel(ax, ch)
    return axes


def _time_figure(channels: Sequence[Channel], ncols: int, height_in: float | None,
                 events: Sequence[TimeEvent]) -> tuple[Figure, list[Axes]]:
    """A figure with one panel per channel (``height_in``, by default from the rows) and the events marked."""
    fig = _new_figure(height_in or _time_height(len(channels), ncols))
    axes = _channel_axes(fig, channels, ncols)
    _draw_events(axes, events)
    return fig, axes


def _plot_trace(axes: Sequence[Axes], channels: Sequence[Channel], trace: Trace, t: np.ndarray, **style) -> None:
    """Draw ``trace`` against ``t`` in the panel of each channel it has a signal for."""
    for ax, ch in zip(axes, channels):
        if ch.name in trace.values:
            ax.plot(t, np.asarray(trace.values[ch.name], float), **style)


def _finish_time_axes(fig: Figure, axes: Sequence[Axes], channels: Sequence[Channel], reference: Trace | None,
                      times: Sequence[np.ndarray], xlim: tuple[float, float] | None, title: str | None,
                      spans: Sequence[TimeSpan] = ()) -> None:
    """Draw the reference, the channels' limits and the shaded spans, set the time limits (by default those of
    all traces) and the figure title."""
    _draw_reference(axes, channels, reference)
    for ax, ch in zip(axes, channels):
        for v in (ch.limits or ()):
            if math.isfinite(v):
                ax.axhline(v, color=_FAIL_COLOR, linestyle=(0, (5, 2)), linewidth=0.9, zorder=2.2,
                           label="actuator limit")
    shades = ("#f2c9a8", "#c9d8f2", "#d9d9d9", "#d8c9f2")
    names = list(dict.fromkeys(sp.label for sp in spans if sp.kind == "validity"))
    for i, sp in enumerate(spans):
        _check_kind(f"spans[{i}].kind", sp.kind, _SPAN_KINDS)
        if not (math.isfinite(sp.start) and math.isfinite(sp.end) and sp.end > sp.start):
            raise PlotError("spans", f"a span needs finite start < end, got {sp.start!r} to {sp.end!r}")
        for ax in axes:
            if sp.kind == "stopped":
                ax.axvspan(sp.start, sp.end, facecolor="none", edgecolor="#8a8a8a", hatch="///", linewidth=0,
                           zorder=0.6, label=sp.label)
            else:
                ax.axvspan(sp.start, sp.end, color=shades[names.index(sp.label) % len(shades)], alpha=0.45,
                           linewidth=0, zorder=0.5, label=sp.label)
    end = max([t[-1] for t in times] + [sp.end for sp in spans])
    for ax in axes:
        ax.set_xlim(*(xlim or (min(t[0] for t in times), end)))
    if title:
        fig.suptitle(title)


def _draw_reference(axes: Sequence[Axes], channels: Sequence[Channel], reference: Trace | None) -> None:
    if reference is None:
        return
    _plot_trace(axes, channels, reference, _check_trace(reference, "reference"), color="black", linestyle="--",
                linewidth=1.1, zorder=4, label=reference.label)


def _figure_legend(fig: Figure, axes: Sequence[Axes], ncol_max: int = 5,
                   overrides: Mapping[str, object] | None = None) -> None:
    """One legend above all panels; ``overrides`` replaces the handle shown for a label."""
    handles, labels = [], []
    for ax in axes:
        h, lab = ax.get_legend_handles_labels()
        handles += h
        labels += lab
    if overrides:
        handles = [overrides.get(lab, h) for h, lab in zip(handles, labels)]
    uniq = [lab for i, lab in enumerate(labels) if lab and not lab.startswith("_") and lab not in labels[:i]]
    if uniq:
        ncol = _legend_columns(uniq, float(fig.get_size_inches()[0]), ncol_max)
        _legend(fig, handles, labels, loc="outside lower center", ncol=ncol)


def _legend_columns(labels: Sequence[str], width_in: float, ncol_max: int, fontsize_pt: float = 8.0) -> int:
    """The most columns (up to ``ncol_max``) whose widest entries fit ``width_in``: an entry is its handle
    (about 0.45 in) and its text at about 0.55 ``fontsize_pt`` points a character."""
    entry = [0.45 + 0.55 * fontsize_pt * len(re.sub(r"\$[^$]*\$", "xx", lab)) / 72.0 for lab in labels]
    for n in range(min(len(labels), ncol_max), 0, -1):
        rows = math.ceil(len(entry) / n)   # matplotlib fills the columns one after the other
        cols = [entry[j * rows:(j + 1) * rows] for j in range(n)]
        if sum(max(c) for c in cols if c) <= 0.97 * width_in:
            return n
    return 1


def _time_height(n: int, ncols: int) -> float:
    rows = math.ceil(n / max(1, min(ncols, n)))
    return 0.9 + 1.75 * rows


@_styled
def plot_time_histories(channels: Sequence[Channel], traces: Sequence[Trace], *, reference: Trace | None = None,
                        events: Sequence[TimeEvent] = (), title: str | None = None, ncols: int = 1,
                        height_in: float | None = None, xlim: tuple[float, float] | None = None,
                        spans: Sequence[TimeSpan] = ()) -> Figure:
    """Time histories, one panel per channel, with several runs overlaid (paper Figs 10-13, 16-19).

    Parameters
    ----------
    channels : sequence of Channel
        The signals, one panel each, in order (filled row by row with ``ncols`` columns).
    traces : sequence of Trace
        Runs to overlay, e.g. linear and nonlinear simulation of the same scenario; each gets a palette colour.
    reference : Trace, optional
        References for some channels, drawn dashed black.
    events : sequence of TimeEvent
        Reference steps and disturbance onsets, marked in every panel.
    title : str, optional
        Figure title.
    ncols : int
        Panels per row.
    height_in : float, optional
        Figure height, inches; by default 1.75 in per row.
    xlim : (float, float), optional
        Time limits, s.
    spans : sequence of TimeSpan
        Stretches of time shaded in every panel (e.g. outside the model's validity).

    Returns
    -------
    matplotlib.figure.Figure
    """
    times = _checked_traces(traces)
    for ch in channels:
        if not any(ch.name in tr.values for tr in traces):
            raise PlotError("channels", f"no trace has a signal named {ch.name!r}; "
                                        f"available: {sorted({k for tr in traces for k in tr.values})}")
    fig, axes = _time_figure(channels, ncols, height_in, events)
    for k, (tr, t) in enumerate(zip(traces, times)):
        _plot_trace(axes, channels, tr, t, color=PALETTE[k % len(PALETTE)], linewidth=1.3 if k == 0 else 1.1,
                    zorder=3 + 0.1 * k, label=tr.label)
    _finish_time_axes(fig, axes, channels, reference, times, xlim, title, spans)
    _figure_legend(fig, axes)
    return fig


@_styled
def plot_time_family(channels: Sequence[Channel], traces: Sequence[Trace], *, parameter=None,
                     parameter_label: str = r"$\delta$", nominal_index: int | None = None,
                     reference: Trace | None = None, events: Sequence[TimeEvent] = (), title: str | None = None,
                     ncols: int = 1, cmap: str = "viridis", height_in: float | None = None,
                     xlim: tuple[float, float] | None = None) -> Figure:
    """Time histories of an uncertainty family, coloured by the uncertain parameter (paper Figs 14, 20).

    Parameters
    ----------
    channels : sequence of Channel
    traces : sequence of Trace
        One run per family member (their labels are not shown one by one).
    parameter : ndarray, shape (len(traces),), optional
        Uncertain parameter of each run (e.g. delta); members are coloured by it and a colour bar is added.
        Without it the members are grey thin lines.
    parameter_label : str
        Colour-bar label.
    nominal_index : int, optional
        Member drawn thick and black on top, labelled with its trace label.
    reference, events, title, ncols, height_in, xlim
        As in :func:`plot_time_histories`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    times = _checked_traces(traces)
    if nominal_index is not None and not 0 <= nominal_index < len(traces):
        raise PlotError("nominal_index", f"must index one of the {len(traces)} traces, got {nominal_index}")
    for ch in channels:
        if not any(ch.name in tr.values for tr in traces):
            raise PlotError("channels", f"no trace has a signal named {ch.name!r}")
    colors, sm = _family_colors(parameter, len(traces), cmap, "parameter")
    fig, axes = _time_figure(channels, ncols, height_in, events)
    m = len(traces)
    for k, (tr, t) in enumerate(zip(traces, times)):
        if k == nominal_index:
            continue
        _plot_trace(axes, channels, tr, t, color=colors[k], linewidth=0.9 if m <= 25 else 0.6,
                    alpha=0.9 if sm is not None else 0.6, zorder=2,
                    label=f"family ({m} runs)" if k == (0 if nominal_index != 0 else 1) else "_")
    if nominal_index is not None:
        # thin and dashed under the family, so that it hides none of the members
        tr = traces[nominal_index]
        _plot_trace(axes, channels, tr, times[nominal_index], color="black", linewidth=0.8, linestyle=(0, (4, 2)),
                    zorder=1.9, label=tr.label)
    _finish_time_axes(fig, axes, channels, reference, times, xlim, title)
    overrides = None
    if sm is not None:
        # The legend entry of the coloured family uses the colour of its middle member.
        overrides = {f"family ({m} runs)": Line2D([], [], color=colors[m // 2], linewidth=1.2)}   # coloured by the bar
        cb = fig.colorbar(sm, ax=axes, pad=0.01, fraction=0.03, aspect=40)
        cb.set_label(parameter_label)
        cb.ax.tick_params(labelsize=8)
    _figure_legend(fig, axes, overrides=overrides)
    return fig


@_styled
def plot_step_responses(panels: Sequence[StepPanel], *, title: str | None = None, ncols: int = 2,
                        height_in: float | None = None) -> Figure:
    """Step responses with their transient metrics marked (paper Figs 15 and 21, Table 1).

    Each panel shows the response, the final value (dashed), the settling band, the peak (a circle at
    ``step_time + peak_time_s``), the settling instant (a dotted line) and a box listing the given metrics.

    Parameters
    ----------
    panels : sequence of StepPanel
    title : str, optional
    ncols : int
    height_in : float, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not panels:
        raise PlotError("panels", "nothing to plot: pass at least one StepPanel")
    n = len(panels)
    cols = max(1, min(ncols, n))
    fig = _new_figure(height_in or (0.8 + 2.3 * math.ceil(n / cols)))
    axes = _grid_axes(fig, n, cols)
    for i, (ax, pnl) in enumerate(zip(axes, panels)):
        t = _vector(f"panels[{i}].time", pnl.time)
        y = _vector(f"panels[{i}].response", pnl.response, finite=False)
        if y.shape != t.shape:
            raise PlotError(f"panels[{i}].response", f"has shape {y.shape} but time has {t.shape}")
        ref = float(pnl.final_value)
        band = abs(ref) * pnl.settling_band
        ax.axhspan(ref - band, ref + band, color=PALETTE[2], alpha=0.2, linewidth=0, zorder=1,
                   label=f"±{100 * pnl.settling_band:g} % settling band")
        ax.axhline(ref, color="black", linestyle="--", linewidth=1.0, zorder=2, label="reference")
        ax.plot(t, y, color=PALETTE[0], linewidth=1.5, zorder=3, label="response")
        lines = []
        if pnl.rise_time_s is not None:
            lines.append(rf"$t_r$ = {_fmt(pnl.rise_time_s)} s")
        if pnl.overshoot_pct is not None:
            lines.append(rf"$M_p$ = {_fmt(pnl.overshoot_pct)} %")
        if pnl.peak_time_s is not None:
            lines.append(rf"$t_p$ = {_fmt(pnl.peak_time_s)} s")
            tp = pnl.step_time + pnl.peak_time_s
            if t[0] <= tp <= t[-1]:
                yp = float(np.interp(tp, t, y))
                ax.plot([tp], [yp], marker="o", markersize=6, markerfacecolor="white", markeredgecolor=PALETTE[1],
                        markeredgewidth=1.5, linestyle="none", zorder=5, label="peak")
        if pnl.settling_time_s is not None and math.isfinite(pnl.settling_time_s):
            lines.append(rf"$t_s$ = {_fmt(pnl.settling_time_s)} s")
            ax.axvline(pnl.step_time + pnl.settling_time_s, color=PALETTE[2], linestyle=":", linewidth=1.2,
                       zorder=2, label="settling time")
        if pnl.note:
            lines += pnl.note.splitlines()
        if lines:
            ax.text(0.98, 0.05, "\n".join(lines), transform=ax.transAxes, ha="right", va="bottom", fontsize=7.8,
                    multialignment="left",
                    bbox=dict(boxstyle="round,pad=0.35", facecolor="white", edgecolor="#bbbbbb", alpha=0.92),
                    zorder=6)
        _label_panel(ax, pnl.channel)
        ax.set_xlim(t[0], t[-1])
    if title:
        fig.suptitle(title)
    _figure_legend(fig, axes)
    return fig


# ----------------------------------------------------------------------------------------------------------
# mu, margins
# ----------------------------------------------------------------------------------------------------------

@_styled
def plot_mu(frequency, upper, lower=None, *, title: str | None = None, label: str = r"$\mu$",
            threshold: float | None = 1.0, threshold_label: str = r"$\mu$ = 1 (robustness limit)",
            note: str = "", height_in: float = 3.2, dc_upper: float | None = None,
            dc_lower: float | None = None) -> Figure:
    """Structured singular value bounds over frequency, with the true peak annotated.

    Robust stability (or performance) holds for all normalized perturbations with norm below ``1/mu_peak``
    (Skogestad & Postlethwaite 2005, Sec. 8.8); the threshold line at 1 is the limit for ``||Delta|| <= 1``.
    The bounds are drawn as markers on their grid, not joined: mu of real parameters is discontinuous in
    frequency, and a line between grid points would draw values nobody computed. A log axis cannot show
    ``omega = 0``: its values (``dc_upper``, ``dc_lower``) are drawn at the left edge as a separate marker
    labelled so, and the peak annotated is the largest of all, at ``omega = 0`` included. The threshold line is
    drawn only when the data reach half of it (otherwise the legend says where it is), so that the y axis
    fits the data.

    Parameters
    ----------
    frequency : ndarray, shape (n,)
        rad/s, positive.
    upper : ndarray, shape (n,)
        Upper bound of mu (e.g. from D-G scalings).
    lower : ndarray, shape (n,), optional
        Lower bound (e.g. from power iteration).
    title, label : str
    threshold : float, optional
        Horizontal reference line, 1 by default; None for none.
    threshold_label : str
    note : str
        Extra text (e.g. the robust stability margin in percent of mass) shown under the peak annotation.
    height_in : float
    dc_upper, dc_lower : float, optional
        The bounds at ``omega = 0``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    w = _frequency("frequency", frequency)
    up = _vector("upper", upper)
    if up.size != w.size:
        raise PlotError("upper", f"has {up.size} values but the frequency grid has {w.size}")
    lo = None
    if lower is not None:
        lo = _vector("lower", lower)
        if lo.size != w.size:
            raise PlotError("lower", f"has {lo.size} values but the frequency grid has {w.size}")
        if np.any(lo > up * (1 + 1e-6) + 1e-12):
            k = int(np.argmax(lo - up))
            raise PlotError("lower", f"exceeds the upper bound at {w[k]:.4g} rad/s ({lo[k]:.6g} > {up[k]:.6g}); "
                                     "the bounds are inconsistent")
    if dc_upper is not None and not (math.isfinite(float(dc_upper)) and float(dc_upper) >= 0):
        raise PlotError("dc_upper", f"must be a finite non-negative number, got {dc_upper!r}")
    fig, ax = _single_axes(height_in)
    ax.plot(w, up, color=PALETTE[0], marker="o", markersize=2.6, linestyle="none", label=f"{label} upper bound",
            zorder=3)
    if lo is not None:
        ax.plot(w, lo, color=PALETTE[1], marker="x", markersize=3.0, markeredgewidth=0.8, linestyle="none",
                label=f"{label} lower bound", zorder=3.5)
    x_dc = w[0]
    if dc_upper is not None:
        ax.plot([x_dc], [float(dc_upper)], marker="s", markersize=6, markerfacecolor="white",
                markeredgecolor=PALETTE[0], markeredgewidth=1.4, linestyle="none", zorder=5,
                label=rf"{label} at $\omega$ = 0 (left edge)")
        if dc_lower is not None:
            ax.plot([x_dc], [float(dc_lower)], marker="x", markersize=6, color=PALETTE[1], linestyle="none", zorder=5.5)
    data_top = max(float(up.max()), float(dc_upper) if dc_upper is not None else 0.0)
    show_threshold = threshold is not None and data_top >= 0.5 * threshold
    if show_threshold:
        ax.axhline(threshold, color="black", linestyle=":", linewidth=1.1, label=threshold_label, zorder=2)
    elif threshold is not None:
        ax.plot([], [], color="black", linestyle=":", linewidth=1.1,
                label=f"{threshold_label}: at {_fmt(threshold)}, above this axis")
    k = int(np.argmax(up))
    at_dc = dc_upper is not None and float(dc_upper) >= float(up[k])
    px, py = (x_dc, float(dc_upper)) if at_dc else (w[k], float(up[k]))
    where = r"$\omega$ = 0" if at_dc else rf"$\omega$ = {_fmt(w[k])} rad/s"
    peak_text = rf"peak {label} = {_fmt(py)} at {where}"
    if lo is not None:
        lmax = max(float(lo.max()), float(dc_lower) if dc_lower is not None else 0.0)
        peak_text += f"\n(lower bound {_fmt(lmax)})"
    if note:
        peak_text += "\n" + note
    if not at_dc:
        ax.plot([px], [py], marker="o", markersize=6, markerfacecolor="white", markeredgecolor=PALETTE[0],
                markeredgewidth=1.5, linestyle="none", zorder=5)
    # The legend goes in the upper corner away from the peak, the annotation in the other upper corner, both in
    # the head room left by the y limit (60 % above the larger of the data and the threshold drawn).
    peak_left = px < math.sqrt(w[0] * w[-1])
    ax.annotate(peak_text, xy=(px, py), xytext=(0.02 if peak_left else 0.98, 0.97), textcoords="axes fraction",
                ha="left" if peak_left else "right", va="top", multialignment="left", fontsize=8,
                bbox=dict(boxstyle="round,pad=0.3", facecolor="white", edgecolor="#bbbbbb", alpha=0.92),
                arrowprops=dict(arrowstyle="-", color="#666666", linewidth=0.8, shrinkA=0, shrinkB=4), zorder=6)
    _log_grid(ax)
    top = max(data_top, threshold if show_threshold else 0.0)
    ax.set_ylim(0, 1.6 * top if top > 0 else 1.0)
    ax.set_xlim(w[0] / 1.15, w[-1])
    ax.set_xlabel(_FREQ_XLABEL)
    ax.set_ylabel(label)
    _title_and_legend(ax, title, "upper right" if peak_left else "upper left")
    return fig


@_styled
def plot_bode(frequency, loops: Sequence[LoopResponse], *, title: str | None = None,
              height_in: float = 4.6) -> Figure:
    """Bode magnitude and phase of loop transfer functions, with crossovers and margins marked.

    Phase is unwrapped and shown in degrees; the -180 deg line and 0 dB line are drawn. Classical margins
    as in Skogestad & Postlethwaite 2005, Sec. 2.4.

    Parameters
    ----------
    frequency : ndarray, shape (n,)
        rad/s.
    loops : sequence of LoopResponse
    title : str, optional
    height_in : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    w = _frequency("frequency", frequency)
    if not loops:
        raise PlotError("loops", "nothing to plot: pass at least one LoopResponse")
    fig = _new_figure(height_in)
    ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    for i, lp in enumerate(loops):
        resp = np.asarray(lp.response, dtype=complex)
        if resp.shape != w.shape:
            raise PlotError(f"loops[{i}].response", f"has shape {resp.shape}, expected {w.shape}")
        color = PALETTE[i % len(PALETTE)]
        phase = np.degrees(np.unwrap(np.angle(resp)))
        mag = to_db(resp)
        lab = lp.label
        extra = []
        if lp.phase_margin_deg is not None:
            extra.append(f"PM {_fmt(lp.phase_margin_deg, 3)}°")
        if lp.gain_margin_db is not None:
            extra.append("GM ∞" if not math.isfinite(lp.gain_margin_db) else f"GM {_fmt(lp.gain_margin_db, 3)} dB")
        if extra:
            lab += " (" + ", ".join(extra) + ")"
        ax_m.plot(w, mag, color=color, linewidth=1.5, label=lab)
        ax_p.plot(w, phase, color=color, linewidth=1.5)
        logw = np.log(w)
        wc = lp.gain_crossover_rad_s
        if wc is not None and w[0] <= wc <= w[-1]:
            # Phase margin: a bar from the -180 deg line (the branch nearest the phase) up to the phase at wc.
            ph = float(np.interp(np.log(wc), logw, phase))
            ref180 = -180.0 + 360.0 * round((ph + 180.0) / 360.0)
            ax_m.plot([wc], [0.0], marker="o", markerfacecolor="white", markeredgecolor=color, linestyle="none",
                      zorder=5)
            ax_p.plot([wc, wc], [ref180, ph], color=color, linewidth=2.6, alpha=0.6, solid_capstyle="butt",
                      zorder=4)
            ax_p.plot([wc], [ph], marker="o", markerfacecolor="white", markeredgecolor=color, linestyle="none",
                      zorder=5)
        wp = lp.phase_crossover_rad_s
        if wp is not None and w[0] <= wp <= w[-1]:
            # Gain margin: a bar from |L(j wp)| up to 0 dB.
            mg = float(np.interp(np.log(wp), logw, mag))
            if math.isfinite(mg):
                ax_m.plot([wp, wp], [mg, 0.0], color=color, linewidth=2.6, alpha=0.6, solid_capstyle="butt",
                          zorder=4)
                ax_m.plot([wp], [mg], marker="s", markerfacecolor="white", markeredgecolor=color,
                          linestyle="none", zorder=5)
    ax_m.axhline(0.0, color="black", linewidth=0.9, zorder=2)
    lo, hi = ax_p.get_ylim()
    for k in range(int(math.floor(lo / 360.0)), int(math.ceil(hi / 360.0)) + 1):
        y = -180.0 + 360.0 * k
        if lo - 30 <= y <= hi + 30:
            ax_p.axhline(y, color="black", linewidth=0.9, linestyle="--", zorder=2)
    for ax in (ax_m, ax_p):
        _log_grid(ax)
    ax_m.set_xlim(w[0], w[-1])
    ax_m.set_ylabel("magnitude (dB)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel(_FREQ_XLABEL)
    ax_m.tick_params(labelbottom=False)
    _title_and_legend(ax_m, title, "best")
    return fig


# ----------------------------------------------------------------------------------------------------------
# Campaign results
# ----------------------------------------------------------------------------------------------------------

def _axis_label(name: str, unit: str) -> str:
    return f"{name} ({unit})" if unit else name


@_styled
def plot_histogram(values, *, label: str, unit: str = "", spec: SpecLimit | None = None, bins: int | str = "auto",
                   title: str | None = None, note: str = "", height_in: float = 3.0) -> Figure:
    """Histogram of one metric over a campaign, split into passing and failing samples by a spec.

    Non-finite samples (e.g. a diverged flight) cannot be placed on the axis; their count is stated in the box.

    Parameters
    ----------
    values : ndarray, shape (m,)
        The metric per sample, in ``unit``.
    label, unit : str
        Metric name and unit for the x axis.
    spec : SpecLimit, optional
        Draws the limit and colours the bars by pass (green) and fail (vermillion).
    bins : int or str
        numpy histogram bins.
    title : str, optional
    note : str
        Extra text, e.g. the probability of meeting the spec with its confidence interval.
    height_in : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    v = _vector("values", values, finite=False)
    fin = v[np.isfinite(v)]
    if fin.size == 0:
        raise PlotError("values", "no finite sample to draw")
    edges = np.histogram_bin_edges(fin, bins=bins)
    fig, ax = _single_axes(height_in)
    if spec is not None:
        ok = spec.passes(fin)
        ax.hist([fin[ok], fin[~ok]], bins=edges, stacked=True, color=[_PASS_COLOR, _FAIL_COLOR],
                edgecolor="white", linewidth=0.5, label=[f"meets spec ({int(ok.sum())})",
                                                         f"fails spec ({int((~ok).sum())})"])
        ax.axvline(spec.limit, color="black", linestyle="--", linewidth=1.2, label=spec.label)
    else:
        ax.hist(fin, bins=edges, color=PALETTE[0], edgecolor="white", linewidth=0.5, label=f"samples ({fin.size})")
    lines = []
    n_bad = int(v.size - fin.size)
    if n_bad:
        lines.append(f"{n_bad} non-finite sample{'s' if n_bad > 1 else ''} not shown")
    if note:
        lines += note.splitlines()
    if lines:
        ax.text(0.02, 0.97, "\n".join(lines), transform=ax.transAxes, ha="left", va="top", fontsize=8,
                bbox=dict(boxstyle="round,pad=0.3", facecolor="white", edgecolor="#bbbbbb", alpha=0.92))
    ax.set_xlabel(_axis_label(label, unit))
    ax.set_ylabel("number of samples")
    ax.grid(True, axis="y")
    ax.grid(False, axis="x")
    _title_and_legend(ax, title, "upper right")
    return fig


@_styled
def plot_scatter(x, y, *, xlabel: str, ylabel: str, xunit: str = "", yunit: str = "", passed=None,
                 spec: SpecLimit | None = None, highlight: int | None = None, highlight_label: str = "worst sample",
                 title: str | None = None, height_in: float = 3.2) -> Figure:
    """Scatter of a parameter against a metric over a campaign (sensitivity at a glance).

    Parameters
    ----------
    x, y : ndarray, shape (m,)
        E.g. the normalized mass deviation and the overshoot of each sample. Non-finite y are dropped.
    xlabel, ylabel, xunit, yunit : str
    passed : ndarray of bool, shape (m,), optional
        Whether each sample met all specs: passing samples are blue dots, failing ones vermillion crosses.
    spec : SpecLimit, optional
        Horizontal limit on y.
    highlight : int, optional
        Index of a sample to ring (e.g. the worst case).
    highlight_label : str
    title : str, optional
    height_in : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    xv = _vector("x", x)
    yv = _vector("y", y, finite=False)
    if xv.size != yv.size:
        raise PlotError("y", f"has {yv.size} values but x has {xv.size}")
    ok_mask = np.ones(xv.size, bool)
    if passed is not None:
        pm = np.asarray(passed)
        if pm.shape != xv.shape or pm.dtype != bool:
            raise PlotError("passed", f"expected a bool array of shape {xv.shape}, got {pm.dtype} {pm.shape}")
        ok_mask = pm
    fin = np.isfinite(yv)
    fig, ax = _single_axes(height_in)
    sel = fin & ok_mask
    ax.scatter(xv[sel], yv[sel], s=14, color=PALETTE[0], alpha=0.8, linewidths=0,
               label=f"meets specs ({int(sel.sum())})" if passed is not None else f"samples ({int(sel.sum())})")
    if passed is not None:
        bad = fin & ~ok_mask
        ax.scatter(xv[bad], yv[bad], s=22, color=_FAIL_COLOR, marker="x", linewidths=1.1,
                   label=f"fails a spec ({int((~ok_mask).sum())})")
    if spec is not None:
        ax.axhline(spec.limit, color="black", linestyle="--", linewidth=1.1, label=spec.label)
    if highlight is not None:
        if not 0 <= highlight < xv.size:
            raise PlotError("highlight", f"must index one of the {xv.size} samples, got {highlight}")
        if fin[highlight]:
            ax.scatter([xv[highlight]], [yv[highlight]], s=110, facecolors="none", edgecolors="black",
                       linewidths=1.3, label=highlight_label, zorder=5)
    n_bad = int((~fin).sum())
    if n_bad:
        ax.text(0.02, 0.97, f"{n_bad} non-finite sample{'s' if n_bad > 1 else ''} not shown", transform=ax.transAxes,
                ha="left", va="top", fontsize=8)
    ax.set_xlabel(_axis_label(xlabel, xunit))
    ax.set_ylabel(_axis_label(ylabel, yunit))
    _title_and_legend(ax, title, "best")
    return fig


@_styled
def plot_pareto(nominal, worst_case, *, on_front, xlabel: str = "nominal cost", ylabel: str = "worst-case cost",
                xunit: str = "", yunit: str = "", best: int | None = None, point_labels: Sequence[str] | None = None,
                title: str | None = None, height_in: float = 3.4) -> Figure:
    """Design-sweep results: nominal against worst-case cost, with the Pareto front (both minimized).

    Parameters
    ----------
    nominal, worst_case : ndarray, shape (m,)
        Cost of each design point (smaller is better), e.g. IAE of the nominal plant and the worst over delta.
        Non-finite points (failed synthesis) are left out and counted.
    on_front : ndarray of bool, shape (m,)
        Which points are non-dominated (computed by the campaign module); they are joined by a staircase.
    xlabel, ylabel, xunit, yunit : str
    best : int, optional
        Index of the chosen design (e.g. best worst case), starred and labelled.
    point_labels : sequence of str, optional
        Text next to each front point (e.g. the weight parameters).
    title : str, optional
    height_in : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    xv = _vector("nominal", nominal, finite=False)
    yv = _vector("worst_case", worst_case, finite=False)
    if xv.size != yv.size:
        raise PlotError("worst_case", f"has {yv.size} values but nominal has {xv.size}")
    front = np.asarray(on_front)
    if front.shape != xv.shape or front.dtype != bool:
        raise PlotError("on_front", f"expected a bool array of shape {xv.shape}, got {front.dtype} {front.shape}")
    if point_labels is not None and len(point_labels) != xv.size:
        raise PlotError("point_labels", f"has {len(point_labels)} entries, expected {xv.size}")
    fin = np.isfinite(xv) & np.isfinite(yv)
    if np.any(front & ~fin):
        raise PlotError("on_front", "marks a non-finite point as on the front")
    fig, ax = _single_axes(height_in)
    dom = fin & ~front
    ax.scatter(xv[dom], yv[dom], s=16, color="#9aa5b1", linewidths=0, label=f"dominated ({int(dom.sum())})")
    idx = np.flatnonzero(front)
    order = idx[np.argsort(xv[idx])]
    if order.size:
        ax.step(xv[order], yv[order], where="post", color=PALETTE[1], linewidth=1.2, zorder=3)
        ax.scatter(xv[order], yv[order], s=30, color=PALETTE[1], zorder=4, label=f"Pareto front ({order.size})")
        if point_labels is not None:
            for k in order:
                ax.annotate(point_labels[k], (xv[k], yv[k]), xytext=(4, 4), textcoords="offset points", fontsize=7,
                            color="#333333")
    if best is not None:
        if not 0 <= best < xv.size or not fin[best]:
            raise PlotError("best", f"must index a finite design point, got {best}")
        ax.scatter([xv[best]], [yv[best]], s=150, marker="*", color=PALETTE[3], edgecolors="black",
                   linewidths=0.7, zorder=5, label="chosen design")
    n_bad = int((~fin).sum())
    if n_bad:
        ax.text(0.98, 0.97, f"{n_bad} failed design point{'s' if n_bad > 1 else ''} not shown",
                transform=ax.transAxes, ha="right", va="top", fontsize=8)
    ax.set_xlabel(_axis_label(xlabel, xunit))
    ax.set_ylabel(_axis_label(ylabel, yunit))
    _title_and_legend(ax, title, "best")
    return fig


# ----------------------------------------------------------------------------------------------------------
# Reduction and comparison charts
# ----------------------------------------------------------------------------------------------------------

@_styled
def plot_reduction(orders, series: Mapping[str, np.ndarray], *, ylabel: str, unit: str = "",
                   full_order: int | None = None, limit: float | None = None, limit_label: str = "limit",
                   chosen_order: int | None = None, secondary: Mapping[str, np.ndarray] | None = None,
                   secondary_label: str = "", logy: bool = False, title: str | None = None,
                   height_in: float = 3.2) -> Figure:
    """Controller order against the closed-loop norm (and, optionally, a second metric such as mu).

    Each series has its own colour, marker and line style (the first filled and solid, the next open, larger
    and dashed), so that curves that coincide stay visible. With two series whose values are both finite at some
    order, a panel below shows their relative difference in percent (two methods that agree to 0.1 % would
    otherwise look like one line). Non-finite values (a reduced controller that does not stabilize the loop) are
    drawn in a strip at the bottom, one row per series, as crosses in the series' colour: which orders are
    unstable, and for which method.

    Parameters
    ----------
    orders : ndarray of int, shape (r,)
        Controller orders.
    series : mapping of str to ndarray, shape (r,)
        Curves against the left axis, e.g. ``{"closed-loop H-inf norm": ...}``.
    ylabel, unit : str
        Left axis.
    full_order : int, optional
        The unreduced order, a dotted vertical line.
    limit : float, optional
        A horizontal limit on the left axis (e.g. gamma of the full design).
    limit_label : str
    chosen_order : int, optional
        Lowest order that keeps every spec: a shaded band.
    secondary : mapping of str to ndarray, shape (r,), optional
        Curves against a right axis.
    secondary_label : str
    logy : bool
        Log scale on the left axis.
    title : str, optional
    height_in : float
        Height of the main panel's share (the difference panel and the strip add to it).

    Returns
    -------
    matplotlib.figure.Figure
    """
    o = _vector("orders", orders)
    if not np.all(o == np.round(o)):
        raise PlotError("orders", "controller orders must be integers")
    if not series:
        raise PlotError("series", "nothing to plot: pass at least one series")
    data = {}
    for name, vals in {**series, **(secondary or {})}.items():
        field_name = "series" if name in series else "secondary"
        v = _vector(f"{field_name}[{name!r}]", vals, finite=False)
        if v.size != o.size:
            raise PlotError(f"{field_name}[{name!r}]", f"has {v.size} values but orders has {o.size}")
        data[name] = v
    names = list(series)
    both = (np.isfinite(data[names[0]]) & np.isfinite(data[names[1]]) & (data[names[0]] != 0)) \
        if len(names) == 2 else np.zeros(o.size, dtype=bool)
    unstable = [n for n in names if np.any(~np.isfinite(data[n]))]   # a secondary curve stops where they do
    ratios = [3.0] + [1.1] * bool(both.any()) + [0.35 + 0.22 * len(unstable)] * bool(unstable)
    fig = _new_figure(height_in * sum(ratios) / 3.0 + 0.4 * bool(len(ratios) > 1))
    axes = list(fig.subplots(len(ratios), 1, sharex=True, squeeze=False, height_ratios=ratios)[:, 0])
    ax = axes[0]
    markers = ("o", "s", "^", "D", "v")
    styles = ("-", "--", ":", "-.")
    color_of = {}

    def draw(axis: Axes, names_: Sequence[str], offset: int, base_style: str | None):
        for k, name in enumerate(names_):
            v, j = data[name], offset + k
            color_of[name] = PALETTE[j % len(PALETTE)]
            fin = np.isfinite(v)
            axis.plot(o[fin], v[fin], marker=markers[j % len(markers)], linestyle=base_style or styles[j % 4],
                      color=color_of[name], linewidth=1.3 if j == 0 else 1.1, markersize=4.5 + 1.5 * (j > 0),
                      markerfacecolor=color_of[name] if j == 0 else "none", markeredgewidth=1.1,
                      zorder=3 + 0.1 * j, label=name)

    draw(ax, names, 0, None)
    if logy:
        _log_grid(ax, x=False, y=True)
    if limit is not None:
        ax.axhline(limit, color="black", linestyle="--", linewidth=1.0, label=limit_label, zorder=2)
    for a in axes:
        if full_order is not None:
            a.axvline(full_order, color="#555555", linestyle=":", linewidth=1.0,
                      label=f"full order ({full_order})" if a is ax else "_")
        if chosen_order is not None:
            a.axvspan(chosen_order - 0.4, chosen_order + 0.4, color=PALETTE[2], alpha=0.15, linewidth=0,
                      label=f"lowest order meeting all specs ({chosen_order})" if a is ax else "_")
    ax2 = None
    if secondary:
        ax2 = ax.twinx()
        ax2.grid(False)
        ax.tick_params(axis="y", right=False)
        ax2.tick_params(axis="y", left=False, right=True)
        draw(ax2, list(secondary), len(series), "--")
        ax2.set_ylabel(secondary_label)
    ax.set_ylabel(_axis_label(ylabel, unit))
    ax.margins(y=0.08)
    k = 1
    if both.any():
        d = axes[k]
        a0, a1 = data[names[0]], data[names[1]]
        rel = 100.0 * (a1[both] - a0[both]) / np.abs(a0[both])
        d.axhline(0.0, color="#555555", linewidth=0.8, zorder=2)
        d.plot(o[both], rel, marker="D", linestyle="-", color="#444444", linewidth=1.0, markersize=3.5, zorder=3,
               label=f"{_short(names[1])} minus {_short(names[0])}, relative to {_short(names[0])}")
        d.set_ylabel("difference (%)")
        top = float(np.max(np.abs(rel))) if rel.size else 0.0
        d.set_ylim(-1.15 * top - 1e-3, 1.15 * top + 1e-3)
        k += 1
    if unstable:
        st = axes[k]
        for row, name in enumerate(unstable):
            bad = ~np.isfinite(data[name])
            st.plot(o[bad], np.full(int(bad.sum()), row), marker="x", linestyle="none", color=color_of[name],
                    markersize=6.5, markeredgewidth=1.6, label="unstable closed loop" if row == 0 else "_")
        st.set_yticks(range(len(unstable)), [_short(n) for n in unstable])
        st.set_ylim(len(unstable) - 0.4, -0.6)
        st.tick_params(axis="y", length=0)
        st.grid(False, axis="y")
        st.set_ylabel("unstable", rotation=0, ha="right", va="center")
    axes[-1].set_xlabel("controller order")
    axes[-1].set_xticks(np.unique(o))
    for a in axes:
        a.set_xlim(o.min() - 0.6, o.max() + 0.6)
    if title:
        fig.suptitle(title)
    handles, labels = [], []
    for a in axes + ([ax2] if ax2 is not None else []):
        h, lab = a.get_legend_handles_labels()
        handles, labels = handles + h, labels + lab
    if unstable:   # the crosses' colour says the series; the legend shows a neutral one
        handles = [Line2D([], [], marker="x", linestyle="none", color="#333333", markersize=6.5,
                          markeredgewidth=1.6) if lab == "unstable closed loop" else h
                   for h, lab in zip(handles, labels)]
    uniq = [lab for i, lab in enumerate(labels) if lab and not lab.startswith("_") and lab not in labels[:i]]
    _legend(fig, handles, labels, loc="outside lower center",
            ncol=_legend_columns(uniq, float(fig.get_size_inches()[0]), 3))
    return fig


def _short(name: str) -> str:
    """A series name's part in parentheses (``"H-inf norm (balanced)"`` -> ``"balanced"``), else the name."""
    m = re.search(r"\(([^()]*)\)\s*$", name)
    return m.group(1) if m else name


@_styled
def plot_bars(categories: Sequence[str], series: Mapping[str, np.ndarray], *, ylabel: str, unit: str = "",
              reference_lines: Mapping[str, float] | None = None, title: str | None = None,
              value_labels: bool = True, height_in: float = 3.0) -> Figure:
    """Grouped bars, e.g. a metric per channel for H-inf, LQI and PID, or disk margins per loop.

    Parameters
    ----------
    categories : sequence of str
        Groups along the x axis (e.g. channels).
    series : mapping of str to ndarray, shape (len(categories),)
        One bar per category and series (e.g. one series per controller). Non-finite values are shown as
        "n/a" without a bar.
    ylabel, unit : str
    reference_lines : mapping of str to float, optional
        Labelled horizontal lines, e.g. ``{"spec": 10.0}`` or ``{"paper": 14.0}``.
    title : str, optional
    value_labels : bool
        Print each value on its bar.
    height_in : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    cats, data = _bar_series(categories, series)
    fig, ax = _single_axes(height_in)
    _grouped_bars(ax, cats, data, (lambda v: f"{v:.3g}") if value_labels else None)
    for i, (lab, val) in enumerate((reference_lines or {}).items()):
        ax.axhline(val, color="black", linestyle=("--", ":", "-.")[i % 3], linewidth=1.1, label=lab, zorder=4)
    ax.set_ylabel(_axis_label(ylabel, unit))
    _title_and_legend(ax, title, "best")
    return fig


def _bar_series(categories: Sequence[str], series: Mapping[str, np.ndarray]) -> tuple[list[str], dict]:
    """The checked categories and series (one value per category each) of a grouped bar chart."""
    cats = list(categories)
    if not cats:
        raise PlotError("categories", "nothing to plot: pass at least one category")
    if not series:
        raise PlotError("series", "nothing to plot: pass at least one series")
    data = {}
    for name, vals in series.items():
        v = _vector(f"series[{name!r}]", vals, finite=False)
        if v.size != len(cats):
            raise PlotError(f"series[{name!r}]", f"has {v.size} values but there are {len(cats)} categories")
        data[name] = v
    return cats, data


def _grouped_bars(ax: Axes, cats: Sequence[str], data: Mapping[str, np.ndarray], label: Callable | None,
                  bottom: Mapping[str, np.ndarray] | None = None, texts: Mapping[str, Sequence[str]] | None = None,
                  fontsize: float = 7.0) -> None:
    """One bar per category and series (from ``bottom``, default 0, to the value); a non-finite value is "n/a"
    without a bar; each bar labelled ``label(value)`` or by ``texts[series][category]``."""
    width = 0.8 / len(data)
    x = np.arange(len(cats))
    for k, (name, v) in enumerate(data.items()):
        pos = x - 0.4 + width * (k + 0.5)
        b = np.zeros(v.size) if bottom is None else np.asarray(bottom[name], dtype=float)
        fin = np.isfinite(v) & np.isfinite(b)
        bars = ax.bar(pos[fin], v[fin] - b[fin], bottom=b[fin], width=width * 0.92, color=PALETTE[k % len(PALETTE)],
                      label=name, zorder=3)
        if texts is not None:
            ax.bar_label(bars, labels=[t for t, f in zip(texts[name], fin) if f], fontsize=fontsize, padding=1.5)
        elif label is not None:
            ax.bar_label(bars, labels=[label(float(val)) for val in v[fin]], fontsize=fontsize, padding=1.5)
        for p in pos[~fin]:
            ax.text(p, 0, "n/a", ha="center", va="bottom", fontsize=fontsize, color="#666666")
    ax.set_xticks(x, [tex_symbol(c) for c in cats])
    ax.tick_params(axis="x", length=0, top=False)
    ax.grid(False, axis="x")
    ax.margins(y=0.12)


@_styled
def plot_disk_margins(categories: Sequence[str], alpha: Mapping[str, np.ndarray], *, skew: float = 0.0,
                      title: str | None = None, height_in: float = 5.0) -> Figure:
    """Disk margins as bars, above the gain and phase margins each one guarantees.

    Three panels, one above the other (so that they keep their labels in a single journal column): the disk
    size ``alpha``; the gain margin it implies, a bar from the lower to the upper gain change in dB (both
    sides: the loop stays stable for any gain in that range); and the phase margin in degrees
    (:func:`helirobust.robust.margins.disk_margin_from_alpha`: for the balanced disk, ``skew = 0``,
    ``[(2 - alpha)/(2 + alpha), (2 + alpha)/(2 - alpha)]`` and ``2 atan(alpha/2)``; Seiler, Packard & Gahinet
    2020). These are the numbers MATLAB's ``diskmargin`` reports as ``GainMargin`` and ``PhaseMargin``. An
    upper gain margin that is infinite (``alpha >= 2`` for ``skew = 0``) is drawn to the top of the panel and
    labelled so.

    Parameters
    ----------
    categories : sequence of str
        Groups along each panel's x axis (e.g. ``"plant input"``, ``"plant output"``).
    alpha : mapping of str to ndarray, shape (len(categories),)
        Disk margin of each series (e.g. one per controller) at each category; non-finite: "n/a".
    skew : float
        Skew of the disks (0: balanced).
    title : str, optional
    height_in : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .robust.margins import disk_margin_from_alpha

    cats, data = _bar_series(categories, alpha)
    lo, hi, pm, txt = {}, {}, {}, {}
    for name, v in data.items():
        dm = [disk_margin_from_alpha(a, skew) if np.isfinite(a) and a >= 0 else None for a in v]
        lo[name] = np.array([d.gain_margin_low_db if d else np.nan for d in dm])
        hi[name] = np.array([d.gain_margin_high_db if d else np.nan for d in dm])
        pm[name] = np.array([d.phase_margin_deg if d else np.nan for d in dm])
    finite_hi = np.concatenate([h[np.isfinite(h)] for h in hi.values()] + [np.zeros(1)])
    finite_lo = np.concatenate([x[np.isfinite(x)] for x in lo.values()] + [np.zeros(1)])
    top = 1.15 * max(float(finite_hi.max()), 1.0)         # where an infinite margin's bar ends
    bottom = 1.15 * min(float(finite_lo.min()), -1.0)
    for name in data:
        inf_hi, inf_lo = np.isposinf(hi[name]), np.isneginf(lo[name])
        txt[name] = [("+∞" if ih else f"+{h:.3g}") + " / " + ("−∞" if il else f"−{-l:.3g}")
                     if ih or il or abs(h + l) > 0.005 * max(abs(h), 1.0) else f"±{h:.3g}"
                     for h, l, ih, il in zip(hi[name], lo[name], inf_hi, inf_lo)]
        hi[name] = np.where(inf_hi, top, hi[name])
        lo[name] = np.where(inf_lo, bottom, lo[name])
    fig = _new_figure(height_in)
    axes = fig.subplots(3, 1, sharex=True)
    for ax in axes[:-1]:
        ax.tick_params(axis="x", labelbottom=False)
    _grouped_bars(axes[0], cats, data, lambda a: f"{a:.3g}")
    axes[0].set_ylabel("disk margin α")
    _grouped_bars(axes[1], cats, hi, None, bottom=lo, texts=txt, fontsize=6.5)
    axes[1].axhline(0.0, color="#555555", linewidth=0.8, zorder=2)
    axes[1].set_ylabel("gain margin (dB)")
    axes[1].set_ylim(1.05 * bottom, 1.15 * top)
    _grouped_bars(axes[2], cats, pm, lambda p: f"{p:.3g}°")
    axes[2].set_ylabel("phase margin (°)")
    axes[2].set_ylim(0.0, min(180.0, 1.2 * max([float(np.nanmax(p)) for p in pm.values()
                                                 if np.isfinite(p).any()] + [10.0])))
    if title:
        fig.suptitle(title)
    h, lab = axes[0].get_legend_handles_labels()
    _legend(fig, h, lab, loc="outside lower center", ncol=_legend_columns(lab, float(fig.get_size_inches()[0]), 5))
    return fig


@_styled
def plot_against_parameter(x, panels: Sequence[tuple[str, str, Mapping[str, np.ndarray]]], *, xlabel: str,
                           xunit: str = "", title: str | None = None, height_in: float | None = None) -> Figure:
    """Quantities against a parameter (e.g. a schedule's gamma, margins and controller poles against speed),
    one panel per quantity, each series drawn with markers at the parameter values.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Parameter values (e.g. design speeds, m/s).
    panels : sequence of (ylabel, unit, {series label: ndarray (n,)}) tuples
        One panel each; non-finite values are left out.
    xlabel, xunit : str
    title : str, optional
    height_in : float, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    xv = _vector("x", x, finite=True)
    if not panels:
        raise PlotError("panels", "nothing to plot: pass at least one panel")
    fig = _new_figure(height_in if height_in is not None else 1.0 + 1.7 * len(panels))
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (ylabel, unit, series) in zip(axes, panels):
        for k, (name, vals) in enumerate(series.items()):
            v = _vector(f"panels[{ylabel!r}][{name!r}]", vals, finite=False)
            if v.size != xv.size:
                raise PlotError(f"panels[{ylabel!r}][{name!r}]", f"has {v.size} values for {xv.size} parameters")
            ok = np.isfinite(v)
            ax.plot(xv[ok], v[ok], marker="o", markersize=3.5, color=PALETTE[k % len(PALETTE)], label=name)
        ax.set_ylabel(_axis_label(ylabel, unit))
        if len(series) > 1:
            ax.legend(loc="best", fontsize=7)
    axes[-1].set_xlabel(_axis_label(xlabel, xunit))
    if title:
        fig.suptitle(title)
    return fig


# ----------------------------------------------------------------------------------------------------------
# Saving
# ----------------------------------------------------------------------------------------------------------

def fit_width(fig: Figure, width_in: float) -> Figure:
    """Resize a drawn figure to ``width_in`` inches, with fonts sized for that width (in place; returns ``fig``).

    The figures are drawn :data:`FIG_WIDTH_IN` wide. Scaled down as an image in a 3.5 in journal column their
    9 pt labels would print at 4.5 pt; resized instead, the layout is redone at the new size (constrained
    layout) and the fonts shrink only by ``(width / 7)^(1/4)`` (9 pt to 7.6 pt at 3.5 in), the height by the
    square root of the width ratio, so that panels keep room for their labels.
    """
    try:
        width_in = float(width_in)
    except (TypeError, ValueError):
        raise PlotError("width_in", f"must be a number of inches, got {width_in!r}") from None
    if not (1.0 <= width_in <= 20.0):
        raise PlotError("width_in", f"must be between 1 and 20 inches, got {width_in:g}")
    w0, h0 = (float(v) for v in fig.get_size_inches())
    if abs(width_in - w0) <= 1e-9:
        return fig
    k = width_in / w0
    fig.set_size_inches(width_in, h0 * math.sqrt(k))
    font = k ** 0.25
    for t in fig.findobj(Text):
        t.set_fontsize(t.get_fontsize() * font)
    if k < 0.75:
        # narrower than about 5 in: long panel titles on two lines, figure legends in fewer columns
        for ax in fig.axes:
            for t in (ax.title, getattr(ax, "_left_title", None)):
                if t is not None and len(t.get_text()) > 24 and "\n" not in t.get_text():
                    t.set_text(_two_lines(t.get_text()))
        for leg in list(fig.legends):   # a legend's layout is fixed when it is made: make it again
            texts = [t.get_text() for t in leg.get_texts()]
            handles = list(leg.legend_handles)
            ncol = _legend_columns(texts, width_in, len(texts), 8.0 * font)
            if ncol < leg._ncols:
                size = leg.get_texts()[0].get_fontsize()
                extra_rows = math.ceil(len(texts) / ncol) - math.ceil(len(texts) / leg._ncols)
                leg.remove()
                fig.legend(handles, texts, loc="outside lower center", ncol=ncol, fontsize=size)
                w, h = fig.get_size_inches()   # the panels keep their height: the legend's new rows add to it
                fig.set_size_inches(w, h + 1.5 * size / 72.0 * extra_rows)
    return fig


def _two_lines(text: str) -> str:
    """``text`` broken at the space nearest its middle (before a parenthesis when there is one)."""
    cut = text.find(" (")
    if cut <= 0:
        spaces = [i for i, c in enumerate(text) if c == " "]
        if not spaces:
            return text
        cut = min(spaces, key=lambda i: abs(i - len(text) / 2))
    return text[:cut] + "\n" + text[cut + 1:]


def save_figure(fig: Figure, path_without_suffix: str | Path, formats: Sequence[str] = ("png", "svg"),
                dpi: int = 200, width_in: float | None = None) -> list[Path]:
    """Write ``fig`` as ``path.png``, ``path.svg`` (and/or ``path.pdf``), each atomically.

    Each file is written to a temporary file in the target folder and renamed over the target
    (:func:`helirobust.fileio.atomic_write_with`), so an interrupted run never leaves a truncated figure. The
    SVG and PDF carry no creation date, so the same figure gives the same bytes.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path_without_suffix : str or Path
        Target path without extension, e.g. ``out/figures/fig07_sensitivity``.
    formats : sequence of {"png", "svg", "pdf"}
    dpi : int
        Raster resolution of the PNG, dots per inch (at least 150).
    width_in : float, optional
        Resize the figure to this width first (:func:`fit_width`); default: as drawn.

    Returns
    -------
    list of Path
        The files written, in the order of ``formats``.
    """
    if not isinstance(fig, Figure):
        raise PlotError("fig", f"expected a matplotlib Figure, got {type(fig).__name__}")
    if width_in is not None:
        fit_width(fig, width_in)
    base = Path(path_without_suffix)
    if base.suffix.lower().lstrip(".") in _FORMATS:
        raise PlotError("path_without_suffix", f"{base} already ends in {base.suffix}; pass the path without "
                                               "its extension, the formats add it")
    if not formats:
        raise PlotError("formats", "pass at least one of 'png', 'svg', 'pdf'")
    bad = [f for f in formats if f not in _FORMATS]
    if bad:
        raise PlotError("formats", f"unsupported {bad}; choose from {', '.join(_FORMATS)}")
    if dpi < 150:
        raise PlotError("dpi", f"must be at least 150 for print quality, got {dpi}")
    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    written = []
    metadata = {"png": {"Software": None}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}
    engine = fig.get_layout_engine()
    try:
        with rc_context(STYLE):
            for fmt in dict.fromkeys(formats):
                target = base.with_name(f"{base.name}.{fmt}")

                def writer(tmp: Path, fmt: str = fmt) -> None:
                    fig.savefig(tmp, format=fmt, dpi=dpi, metadata=metadata[fmt])

                written.append(atomic_write_with(target, writer))
                # the first format has laid the figure out; the others reuse that layout instead of redoing it
                if engine is not None:
                    fig.set_layout_engine("none")
    finally:
        if engine is not None:
            fig.set_layout_engine(engine)
    return written
