"""Mu-synthesis against H-infinity (beyond the paper): the stage that designs the ``hover-musyn`` preset and the
flight designs' mu presets (:data:`FLIGHT_MUSYN_DESIGNS`) and flies their worst cases, and the report section
that compares each mu design with its H-infinity start.

The preset (docs/robustness.md, "Mu-synthesis of the helicopter designs") is the paper's hover design on a
model with the nominal servos, redesigned by D-K iteration (:func:`helirobust.heli.mu_design.run_mu_design`)
against mass, roll and pitch inertia, hub stiffness, stabilizer-bar Lock number (+-20 %) and the servos'
bandwidth spread (+-10 %, with a 5 % gain error) as unmodelled dynamics. The section sets the H-infinity start
and the mu design side by side: the D-K iteration's own complex-mu bound, the robust-performance mu of the
independent verification (exact mixed structure, :func:`helirobust.heli.mu_design.robust_performance_check`),
nominal performance, controller order (and the verified order reduction), margins on the nominal plant, and
each controller flown on the nonlinear helicopter at both designs' worst-case parameters with the slowest servo
(:func:`helirobust.heli.worst_case_flight.design_worst_case_flights`).

The D-K iteration, the verification and the reduction take a few minutes on a shared 2-core machine, so the
stage runs only when asked for (``helirobust reproduce --musyn``, :attr:`PipelineOptions.musyn`); without it
the report carries a short section saying so and how to get it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from .. import plotting as pl
from ..heli.design import DesignConfig, load_design_config, write_design
from ..heli.mu_design import run_mu_design
from ..heli.worst_case_flight import design_worst_case_flights
from ..report import Figure, Prose, Section, Table
from ._format import fmt
from .context import RunContext

__all__ = ["MUSYN_DESIGN", "FLIGHT_MUSYN_DESIGNS", "QUICK_SETTINGS", "MuSynthesisOutcome", "musyn_config",
           "stage_musyn", "section_musyn"]

#: The design preset of the stage.
MUSYN_DESIGN = "hover-musyn"
#: The flight designs' mu presets (signal-based, docs/robustness.md "Mu-synthesis of the flight designs"), designed
#: after :data:`MUSYN_DESIGN` with the same quick settings; each gets its comparison table in the section.
FLIGHT_MUSYN_DESIGNS = ("hover-velocity-musyn", "forward-velocity-musyn")
#: ``[synthesis.musyn]`` settings of a quick run (``--quick``): fewer iterations, a coarser verification grid.
QUICK_SETTINGS = {"max_iter": 3, "check_frequencies": 10}
#: The section's id (its anchor in report.html).
SECTION_ID = "musyn"


@dataclass(frozen=True)
class MuSynthesisOutcome:
    """The mu-synthesis stage: the design folder, its ``design.json["musyn"]`` record, the verified mu curves'
    figures and the time each part took.

    Attributes
    ----------
    design : str
        The preset designed.
    folder : str
        Its folder, relative to the run.
    musyn : dict
        ``design.json["musyn"]`` (:meth:`helirobust.heli.mu_design.MuDesign.summary`, worst-case flights
        included).
    hinf_order : int
        Order of the H-infinity start.
    figures : dict of str to FigureFile
        ``"hinf"`` and ``"mu"``: the verified robust-performance mu over frequency of each controller.
    seconds : dict of str to float
        ``"design"`` (H-infinity start, D-K iteration, verification, reduction, margins), ``"flights"``,
        ``"figures"``.
    quick : bool
    flight_designs : tuple of dict
        Per flight-design preset of :data:`FLIGHT_MUSYN_DESIGNS`: ``design``, ``folder``, ``musyn``,
        ``hinf_order`` and ``seconds`` (design, verification, reduction and flights together).
    """

    design: str
    folder: str
    musyn: dict
    hinf_order: int
    figures: dict
    seconds: dict
    quick: bool = False
    flight_designs: tuple = ()

    def summary(self) -> dict:
        return {"design": self.design, "folder": self.folder, "quick": self.quick, "hinf_order": self.hinf_order,
                "musyn": self.musyn, "figures": {k: f.path for k, f in self.figures.items()},
                "seconds": dict(self.seconds), "flight_designs": [dict(f) for f in self.flight_designs]}


def musyn_config(quick: bool = False, name: str = MUSYN_DESIGN) -> DesignConfig:
    """The stage's design file: the preset, with :data:`QUICK_SETTINGS` in a quick run."""
    cfg = load_design_config(name)
    if not quick:
        return cfg
    table = dict((cfg.raw or cfg.to_dict()).get("synthesis") or {})
    table["musyn"] = {**dict(table.get("musyn") or {}), **QUICK_SETTINGS}
    return cfg.with_values({"synthesis": table})


def _mu_figure(check, title: str) -> pl.Figure:
    rp = check.rp
    w = rp.omega
    pos = w > 0
    dc = ~pos
    return pl.plot_mu(w[pos], rp.upper[pos], rp.lower[pos], title=title, label=r"$\mu_{RP}$",
                      threshold_label=r"$\mu$ = 1 (robust performance limit)",
                      dc_upper=float(rp.upper[dc][0]) if dc.any() else None,
                      dc_lower=float(rp.lower[dc][0]) if dc.any() else None)


def stage_musyn(ctx: RunContext, config: DesignConfig | None = None) -> None:
    """Design :data:`MUSYN_DESIGN` by mu-synthesis (quick settings with ``--quick``), fly the worst cases,
    write ``designs/hover-musyn/`` and draw the verified mu of both controllers (see the module docstring).
    ``config`` replaces the preset (a test passes a small problem; the flight designs of
    :data:`FLIGHT_MUSYN_DESIGNS` are then left out)."""
    quick = bool(ctx.options.quick)
    cfg = musyn_config(quick) if config is None else config
    t0 = time.perf_counter()
    with ctx.progress.loop("D-K iteration, verification, reduction and worst-case flights", 2) as advance:
        res = run_mu_design(cfg, rng=ctx.rng("musyn/verification"))
        advance()
        t1 = time.perf_counter()
        res = design_worst_case_flights(res, seed=int(ctx.rng("musyn/flights").integers(2 ** 31)), quick=quick)
        advance()
    t2 = time.perf_counter()
    folder = write_design(res, ctx.out / "designs" / cfg.name)
    ctx.wrote(*sorted(p for p in folder.iterdir() if p.is_file()))
    md = res.mu
    figs = {"hinf": ctx.save_figure("musyn_rp_hinf", _mu_figure(
                md.hinf_check, f"Robust performance μ, H∞ start of '{cfg.name}' (verified)")),
            "mu": ctx.save_figure("musyn_rp_mu", _mu_figure(
                md.mu_check, f"Robust performance μ, μ design '{cfg.name}' (verified)"))}
    seconds = {"design": t1 - t0, "flights": t2 - t1, "figures": time.perf_counter() - t2}
    flight = []
    for name in (FLIGHT_MUSYN_DESIGNS if config is None else ()):
        t3 = time.perf_counter()
        with ctx.progress.loop(f"{name}: D-K iteration, verification, reduction and worst-case flights", 1) as adv:
            r = design_worst_case_flights(run_mu_design(musyn_config(quick, name), rng=ctx.rng(f"musyn/{name}")),
                                          seed=int(ctx.rng(f"musyn/{name}/flights").integers(2 ** 31)), quick=quick)
            adv()
        fo = write_design(r, ctx.out / "designs" / name)
        ctx.wrote(*sorted(p for p in fo.iterdir() if p.is_file()))
        flight.append({"design": name, "folder": ctx.rel(fo), "musyn": r.summary()["musyn"],
                       "hinf_order": int(r.hinf_controller.nstates), "seconds": time.perf_counter() - t3})
    ctx.musyn = MuSynthesisOutcome(design=cfg.name, folder=ctx.rel(folder), musyn=res.summary()["musyn"],
                                   hinf_order=int(res.hinf_controller.nstates), figures=figs, seconds=seconds,
                                   quick=quick, flight_designs=tuple(flight))


# ==========================================================================================================
# The report section
# ==========================================================================================================

def _not_run() -> Section:
    return Section("Mu-synthesis against H∞ (beyond the paper)", (Prose(
        "Not computed in this run. `helirobust reproduce --musyn` adds this section: the hover design on a model "
        "with its nominal servos, redesigned by μ-synthesis (D-K iteration) against mass, roll and pitch inertia, "
        "hub stiffness and stabilizer-bar Lock number (±20 %) and the servos' bandwidth spread (±10 %), and "
        "compared with its H∞ start: robust-performance μ verified independently on the exact mixed structure, "
        "nominal performance, margins, the verified order reduction and the worst-case flights on the nonlinear "
        "helicopter (a few minutes; `helirobust design --config hover-musyn` designs the same controller on its "
        "own, docs/robustness.md); and the same comparison for the flight designs `hover-velocity` and "
        "`forward-velocity` (presets `hover-velocity-musyn`, `forward-velocity-musyn`)."),), id=SECTION_ID)


def _flight_cell(f: dict | None) -> str:
    if f is None:
        return "—"
    rms = ", ".join(f"{ch} {fmt(v)}" for ch, v in f["tracking_rms"].items())
    return f"{rms} ({f['status']})"


def _loop_words(v: dict) -> str:
    loop = v.get("loop", "continuous")
    return "continuous loop" if loop == "continuous" else f"loop {loop}"


def _comparison_rows(m: dict, hinf_order: int, rms_unit: str = "rad") -> tuple:
    v, dk = m["verification"], m["dk_iteration"]
    h, u = v["hinf"], v["mu"]
    its = dk["iterations"]
    red = m.get("reduction") or {}
    order_mu = (f"{m['full_controller_order']}, reduced to {m['controller_order']} (verified)"
                if m["controller_order"] != m["full_controller_order"] else f"{m['full_controller_order']}")
    best = next((i for i in its if i["iteration"] == dk["best_iteration"]), its[-1])
    rows = [
        ("D-K iteration: complex μ of the relaxed structure", f"{fmt(its[0]['peak_upper'])} (iteration 1)",
         f"{fmt(dk['peak_upper'])} (iteration {dk['best_iteration']} of {len(its)}, {best['controller_order']} "
         "states)"),
        (f"verified robust-performance μ, {_loop_words(v)}, upper / lower bound",
         f"{fmt(h['peak_upper'])} / {fmt(h['peak_lower'])}", f"{fmt(u['peak_upper'])} / {fmt(u['peak_lower'])}"),
        ("at (rad/s)", fmt(h["peak_frequency_rad_s"]), fmt(u["peak_frequency_rad_s"])),
        ("robust performance holds (verified μ < 1)", bool(h["holds"]), bool(u["holds"])),
        ("nominal performance ‖z/w‖∞", fmt(h["nominal_performance"]), fmt(u["nominal_performance"])),
    ]
    hc = v.get("hinf_continuous")
    if hc is not None:
        rows.append(("continuous loop (the design model without the sampling): verified μ / nominal performance",
                     f"{fmt(hc['peak_upper'])} / {fmt(hc['nominal_performance'])}", "—"))
    rows.append(("controller order", str(hinf_order), order_mu))
    if red.get("rows"):
        last = [r for r in red["rows"] if r.get("meets")]
        if last:
            rows.append(("verified μ of the reduced controller", "—", fmt(last[-1]["rp_peak_upper"])))
    mg = m.get("margins") or {}
    if mg:
        where = " (sampled loop)" if dk.get("sample_time_s") else ""
        for loc in ("input", "output"):
            rows.append((f"multiloop disk margin α at the plant {loc}{where}", fmt(mg["hinf"][loc]["multiloop_alpha"]),
                         fmt(mg["mu"][loc]["multiloop_alpha"])))
        rows.append((f"smallest loop-at-a-time gain margin at the plant input (dB){where}",
                     fmt(mg["hinf"]["input"]["gain_margin_db_min"]), fmt(mg["mu"]["input"]["gain_margin_db_min"])))
        rows.append((f"smallest loop-at-a-time phase margin at the plant input (°){where}",
                     fmt(mg["hinf"]["input"]["phase_margin_deg_min"]),
                     fmt(mg["mu"]["input"]["phase_margin_deg_min"])))
    sd = m.get("sampled_loop")
    if sd:
        how = ("H∞ by ZOH, μ controller discrete as designed" if dk.get("sample_time_s") else "ZOH")
        rows.append((f"nominal loop sampled at {fmt(sd['rate_hz'])} Hz ({how}): spectral radius (< 1 stable)",
                     f"{sd['hinf']:.4f}", f"{sd['mu']:.4f}"))
    flights = {f["label"]: f for f in m.get("worst_case_flights") or ()}
    for case, what in (("hinf_worst_case", "the H∞ start's"), ("mu_worst_case", "the μ design's")):
        if any(k.endswith(case) for k in flights):
            rows.append((f"nonlinear flight at {what} worst case: tracking RMS ({rms_unit})",
                         _flight_cell(flights.get(f"hinf at {case}")), _flight_cell(flights.get(f"mu at {case}"))))
    return tuple(rows)


def _iteration_rows(m: dict) -> tuple:
    return tuple((i["iteration"], i["peak_upper"], i["peak_lower"], i["peak_frequency_rad_s"], i["controller_order"],
                  math.nan if i["fit_ratio"] is None else i["fit_ratio"], i["time_s"])
                 for i in m["dk_iteration"]["iterations"])


def _deltas_text(m: dict) -> str:
    flights = m.get("worst_case_flights") or ()
    parts = []
    for case in ("hinf_worst_case", "mu_worst_case"):
        f = next((f for f in flights if f["label"].endswith(case)), None)
        if f is not None:
            d = ", ".join(f"{k} {v:+.2f}" for k, v in f["deltas"].items())
            parts.append(f"{case.replace('_', ' ')}: {d} (normalized), servo {fmt(f['servo_wn_rad_s'])} rad/s")
    return "; ".join(parts)


def section_musyn(ctx: RunContext) -> Section:
    """Report section: the H-infinity start and the mu design of :data:`MUSYN_DESIGN` side by side (a note on
    how to compute it when the stage did not run)."""
    o = getattr(ctx, "musyn", None)
    if o is None:
        return _not_run()
    m = o.musyn
    unc = m["uncertainty"]
    params = ", ".join(f"`{p['parameter']}` ±{p['percent']:g} %" for p in unc["parameters"])
    um = unc.get("unmodelled")
    servo = ("the nominal servos in the design model" if unc.get("servos_in_linear_model")
             else "no servos in the design model")
    unm = (f"; unmodelled dynamics at the plant input, weight ({fmt(um['r0'])} at low frequency, crossing 1 near "
           f"{fmt(um['crossover_rad_s'])} rad/s) covering {um['covers']} (servo bandwidth ±"
           f"{100 * um['servo_range']:g} %)" if um else "")
    dk = m["dk_iteration"]
    s = o.seconds
    dt = dk.get("sample_time_s")
    sampled = (f" The D-K iteration runs on the plant sampled at the flight computer's {fmt(1.0 / dt)} Hz "
               "(zero-order hold; designed on its bilinear w-plane equivalent), from the H∞ controller sampled as "
               "the flights sample it: the μ controller is discrete and flown as designed, and the verification "
               "checks both controllers' sampled loops (μ on the unit circle, below the Nyquist frequency)."
               if dt else "")
    intro = Prose(
        f"`{o.design}` (folder [{o.folder}]({o.folder}/design.json)): the hover design's weights with "
        f"{servo}, redesigned by μ-synthesis (D-K iteration, docs/robustness.md) from its H∞ controller against "
        f"{params}{unm}.{sampled} Robust performance means the weights' bounds (‖z/w‖∞ < 1, paper Eqs 29 and 32) for "
        f"every plant of the set. The iteration stopped: {dk['stop_reason']}. The verification rebuilds the "
        "uncertain closed loop from the plant and each controller and computes μ with the exact mixed structure "
        "(real repeated parameters; D-G upper and power-iteration lower bound), independently of the "
        f"iteration's own numbers. Worst-case flights: {_deltas_text(m) or 'none'}; nonlinear helicopter, "
        f"sensor noise, the slowest servo of the range. This stage took {fmt(s['design'])} s of design and "
        f"verification, {fmt(s['flights'])} s of flights" + (" (quick settings)" if o.quick else "") + ".")
    comparison = Table(f"The H∞ start and the μ design of `{o.design}`.", ("", "H∞", "μ design"),
                       _comparison_rows(m, o.hinf_order), float_format="{:.3g}")
    iterations = Table("The D-K iteration (complex μ of the relaxed structure on the D-step grid).",
                       ("iteration", "μ upper", "μ lower", "at (rad/s)", "controller order", "fit ratio", "time (s)"),
                       _iteration_rows(m), float_format="{:.4g}",
                       notes="Fit ratio: the fitted D-scales' bound over the pointwise one at the peak (the 5 % "
                             "check); none for the last iteration.")
    figs = tuple(Figure(o.figures[k].path, cap, alternates=o.figures[k].alternates) for k, cap in (
        ("hinf", "Verified robust-performance μ of the H∞ start over frequency (upper and lower bounds)."),
        ("mu", "Verified robust-performance μ of the μ design over frequency (upper and lower bounds).")))
    flight = tuple(Table(
        f"The flight design and its μ design, `{f['design']}` (folder [{f['folder']}]({f['folder']}/design.json); "
        f"robust performance at level {fmt(f['musyn']['level'])}, the H∞ design's γ; {fmt(f['seconds'])} s).",
        ("", "H∞", "μ design"), _comparison_rows(f["musyn"], f["hinf_order"], "m/s, m, rad"), float_format="{:.3g}")
        for f in o.flight_designs)
    verdicts = (Prose(" ".join(_flight_verdict(f) for f in o.flight_designs)),) if o.flight_designs else ()
    return Section("Mu-synthesis against H∞ (beyond the paper)",
                   (intro, comparison, iterations, *figs, *verdicts, *flight), id=SECTION_ID)


def _flight_verdict(f: dict) -> str:
    """One sentence per flight-design mu preset: whether the independent check finds it more robust than its
    H-infinity start, and what to fly when it does not."""
    m = f["musyn"]
    v = m["verification"]
    its = m["dk_iteration"]["iterations"]
    first, last = its[0]["peak_upper"], min(it["peak_upper"] for it in its)
    if v.get("improved"):
        return (f"`{f['design']}`: the μ design is the more robust controller (verified robust-performance μ "
                f"{fmt(v['mu']['peak_upper'])} against the H∞ design's {fmt(v['hinf']['peak_upper'])}), still "
                "above 1 at the H∞ design's level.")
    return (f"`{f['design']}`: the μ design is **not** more robust than its H∞ start (verified robust-performance "
            f"μ {fmt(v['mu']['peak_upper'])} against {fmt(v['hinf']['peak_upper'])}): the D-K iteration lowered its "
            f"own complex-μ bound ({fmt(first)} to {fmt(last)}), which treats the real parameters as complex and "
            "overstates their μ, and lost nominal performance doing so; a real-parameter (D-G-K) iteration would be "
            "needed. Fly the H∞ design (`controller_hinf.*` in the folder).")
