"""Tests of helirobust.plotting: what is drawn matches the data handed in, and files are written atomically.

Expected numbers come from closed forms: 20 log10 of a gain, the peak of a second-order step response
(overshoot exp(-zeta pi / sqrt(1 - zeta^2)) at t_p = pi / omega_d), the size of a 7 in x 200 dpi raster.
"""

from __future__ import annotations

import ast
import math
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.colorbar import Colorbar
from matplotlib.figure import Figure

from helirobust import plotting as P
from helirobust.errors import InputError

W = np.logspace(-2, 2, 200)


def _lines_with_label(ax, label):
    return [ln for ln in ax.get_lines() if ln.get_label() == label]


def _legend_texts(obj):
    legends = [obj.get_legend()] if hasattr(obj, "get_legend") and obj.get_legend() else []
    legends += list(getattr(obj, "legends", []))
    return [t.get_text() for lg in legends for t in lg.get_texts()]


# ---------------------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------------------

def test_to_db_closed_form_and_gaps():
    # 20 log10(10) = 20 dB, 20 log10(0.1) = -20 dB, |-1| -> 0 dB; zero and inf have no dB value (closed form).
    out = P.to_db(np.array([10.0, 0.1, -1.0, 0.0, np.inf]))
    assert out[:3] == pytest.approx([20.0, -20.0, 0.0])
    assert np.isnan(out[3]) and np.isnan(out[4])
    # Complex gains use their modulus: |3 + 4j| = 5 -> 20 log10 5 (closed form).
    assert P.to_db(np.array([3 + 4j]))[0] == pytest.approx(20 * math.log10(5.0))


@pytest.mark.parametrize("name, expected", [
    ("theta", r"$\theta$"), ("phi", r"$\phi$"), ("delta_a", r"$\delta_{a}$"), ("u", "$u$"),
    ("x_1", "$x_{1}$"), ("Bc", "Bc"), ("$B_c$", "$B_c$"), ("r_fb", r"$r_{\mathrm{fb}}$"), ("my signal", "my signal"),
])
def test_tex_symbol(name, expected):
    assert P.tex_symbol(name) == expected


def test_channel_axis_label_has_unit():
    assert P.Channel("theta", "rad").axis_label() == r"$\theta$ (rad)"
    assert P.Channel("ratio").axis_label() == "ratio"
    assert P.Channel("Bc", "rad", symbol="$B_c$").axis_label() == "$B_c$ (rad)"


def test_module_uses_no_pyplot_and_leaves_rcparams_alone():
    src = Path(P.__file__).read_text()
    mods = {n.module for n in ast.walk(ast.parse(src)) if isinstance(n, ast.ImportFrom)}
    mods |= {a.name for n in ast.walk(ast.parse(src)) if isinstance(n, ast.Import) for a in n.names}
    assert "matplotlib.pyplot" not in mods
    before = dict(matplotlib.rcParams)
    P.plot_singular_values([P.SigmaCurve(W, 1 / W, "a")])
    after = dict(matplotlib.rcParams)
    changed = {k for k in before if before[k] != after[k] and not (isinstance(before[k], float)
                                                                    and math.isnan(before[k]))}
    assert not changed, f"plotting changed global rcParams: {sorted(changed)}"


# ---------------------------------------------------------------------------------------------------------
# singular values
# ---------------------------------------------------------------------------------------------------------

def test_singular_values_draws_db_of_every_column_and_bounds():
    # sigma_1 = 10/w and sigma_2 = 1/w: 20 log10 of them is a -20 dB/decade line (closed form).
    sv = np.column_stack([1.0 / W, 10.0 / W])   # unsorted on purpose: the largest is drawn first
    bound = np.full(W.size, 2.0)
    fig = P.plot_singular_values(
        [P.SigmaCurve(W, sv, "P"), P.SigmaCurve(W, bound, "1/W1", kind="bound"),
         P.SigmaCurve(W, 2 * bound, "gamma/W1", kind="scaled_bound")],
        markers=[P.FrequencyMarker(1.0, "crossover", level=10.0)], title="t")
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log"
    assert "rad/s" in ax.get_xlabel() and "dB" in ax.get_ylabel()
    # each line of the legend says which singular value it is: the largest thick, the others thin
    main = _lines_with_label(ax, r"P ($\bar\sigma$, thick)")
    assert len(main) == 1
    np.testing.assert_allclose(main[0].get_ydata(), 20 * np.log10(10.0 / W))   # largest singular value
    minor = _lines_with_label(ax, r"P (other $\sigma_i$, thin)")
    np.testing.assert_allclose(minor[0].get_ydata(), 20 * np.log10(1.0 / W))
    assert minor[0].get_linewidth() < main[0].get_linewidth()
    (b,) = _lines_with_label(ax, "1/W1")
    assert b.get_linestyle() == "--"
    np.testing.assert_allclose(b.get_ydata(), 20 * math.log10(2.0))            # 6.02 dB (closed form)
    (sb,) = _lines_with_label(ax, "gamma/W1")
    assert sb.get_linestyle() == ":"
    texts = _legend_texts(ax)
    assert r"P ($\bar\sigma$, thick)" in texts and "1/W1" in texts
    assert any(t.startswith("crossover") and "1.00 rad/s" in t for t in texts)
    # The marker point sits at 20 log10(10) = 20 dB (closed form).
    pts = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    assert pts and pts[0].get_ydata()[0] == pytest.approx(20.0)


@pytest.mark.parametrize("bad, field", [
    (dict(frequency=-W), "frequency"),
    (dict(frequency=W[::-1]), "frequency"),
    (dict(sigma=np.ones(W.size - 1)), "sigma"),
    (dict(sigma=np.full(W.size, np.nan)), "sigma"),
    (dict(kind="dotted"), "kind"),
])
def test_singular_values_rejects_bad_data(bad, field):
    kw = dict(frequency=W, sigma=np.ones(W.size), label="x")
    kw.update(bad)
    with pytest.raises(P.PlotError) as err:
        P.plot_singular_values([P.SigmaCurve(**kw)])
    assert field in err.value.field
    assert isinstance(err.value, InputError)


def test_singular_values_needs_a_curve():
    with pytest.raises(P.PlotError, match="at least one"):
        P.plot_singular_values([])


def test_sigma_family_colours_members_by_parameter_and_adds_colorbar():
    deltas = np.array([-1.0, 0.0, 1.0])
    fam = np.stack([np.column_stack([(1 + 0.2 * d) / W, 0.1 / W]) for d in deltas])   # (3, n, 2)
    fig = P.plot_sigma_family(W, fam, parameter=deltas, nominal=fam[1], bounds=[P.SigmaCurve(W, np.ones(W.size),
                                                                                               "1/W", kind="bound")])
    ax = fig.axes[0]
    members = [ln for ln in ax.get_lines() if ln.get_zorder() == 2]
    assert len(members) == 3 * 2                                  # m members x k singular values
    colors = {tuple(ln.get_color()) for ln in members}
    assert len(colors) == 3                                       # one colour per delta
    (nom,) = _lines_with_label(ax, r"nominal ($\delta$ = 0)")
    np.testing.assert_allclose(nom.get_ydata(), 20 * np.log10(1.0 / W))    # 20 log10 of the nominal sigma_max
    assert len(fig.axes) == 2, "a colour bar axis is added for the parameter"
    assert any("3 members" in t for t in _legend_texts(ax))


def test_sigma_family_without_parameter_is_grey_and_has_no_colorbar():
    fam = np.stack([k / W for k in (1.0, 2.0, 3.0)])
    fig = P.plot_sigma_family(W, fam)
    assert len(fig.axes) == 1
    colors = {ln.get_color() for ln in fig.axes[0].get_lines()}
    assert len(colors) == 1


def test_sigma_family_checks_parameter_length():
    with pytest.raises(P.PlotError, match="2 values but the family has 3"):
        P.plot_sigma_family(W, np.ones((3, W.size)), parameter=[0.0, 1.0])


# ---------------------------------------------------------------------------------------------------------
# time histories
# ---------------------------------------------------------------------------------------------------------

T = np.linspace(0.0, 10.0, 501)
CHANNELS = [P.Channel("theta", "rad", description="pitch angle"), P.Channel("q", "rad/s", description="pitch rate")]


def _trace(label, scale=1.0, t=T):
    return P.Trace(label, t, {"theta": scale * np.sin(t), "q": scale * np.cos(t)})


def test_time_histories_one_panel_per_channel_with_units_reference_and_events():
    ref = P.Trace("reference", T, {"theta": np.where(T < 5, 0.6, 0.5)})
    events = [P.TimeEvent(5.0, "reference step", "step"), P.TimeEvent(2.0, "output disturbance", "disturbance"),
              P.TimeEvent(7.0, "output disturbance", "disturbance")]
    short = _trace("nonlinear (stopped at 8 s)", 1.1, T[T <= 8.0])
    fig = P.plot_time_histories(CHANNELS, [_trace("linear"), short], reference=ref, events=events, ncols=1)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 2
    assert axes[0].get_ylabel() == r"$\theta$ (rad)" and axes[1].get_ylabel() == "$q$ (rad/s)"
    assert axes[0].get_title(loc="left") == "pitch angle"
    assert axes[1].get_xlabel() == "time (s)"
    # Reference only where given: dashed and black, on the theta panel.
    refs0 = _lines_with_label(axes[0], "reference")
    assert len(refs0) == 1 and refs0[0].get_linestyle() == "--"
    assert not _lines_with_label(axes[1], "reference")
    # Three vertical event lines per panel.
    assert len([ln for ln in axes[1].get_lines() if ln.get_label() in ("reference step", "output disturbance")]) == 3
    # The shorter run keeps its own time vector.
    (nl,) = _lines_with_label(axes[0], "nonlinear (stopped at 8 s)")
    assert nl.get_xdata()[-1] == pytest.approx(8.0)
    np.testing.assert_allclose(nl.get_ydata(), 1.1 * np.sin(T[T <= 8.0]))
    # One figure legend listing each label once.
    texts = _legend_texts(fig)
    assert sorted(texts) == sorted({"linear", "nonlinear (stopped at 8 s)", "reference", "reference step",
                                    "output disturbance"})


def test_time_histories_grid_hides_unused_panels():
    chans = CHANNELS + [P.Channel("theta2", "rad")]
    tr = P.Trace("a", T, {"theta": T, "q": T, "theta2": T})
    fig = P.plot_time_histories(chans, [tr], ncols=2)
    assert len(fig.axes) == 4 and sum(ax.get_visible() for ax in fig.axes) == 3


def test_time_histories_errors_name_the_problem():
    with pytest.raises(P.PlotError, match="no trace has a signal named 'r'"):
        P.plot_time_histories([P.Channel("r", "rad/s")], [_trace("a")])
    bad = P.Trace("a", T, {"theta": np.ones(3), "q": np.cos(T)})
    with pytest.raises(P.PlotError) as err:
        P.plot_time_histories(CHANNELS, [bad])
    assert "values['theta']" in err.value.field
    with pytest.raises(P.PlotError, match="duplicate"):
        P.plot_time_histories([CHANNELS[0], CHANNELS[0]], [_trace("a")])
    with pytest.raises(P.PlotError, match="kind"):
        P.plot_time_histories(CHANNELS, [_trace("a")], events=[P.TimeEvent(1.0, "x", "explosion")])


def test_time_family_colourbar_and_nominal():
    deltas = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
    traces = [_trace(f"delta = {d:g}", 1 + 0.1 * d) for d in deltas]
    fig = P.plot_time_family(CHANNELS, traces, parameter=deltas, nominal_index=2)
    assert any(isinstance(getattr(ax, "_colorbar", None), Colorbar) for ax in fig.axes)
    panel = fig.axes[0]
    (nom,) = _lines_with_label(panel, "delta = 0")
    members = [ln for ln in panel.get_lines() if ln.get_zorder() == 2]
    # the nominal is black, thin and under the family, so that it hides no member
    assert nom.get_color() == "black" and nom.get_zorder() < members[0].get_zorder()
    assert nom.get_linewidth() <= members[0].get_linewidth()
    assert len(members) == 4 and len({tuple(ln.get_color()) for ln in members}) == 4
    assert any(t == "family (5 runs)" for t in _legend_texts(fig))
    with pytest.raises(P.PlotError, match="nominal_index"):
        P.plot_time_family(CHANNELS, traces, nominal_index=5)


def test_step_panel_marks_peak_of_second_order_response():
    zeta, wn = 0.5, 2.0
    wd = wn * math.sqrt(1 - zeta ** 2)
    t = np.linspace(0, 10, 4001)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * t))
    tp = math.pi / wd                                           # closed form peak time
    mp = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))   # closed form overshoot, 16.3 %
    panel = P.StepPanel(P.Channel("theta", "rad"), t, y, rise_time_s=0.8, overshoot_pct=mp, peak_time_s=tp,
                        settling_time_s=4.0, note="paper: 14 %")
    fig = P.plot_step_responses([panel])
    ax = fig.axes[0]
    (peak,) = _lines_with_label(ax, "peak")
    assert peak.get_xdata()[0] == pytest.approx(tp)
    assert peak.get_ydata()[0] == pytest.approx(1 + mp / 100, rel=1e-4)
    box = [t.get_text() for t in ax.texts]
    assert any("16.3 %" in s and "paper: 14 %" in s for s in box)
    (settle,) = _lines_with_label(ax, "settling time")
    assert settle.get_xdata()[0] == pytest.approx(4.0)


# ---------------------------------------------------------------------------------------------------------
# mu and margins
# ---------------------------------------------------------------------------------------------------------

def test_mu_plot_annotates_the_peak():
    up = 0.5 + 0.3 * np.exp(-np.log(W / 3.0) ** 2)   # peak 0.8 at 3 rad/s... on the grid
    k = int(np.argmax(up))
    fig = P.plot_mu(W, up, 0.95 * up, note="margin 125 %")
    ax = fig.axes[0]
    ann = [c for c in ax.texts if "peak" in c.get_text()]
    assert ann and f"{up[k]:.3f}" in ann[0].get_text() and "margin 125 %" in ann[0].get_text()
    assert ax.get_ylim()[0] == 0.0 and ax.get_ylim()[1] >= 1.0
    with pytest.raises(P.PlotError, match="exceeds the upper bound"):
        P.plot_mu(W, up, 1.1 * up)


def test_bode_margins_drawn_where_given():
    s = 1j * W
    L = 5 / (s * (0.1 * s + 1))
    fig = P.plot_bode(W, [P.LoopResponse("L", L, gain_crossover_rad_s=6.0, phase_margin_deg=59.0)])
    ax_m, ax_p = fig.axes
    (mag,) = _lines_with_label(ax_m, "L (PM 59.0°)")
    np.testing.assert_allclose(mag.get_ydata(), 20 * np.log10(np.abs(L)))
    # Phase is unwrapped in degrees: an integrator plus a lag starts near -90 deg (closed form).
    assert ax_p.get_lines()[0].get_ydata()[0] == pytest.approx(-90.0, abs=0.1)
    with pytest.raises(P.PlotError, match="shape"):
        P.plot_bode(W, [P.LoopResponse("L", L[:-1])])


# ---------------------------------------------------------------------------------------------------------
# campaign charts
# ---------------------------------------------------------------------------------------------------------

def test_histogram_splits_pass_and_fail_and_counts_non_finite():
    vals = np.array([1.0, 2.0, 3.0, 12.0, 15.0, np.nan])
    fig = P.plot_histogram(vals, label="overshoot", unit="%", spec=P.SpecLimit(10.0, "<=", "spec"), bins=5)
    ax = fig.axes[0]
    texts = _legend_texts(ax)
    assert "meets spec (3)" in texts and "fails spec (2)" in texts     # counted by hand from vals
    heights = sum(p.get_height() for p in ax.patches)
    assert heights == 5                                                 # the finite samples
    assert any("1 non-finite sample not shown" in t.get_text() for t in ax.texts)
    assert ax.get_xlabel() == "overshoot (%)"
    with pytest.raises(P.PlotError, match="no finite sample"):
        P.plot_histogram([np.nan], label="x")


def test_spec_limit_directions():
    assert list(P.SpecLimit(1.0, "<=").passes([0.5, 1.0, 2.0])) == [True, True, False]
    assert list(P.SpecLimit(1.0, ">=").passes([0.5, 1.0, 2.0])) == [False, True, True]
    with pytest.raises(P.PlotError, match="direction"):
        P.SpecLimit(1.0, "<")


def test_scatter_and_pareto():
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, 40)
    y = 5 + 10 * x ** 2
    passed = y <= 10
    fig = P.plot_scatter(x, y, xlabel="delta", ylabel="overshoot", yunit="%", passed=passed,
                         spec=P.SpecLimit(10.0), highlight=int(np.argmax(y)))
    texts = _legend_texts(fig.axes[0])
    assert f"meets specs ({int(passed.sum())})" in texts and f"fails a spec ({int((~passed).sum())})" in texts
    with pytest.raises(P.PlotError, match="bool"):
        P.plot_scatter(x, y, xlabel="a", ylabel="b", passed=passed.astype(int))

    nominal = np.array([1.0, 2.0, 3.0, 2.5, np.nan])
    worst = np.array([3.0, 2.0, 1.0, 2.5, 1.0])
    front = np.array([True, True, True, False, False])   # non-dominated by inspection
    fig = P.plot_pareto(nominal, worst, on_front=front, best=1, point_labels=["a", "b", "c", "d", "e"])
    ax = fig.axes[0]
    texts = _legend_texts(ax)
    assert "Pareto front (3)" in texts and "dominated (1)" in texts and "chosen design" in texts
    assert any("1 failed design point" in t.get_text() for t in ax.texts)
    with pytest.raises(P.PlotError, match="non-finite"):
        P.plot_pareto(nominal, worst, on_front=np.array([True, True, True, False, True]))


def test_reduction_marks_unstable_orders_and_bars_mark_missing():
    orders = np.array([2, 4, 6, 8])
    norm = np.array([np.inf, 2.0, 1.4, 1.3])
    fig = P.plot_reduction(orders, {"closed-loop norm": norm}, ylabel="norm", full_order=8, limit=1.35,
                           chosen_order=6, secondary={"mu peak": np.array([1.2, 0.9, 0.7, 0.6])},
                           secondary_label="mu")
    ax = fig.axes[0]
    (line,) = _lines_with_label(ax, "closed-loop norm")
    np.testing.assert_allclose(line.get_xdata(), [4, 6, 8])
    texts = _legend_texts(fig)
    assert "unstable closed loop" in texts and "mu peak" in texts
    # the unstable order is a cross in a strip of its own, not on the main panel's top spine
    strip = fig.axes[1]
    (cross,) = _lines_with_label(strip, "unstable closed loop")
    np.testing.assert_allclose(cross.get_xdata(), [2])
    assert not _lines_with_label(ax, "unstable closed loop")
    with pytest.raises(P.PlotError, match="integers"):
        P.plot_reduction([1.5, 2.0], {"a": [1.0, 2.0]}, ylabel="n")


def test_reduction_keeps_two_coinciding_methods_apart_and_says_whose_orders_are_unstable():
    orders = np.array([1, 2, 3, 4])
    bal = np.array([np.inf, 2.0, 1.5, 1.0])
    cop = np.array([np.inf, np.inf, 1.5015, 1.0])     # 0.1 % above balanced at order 3: the curves coincide
    fig = P.plot_reduction(orders, {"norm (balanced)": bal, "norm (coprime)": cop}, ylabel="norm")
    main, diff, strip = fig.axes
    (b,) = _lines_with_label(main, "norm (balanced)")
    (c,) = _lines_with_label(main, "norm (coprime)")
    assert b.get_marker() != c.get_marker() and b.get_linestyle() != c.get_linestyle()
    assert c.get_markerfacecolor() == "none"                 # open marker: the one below shows through
    (d,) = [ln for ln in diff.get_lines() if "relative" in ln.get_label()]
    # (1.5015 - 1.5) / 1.5 = 0.1 %, (1 - 1) / 1 = 0 %
    np.testing.assert_allclose(d.get_xdata(), [3, 4])
    np.testing.assert_allclose(d.get_ydata(), [0.1, 0.0], atol=1e-9)
    rows = {t.get_text() for t in strip.get_yticklabels()}
    assert rows == {"balanced", "coprime"}
    (x,) = [ln for ln in strip.get_lines() if ln.get_color() == c.get_color()]
    np.testing.assert_allclose(x.get_xdata(), [1, 2])        # coprime unstable at 1 and 2, balanced at 1 only


def test_disk_margins_show_the_gain_and_phase_margins_each_alpha_guarantees():
    # balanced disk, alpha = 0.7835 (translation H-inf): (2 + a)/(2 - a) = 2.288 -> +-7.19 dB,
    # 2 atan(a / 2) = 42.8 deg (Seiler, Packard & Gahinet 2020, Eqs for sigma = 0); alpha = 2.5 -> any gain
    fig = P.plot_disk_margins(["input", "output"], {"hinf": [0.7835, 2.5], "pid": [np.nan, 0.5]})
    a_ax, g_ax, p_ax = fig.axes
    gain_texts = [t.get_text() for t in g_ax.texts]
    assert "±7.19" in gain_texts and "+∞ / −∞" in gain_texts
    phase_texts = [t.get_text() for t in p_ax.texts]
    assert "42.8°" in phase_texts and "n/a" in phase_texts
    bars = [r for r in g_ax.patches if r.get_label() == "hinf" or r.get_height() > 0]
    first = min(bars, key=lambda r: r.get_x())
    assert first.get_y() == pytest.approx(-7.19, abs=0.01) and first.get_height() == pytest.approx(14.38, abs=0.02)
    assert set(_legend_texts(fig)) == {"hinf", "pid"}

    fig = P.plot_bars(["theta", "phi"], {"H-inf": [5.0, 6.0], "PID": [np.nan, 9.0]}, ylabel="overshoot", unit="%",
                      reference_lines={"paper": 14.0})
    ax = fig.axes[0]
    assert len(ax.patches) == 3                                  # the NaN bar is not drawn
    assert any(t.get_text() == "n/a" for t in ax.texts)
    assert [t.get_text() for t in ax.get_xticklabels()] == [r"$\theta$", r"$\phi$"]
    with pytest.raises(P.PlotError, match="categories"):
        P.plot_bars(["a"], {"x": [1.0, 2.0]}, ylabel="y")


# ---------------------------------------------------------------------------------------------------------
# saving
# ---------------------------------------------------------------------------------------------------------

def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_save_figure_png_and_svg_deterministic(tmp_path):
    def make():
        return P.plot_singular_values([P.SigmaCurve(W, 1 / W, "a")], height_in=3.0)

    paths = P.save_figure(make(), tmp_path / "figures" / "fig02_sigma")
    assert [p.name for p in paths] == ["fig02_sigma.png", "fig02_sigma.svg"]
    # 7.0 in x 200 dpi = 1400 px wide, 3.0 in x 200 dpi = 600 px high (constrained layout keeps the size).
    assert _png_size(paths[0]) == (1400, 600)
    root = ET.parse(paths[1]).getroot()
    assert root.tag.endswith("svg")
    svg = paths[1].read_text()
    assert "<dc:date>" not in svg
    first = [p.read_bytes() for p in paths]
    again = P.save_figure(make(), tmp_path / "figures" / "fig02_sigma")
    assert [p.read_bytes() for p in again] == first, "the same figure must give the same bytes"
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == ["fig02_sigma.png", "fig02_sigma.svg"]
    # A dot in the stem is kept (the suffix is appended, not substituted).
    (p,) = P.save_figure(make(), tmp_path / "fig.v2", formats=("png",), dpi=150)
    assert p.name == "fig.v2.png" and _png_size(p)[0] == 1050    # 7.0 in x 150 dpi


def test_save_figure_is_atomic_on_failure(tmp_path):
    fig = P.plot_singular_values([P.SigmaCurve(W, 1 / W, "a")])
    (good,) = P.save_figure(fig, tmp_path / "f", formats=("png",))
    before = good.read_bytes()

    class Boom(RuntimeError):
        pass

    def failing_savefig(path, **kw):
        Path(path).write_bytes(b"partial")
        raise Boom("disk full")

    fig.savefig = failing_savefig
    with pytest.raises(Boom):
        P.save_figure(fig, tmp_path / "f", formats=("png",))
    assert good.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"], "no temporary file may be left behind"


@pytest.mark.parametrize("kwargs, match", [
    (dict(path_without_suffix="x.png"), "without"),
    (dict(formats=("jpg",)), "unsupported"),
    (dict(formats=()), "at least one"),
    (dict(dpi=72), "at least 150"),
])
def test_save_figure_rejects_bad_arguments(tmp_path, kwargs, match):
    fig = P.plot_singular_values([P.SigmaCurve(W, 1 / W, "a")])
    args = dict(path_without_suffix=tmp_path / "x", formats=("png",))
    args.update({k: (tmp_path / v if k == "path_without_suffix" else v) for k, v in kwargs.items()})
    with pytest.raises(P.PlotError, match=match):
        P.save_figure(fig, **args)
    with pytest.raises(P.PlotError, match="Figure"):
        P.save_figure("not a figure", tmp_path / "x")


def test_fit_width_resizes_with_fonts_sized_for_the_width():
    fig = P.plot_singular_values([P.SigmaCurve(W, 1.0 / W, "P")])
    w0, h0 = fig.get_size_inches()
    size0 = fig.axes[0].xaxis.label.get_fontsize()
    P.fit_width(fig, 3.5)
    w1, h1 = fig.get_size_inches()
    # the rule of fit_width: height by the square root of the width ratio, fonts by its fourth root
    assert w1 == pytest.approx(3.5) and h1 == pytest.approx(h0 * math.sqrt(3.5 / w0))
    assert fig.axes[0].xaxis.label.get_fontsize() == pytest.approx(size0 * (3.5 / w0) ** 0.25)
    with pytest.raises(P.PlotError, match="width_in"):
        P.fit_width(fig, 0.2)


def test_mu_plot_marks_the_peak_at_omega_zero_and_fits_the_axis_to_the_data():
    w = np.logspace(-2, 2, 50)
    up = 0.05 + 0.0 * w
    fig = P.plot_mu(w, up, 0.9 * up, dc_upper=0.136, dc_lower=0.136)
    ax = fig.axes[0]
    text = " ".join(t.get_text() for t in ax.texts)
    assert "0.136" in text and "= 0" in text                   # the true peak is the one at omega = 0
    assert ax.get_ylim()[1] < 0.5                               # the mu = 1 line is not drawn for data below 0.14
    assert any("above this axis" in t for t in _legend_texts(ax))
    assert all(ln.get_linestyle() in ("None", "none", "") for ln in ax.get_lines() if "bound" in ln.get_label())


def test_time_histories_draw_limits_and_shaded_spans():
    t = np.linspace(0, 10, 101)
    tr = P.Trace("run", t, {"delta_c": 0.2 * np.sin(t)})
    fig = P.plot_time_histories([P.Channel("delta_c", "rad", limits=(-0.096, 0.096))], [tr],
                                spans=[P.TimeSpan(2.0, 4.0, "outside validity")])
    ax = fig.axes[0]
    lims = sorted(ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_label() == "actuator limit")
    assert lims == [-0.096, 0.096]
    assert any(p.get_label() == "outside validity" for p in ax.patches)
    with pytest.raises(P.PlotError, match="spans"):
        P.plot_time_histories([P.Channel("delta_c", "rad")], [tr], spans=[P.TimeSpan(4.0, 2.0, "bad")])
