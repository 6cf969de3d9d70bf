"""The study's computing stages: model, uncertainty, designs, linear and nonlinear simulations, robustness
analysis. Each reads the results of earlier stages from the run context and stores its own there
(:mod:`helirobust.study.context`); the report stage is in :mod:`helirobust.study.run`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..fileio import write_json
from ..heli.airframe import load_airframe
from ..heli.design import load_design_config, run_design, write_design
from ..heli.linearize import linearize
from ..heli.closed_loop_metrics import result_metrics, unit_step_metrics
from ..heli.scenarios import load_scenario
from ..heli.closed_loop import simulate_family, unit_step_responses
from ..heli.loop_model import loop_from_design
from ..heli.flight.design_flight import compare_linear_nonlinear
from ..heli.subsystems import coupling
from ..heli.trim import trim
from ..heli.parameter_uncertainty import sigma_figures
from . import figures
from ._format import db, peaks
from .background import AnalysisJob
from .context import (AnalysisOutcome, ChannelDeparture, DesignOutcome, FlightOutcome, ModelOutcome,
                      NonlinearOutcome, RunContext, ScheduleOutcome, SigmaNumbers, SimOutcome, StepMetrics,
                      UncertaintyOutcome)
from .paper import DESIGN_NAMES, HISTORY_FIGURES, PAPER_DESIGNS, PAPER_TABLE1, SCENARIOS

if TYPE_CHECKING:
    from ..heli.design import DesignConfig
    from ..heli.closed_loop_results import ClosedLoopResult, StepResponses
    from ..heli.flight.design_flight import LinearNonlinearComparison
    from ..heli.parameter_uncertainty import SingularValueFamily

__all__ = ["stage_model", "stage_uncertainty", "stage_design", "stage_simulate", "stage_nonlinear",
           "stage_analysis", "stage_schedule", "PEAK_PROMINENCE_DB", "DEPARTURE_FRACTION", "SCHEDULE_DESIGN",
           "SCHEDULE_SCENARIO", "departures", "scenario_metrics", "step_metrics_by_channel"]

#: The resonance criterion of the Fig. 2 claim: a peak of sigma_max at least this prominent (dB).
PEAK_PROMINENCE_DB = 3.0
#: The nonlinear flight departs from the linear prediction where |nonlinear - linear| first exceeds this
#: fraction of the linear response's peak on a channel.
DEPARTURE_FRACTION = 0.1
#: Relative tolerance of the gamma bisection in a quick run (the design files ask for 1e-4).
_QUICK_RTOL = 1e-3
#: Family grid of the full run and of a quick run (normalized mass delta; paper Figs 14 and 20).
_FAMILY_DELTAS = (-1.0, -0.5, 0.0, 0.5, 1.0)
_FAMILY_DELTAS_QUICK = (-1.0, 0.0, 1.0)
#: Random family members of the full and the quick run.
_FAMILY_SAMPLES, _FAMILY_SAMPLES_QUICK = 10, 0
#: The scheduled design and its envelope scenario (docs/scheduling.md).
SCHEDULE_DESIGN, SCHEDULE_SCENARIO = "scheduled", "accelerate"
#: Length of the unit-step runs (s): long enough for the paper's 4 s peak time and our settling.
_STEP_DURATION_S = 10.0


def scenario_metrics(result: ClosedLoopResult) -> StepMetrics:
    """Step metrics of every tracked channel and reference step of a run (:func:`helirobust.heli.closed_loop_metrics.
    result_metrics`, on the paper's output ``y + d``): ``{channel: [one dict per step]}`` with the eight metrics
    of :data:`helirobust.robust.step_metrics.METRIC_KEYS`, the step's window and levels, ``step_size``, ``complete``
    and the reasons of undefined metrics."""
    out: dict[str, list] = {ch: [] for ch in result.tracked}
    for row in result_metrics(result):
        d = row.summary()
        for k in ("scenario", "run", "kind", "channel"):
            d.pop(k)
        out[row.channel].append(d)
    return out


def step_metrics_by_channel(steps: StepResponses) -> dict[str, dict[str, float]]:
    """The unit-step metrics of each tracked channel (paper Table 1; :func:`helirobust.heli.closed_loop_metrics.
    unit_step_metrics`): ``{channel: {metric: value}}``."""
    return {row.channel: row.metric_values() for row in unit_step_metrics(steps)}


# ==========================================================================================================
# Stage 1: model, trim, linearization
# ==========================================================================================================

def stage_model(ctx: RunContext) -> None:
    """Load the airframe, trim it in hover, linearize, measure the coupling the subsystem split neglects."""
    af = load_airframe(ctx.options.airframe)
    af.require_nonlinear("the reproduction (trim, design and nonlinear simulation)")
    tp = trim(af)
    lin = linearize(af, tp)
    ctx.model = ModelOutcome(airframe=af, hover_trim=tp, hover=lin, coupling=coupling(lin.sys))


# ==========================================================================================================
# Stage 2: uncertainty and the open-loop singular values (paper Figs 2-4)
# ==========================================================================================================

def _sigma_numbers(fam: SingularValueFamily) -> SigmaNumbers:
    """The disparity, resonance peaks and family spread of a singular-value family (dB)."""
    w = np.asarray(fam.omega)
    nom = db(fam.nominal)
    ratio = nom[:, 0] - nom[:, -1]
    k = int(np.argmax(ratio))
    if fam.sigma.shape[0]:
        top = db(fam.sigma[:, :, 0])
        spread = top.max(axis=0) - top.min(axis=0)
        j = int(np.argmax(spread))
        spread_db, spread_at = float(spread[j]), float(w[j])
        spread_hi = float(spread[w >= 1.0].max()) if np.any(w >= 1.0) else float("nan")
    else:
        spread_db, spread_at, spread_hi = 0.0, float("nan"), 0.0
    top_peaks = tuple(peaks(w, nom[:, 0], PEAK_PROMINENCE_DB))
    return SigmaNumbers(float(ratio[k]), float(w[k]), top_peaks, spread_db, spread_at, spread_hi)


def stage_uncertainty(ctx: RunContext) -> None:
    """The mass-uncertain model from re-trimmed linearizations, and paper Figs 2-4."""
    model = ctx.model
    sf = sigma_figures(model.airframe, {"mass.m": float(ctx.options.mass_range)})
    numbers = {k: _sigma_numbers(getattr(sf, k)) for k in ("nominal", "family", "lat_long")}
    figs = {}
    with ctx.progress.loop("figures 2-4", 3) as advance:
        figs["fig02"] = ctx.save_figure("fig02_nominal_sigma", figures.nominal_sigma_figure(
            sf.nominal, numbers["nominal"].peaks))
        advance()
        for key, stem in (("family", "fig03_uncertain_sigma"), ("lat_long", "fig04_latlong_sigma")):
            figs["fig03" if key == "family" else "fig04"] = ctx.save_figure(stem, figures.sigma_family_figure(
                getattr(sf, key)))
            advance()
    ctx.uncertainty = UncertaintyOutcome(sigma=sf, numbers=numbers,
                                         lat_long=sf.model.for_subsystem("lat-long"), figures=figs)


# ==========================================================================================================
# Stage 3: the designs, verified (paper Figs 7-9)
# ==========================================================================================================

def _design_config(ctx: RunContext, name: str) -> DesignConfig:
    """The design file of a design (a preset, or the file given in the options), coarser in a quick run."""
    cfg = load_design_config(ctx.options.designs.get(name, name))
    if ctx.options.quick:
        # A coarser bisection (gamma within 0.1 %); the controller is still computed at gamma_rel x gamma_opt
        # and verified independently.
        table = dict((cfg.raw or cfg.to_dict()).get("synthesis") or {})
        table["rtol"] = max(cfg.synthesis.rtol, _QUICK_RTOL)
        cfg = cfg.with_values({"synthesis": table})
    return cfg


def stage_design(ctx: RunContext) -> None:
    """Synthesize and verify every design (:data:`DESIGN_NAMES`), write its folder, draw Figs 7-9."""
    outcomes = {}
    with ctx.progress.loop("synthesis and verification", len(DESIGN_NAMES)) as advance:
        for name in DESIGN_NAMES:
            res = run_design(_design_config(ctx, name))
            folder = write_design(res, ctx.out / "designs" / name)
            ctx.wrote(*sorted(p for p in folder.iterdir() if p.is_file()))
            rep = res.conditions
            figs = {} if name not in PAPER_DESIGNS else {
                "fig07": ctx.save_figure(f"fig07_sensitivity_{name}", figures.sigma_condition_figure(rep, "S")),
                "fig08": ctx.save_figure(f"fig08_control_sensitivity_{name}",
                                         figures.sigma_condition_figure(rep, "KS")),
                "fig09": ctx.save_figure(f"fig09_controller_{name}", figures.controller_figure(rep)),
            }
            outcomes[name] = DesignOutcome(name, res, ctx.rel(folder), figs)
            advance()
    ctx.designs = outcomes
    if "analysis" in ctx.selected:   # overlaps the simulations (a worker process on 2+ cores)
        ctx.analysis_job = _analysis_job(ctx)


# ==========================================================================================================
# Stage 4: linear closed-loop simulations (paper Figs 14, 15, 20, 21 and Table 1)
# ==========================================================================================================

def stage_simulate(ctx: RunContext) -> None:
    """The paper's scenario over the mass family and the unit steps of each paper design (Figs 14, 15, 20,
    21); the unit steps of the designs beyond the paper (Table 1)."""
    quick = ctx.options.quick
    outcomes = {}
    designs = ctx.designs
    with ctx.progress.loop("linear runs, families and unit steps", len(designs)) as advance:
        for name, o in designs.items():
            if name not in PAPER_DESIGNS:   # beyond the paper: its unit steps for Table 1 only
                loop = loop_from_design(o.result, controller="continuous")
                steps = unit_step_responses(loop, duration_s=_STEP_DURATION_S)
                outcomes[name] = SimOutcome(name, loop, None, None, steps, step_metrics_by_channel(steps), None, {},
                                            {})
                advance()
                continue
            loop = loop_from_design(o.result, controller="continuous", uncertainty="mass",
                                    mass_range=float(ctx.options.mass_range))
            scen = load_scenario(SCENARIOS[name][0])
            fam = simulate_family(loop, scen, ctx.rng(f"{name}/{scen.name}/family"),
                                  deltas=_FAMILY_DELTAS_QUICK if quick else _FAMILY_DELTAS,
                                  samples=_FAMILY_SAMPLES_QUICK if quick else _FAMILY_SAMPLES)
            steps = unit_step_responses(loop, duration_s=_STEP_DURATION_S, dt_s=scen.dt_s)
            step_m = step_metrics_by_channel(steps)
            fam_m = {r.label: scenario_metrics(r) for r in fam.results}
            nominal = fam.at(0.0)
            fkey, skey = ("fig14", "fig15") if name == "hover" else ("fig20", "fig21")
            chans = tuple(loop.tracked) + tuple(loop.plant_inputs)
            figs = {
                "family": ctx.save_figure(f"{fkey}_{name}_family", figures.family_figure(
                    fam, chans, scen, airframe=loop.airframe)),
                "step": ctx.save_figure(f"{skey}_{name}_step", figures.step_figure(
                    steps, step_m, PAPER_TABLE1.get(name, {}))),
            }
            outcomes[name] = SimOutcome(name, loop, scen, fam, steps, step_m, fam_m[nominal.label], fam_m, figs)
            advance()
    ctx.simulations = outcomes

# ==========================================================================================================
# Stage 5: the controllers on the nonlinear helicopter (paper Figs 10-13, 16-19, and the validation)
# ==========================================================================================================

def departures(cmp: LinearNonlinearComparison) -> dict[str, ChannelDeparture]:
    """Where a nonlinear flight departs from its linear prediction, per compared channel."""
    out = {}
    t = np.asarray(cmp.comparison.t)
    for ch, d in cmp.comparison.differences.items():
        diff = np.abs(np.asarray(cmp.comparison.nonlinear[ch]) - np.asarray(cmp.comparison.linear[ch]))
        over = np.nonzero(diff > DEPARTURE_FRACTION * d.peak_linear)[0] if d.peak_linear > 0 else np.array([], int)
        out[ch] = ChannelDeparture(ch, d.max_abs, d.relative_max, float(t[over[0]]) if over.size else None)
    return out


def stage_nonlinear(ctx: RunContext) -> None:
    """Each design on the nonlinear helicopter beside its linear prediction: the paper's scenario (Figs 10-13,
    16-19) and the realistic one (the validation figures)."""
    outcomes = {}
    designs = ctx.designs
    flights_total = sum(1 for n in designs for s in SCENARIOS[n] if s is not None)
    with ctx.progress.loop("nonlinear flights and figures", flights_total) as advance:
        for name, o in designs.items():
            loop = loop_from_design(o.result, controller="auto")
            kdt = loop.controller.dt
            discrete = bool(loop.controller.isdtime(strict=True))
            rate = 1.0 / float(kdt) if discrete else 100.0
            kind = f"discrete design at {rate:g} Hz" if discrete else f"continuous K, ZOH at {rate:g} Hz"
            flights = {"paper": None}
            for which, scen_name in zip(("paper", "realistic"), SCENARIOS[name]):
                if scen_name is None:
                    continue
                scen = load_scenario(scen_name)
                cmp = compare_linear_nonlinear(loop, scen, ctx.rng(f"{name}/{scen_name}/nonlinear-noise"),
                                               controller_rate_hz=rate)
                flights[which] = FlightOutcome(scen, cmp, departures(cmp), scenario_metrics(cmp.nonlinear),
                                               scenario_metrics(cmp.linear))
                advance()
            figs = {}
            paper = flights["paper"]
            for key, _, chans, _ in (HISTORY_FIGURES.get(name, ()) if paper is not None else ()):
                figs[key] = ctx.save_figure(key, figures.history_figure(paper.comparison, chans, paper.scenario,
                                                                        airframe=loop.airframe))
            real = flights["realistic"]
            key = f"validation_{name}_small"
            figs[key] = ctx.save_figure(key, figures.history_figure(real.comparison, loop.tracked, real.scenario,
                                                                    inputs=True, airframe=loop.airframe))
            outcomes[name] = NonlinearOutcome(name, kind, rate, paper, real, loop.airframe, figs)
    ctx.flights = outcomes


# ==========================================================================================================
# Stage 6: robustness beyond the paper
# ==========================================================================================================

def stage_analysis(ctx: RunContext) -> None:
    """mu with the mass uncertainty, margins, controller order reduction and the LQI and cascade-PID baselines
    of each paper design (:func:`helirobust.heli.robustness.analyze_design`), written as analysis.json; computed
    by the job the design stage started (:class:`helirobust.study.background.AnalysisJob`)."""
    job, ctx.analysis_job = ctx.analysis_job or _analysis_job(ctx), None
    background = job.background
    outcomes = {}
    with ctx.progress.loop("mu, margins, reduction, baselines" + (" (worker process)" if background else ""),
                           len(job.folders)) as advance:
        results = job.result()
        for name, (summary, seconds) in results.items():
            path = write_json(ctx.out / "analysis" / name / "analysis.json", summary)
            ctx.wrote(path)
            figs = {key: ctx.save_figure(stem, fig) for key, (stem, fig) in
                    figures.analysis_figures(name, summary).items()}
            outcomes[name] = AnalysisOutcome(name, summary, ctx.rel(path), figs, seconds)
            advance()
    ctx.analyses = outcomes
    ctx.analysis_in_background = background


def _analysis_job(ctx: RunContext) -> AnalysisJob:
    """The analysis of the paper designs written by the design stage (started now), with the multi-parameter
    robustness of the designs :func:`multi_parameter_designs` names."""
    folders = {n: str(ctx.out / ctx.designs[n].folder) for n in PAPER_DESIGNS if n in ctx.designs}
    return AnalysisJob(folders, ctx.options.quick, ctx.options.mass_range, ctx.options.seed,
                       multi_parameter_designs(ctx.options, folders))


#: The paper design whose multi-parameter robustness every full run computes, its baselines without their own
#: robust-performance check (about 30 s of CPU, in the worker process beside the simulation, schedule and
#: flight-design stages); ``--multi-parameter`` adds the other design and the baselines' checks.
DEFAULT_MULTI_PARAMETER = ("hover",)


def multi_parameter_designs(options, designs) -> dict[str, bool]:
    """The designs among ``designs`` that get the multi-parameter analysis, each with whether its baselines get
    the robust-performance check too: every one, with the checks, with ``options.multi_parameter``; none in a
    quick run; else :data:`DEFAULT_MULTI_PARAMETER` without the baselines' checks."""
    if options.multi_parameter:
        return {n: True for n in designs}
    return {} if options.quick else {n: False for n in DEFAULT_MULTI_PARAMETER if n in designs}


# ==========================================================================================================
# Stage 7: gain scheduling across forward speed (beyond the paper)
# ==========================================================================================================

def stage_schedule(ctx: RunContext) -> None:
    """The `scheduled` design built (its build time reported), written, and flown on `accelerate` at -20 %,
    nominal and +20 % mass, with its hover and cruise points flown alone beside it."""
    from ..heli.schedule import build_schedule, fly_schedule, single_point, write_schedule
    from ..heli.schedule.flights import frozen_by_mass

    res = build_schedule(load_design_config(SCHEDULE_DESIGN))
    folder = ctx.out / "designs" / SCHEDULE_DESIGN
    write_schedule(res, folder)
    ctx.wrote(*sorted(p for p in folder.rglob("*") if p.is_file()))
    sc = load_scenario(SCHEDULE_SCENARIO)
    sch = res.controller()
    af = load_airframe(ctx.options.airframe)
    seed = int(ctx.rng("schedule/accelerate").integers(2 ** 31))
    deltas = (-1.0, 0.0, 1.0)
    frozen = frozen_by_mass(res.config, af, deltas, ctx.options.mass_range, nominal=res.frozen_points())
    flights = fly_schedule(sch, af, sc, seed=seed, mass_deltas=deltas, mass_range=ctx.options.mass_range,
                           frozen=frozen)
    for i in sorted({0, len(sch.points) - 1}):
        flights += fly_schedule(single_point(sch, i), af, sc, seed=seed, frozen=frozen,
                                label=f"{res.points[i].speed:g} m/s point alone")
    figs = {"schedule_points": ctx.save_figure("schedule_points", figures.schedule_points_figure(res)),
            "schedule_flights": ctx.save_figure("schedule_flights", figures.schedule_flights_figure(flights, sc))}
    ctx.schedule = ScheduleOutcome(res, ctx.rel(folder), sc.name, flights, figs)
