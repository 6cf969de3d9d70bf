"""summary.json: the numbers of a run, its stages and its claims (schema: docs/summary-schema.md,
:data:`SUMMARY_SCHEMA_VERSION`)."""

from __future__ import annotations

import platform
from typing import TYPE_CHECKING, Any

from ..fileio import to_jsonable, write_json
from ._format import finite
from .claims import VERDICTS, steps_tracked
from .context import DesignOutcome, FlightOutcome, RunContext, StepMetrics
from .paper import COUNTERPART, DEPARTURES, PAPER_DESIGNS, PAPER_TABLE1
from .runner import StageError, created_timestamp, package_versions

if TYPE_CHECKING:
    from ..robust.conditions import ConditionCheck

__all__ = ["SUMMARY_SCHEMA_VERSION", "write_summary"]

#: Version of the summary.json layout (docs/summary-schema.md); bumped on any incompatible change.
SUMMARY_SCHEMA_VERSION = 2
#: summary.json's key of each condition check, by its role (the paper's equation numbers of S and KS).
_CONDITION_KEYS: dict[str, str] = {"S": "eq29_S", "KS": "eq32_KS", "T": "T"}


def _summary_model(ctx: RunContext) -> dict:
    """summary.json: the ``model`` block."""
    m = ctx.model
    tp = m.hover_trim
    return {"airframe": m.airframe.name,
            "hover_trim": {"thrust_N": tp.thrust_N, "residual": tp.residual, "states": dict(tp.states),
                           "inputs": dict(tp.inputs), "induced_velocity_m_s": tp.induced_velocity},
            "hover_eigenvalues": [[float(z.real), float(z.imag)] for z in m.hover.eigenvalues()],
            "hover_unstable_modes": int(sum(1 for z in m.hover.eigenvalues() if z.real > 0)),
            "coupling": {"A_offdiag_ratio": m.coupling.A_offdiag_ratio, "B_offdiag_ratio": m.coupling.B_offdiag_ratio,
                         "max_eig_shift": m.coupling.max_eig_shift}}


def _summary_uncertainty(ctx: RunContext) -> dict:
    """summary.json: the ``uncertainty`` block."""
    u = ctx.uncertainty
    out = {"mass_range": float(ctx.options.mass_range)}
    for key, model in (("full", u.sigma.model), ("lat_long", u.lat_long)):
        f = model.fit("mass")
        out[key] = {"rank": int(f.rank), "max_rel_matrix_error": f.max_rel_matrix_error,
                    "max_eig_error": f.max_eig_error}
    for key in ("nominal", "family", "lat_long"):
        n = u.numbers[key]
        out[f"sigma_{key}"] = {"max_ratio_db": n.ratio_db, "max_ratio_at_rad_s": n.ratio_at_rad_s,
                               "peaks_rad_s": [p[0] for p in n.peaks], "spread_db": n.spread_db,
                               "spread_at_rad_s": n.spread_at_rad_s, "spread_above_1_rad_s_db": n.spread_above_1_db}
    return out


def _condition_summary(c: ConditionCheck) -> dict:
    """summary.json: one condition check (as stated and scaled by gamma)."""
    return {"holds": bool(c.satisfied), "margin_db": c.worst_margin_db, "frequency_rad_s": c.frequency_rad_s,
            "holds_scaled": bool(c.satisfied_scaled), "margin_scaled_db": c.worst_margin_scaled_db}


def _summary_design(o: DesignOutcome) -> dict:
    """summary.json: the design keys of a design's block."""
    res, rep = o.result, o.result.conditions
    conds = {}
    for c in rep.checks:
        conds[_CONDITION_KEYS[c.role]] = _condition_summary(c)
    out = {
        "paper_design": o.name in PAPER_DESIGNS,
        "gamma_opt": res.gamma_opt, "gamma": res.gamma, "conditions": conds,
        "controller": {"order": int(res.controller_order), "stable": bool(res.controller_stable),
                       "max_pole_magnitude_rad_s": rep.controller.max_pole_magnitude},
        "closed_loop_stable": bool(res.closed_loop_stable),
        "achieved_norm": res.synthesis.checks.achieved_norm,
        "crossover_rad_s": res.crossover_rad_s, "bandwidth_rad_s": res.bandwidth_rad_s,
        "phase_margin_deg": {x.channel: x.phase_margin_deg for x in res.crossovers},
        "tracked": list(res.config.tracking.tracked),
        "operating_point": None if res.linearization is None else res.linearization.operating_point,
        "design_folder": o.folder,
        "discrete": None if res.discrete is None else {
            "sample_time_s": res.discrete.sample_time_s, "gamma_opt": res.discrete.synthesis.gamma_opt,
            "gamma": res.discrete.synthesis.gamma,
            "closed_loop_stable": bool(res.discrete.synthesis.checks.closed_loop_stable
                                       and res.discrete.conditions.closed_loop_stable)},
        "synthesis_time_s": res.synthesis_time_s,
    }
    return out


def _summary(ctx: RunContext, failure: StageError | None, total_s: float) -> dict:
    """summary.json's content (docs/summary-schema.md)."""
    timing = {r.name: r.seconds for r in ctx.records if r.status != "skipped"}
    timing["total"] = total_s
    out: dict[str, Any] = {
        "schema_version": SUMMARY_SCHEMA_VERSION,
        "status": "failed" if failure is not None else "completed",
        "failure": None if failure is None else {"stage": failure.stage, "error": str(failure),
                                                 "cause_type": type(failure.cause).__name__},
        "run": {"seed": ctx.options.seed, "quick": bool(ctx.options.quick), "command": ctx.options.command,
                "created": created_timestamp(), "platform": platform.platform(), "figure_formats": list(ctx.formats),
                # the robustness analysis always ships; the key stays from schema version 1
                "analysis_available": True,
                "analysis_in_background": bool(ctx.analysis_in_background)},
        "stages": [{"name": r.name, "status": r.status, "seconds": r.seconds, "error": r.error or None,
                    "outputs": list(r.outputs)} for r in ctx.records],
        "timing_s": timing,
        "package_versions": package_versions(),
    }
    if ctx.model is not None:
        out["model"] = _summary_model(ctx)
    if ctx.uncertainty is not None:
        out["uncertainty"] = _summary_uncertainty(ctx)
    for name, o in (ctx.designs or {}).items():
        out[name] = _summary_design(o)
    if ctx.simulations is not None:
        _summary_simulation(ctx, out)
    if ctx.flights is not None:
        _summary_nonlinear(ctx, out)
    if ctx.analyses is not None:
        out["analysis"] = _summary_analysis(ctx)
    if ctx.schedule is not None:
        o = ctx.schedule
        out["schedule"] = {"folder": o.folder, "scenario": o.scenario, **o.result.schedule_summary(),
                           "flights": [f.summary() for f in o.flights]}
    if ctx.flight_designs is not None:
        out["flight_designs"] = ctx.flight_designs.summary()
    if ctx.musyn is not None:
        out["musyn"] = ctx.musyn.summary()
    out["figures"] = sorted(ctx.figure_files())
    out["claims"] = ctx.claims
    out["claim_counts"] = {which: {v: sum(1 for c in ctx.claims if c[f"verdict_{which}"]["status"] == v)
                                   for v in VERDICTS} for which in ("linear", "nonlinear")}
    out["departures"] = [d.topic for d in DEPARTURES]
    return out


def write_summary(ctx: RunContext, failure: StageError | None, total_s: float) -> dict:
    """Write summary.json atomically; returns what it holds (NaN as None)."""
    summary = to_jsonable(_summary(ctx, failure, total_s))   # what is returned is what the file holds
    path = write_json(ctx.out / "summary.json", summary)
    ctx.wrote(path)
    return summary


def _metrics_json(metrics: StepMetrics) -> dict:
    """Step metrics as JSON-ready lists of dicts."""
    return {ch: [dict(m) for m in steps] for ch, steps in metrics.items()}


def _summary_simulation(ctx: RunContext, out: dict) -> None:
    """summary.json: the simulate stage's keys of each design's block."""
    for name, sim in ctx.simulations.items():
        d = out.setdefault(name, {})
        paper = PAPER_TABLE1[COUNTERPART.get(name, name)]
        d["step_metrics"] = {ch: {k: finite(m[k]) for k in ("rise_time_s", "overshoot_pct", "peak_time_s",
                                                            "settling_time_s")}
                             for ch, m in sim.step_metrics.items()}
        d["paper_step_metrics"] = {ch: {"rise_time_s": pm.rise_time_s, "overshoot_pct": pm.overshoot_pct,
                                        "peak_time_s": pm.peak_time_s} for ch, pm in paper.items()}
        if sim.family is None:        # a design beyond the paper: unit steps only
            continue
        nominal = sim.family.at(0.0)
        d["linear"] = {"scenario": sim.scenario.name, "exit_status": nominal.status.value,
                       "metrics": _metrics_json(sim.scenario_metrics),
                       "saturated_fraction": dict(nominal.saturated_fraction)}
        d["family"] = {"scenario": sim.scenario.name, "grid": list(sim.family.grid),
                       "samples": sim.family.n_samples,
                       "members": [{"label": r.label, "deltas": r.deltas, "exit_status": r.status.value,
                                    "tracked": steps_tracked(sim.family_metrics[r.label], r)[0]}
                                   for r in sim.family.results]}


def _flight_json(f: FlightOutcome) -> dict:
    """summary.json: one nonlinear flight."""
    nl = f.comparison.nonlinear
    return {"scenario": f.scenario.name, "exit_status": nl.status.value, "reason": nl.reason,
            "exit_time_s": float(nl.t[-1]), "completed": bool(nl.completed),
            "saturated_fraction": dict(nl.saturated_fraction),
            "max_advance_ratio": f.comparison.raw.summary().get("max_advance_ratio"),
            "metrics": _metrics_json(f.metrics),
            "difference_from_linear": {ch: {"max_abs": d.max_abs, "relative_max": d.relative_max,
                                            "first_departure_s": d.first_time_s}
                                       for ch, d in f.departures.items()}}


def _summary_nonlinear(ctx: RunContext, out: dict) -> None:
    """summary.json: the ``nonlinear`` key of each design's block."""
    for name, o in ctx.flights.items():
        flights = [_flight_json(f) for f in (o.paper, o.realistic) if f is not None]
        first = flights[0]        # the paper's scenario, or the realistic one for a design beyond the paper
        out.setdefault(name, {})["nonlinear"] = {
            "controller": o.controller, "controller_rate_hz": o.rate_hz, "scenario": first["scenario"],
            "exit_status": first["exit_status"], "metrics": first["metrics"],
            "scenarios": {f["scenario"]: f for f in flights}}


def _summary_analysis(ctx: RunContext) -> dict:
    """summary.json: the ``analysis`` block (the headline numbers of each design's analysis.json)."""
    out = {}
    for name, o in ctx.analyses.items():
        s = o.summary
        out[name] = {
            "file": o.file,
            "seconds": o.seconds,
            "mu": {k: s["mu"].get(k) for k in ("peak_upper", "peak_lower", "peak_frequency_rad_s", "worst_delta")},
            "robust_stability_margin_pct": s["robust_stability_margin_pct"],
            "exact_scan_margin_pct": s["exact_scan_margin_pct"],
            "mu_guarantee": {k: s["mu_guarantee"][k] for k in ("fitted_low", "fitted_high", "mu_peak_upper",
                                                               "holds_over_fitted_range")},
            "physical_intervals": {p: {k: v[k] for k in ("low", "high", "unit", "nominal", "bounded_by")}
                                   for p, v in s["physical_intervals"].items()},
            "sampling_unstable": s["sampling"]["n_unstable"],
            "robust_performance": None if s["robust_performance"] is None else {
                k: s["robust_performance"][k] for k in ("peak_upper", "performance_level", "holds")},
            "margins": s["margins"]["worst"],
            "reduction_lowest_order": s["reduction_summary"]["lowest_order"],
            "baselines": [{"name": c["name"], "kind": c["kind"], "order": c["order"],
                           "mass_margin_pct": c["mass_margin"]["exact_pct"],
                           "multiloop_disk_margin_input": c["margins"]["input"]["multiloop_alpha"],
                           "multiloop_disk_margin_output": c["margins"]["output"]["multiloop_alpha"],
                           "step": {ch: {k: v.get(k) for k in ("rise_time_s", "overshoot_pct", "settling_time_s")}
                                    for ch, v in c["nominal"]["channels"].items()}}
                          for c in s["baselines"]["comparison"]],
        }
    return out
