"""The report's sections, one per stage, built from what ran (:mod:`helirobust.report` renders them), and the
list of the report's claims that summary.json repeats."""

from __future__ import annotations

import math
import platform
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from ..heli.airframe import load_airframe
from ..heli.design import AirframePlant
from ..heli.signals import DESCRIPTIONS, LINEAR_STATES, UNITS
from ..heli.trim import MU_VALIDITY
from ..report import (Cell, Check, CheckList, Claim, Figure, Finding, Prose, Provenance, ReportContent, Section, Status,
                      Table, render_report)
from . import claims
from ._format import disk_text, finite, fmt, modes, unit
from .context import FigureFile, FlightOutcome, RunContext
from .flight_designs import section_flight_designs
from .mu_synthesis import section_musyn
from .paper import COUNTERPART, DEPARTURES, EXTRA_DESIGNS, HISTORY_FIGURES, PAPER_DESIGNS, PAPER_EQUATION, PAPER_TABLE1
from .runner import StageError, created_timestamp, package_versions
from .stages import DEPARTURE_FRACTION

if TYPE_CHECKING:
    from ..heli.airframe import Airframe
    from ..heli.design import DesignConfig, DesignResult

__all__ = ["write_report", "report_claims", "to_claim", "tip_speed", "condition_checks", "weights_text",
           "robustness_rows", "margin_rows", "physical_interval_table", "multi_parameter_blocks"]


#: The labels of a claim's two verdicts in the report (the claims table has one column for each).
LINEAR_LABEL, NONLINEAR_LABEL = "linear model", "nonlinear helicopter"


def to_claim(v: claims.Verdict) -> Claim:
    """A verdict as the report shows it: the linear finding first, the nonlinear one beside it."""
    return Claim(v.claim, Status(v.linear.status), v.linear.evidence, v.source, id=v.id, subject=v.design or "",
                 label=LINEAR_LABEL, also=(Finding(NONLINEAR_LABEL, Status(v.nonlinear.status), v.nonlinear.evidence),))


def tip_speed(af: Airframe | None) -> float | None:
    """The main-rotor tip speed Omega R (m/s) of an airframe, None without one."""
    return None if af is None else af.main_rotor.Omega * af.main_rotor.R


def _airframe_of(result: DesignResult) -> Airframe | None:
    """The airframe of a design (with its mass override), or None for a plant file or an identified model."""
    p = result.config.plant
    if not isinstance(p, AirframePlant) or p.identified:
        return None
    af = load_airframe(p.airframe)
    return af.with_mass(p.mass) if p.mass is not None else af


def _figure(ff: FigureFile, caption: str, claim: claims.Verdict | None, paper_ref: str) -> Figure:
    """A report figure for a saved figure file, with its other formats linked."""
    return Figure(ff.path, caption, None if claim is None else to_claim(claim), paper_ref=paper_ref,
                  alternates=ff.alternates)


# ==========================================================================================================
# Model, uncertainty, designs
# ==========================================================================================================

def _section_model(ctx: RunContext) -> Section:
    """Report section: the airframe, the model, its assumptions, the hover trim and modes."""
    m = ctx.model
    af, tp = m.airframe, m.hover_trim
    ev = m.hover.eigenvalues()
    states = ", ".join(f"`{s}` ({DESCRIPTIONS[s]}, {UNITS[s]})" for s in LINEAR_STATES)
    intro = Prose(
        f"**Airframe.** {af.description or af.name} (preset `{af.name}`; {af.source}). Mass {fmt(af.mass.m)} kg, "
        f"main-rotor radius {fmt(af.main_rotor.R)} m at {fmt(af.main_rotor.Omega)} rad/s.\n\n"
        "**Model.** A rigid body with the force and moment equations of the paper (Eqs 2-3, with I_xz), exact "
        "ZYX Euler-angle kinematics, main-rotor thrust from blade-element and momentum theory with the inflow "
        "solved exactly, first-order tip-path-plane flapping with the stabilizer bar lumped in (Gavrilets), "
        "tail rotor, fuselage drag, vertical fin and horizontal stabilizer, gravity. Constant rotor speed, no "
        f"ground effect and no dynamic inflow; the model is valid up to an advance ratio of {MU_VALIDITY:g}. "
        "docs/model.md gives every equation and its source.\n\n"
        f"**Linear model.** Central differences about each trim, in the paper's order: {states}; inputs "
        "`delta_e`, `delta_c`, `delta_a`, `delta_p` (rad). The designs use the lateral-longitudinal block "
        "(Eqs 12-13: 8 states, the two cyclics).")
    def clean(x: float) -> float:   # the trim solver's exact zeros come out as 1e-30 and below
        return 0.0 if abs(x) < 1e-12 else float(x)

    trim_rows = tuple((k, clean(v)) for k, v in (
        ("thrust (N)", tp.thrust_N), ("induced velocity (m/s)", tp.induced_velocity),
        ("collective delta_e (rad)", tp.inputs["delta_e"]), ("longitudinal cyclic delta_c (rad)", tp.inputs["delta_c"]),
        ("lateral cyclic delta_a (rad)", tp.inputs["delta_a"]), ("tail pitch delta_p (rad)", tp.inputs["delta_p"]),
        ("pitch theta (rad)", tp.states["theta"]), ("roll phi (rad)", tp.states["phi"]),
    )) + (("trim residual (scaled)", tp.residual),)
    hover_modes = modes(ev)
    mode_rows = tuple((f"{r['re']:.4g} ± {abs(r['im']):.4g}j" if r["im"] > 1e-12 else f"{r['re']:.4g}",
                       r["wn_rad_s"], r["zeta"] if r["im"] > 1e-12 else None) for r in hover_modes)
    # Gavrilets' closed form of the rotor-fuselage modes, sqrt((T h + K_beta) / I) [G15], beside the nearest
    # computed mode.
    stiff = tp.thrust_N * af.main_rotor.h + af.main_rotor.K_beta
    parts = []
    for axis, inertia in (("pitch", af.inertia.I_yy), ("roll", af.inertia.I_xx)):
        wn = math.sqrt(stiff / inertia)
        near = min((r["wn_rad_s"] for r in hover_modes), key=lambda x: abs(x - wn), default=float("nan"))
        parts.append(f"{axis} {fmt(wn)} rad/s (nearest mode {fmt(near)} rad/s)")
    rotor_note = ("Gavrilets' closed form of the rotor-fuselage modes, sqrt((T h + K_β)/I) with the trim thrust: "
                  + ", ".join(parts) + " (docs/model.md).")
    return Section("The model and its assumptions", (
        intro,
        Table("Hover trim of the nonlinear model.", ("quantity", "value"), trim_rows, float_format="{:.4g}"),
        Table("Modes of the hover linearization (10 states).", ("eigenvalue (1/s)", "ω_n (rad/s)", "ζ"),
              mode_rows, float_format="{:.3g}",
              notes=rotor_note),
        to_claim(claims.unstable_coupling(m)),
    ), id="model")


def _section_uncertainty(ctx: RunContext) -> Section:
    """Report section: paper Figs 2-4 and the affine mass-uncertain model."""
    u = ctx.uncertainty
    r = ctx.options.mass_range
    nom = u.numbers["nominal"]
    blocks = [
        _figure(u.figures["fig02"], "Singular values of the nominal 10-state, 4-input open-loop model in hover "
                "(absolute gains in SI units, rad of control to m/s, rad/s and rad).",
                claims.open_loop_coupling(nom, ctx.model.hover.eigenvalues()), "Fig. 2"),
    ]
    for key, stem, what, src in (("family", "fig03", "the full model", "Sec. 2.1.2, Fig. 3"),
                                 ("lat_long", "fig04", "the lateral-longitudinal subsystem P1 (Eqs 12-13)",
                                  "Sec. 2.1.2, Fig. 4")):
        n = u.numbers[key]
        sf = getattr(u.sigma, key)
        blocks.append(_figure(
            u.figures[stem], f"Singular values of {what} in hover with the mass uncertain, m = m0 (1 + {r:g} δ), at "
                       f"{sf.sigma.shape[0]} values of δ in [-1, 1] (colour), nominal in black.",
            claims.uncertainty_visible(n, what, src), "Fig. 3" if key == "family" else "Fig. 4"))
    model = u.sigma.model
    fit = model.fit("mass")
    ll_fit = u.lat_long.fit("mass")
    blocks.append(Table(
        "The affine mass-uncertain model (Eq. 11) against linearizations re-trimmed at each δ.",
        ("model", "rank of [Â B̂]", "max relative matrix error", "max eigenvalue error (1/s)"),
        (("full (10 states)", fit.rank, fit.max_rel_matrix_error, fit.max_eig_error),
         ("lateral-longitudinal P1", ll_fit.rank, ll_fit.max_rel_matrix_error, ll_fit.max_eig_error)),
        float_format="{:.3g}",
        notes=f"Â, B̂ are the central difference of re-trimmed linearizations at m0 (1 ± {r:g}); the mass block "
              "of Δ is repeated rank times (docs/uncertainty.md)."))
    return Section("Open-loop singular values and the mass uncertainty", tuple(blocks), id="uncertainty")


def condition_checks(rep) -> list[Check]:
    """The checks of a design's weight conditions, as stated and scaled by gamma, then closed-loop stability."""
    checks = []
    for c in rep.checks:
        label = f"{PAPER_EQUATION[c.role]}: {c.bound}" if c.role in PAPER_EQUATION else c.name
        checks.append(Check(f"{label} (as stated)", c.satisfied, c.worst_margin_db, "dB",
                            f"tightest at {fmt(c.frequency_rad_s)} rad/s"))
        checks.append(Check(f"{label} scaled by γ = {fmt(c.gamma)}", c.satisfied_scaled,
                            c.worst_margin_scaled_db, "dB", f"tightest at {fmt(c.frequency_rad_s)} rad/s"))
    return checks


def weights_text(cfg: DesignConfig) -> str:
    """The weights of a design file in words (form and parameters, per-channel overrides)."""
    parts = []
    for role, label in (("S", "W1 on S"), ("KS", "W2 on KS"), ("T", "W3 on T")):
        ws = getattr(cfg, role)
        if ws is None:
            continue
        p = ", ".join(f"{k} = {v:g}" for k, v in ws.default.params)
        over = "".join(f"; {ch}: " + ", ".join(f"{k} = {v:g}" for k, v in spec.params) for ch, spec in ws.overrides)
        parts.append(f"{label}: {ws.default.form} form, {p}{over}")
    return "; ".join(parts)


def _section_design(ctx: RunContext) -> Section:
    """Report section: each design, its condition checks and numbers, Figs 7-9."""
    subs = []
    for name, o in ctx.designs.items():
        res, rep, cfg = o.result, o.result.conditions, o.result.config
        p = cfg.plant
        where = (o.result.linearization.operating_point if o.result.linearization is not None else "a plant file")
        checks = condition_checks(rep)
        checks.append(Check("closed loop stable (eigenvalues of Fl(P, K))", res.closed_loop_stable))
        checks.append(Check("controller stable", res.controller_stable, None, "",
                            f"order {res.controller_order}, largest |pole| "
                            f"{fmt(rep.controller.max_pole_magnitude)} rad/s"))
        checks.append(Check("achieved ||Fl(P, K)||∞ ≤ γ (independent norm)",
                            bool(res.synthesis.checks.norm_within_gamma),
                            res.synthesis.checks.achieved_norm, "", f"γ = {fmt(res.gamma)}"))
        if res.discrete is not None:
            d = res.discrete
            checks.append(Check(f"discrete design at {1 / d.sample_time_s:g} Hz: closed loop stable",
                                bool(d.synthesis.checks.closed_loop_stable and d.conditions.closed_loop_stable),
                                None, "", f"γ = {fmt(d.synthesis.gamma)} (γ_opt {fmt(d.synthesis.gamma_opt)})"))
        rows = [("γ_opt", res.gamma_opt), ("γ (design, γ_rel × γ_opt)", res.gamma),
                ("controller order", res.controller_order),
                ("loop crossover (rad/s)", res.crossover_rad_s), ("bandwidth w_B of S (rad/s)", res.bandwidth_rad_s),
                ("peak of σ_max(S)", rep.peak_S), ("synthesis time (s)", res.synthesis_time_s)]
        rows += [(f"phase margin at {x.channel}, loop at a time (deg)", x.phase_margin_deg) for x in res.crossovers]
        rows += [(f"crossover at {x.channel} (rad/s)", x.crossover_rad_s) for x in res.crossovers]
        af = _airframe_of(res)
        cut_claim = claims.cutoff_frequency(res, af.actuators.servo_wn if af is not None else None, name)
        ctrl_claim = claims.controller_stable(res, name)
        extra = name not in PAPER_DESIGNS
        blocks = (
            Prose((f"**Beyond the paper**, beside its {COUNTERPART.get(name, '')} design. " if extra else "")
                  + f"**{cfg.description or name}.** Plant: {getattr(p, 'subsystem', 'file')} model at "
                  f"{where}; tracked {', '.join(f'`{t}`' for t in cfg.tracking.tracked)}, also measured "
                  f"{', '.join(f'`{t}`' for t in cfg.tracking.measurements) or 'nothing else'}; controls "
                  f"{', '.join(f'`{t}`' for t in cfg.plant.controls)}; {cfg.scheme} mixed sensitivity. Weights: "
                  f"{weights_text(cfg)}. Design folder: [{o.folder}/design.json]({o.folder}/design.json)."),
            CheckList(f"Conditions and verification of the {name} design.", tuple(checks),
                      value_label="margin / value"),
            Table(f"Numbers of the {name} design.", ("quantity", "value"), tuple(rows), float_format="{:.4g}"),
        )
        if extra:
            subs.append(Section(f"{name.capitalize()} design (beyond the paper)", blocks, id=f"design-{name}"))
            continue
        blocks += (
            _figure(o.figures["fig07"],
                    f"σ_max of the sensitivity S (reference to tracking error) of the {name} design against the "
                    "bound 1/|W1| as the paper states it (dashed) and scaled by γ (dotted); the tightest point is "
                    "marked.", claims.condition(rep, "S", name), "Fig. 7"),
            _figure(o.figures["fig08"],
                    f"σ_max of the control sensitivity KS (reference to cyclic) of the {name} design against "
                    "1/|W2| and γ/|W2|.", claims.condition(rep, "KS", name), "Fig. 8"),
            _figure(o.figures["fig09"],
                    f"Singular values of the {name} controller K ({res.controller.ninputs} inputs, "
                    f"{res.controller.noutputs} outputs), with the loop crossover.", ctrl_claim, "Fig. 9"),
            to_claim(cut_claim),
        )
        subs.append(Section(f"{name.capitalize()} design", blocks, id=f"design-{name}"))
    return Section("H∞ designs and the paper's conditions", (
        Prose("Each design file (`src/helirobust/heli/designs/*.toml`) names the plant, the tracked outputs, the "
              "weights of Eqs 33-34 and the synthesis settings. γ_opt is found by a search on the Riccati "
              "existence conditions (docs/synthesis.md), the controller is "
              "computed at γ_rel × γ_opt and then verified independently; Eqs 29 and 32 are checked on a "
              "frequency grid as the paper states them and scaled by γ."),), tuple(subs), id="designs")


# ==========================================================================================================
# Simulations, Table 1, nonlinear validation
# ==========================================================================================================

def _table1(ctx: RunContext) -> Table:
    """Table 1: the paper's unit-step metrics beside ours, each cell marked as meeting the paper or not."""
    sims = ctx.simulations
    entries = [(d, ch, pm, f"{d} {ch}") for d in PAPER_DESIGNS for ch, pm in PAPER_TABLE1[d].items()]
    entries += [(d, ch, PAPER_TABLE1[COUNTERPART[d]][ch], f"{d} {ch} (beyond the paper)")
                for d in EXTRA_DESIGNS if d in sims for ch in sims[d].step_metrics]

    def cell(ours, target):
        ok = ours is not None and math.isfinite(ours) and ours <= target
        return Cell(finite(ours), Status.of(ok), "meets the paper" if ok else "slower / larger")

    rows = []
    for design, ch, pm, label in entries:
        sim = sims.get(design)
        m = sim.step_metrics.get(ch) if sim is not None else None
        if m is None:
            why = "not tracked by this design (see the departures)" if sim is not None else "not simulated"
            rows.append((label, pm.rise_time_s, Cell(None, Status.NOT_CHECKED, why), pm.overshoot_pct,
                         Cell(None, Status.NOT_CHECKED), pm.peak_time_s, Cell(None, Status.NOT_CHECKED), None))
            continue
        flat = not m["overshoot_pct"] > claims.NO_OVERSHOOT_PCT
        peak = (Cell(finite(m["peak_time_s"]), Status.NOT_CHECKED, "no overshoot: the peak is on the flat top")
                if flat else cell(m["peak_time_s"], pm.peak_time_s))
        rows.append((label, pm.rise_time_s, cell(m["rise_time_s"], pm.rise_time_s),
                     pm.overshoot_pct, cell(m["overshoot_pct"], pm.overshoot_pct),
                     pm.peak_time_s, peak, finite(m["settling_time_s"])))
    return Table("Transient performance of unit steps: the paper's Table 1 beside ours.",
                 ("channel", "paper", "ours", "paper", "ours", "paper", "ours", "ours"), tuple(rows),
                 column_groups=(("", 1), ("rise time (s)", 2), ("overshoot (%)", 2), ("peak time (s)", 2),
                                ("2 % settling (s)", 1)),
                 float_format="{:.3g}", paper_ref="Table 1",
                 notes="Our numbers are the 10-90 % rise time, overshoot and peak time of each tracked channel's "
                       "unit-step response on the nominal linear model with the continuous controller, the other "
                       "reference held at zero. A cell is green where it meets or beats the paper's value (the "
                       "paper's numbers are the targets). The translation design tracks u and v only: θ, φ, p and q "
                       "cannot be tracked at the same time with two cyclic inputs. Rows marked beyond the paper "
                       "are our designs compared with the paper's translation column.")


def _section_simulation(ctx: RunContext) -> Section:
    """Report section: Table 1 and, per paper design, Figs 10-15 or 16-21 with their claims."""
    subs = []
    nl = ctx.flights or {}
    for name, sim in ctx.simulations.items():
        if sim.scenario is None:      # a design beyond the paper: in Table 1 and the nonlinear validation only
            continue
        blocks = [Prose(f"Scenario `{sim.scenario.name}`: {sim.scenario.description}. "
                        + ("References are absolute speeds; the plots show absolute values. "
                           if sim.scenario.references_absolute else
                           "References and the plotted signals are deviations from the trim. ")
                        + "Plotted outputs include the output disturbances (the paper's output disturbance adds to "
                          "the output and the loop rejects it); sensor noise is what the controller sees on top. "
                        + (f"Figures of the scenario overlay the linear model and the nonlinear helicopter, both with "
                           f"the {nl[name].controller}." if name in nl else ""))]
        if name in nl:
            o = nl[name]
            for key, ref, chans, what in HISTORY_FIGURES.get(name, ()):
                kind = claims.history_kind(name, what)
                blocks.append(_figure(o.figures[key], f"{name.capitalize()}, the paper's scenario: {what} "
                                      f"({', '.join(chans)}); linear model and nonlinear 6-DOF helicopter, reference "
                                      "dashed, reference steps and disturbances marked.",
                                      claims.history(kind, name, o.paper.comparison, o.paper.scenario,
                                                     o.paper.linear_metrics, o.paper.metrics,
                                                     tip_speed(o.airframe)), ref))
        fref, sref = ("Fig. 14", "Fig. 15") if name == "hover" else ("Fig. 20", "Fig. 21")
        blocks.append(_figure(sim.figures["family"], f"{name.capitalize()}, the paper's scenario on the linear "
                              f"model over the mass range: tracked outputs and cyclic commands of every member, "
                              "nominal in black.", claims.family(name, sim), fref))
        blocks.append(_figure(sim.figures["step"], f"{name.capitalize()}: unit step on each tracked reference "
                              "(the other held at zero), nominal linear model, with the metrics and the paper's "
                              "Table 1 values.", claims.step(name, sim), sref))
        subs.append(Section(f"{name.capitalize()}", tuple(blocks), id=f"simulation-{name}"))
    return Section("Simulations of the paper's scenarios", (_table1(ctx),), tuple(subs), id="simulations")


def _flight_row(name: str, f: FlightOutcome) -> tuple:
    """One row of the table of nonlinear flights: design / scenario, exit, time flown, saturation, advance ratio."""
    nl = f.comparison.nonlinear
    sat = max(nl.saturated_fraction.values(), default=0.0)
    return (f"{name} / {f.scenario.name}", nl.status.value.replace("_", " "), float(nl.t[-1]), 100 * sat,
            f.comparison.raw.summary().get("max_advance_ratio"))


def _channel_rows(name: str, f: FlightOutcome) -> list[tuple]:
    """Rows of the table of departures from the linear prediction, one per tracked channel."""
    return [(f"{name} / {f.scenario.name}", ch, f.departures[ch].max_abs, 100 * f.departures[ch].relative_max,
             f.departures[ch].first_time_s) for ch in f.comparison.nonlinear.tracked]


def _departure_text(name: str, f: FlightOutcome) -> str:
    """One sentence on where a nonlinear flight departs from the linear prediction."""
    nl = f.comparison.nonlinear
    parts = []
    for ch in nl.tracked:
        d = f.departures[ch]
        when = (f"from {fmt(d.first_time_s)} s on" if d.first_time_s is not None else "never by more than "
                f"{100 * DEPARTURE_FRACTION:g} % of the linear peak")
        parts.append(f"{ch} departs {when} (largest difference {fmt(d.max_abs)} {unit(ch)}, "
                     f"{fmt(100 * d.relative_max)} % of the linear peak)")
    sat = max(nl.saturated_fraction.values(), default=0.0)
    end = ("it completes" if nl.completed else f"it stops at {nl.t[-1]:.2f} s: {nl.reason}")
    return (f"**{name}, `{f.scenario.name}`:** {end}; " + "; ".join(parts)
            + (f"; the cyclic saturates {fmt(100 * sat)} % of the time" if sat > 0 else "; the cyclic never saturates")
            + ".")


def _section_nonlinear(ctx: RunContext) -> Section:
    """Report section: the nonlinear validation (checks, tables, the realistic scenarios' figures)."""
    nlo = ctx.flights
    flights, rows, checks, texts, figs = [], [], [], [], []
    for name, o in nlo.items():
        for f in (o.paper, o.realistic):
            if f is None:
                continue
            flights.append(_flight_row(name, f))
            rows += _channel_rows(name, f)
            texts.append(_departure_text(name, f))
            ok, detail = claims.steps_tracked(f.metrics, f.comparison.nonlinear)
            checks.append(Check(f"{name}, {f.scenario.name}: the nonlinear flight completes",
                                f.comparison.nonlinear.completed, float(f.comparison.nonlinear.t[-1]), "s",
                                f.comparison.nonlinear.reason))
            checks.append(Check(f"{name}, {f.scenario.name}: every reference step ends within "
                                f"{100 * claims.TRACKING_TOL:g} % of its channel's largest step on the nonlinear "
                                "helicopter", ok, None, "", detail))
        key = f"validation_{name}_small"
        beyond = "" if name in PAPER_DESIGNS else " (a design beyond the paper)"
        figs.append(_figure(o.figures[key], f"{name.capitalize()}{beyond}, realistic scenario "
                            f"`{o.realistic.scenario.name}`: tracked outputs and control inputs, linear prediction "
                            f"against the nonlinear helicopter ({o.controller}, saturation and servos).",
                            claims.realistic_tracking(name, o.realistic, tip_speed(o.airframe)), ""))

    af = next((o.airframe for o in nlo.values() if o.airframe is not None), None)
    act = (f"the cyclic is clipped at {fmt(af.actuators.delta_c_min)} to {fmt(af.actuators.delta_c_max)} rad "
           f"(longitudinal) and {fmt(af.actuators.delta_a_min)} to {fmt(af.actuators.delta_a_max)} rad "
           f"(lateral) and passes second-order servos ({fmt(af.actuators.servo_wn)} rad/s, ζ "
           f"{fmt(af.actuators.servo_zeta)}), " if af is not None else "commands are clipped at the actuator "
                                                                         "limits and pass the servos, ")
    intro = Prose(
        "The paper simulates the linear model only. Here each controller also flies the nonlinear 6-DOF model "
        "(helirobust.heli.flight): the controller runs in discrete time on deviations from the trim, "
        + act + "the sensors are noisy, an LQI loop holds heading and height where a design leaves them open "
        "(the paper's designs do; a design that drives all four controls does it itself), and a flight stops "
        f"with its exit status when it diverges or leaves the model's validity (advance ratio {MU_VALIDITY:g}). "
        "The linear prediction "
        "beside it uses the same controller, rate and noise, without saturation or servos, so where the two part "
        "is where the nonlinearity and the actuators matter.\n\n" + "\n\n".join(texts))
    flight_table = Table("The nonlinear flights.", ("design / scenario", "exit", "flown (s)",
                                                     "largest fraction of time an input saturates (%)",
                                                     "max advance ratio"), tuple(flights), float_format="{:.3g}")
    table = Table("Where the nonlinear flights depart from the linear prediction, per tracked channel.",
                  ("design / scenario", "channel", "max |nonlinear − linear|", "% of the linear peak",
                   f"first above {100 * DEPARTURE_FRACTION:g} % (s)"), tuple(rows), float_format="{:.3g}",
                  notes="Differences of the deviations from trim, in the channel's unit (m/s or rad), over the part "
                        "of the flight that was flown.")
    return Section("Nonlinear validation", (intro, CheckList("Nonlinear validation checks.", tuple(checks)),
                                            flight_table,
                                            table, *figs), id="nonlinear")


def robustness_rows(s) -> tuple[tuple[str, str], ...]:
    """The mass robustness of an analysis.json content ``s`` as (quantity, value) rows: mu's guarantee over the
    fitted range, the physical mass interval on the re-trimmed helicopter, and the affine model's margin
    labelled as an extrapolation."""
    g, margin = s.get("mu_guarantee"), s["robust_stability_margin_pct"]
    rows = []
    if g is not None:
        what = ("stable over the whole fitted range" if g["holds_over_fitted_range"] else
                f"stable from {fmt(g['guaranteed_low'])} to {fmt(g['guaranteed_high'])} kg only")
        rows.append((f"μ guarantee on the affine model fitted over ±{fmt(g['fitted_pct'])} % "
                     f"({fmt(g['fitted_low'])} to {fmt(g['fitted_high'])} kg)", what))
    m = (s.get("physical_intervals") or {}).get("mass.m")
    if m is not None:
        rows.append(("stable mass on the re-trimmed helicopter",
                     f"{fmt(m['low'])} to {fmt(m['high'])} kg ({m['low_pct']:+.0f} % to {m['high_pct']:+.0f} %), "
                     f"bounded by {m['bounded_by']['low']} / {m['bounded_by']['high']}"))
    rows.append(("affine model's margin 100 r / μ (rank-truncated model; beyond the fit it extrapolates)",
                 f"{fmt(margin)} % of mass"))
    return tuple(rows)


def margin_rows(s) -> tuple[tuple[str, str], ...]:
    """The margins of an analysis.json content ``s`` as (quantity, value) rows: the multiloop disk margins with
    the gain and phase margins each guarantees (what MATLAB's ``diskmargin`` reports), and the classical margins
    of the worst loop."""
    w, skew = s["margins"]["worst"], float(s["margins"].get("skew", 0.0))
    return (("multiloop disk margin α (gain and phase margin it guarantees, every loop varying at once), plant input",
             disk_text(w["input"]["multiloop_alpha"], skew)),
            ("the same at the plant output", disk_text(w["output"]["multiloop_alpha"], skew)),
            ("classical gain / phase margin, worst loop", f"{fmt(w['input']['gain_margin_db_min'])} dB / "
                                                         f"{fmt(w['input']['phase_margin_deg_min'])}°"))


def physical_interval_table(s, name: str) -> Table | None:
    """The physical stable intervals of an analysis.json content ``s`` (None when it has none)."""
    ivs = s.get("physical_intervals") or {}
    if not ivs:
        return None
    rows = tuple((p, f"{fmt(v['nominal'])} {v['unit']}", fmt(v["low"]), fmt(v["high"]),
                  f"{v['low_pct']:+.0f} % / {v['high_pct']:+.0f} %",
                  f"{v['bounded_by']['low']} / {v['bounded_by']['high']}") for p, v in ivs.items())
    g = s.get("mu_guarantee")
    fitted = f"±{fmt(g['fitted_pct'])} %" if g else "its fitted range"
    m = ivs.get("mass.m")
    diff = ""
    if m is not None and g is not None:
        at = s["mu"].get("worst_delta_physical")
        where = ""
        if at is not None:
            inside = m["low"] <= at <= m["high"]
            where = (f", reached at {fmt(at)} kg" + (", inside" if inside else ", outside")
                     + f" the {fmt(m['low'])} to {fmt(m['high'])} kg at which the re-trimmed helicopter is stable"
                     + ("" if inside else (" (a nonphysical mass)" if at <= 0 else "")))
        diff = (f" For the mass, μ on the affine model guarantees {fitted}; the affine model's own margin "
                f"({fmt(g['affine_margin_pct'])} %) extrapolates that model beyond its fit{where}. Beyond an end "
                "bounded by `trim` no equilibrium, hence no linear model, exists.")
    return Table(
        f"Stable intervals of the {name} loop on the re-trimmed helicopter, parameter by parameter (the others "
        "nominal).", ("parameter", "nominal", "stable from", "stable to", "change from nominal", "bounded by"),
        rows, notes=(
            "Each value re-trims and re-linearizes the helicopter at the design's flight condition and closes the "
            "design's controller on it; a scan outward and a bisection to 1 % of the nominal find each end. "
            "`instability`: a closed-loop pole crosses into the right half plane; `trim`: the trim fails (a "
            "control at its actuator limit, or no equilibrium); `physical`: the parameter's physical limit "
            "(a positive mass, inertia, Lock number or servo bandwidth, a nonnegative hub stiffness) reached; "
            "`scan`: stable up to ten times the nominal. The servo bandwidth is judged with the servos in series "
            "(the design model has none)." + diff))


def multi_parameter_blocks(s, name: str) -> tuple:
    """The multi-parameter table and the worst-case flights of an analysis.json content ``s`` (a note saying how
    to compute them when it has none)."""
    mp = s.get("multi_parameter")
    if not mp:
        return (Prose(f"**Several parameters at once.** Not computed for the {name} design in this run. μ over "
                      "mass, roll and pitch inertia, hub stiffness, stabilizer-bar Lock number (each ±20 %) and "
                      "the unmodelled servo dynamics, for the H∞ design and both baselines, with the worst cases "
                      "flown on the nonlinear helicopter, costs about 50 s of CPU per design: a full `helirobust "
                      "reproduce` computes it for the hover design (without the baselines' robust performance, "
                      "about 30 s, in the worker process beside the other stages; a `--quick` run for none), "
                      "`helirobust reproduce --multi-parameter` for every paper design, `helirobust analyze "
                      "--multi-parameter` for one design folder."),)
    pl = mp["plant"]
    params = ", ".join(f"`{p['parameter']}` ±{p['percent']:g} %" for p in pl["parameters"])
    um = pl.get("unmodelled")
    unm = (f"; unmodelled servo dynamics as a full complex input-multiplicative block, weight crossing 1 near "
           f"{fmt(um['crossover_rad_s'])} rad/s (servo bandwidth ±{100 * um['servo_range']:g} % covered)"
           if um else "")
    rows, flights = [], []
    for c in mp["controllers"]:
        rs, rp = c["robust_stability"], c["robust_performance"]
        rows.append((c["name"], c["order"], f"{fmt(rs['peak_upper'])} / {fmt(rs['peak_lower'])}",
                     fmt(rs["peak_frequency_rad_s"]), f"{fmt(100 * min(rs['margin'], 99.99))} %",
                     "not computed" if rp is None else f"{fmt(rp['peak_upper'])} / {fmt(rp['peak_lower'])}",
                     1000 * c["delay_margin_s"]))
        for f in c["flights"]:
            err = ", ".join(f"{ch} {fmt(v)} {UNITS.get(ch, '')}".rstrip() for ch, v in f["max_tracking_error"].items())
            sat = max(f["saturated_fraction"].values(), default=0.0)
            wc = ", ".join(f"{k} {v:+.2f}" for k, v in f["deltas"].items())
            flights.append((f["label"], wc, fmt(f["servo_wn_rad_s"]), f["status"], err, 100 * sat))
    margins = [r[4] for r in rows]
    alike = len(set(margins)) == 1
    return (
        Table(f"The {name} H∞ design and the baselines on several uncertain parameters at once.",
              ("controller", "order", "robust stability μ, upper / lower", "at (rad/s)",
               "stable fraction of the set (1/μ)", f"robust performance μ at γ = {fmt(mp['level'])}",
               "time-delay margin (ms)"), tuple(rows), float_format="{:.3g}",
              notes=(f"Uncertainty: {params}{unm}. μ on the affine model fitted over these ranges "
                     "(re-trimmed linearizations), at ω = 0 and 24 frequencies from 1e-3 to 1e2 rad/s (a peak "
                     "between them can be higher); below 1 the loop is stable for every plant of the set, above 1 "
                     "only for the set shrunk by 1/μ. Time-delay margin: phase margin over crossover, the smallest "
                     "loop broken at the plant input. "
                     + ("The controllers are alike on this measure." if alike else
                        "Unlike the mass margin alone, this separates the controllers.")
                     + (" The baselines' robust performance is not computed in a default run (a third of the "
                        "cost): `helirobust reproduce --multi-parameter` adds it, with each baseline also flown "
                        "at its own worst case." if any(c["robust_performance"] is None for c in mp["controllers"])
                        else ""))),
        Table(f"Worst cases of the {name} robust-performance μ flown on the nonlinear helicopter "
              f"(`{mp['scenario']}`).",
              ("flight", "normalized parameter deltas", "servo ω_n (rad/s)", "exit", "largest tracking error",
               "cyclic saturated (%)"), tuple(flights), float_format="{:.3g}",
              notes="The real-parameter part of the worst perturbation found by the μ lower bound, scaled to the "
                    "set's boundary and clipped to ±1, as an airframe re-trimmed at the design's condition; the "
                    "servo bandwidth at the slow end of the covered range; sensor noise common to all flights."),
    )


def _section_analysis(ctx: RunContext) -> Section:
    """Report section: the robustness analysis beyond the paper (mu, margins, reduction, baselines)."""
    r = ctx.options.mass_range
    subs = []
    for name, o in ctx.analyses.items():
        s = o.summary
        mu, scan = s["mu"], s["exact_scan"]
        rs_claim = claims.robust_stability(s, r, name)
        rp_claim = (None if s["robust_performance"] is None else
                    claims.robust_performance(s["robust_performance"], name))
        red = s["reduction_summary"]
        skew = float(s["margins"].get("skew", 0.0))
        rows = (("μ peak, upper / lower bound", f"{fmt(mu['peak_upper'])} / {fmt(mu['peak_lower'])}"),
                *robustness_rows(s),
                ("stability margin, exact scan (rank-truncated / full-rank affine model)",
                 f"{fmt(scan['margin_pct'])} % / {fmt(s['exact_scan_margin_full_rank_pct'])} % of mass"),
                *margin_rows(s),
                ("lowest controller order meeting every spec",
                 f"{red['lowest_order'].get('any')} of {red['full_order']}"))
        comp = []
        for c in s["baselines"]["comparison"]:
            ch = c["nominal"]["channels"]
            comp.append((c["name"], c["order"], ", ".join(f"{k} {fmt(v['rise_time_s'])} s" for k, v in ch.items()),
                         ", ".join(f"{k} {fmt(v['overshoot_pct'])} %" for k, v in ch.items()),
                         disk_text(c["margins"]["input"]["multiloop_alpha"], skew),
                         disk_text(c["margins"]["output"]["multiloop_alpha"], skew), c["mass_margin"]["exact_pct"]))
        blocks = [
            Table(f"Robustness of the {name} design ([analysis.json]({o.file})).", ("quantity", "value"), rows,
                  float_format="{:.4g}", notes=red["specs"]["text"] if isinstance(red.get("specs"), dict)
                  and "text" in red["specs"] else ""),
        ]
        phys = physical_interval_table(s, name)
        if phys is not None:
            blocks.append(phys)
        if "mu" in o.figures:
            blocks.append(_figure(o.figures["mu"], f"Structured singular value of the {name} loop with the mass "
                                  "uncertainty: upper (D-G scalings) and lower (power iteration) bounds over "
                                  "frequency; robust stability over the modelled range while μ < 1.", rs_claim, ""))
        else:
            blocks.append(to_claim(rs_claim))
        if rp_claim is not None:
            blocks.append(to_claim(rp_claim))
        if "reduction" in o.figures:
            blocks.append(_figure(o.figures["reduction"], f"Order reduction of the {name} controller (balanced and "
                                  "coprime-factor truncation): closed-loop H∞ norm against the order, the spec and "
                                  "the lowest order that keeps every spec.", None, ""))
        blocks.append(Table(f"The {name} H∞ design against the LQI and cascade-PID baselines (unit steps on the "
                            "nominal model, multiloop disk margins, exact mass margin).",
                            ("controller", "order", "rise time", "overshoot", "disk margin α at the plant input "
                             "(gain, phase margin)", "at the plant output", "mass margin (%)"),
                            tuple(comp), float_format="{:.3g}",
                            notes="The gain margin (both sides, dB) and phase margin each disk margin α guarantees "
                                  "for simultaneous, independent changes in every loop (balanced disk: gain "
                                  "(2 − α)/(2 + α) to (2 + α)/(2 − α), phase 2 atan(α/2); Seiler, Packard & "
                                  "Gahinet 2020), the GainMargin and PhaseMargin of MATLAB's diskmargin."))
        blocks.append(_figure(o.figures["comparison"], f"Multiloop disk margins of the {name} H∞ design and the "
                              "baselines at the plant input and output (top), the gain margin each guarantees, "
                              "from its lower to its upper gain change in dB (middle), and the phase margin "
                              "(bottom).", None, ""))
        blocks.extend(multi_parameter_blocks(s, name))
        subs.append(Section(f"{name.capitalize()}", tuple(blocks), id=f"analysis-{name}"))
    intro = Prose("The paper's stated future work, done: μ analysis with the structured (real, repeated) mass "
                  "uncertainty, disk and classical margins, controller order reduction, and two baselines on the same "
                  "plant and measurements, an LQI and a cascade PID (helirobust.heli.robustness, docs/robustness.md).")
    return Section("Robustness analysis (beyond the paper)", (intro,), tuple(subs), id="analysis")


def _section_schedule(ctx: RunContext) -> Section:
    """Report section: gain scheduling from hover to 18 m/s (beyond the paper; docs/scheduling.md)."""
    from ..heli.schedule.flights import ATTITUDE_VALIDITY_DEG

    o = ctx.schedule
    res = o.result
    sch = res.schedule_summary()
    point_rows = tuple((p["speed"], p["advance_ratio"], p["gamma"], p["margins"]["disk_gain_db"],
                        p["margins"]["disk_phase_deg"]) for p in sch["points"])
    overlap_rows = tuple((r.point_speed, r.speed, r.kind, r.stable, r.max_pole_real, r.disk_margin_db,
                          r.disk_phase_deg) for r in res.overlap)
    flight_rows, checks = [], []
    for f in o.flights:
        m = f.metrics
        flight_rows.append((f.label, f"{f.mass_kg:.2f}", m["exit_status"], m["duration_s"], m["rms_u_error_m_s"],
                            m["max_abs_v_m_s"], m["max_abs_phi_deg"], m["max_abs_theta_deg"],
                            100 * m["cyclic_saturated_fraction"], m["max_advance_ratio"]))
        lp = f.summary().get("linear_prediction")
        if lp is not None:
            du = next(r for r in lp["nonlinear_minus_linear"] if r["channel"] == "u")
            flight_rows.append((f"{f.label}, linear prediction", f"{f.mass_kg:.2f}",
                                "completed" if lp["completed"] else "diverged", "", lp["rms_u_error_m_s"],
                                lp["max_abs_v_m_s"], lp["max_abs_phi_deg"], lp["max_abs_theta_deg"],
                                f"(u off by RMS {du['rms']:.2g} m/s)", ""))
        if f.label != "scheduled" and not f.label.startswith(res.config.name):
            continue
        tag = f"scheduled, {f.mass_kg:.2f} kg"
        checks += [Check(f"{tag}: completes `{o.scenario}`", m["exit_status"] == "completed", m["duration_s"], "s",
                         m["exit_reason"]),
                   Check(f"{tag}: RMS u error after {m['metrics_from_s']:g} s at most 1.0 m/s",
                         m["rms_u_error_m_s"] <= 1.0, m["rms_u_error_m_s"], "m/s"),
                   Check(f"{tag}: max |v| at most 1.5 m/s", m["max_abs_v_m_s"] <= 1.5, m["max_abs_v_m_s"], "m/s"),
                   Check(f"{tag}: attitude within {ATTITUDE_VALIDITY_DEG:g} deg", m["attitude_within_validity"],
                         max(m["max_abs_phi_deg"], m["max_abs_theta_deg"]), "deg"),
                   Check(f"{tag}: cyclic saturated less than 5 % of the time", m["cyclic_saturated_fraction"] < 0.05,
                         100 * m["cyclic_saturated_fraction"], "%")]
    checks.append(Check("overlap: every point stable with margin on its neighbours' and the midpoints' models",
                        res.overlap_ok, min(r.disk_margin_db for r in res.overlap), "dB",
                        "smallest loop-at-a-time input disk gain margin"))
    checks.append(Check("the schedule builds in under 10 s", res.build_time_s < 10.0, res.build_time_s, "s",
                        f"{res.build_cpu_s:.2f} s of CPU (the wall time grows with the machine's load)"))
    intro = Prose(
        f"The `{res.config.name}` design file designed at {len(res.points)} forward speeds "
        f"({', '.join(f'{v:g}' for v in res.spec.speeds)} m/s, built in {res.build_time_s:.2f} s, "
        f"{res.build_cpu_s:.2f} s of CPU; folder "
        f"[{o.folder}]({o.folder}/design.json)) and flown as one controller: the point controllers run together and "
        "the increments of their outputs are blended with piecewise-linear weights of the measured forward "
        "velocity, the trim interpolated with the same weights (output blending in its velocity form; "
        "docs/scheduling.md says why and where it is weak). "
        f"Scenario `{o.scenario}`: hover to 18 m/s ground speed in 15 s, a 1 m/s sideways step and a cyclic input "
        "disturbance in cruise, back to hover; sensor noise. The scheduled controller flies it at -20 %, nominal "
        "and +20 % mass (each re-trimmed); the hover and the cruise point designs fly it alone at nominal mass. "
        "Beside each flight, its linear prediction: the same controller on the frozen-point linearizations at the "
        "design speeds, blended along the predicted trajectory (no saturation, no noise).")
    return Section("Gain scheduling (beyond the paper)", (
        intro,
        Table("Point designs against speed (continuous designs, flown at 100 Hz through their zero-order-hold "
              "equivalents).", ("speed (m/s)", "advance ratio", "γ", "disk gain margin (dB)",
                                "disk phase margin (°)"), point_rows,
              float_format="{:.3g}"),
        _figure(o.figures["schedule_points"], "γ, disk margins (own model and worst neighbour or midpoint) and "
                "the slowest and fastest controller poles of the point designs against speed.", None, ""),
        Table("Overlap check: each point's controller on its neighbours' and the midpoints' models.",
              ("point (m/s)", "model (m/s)", "kind", "stable", "slowest pole real part (1/s)",
               "disk gain margin (dB)", "disk phase margin (°)"), overlap_rows, float_format="{:.3g}"),
        CheckList("Gain-scheduling checks.", tuple(checks)),
        Table(f"The `{o.scenario}` flights on the nonlinear helicopter.",
              ("controller", "mass (kg)", "exit", "flown (s)", "RMS u error after 2 s (m/s)", "max |v| (m/s)",
               "max |φ| (°)", "max |θ| (°)", "cyclic saturated (%)", "max advance ratio"), tuple(flight_rows),
              float_format="{:.3g}"),
        _figure(o.figures["schedule_flights"], f"`{o.scenario}` on the nonlinear helicopter: u against its "
                "reference, v and pitch attitude for the scheduled controller at three masses and the single "
                "points alone, and the linear prediction of each completed nominal-mass flight.", None, ""),
    ), id="schedule")


# ==========================================================================================================
# The whole report
# ==========================================================================================================

def _section_failure(ctx: RunContext, failure: StageError) -> Section:
    """Report section of a failed run: which stage failed, why, and how each stage went."""
    rows = tuple((r.name, r.status, r.seconds, r.error or "") for r in ctx.records)
    return Section("This run did not complete", (
        Prose(f"**Stage `{failure.stage}` failed:** {str(failure.cause) or type(failure.cause).__name__}\n\n"
              "The sections below show what the earlier stages computed; later stages did not run. "
              "[summary.json](summary.json) records the failure."),
        Table("Stages of this run.", ("stage", "status", "time (s)", "detail"), rows, float_format="{:.2f}"),
    ), id="failure")


def _section_files(ctx: RunContext) -> Section:
    """Report section: what the output folder holds."""
    return Section("Files of this run", (Prose(
        "- [summary.json](summary.json): the numbers of this report (schema: docs/summary-schema.md in the "
        "repository);\n"
        "- `figures/`: every figure as " + (" and ".join(f.upper() for f in ctx.formats)) + ";\n"
        "- `designs/<name>/`: each design's controller (`controller.json`, `controller.mat`), generalized plant "
        "(`plant.json`, `plant.mat`) and `design.json`, readable by `helirobust simulate --design`"
        + (" and `helirobust analyze --design`;\n- `analysis/<name>/analysis.json`: the robustness analysis of "
           "each paper design." if ctx.has("analysis") else ".")),), id="files")


def report_claims(content: ReportContent) -> list[dict]:
    """Every claim of a report content, in order: figure claims and standalone ones."""
    out = []

    def walk(sec: Section):
        for b in sec.blocks:
            c = b.claim if isinstance(b, Figure) else b if isinstance(b, Claim) else None
            if c is not None:
                found = {f.label: {"status": f.status.value, "evidence": f.evidence} for f in c.findings()}
                out.append({"id": c.id, "design": c.subject or None, "text": c.text,
                            "verdict_linear": found[LINEAR_LABEL], "verdict_nonlinear": found[NONLINEAR_LABEL],
                            "source": c.source, "figure": b.path if isinstance(b, Figure) else None})
        for s in sec.subsections:
            walk(s)

    for s in content.sections:
        walk(s)
    return out


#: Report sections in order: (stage whose results it shows, builder).
def _section_builders() -> tuple[tuple[str, Callable[[RunContext], Section]], ...]:
    """Report sections in order: (stage whose results a section shows, its builder)."""
    return (("model", _section_model), ("uncertainty", _section_uncertainty), ("design", _section_design),
            ("simulate", _section_simulation), ("nonlinear", _section_nonlinear), ("analysis", _section_analysis),
            ("schedule", _section_schedule), ("flight-designs", section_flight_designs), ("musyn", section_musyn))


def _report_content(ctx: RunContext, failure: StageError | None) -> ReportContent:
    """The report's content from what ran (a failure notice first when a stage failed)."""
    sections = [_section_failure(ctx, failure)] if failure is not None else []
    for stage, build in _section_builders():
        if ctx.has(stage):
            sections.append(build(ctx))
    if not ctx.has("musyn"):
        sections.append(section_musyn(ctx))   # says the section exists and how to get it
    sections.append(_section_files(ctx))
    timings = {r.name: r.seconds for r in ctx.records if r.status != "skipped"}
    prov = Provenance(package_versions=package_versions(), seed=ctx.options.seed, timings_s=timings,
                      command=ctx.options.command or "helirobust.pipeline.run_pipeline",
                      created=created_timestamp(),
                      platform=f"{platform.platform()}, Python {platform.python_version()}",
                      extra={"quick mode": "yes" if ctx.options.quick else "no",
                             "mass uncertainty": f"±{100 * ctx.options.mass_range:g} %",
                             "report stage": "the report stage's own time is in summary.json"})
    abstract = (
        "The paper *Robust H∞ optimal control for longitudinal and lateral dynamics in small-scale helicopters* "
        "reproduced from first principles: a 6-DOF model of the MIT X-Cell 60, its trim and linearization, the "
        "mass-uncertain model, the hover and translation mixed-sensitivity designs, their verification, linear, "
        "uncertain and nonlinear simulations. Each of the paper's figures is recomputed, each claim is checked "
        "against the computed numbers and marked as holding or not, and every departure from the paper is "
        "listed with its reason.")
    return ReportContent(title="Robust H∞ control of a small-scale helicopter: a reproduction",
                         subtitle="Hover and forward-translation designs for the MIT X-Cell 60, checked claim by claim",
                         abstract=abstract, sections=tuple(sections), departures=DEPARTURES, provenance=prov)


def write_report(ctx: RunContext, failure: StageError | None) -> Path:
    """Render report.html (atomically) and remember its claims for summary.json."""
    content = _report_content(ctx, failure)
    ctx.claims = report_claims(content)
    path = render_report(content, ctx.out)
    ctx.wrote(path)
    return path
