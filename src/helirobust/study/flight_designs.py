"""The flight designs beside the paper's (beyond the paper): the stage that designs them and measures every
design's flight criteria on the nonlinear helicopter, and the report section that shows them.

Each flight design (role ``flight``: :data:`PAIRS`) is synthesized from its preset, written to
``designs/<name>/``, and judged with its paper counterpart by :func:`helirobust.heli.flight.criteria.
flight_criteria` on the nonlinear helicopter at the nominal mass and at -20 % and +20 % (re-trimmed; the paper
design at the nominal mass): the
plant poles kept in the closed loop, a 0.01 rad step on each cyclic (the input disturbance the paper's S/KS
designs do not reject), its realistic tracking scenario (with and without a 20 ms sensor delay), the
loop-at-a-time and multiloop disk margins. Both designs of a pair meet the same cyclic step at their own trim,
drawn in one figure; the flight design's tracking scenario is drawn too. The limits are those of
:data:`helirobust.heli.flight.criteria.LIMITS` (docs/designs.md, "Flight designs").
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from .. import plotting as pl
from ..heli.loop_model import loop_from_design
from ..heli.design import load_design, run_design, write_design
from ..heli.flight.criteria import LIMITS, FlightCriteria, flight_criteria, output_feedback
from ..heli.flight.design_flight import simulate_nonlinear_design
from ..heli.scenarios import Disturbance, NoiseSpec, Scenario, load_scenario
from ..robust.freqresp import default_grid
from ..robust.margins import multiloop_disk_margin
from ..report import Check, CheckList, Figure, Prose, Section, Table
from ._format import disk_text
from .context import FigureFile, RunContext
from .figures import _channel, _events, run_spans, stop_span
from .paper import SCENARIOS
from .stages import _design_config

__all__ = ["PAIRS", "FlightDesignsOutcome", "stage_flight_designs", "section_flight_designs"]

#: (flight design, the paper's design it is set against, the flight design's tracking scenario).
PAIRS: tuple[tuple[str, str, str], ...] = (("hover-velocity", "hover", "hover-velocity-small"),
                                           ("hover-attitude", "hover", "hover-small"),
                                           ("forward-velocity", "translation", "forward-velocity-small"))
#: Masses of the flight designs' criteria, as fractions of the airframe's: nominal, -20 %, +20 %. The paper's
#: designs are flown at the nominal mass only (what they miss, they miss there; the stage stays cheap).
MASS_FRACTIONS = (1.0, 0.8, 1.2)
PAPER_MASS_FRACTIONS = (1.0,)
#: Frequencies of the multiloop disk-margin sweeps (refined at their peak): fewer than ``helirobust criteria``'s
#: 200, since the output sweep of a 10-measurement design is the stage's largest cost.
DISK_GRID_POINTS = 40
#: The cyclic input step of the figures (rad) and its onset (s); the criteria use the same step.
_STEP_RAD, _STEP_AT_S, _STEP_FLIGHT_S = 0.01, 1.0, 12.0


@dataclass(frozen=True)
class FlightDesignsOutcome:
    """The flight-designs stage: per flight design its folder and criteria, its paper counterpart's criteria,
    the figures, and the time each part took."""

    folders: dict[str, str]                  # flight design -> folder (relative to the run)
    criteria: dict[str, FlightCriteria]      # every design of PAIRS (flight and paper) -> its criteria
    figures: dict[str, FigureFile]           # "<flight design>_disturbance" | "<flight design>_tracking"
    seconds: dict[str, float]                # "synthesis" | "criteria" | "figures"

    def summary(self) -> dict:
        return {"pairs": [{"flight": f, "paper": p, "scenario": s} for f, p, s in PAIRS if f in self.criteria],
                "folders": dict(self.folders), "criteria": {k: v.summary() for k, v in self.criteria.items()},
                "seconds": dict(self.seconds)}


def _cyclic_step(flight: str, channel: str) -> Scenario:
    return Scenario(name=f"{channel}-step", description=f"{_STEP_RAD:g} rad step on {channel}", flight=flight,
                    duration_s=_STEP_FLIGHT_S, dt_s=0.01, references=(),
                    disturbances=(Disturbance(channel, _STEP_AT_S, _STEP_RAD, entry="input"),), noise=NoiseSpec())


def _padded(run, name: str, n: int) -> np.ndarray:
    """A deviation history of a flight, NaN after its end (a flight that diverged stops early)."""
    x = np.full(n, np.nan)
    y = run.raw.deviation(name)
    x[:y.size] = y
    return x


def _disturbance_figure(loops: dict, flight: str) -> pl.Figure:
    """Pitch after the longitudinal and roll after the lateral cyclic step, each design at its own trim."""
    n = int(round(_STEP_FLIGHT_S / 0.01)) + 1
    t = np.arange(n) * 0.01
    traces, spans = [], []
    for label, loop in loops.items():
        c = simulate_nonlinear_design(loop, _cyclic_step(flight, "delta_c"), noise=False)
        a = simulate_nonlinear_design(loop, _cyclic_step(flight, "delta_a"), noise=False)
        for ch, r in (("delta_c", c), ("delta_a", a)):
            if r.raw.status.value != "completed":
                spans += stop_span(f"{label} after the {ch} step", float(r.raw.t[-1]), r.raw.status.value,
                                   float(t[-1]))
        traces.append(pl.Trace(label, t, {"theta": _padded(c, "theta", n), "phi": _padded(a, "phi", n)}))
    lim = pl.Trace("limit", t, {"theta": np.full(n, LIMITS["disturbance_peak_rad"]),
                                "phi": np.full(n, LIMITS["disturbance_peak_rad"])})
    return pl.plot_time_histories([_channel("theta"), _channel("phi")], traces, reference=lim,
                                  events=(pl.TimeEvent(_STEP_AT_S, "input disturbance", "disturbance"),),
                                  spans=tuple(spans), title=f"{_STEP_RAD:g} rad cyclic steps, nonlinear helicopter")


def _tracking_figure(loop, scenario: Scenario, rng) -> pl.Figure:
    run = simulate_nonlinear_design(loop, scenario, rng).result
    tracked = tuple(loop.tracked)
    tr = pl.Trace(loop.name, run.t, {ch: np.asarray(run.outputs[ch]) for ch in tracked})
    ref = pl.Trace("reference", run.t, {ch: np.asarray(run.references[ch]) for ch in tracked})
    spans = run_spans(loop.name, run, loop.airframe, float(scenario.duration_s))
    return pl.plot_time_histories([_channel(ch) for ch in tracked], [tr], reference=ref, events=_events(scenario),
                                  ncols=2, spans=spans,
                                  title=f"'{scenario.name}' on the nonlinear helicopter, nominal mass")


def _criteria(design, scenario: Scenario, seed: int, masses=MASS_FRACTIONS) -> FlightCriteria:
    """:func:`flight_criteria` at :data:`MASS_FRACTIONS`, the loop properties (kept poles, margins, delay) on the
    design model only (``helirobust criteria`` also re-linearizes at each mass, and measures a design's velocity
    hold engaged too: 6-7 s of CPU the reproduction leaves out), the multiloop disk margins swept on
    :data:`DISK_GRID_POINTS` frequencies; the flights fly the design's velocity hold."""
    c = flight_criteria(design, scenario, mass_fractions=masses, multiloop=False, seed=seed,
                        relinearize=False, hold_margins=False)
    Gy, Ky = output_feedback(design)
    grid = default_grid(Gy, Ky, n=DISK_GRID_POINTS)
    alpha = {loc: float(multiloop_disk_margin(Gy, Ky, location=loc, sign=+1, omega=grid).disk.alpha)
             for loc in ("input", "output")}
    return dataclasses.replace(c, disk_alpha_input=alpha["input"], disk_alpha_output=alpha["output"])


def stage_flight_designs(ctx: RunContext) -> None:
    """Design each flight design of :data:`PAIRS`, measure its and its paper counterpart's flight criteria, and
    draw the figures (see the module docstring)."""
    folders, crit, figs, secs = {}, {}, {}, {"synthesis": 0.0, "criteria": 0.0, "figures": 0.0}
    pairs = [p for p in PAIRS if p[1] in (ctx.designs or {})]
    with ctx.progress.loop("flight designs and their criteria", len(pairs)) as advance:
        for flight, paper, scen_name in pairs:
            t0 = time.perf_counter()
            res = run_design(_design_config(ctx, flight))
            folder = write_design(res, ctx.out / "designs" / flight)
            ctx.wrote(*sorted(p for p in folder.iterdir() if p.is_file()))
            folders[flight] = ctx.rel(folder)
            t1 = time.perf_counter()
            loaded = {flight: load_design(folder), paper: load_design(ctx.out / ctx.designs[paper].folder)}
            scen = {flight: load_scenario(scen_name), paper: load_scenario(SCENARIOS[paper][1])}
            for name, d in loaded.items():
                if name in crit:      # a paper design set against two flight designs is measured once
                    continue
                seed = int(ctx.rng(f"flight-designs/{name}").integers(2 ** 31))
                crit[name] = _criteria(d, scen[name], seed, MASS_FRACTIONS if name == flight else PAPER_MASS_FRACTIONS)
            t2 = time.perf_counter()
            loops = {f"{n} ({'flight' if n == flight else 'paper'} design)":
                     loop_from_design(d, controller="continuous") for n, d in loaded.items()}
            figs[f"{flight}_disturbance"] = ctx.save_figure(f"flight_{flight}_disturbance",
                                                            _disturbance_figure(loops, scen[flight].flight))
            figs[f"{flight}_tracking"] = ctx.save_figure(f"flight_{flight}_tracking", _tracking_figure(
                loop_from_design(loaded[flight], controller="continuous"), scen[flight],
                ctx.rng(f"flight-designs/{flight}/figure")))
            secs["synthesis"] += t1 - t0
            secs["criteria"] += t2 - t1
            secs["figures"] += time.perf_counter() - t2
            advance()
    ctx.flight_designs = FlightDesignsOutcome(folders, crit, figs, secs)


# ==========================================================================================================
# The report section
# ==========================================================================================================

def _worst(c: FlightCriteria) -> dict:
    """The worst value over the masses of each nonlinear measurement of a design's criteria."""
    def peak(ctrl):
        return max((v["peak"] for m in c.masses for v in m.disturbance.get(ctrl, {}).values()), default=math.nan)

    def back(ctrl):
        return max((v["recovery_time_s"] for m in c.masses for v in m.disturbance.get(ctrl, {}).values()),
                   default=math.nan)

    return {"peak_c": peak("delta_c"), "back_c": back("delta_c"), "peak_a": peak("delta_a"),
            "back_a": back("delta_a"),
            "completed": all(m.tracking_status == "completed" for m in c.masses),
            "step": max(m.worst_step_error for m in c.masses),
            "delayed": all(m.delayed_status == "completed" for m in c.masses),
            "step_delayed": max(m.delayed_worst_step_error for m in c.masses),
            "gm": min((v["gain_margin_db"] for v in c.loop_margins.values()), default=math.nan),
            "pm": min((v["phase_margin_deg"] for v in c.loop_margins.values()), default=math.nan)}


def _rows(flight: FlightCriteria, paper: FlightCriteria) -> tuple:
    L = LIMITS
    wf, wp = _worst(flight), _worst(paper)
    pct = 100.0

    def row(label, key, scale=1.0):
        return (label, scale * wf[key], scale * wp[key])

    return (
        ("plant poles with ζ < 0.5 kept in the closed loop (none)", len(flight.kept_lightly_damped),
         len(paper.kept_lightly_damped)),
        row(f"pitch peak after a {_STEP_RAD:g} rad δ_c step, rad ({L['disturbance_peak_rad']:g})", "peak_c"),
        row(f"back within 10 % of that peak, s ({L['recovery_s']:g})", "back_c"),
        row(f"roll peak after a {_STEP_RAD:g} rad δ_a step, rad ({L['disturbance_peak_rad']:g})", "peak_a"),
        row(f"back within 10 % of that peak, s ({L['recovery_s']:g})", "back_a"),
        ("tracking scenario completes at every mass", wf["completed"], wp["completed"]),
        row(f"worst reference step end error, % ({pct * L['step_error']:g})", "step", pct),
        (f"with a {1000 * flight.delay_s:g} ms sensor delay: completes at every mass", wf["delayed"], wp["delayed"]),
        row(f"with the delay: worst step end error, % ({pct * L['step_error']:g})", "step_delayed", pct),
        row(f"smallest loop-at-a-time gain margin at the plant input, dB ({L['gain_margin_db']:g})", "gm"),
        row(f"smallest loop-at-a-time phase margin at the plant input, ° ({L['phase_margin_deg']:g})", "pm"),
        ("multiloop disk margin α at the plant input (0.4), with the gain and phase margin it guarantees",
         disk_text(flight.disk_alpha_input), disk_text(paper.disk_alpha_input)),
        ("multiloop disk margin α at the plant output (0.4), the same", disk_text(flight.disk_alpha_output),
         disk_text(paper.disk_alpha_output)),
        (f"linear loop stable with a {1000 * flight.delay_s:g} ms delay on every measurement", flight.delay_stable,
         paper.delay_stable),
    )


def _checks(c: FlightCriteria) -> tuple[Check, ...]:
    names = {"no_cancelled_modes": "no plant pole with ζ < 0.5 kept in the closed loop",
             "input_disturbance": "cyclic steps: attitude peak ≤ 0.05 rad, back within 10 % in 5 s, every mass",
             "tracking": "tracking scenario completes, every step ends within 10 %, every mass",
             "loop_at_a_time_margins": "gain margin ≥ 6 dB and phase margin ≥ 45° at each control",
             "disk_margins": "multiloop disk margin α ≥ 0.4 at the plant input and output",
             "delay": f"{1000 * c.delay_s:g} ms sensor delay: linear loop stable, nonlinear flights complete with "
                      "steps within 10 %",
             "table1": "Table 1: attitude rise time ≤ 1.75 s and overshoot ≤ 14 % (the paper's hover design)",
             "no_drift": "no drift: 20 s after a 3 s attitude command, the speed back within 20 % of its peak"}
    return tuple(Check(names.get(k, k), None if ok is None else bool(ok)) for k, ok in c.passed().items())


def section_flight_designs(ctx: RunContext) -> Section:
    """Report section: the flight designs against the paper's, on the nonlinear helicopter (beyond the paper)."""
    o = ctx.flight_designs
    subs = []
    for flight, paper, scen_name in PAIRS:
        if flight not in o.criteria:
            continue
        cf, cp = o.criteria[flight], o.criteria[paper]
        ff_d, ff_t = o.figures[f"{flight}_disturbance"], o.figures[f"{flight}_tracking"]
        mass_rows = tuple((f"{m.mass_kg:.2f}", *(m.disturbance.get(c, {}).get(a, {}).get("peak", math.nan)
                                                 for c, a in (("delta_c", "theta"), ("delta_a", "phi"))),
                           m.tracking_status, 100 * m.worst_step_error, m.delayed_status,
                           100 * m.delayed_worst_step_error) for m in cf.masses)
        subs.append(Section(f"{flight} against the paper's {paper} design", (
            Prose(f"`{flight}` (folder [{o.folders[flight]}]({o.folders[flight]}/design.json)) and the paper's "
                  f"`{paper}` design, each flown at its own trim with its own tracking scenario (`{scen_name}` and "
                  f"`{cp.scenario}`) and the same {_STEP_RAD:g} rad cyclic steps; `{flight}` at {len(cf.masses)} "
                  f"masses (nominal, -20 %, +20 %, re-trimmed; the worst is shown), `{paper}` at the nominal mass. "
                  "The limit in brackets. The loop "
                  "properties (kept poles, margins, delay in the linear loop) are those of the design model; "
                  "`helirobust criteria` also measures them on the model re-linearized at each mass."),
            Table(f"Flight criteria: `{flight}` and `{paper}`.", ("criterion (limit)", flight, paper),
                  _rows(cf, cp), float_format="{:.3g}"),
            CheckList(f"`{flight}` against the criteria of a flight design.", _checks(cf)),
            Table(f"`{flight}` at each mass on the nonlinear helicopter.",
                  ("mass (kg)", "pitch peak, δ_c step (rad)", "roll peak, δ_a step (rad)", f"`{scen_name}`",
                   "worst step error (%)", f"with {1000 * cf.delay_s:g} ms delay", "worst step error (%)"),
                  mass_rows, float_format="{:.3g}"),
            Figure(ff_d.path, f"Pitch after a {_STEP_RAD:g} rad step on the longitudinal cyclic δ_c and roll after "
                   f"one on the lateral cyclic δ_a: `{flight}` and the paper's "
                   f"`{paper}` design on the nonlinear helicopter, nominal mass; the dashed line is the "
                   f"{LIMITS['disturbance_peak_rad']:g} rad limit.", alternates=ff_d.alternates),
            Figure(ff_t.path, f"`{flight}` on `{scen_name}` (sensor noise, the cyclic steps at its end), nominal "
                   "mass: tracked outputs against their references.", alternates=ff_t.alternates),
        ), id=f"flight-{flight}"))
    secs = o.seconds
    intro = Prose(
        "The paper's S/KS designs cancel their plant's poles and feed nothing back against a disturbance at the "
        "plant input. The flight designs (docs/designs.md, \"Flight designs\") measure what a small helicopter "
        "carries (IMU rates, AHRS attitude, INS velocities, height; no flapping angles) and are synthesized as "
        "signal-based H-infinity problems with input disturbances or, hover-velocity, by H-infinity loop-shaping "
        "(Glover-McFarlane). Each is set against the paper's design for "
        "the same flight condition with `helirobust criteria` (helirobust.heli.flight.criteria). This stage took "
        f"{secs['synthesis']:.1f} s of synthesis, {secs['criteria']:.1f} s of criteria and "
        f"{secs['figures']:.1f} s of figures.")
    return Section("Flight designs (beyond the paper)", (intro,), tuple(subs), id="flight-designs")
