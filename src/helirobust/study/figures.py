"""Glue from the study's results to the figure primitives of :mod:`helirobust.plotting`: which signals, units,
events, bounds and markers each of the paper's figures shows. The figures are returned, not saved (the stages
save them). The report's figures carry no title (``title=""``, the default): the report's caption says what a
figure shows, so that the image can go into a paper as it is."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from .. import plotting as pl
from ..heli.linearize import SMALL_ANGLE_RAD
from ..heli.signals import DESCRIPTIONS, UNITS
from ..heli.trim import MU_VALIDITY
from ..robust.step_metrics import NO_OVERSHOOT_PCT
from ._format import finite, fmt

if TYPE_CHECKING:
    from ..heli.airframe import Airframe
    from ..heli.scenarios import Scenario
    from ..heli.schedule import EnvelopeFlight, ScheduleResult
    from ..heli.closed_loop_results import ClosedLoopResult, FamilyResult, StepResponses
    from ..heli.flight.design_flight import LinearNonlinearComparison
    from ..heli.parameter_uncertainty import SingularValueFamily
    from ..robust.conditions import ConditionReport
    from .paper import PaperStepMetrics

__all__ = ["validity_spans", "stop_span", "run_spans", "nominal_sigma_figure", "sigma_family_figure",
           "sigma_condition_figure", "controller_figure", "family_figure", "step_figure", "history_figure",
           "runs_figure", "analysis_figures", "schedule_points_figure", "schedule_flights_figure"]


def _channel(name: str, absolute: bool = False, airframe: Airframe | None = None,
             trim_inputs: Mapping[str, float] | None = None) -> pl.Channel:
    """A plotting channel for a signal, with its unit and description from :mod:`helirobust.heli.signals`; a
    control input of an airframe gets its actuator limits (as deviations from its trim value unless
    ``absolute``)."""
    desc = DESCRIPTIONS.get(name, name)
    limits = None
    if airframe is not None and name in airframe.input_limits():
        lo, hi = airframe.input_limits()[name]
        base = 0.0 if absolute else float((trim_inputs or {}).get(name, 0.0))
        limits = (lo - base, hi - base)
    suffix = "" if absolute or name.startswith("delta") else " (deviation from trim)"
    return pl.Channel(name, UNITS.get(name, ""), description=desc + suffix, limits=limits)


def _mask_spans(t: np.ndarray, outside: np.ndarray, label: str) -> list[pl.TimeSpan]:
    """The runs of ``True`` in ``outside`` (one per sample of ``t``) as shaded spans."""
    spans, k = [], 0
    while k < t.size:
        if not outside[k]:
            k += 1
            continue
        j = k
        while j + 1 < t.size and outside[j + 1]:
            j += 1
        spans.append(pl.TimeSpan(float(t[k]), float(t[j] if j > k else t[min(k + 1, t.size - 1)]), label))
        k = j + 1
    return [sp for sp in spans if sp.end > sp.start]


def validity_spans(result: ClosedLoopResult, airframe: Airframe | None, label: str) -> tuple[pl.TimeSpan, ...]:
    """The stretches of a run outside the helicopter model's validity, as the claims judge it: an advance ratio
    beyond :data:`helirobust.heli.trim.MU_VALIDITY` (the rotor model [G15]) from the run's absolute velocity
    (trim plus deviation), and, for a linear run, an attitude deviation beyond the linearization's small-angle
    range :data:`helirobust.heli.linearize.SMALL_ANGLE_RAD` (the 6-DOF model has no such limit)."""
    t = np.asarray(result.t)
    out = np.zeros(t.size, dtype=bool)
    if getattr(result, "kind", "linear") != "nonlinear":
        for ang in ("phi", "theta"):
            if ang in result.outputs:
                out |= np.abs(np.asarray(result.outputs[ang])) > SMALL_ANGLE_RAD
    if airframe is not None and airframe.kind == "nonlinear":
        vel = [np.asarray(result.outputs[c]) + result.trim_states.get(c, 0.0) for c in ("u", "v", "w")
               if c in result.outputs]
        if vel:
            tip = airframe.main_rotor.Omega * airframe.main_rotor.R
            out |= np.sqrt(sum(v * v for v in vel)) / tip > MU_VALIDITY
    return tuple(_mask_spans(t, out, label))


def stop_span(label: str, t_stop: float, status: str, end_s: float) -> tuple[pl.TimeSpan, ...]:
    """A flight that stopped at ``t_stop`` (s) with exit ``status`` before the figure's end ``end_s`` (s): the
    stretch it did not fly, hatched (none when it flew to the end)."""
    if not (math.isfinite(t_stop) and end_s > t_stop):
        return ()
    why = status.replace("_", " ").replace("left validity", "left the model's validity")
    return (pl.TimeSpan(float(t_stop), float(end_s), f"{label}: stopped at {t_stop:.2f} s ({why})", "stopped"),)


def run_spans(label: str, result: ClosedLoopResult, airframe: Airframe | None, end_s: float
              ) -> tuple[pl.TimeSpan, ...]:
    """Where a run is outside the model's validity (:func:`validity_spans`) and, for a run that stopped early,
    the stretch after its stop up to ``end_s`` (:func:`stop_span`)."""
    spans = validity_spans(result, airframe, f"{label} run outside the model's validity")
    if result.status.value != "completed":
        spans += stop_span(label, float(result.t[-1]), result.status.value, end_s)
    return spans


def _events(scenario: Scenario) -> tuple[pl.TimeEvent, ...]:
    """The reference steps (after t = 0) and disturbance onsets of a scenario, as plotting events."""
    ev = [pl.TimeEvent(t, "reference step", "step") for t in scenario.step_times() if t > 0]
    ev += [pl.TimeEvent(d.time_s, f"{d.entry} disturbance", "disturbance") for d in scenario.disturbances]
    return tuple(ev)


def _signal(result: ClosedLoopResult, name: str, absolute: bool) -> np.ndarray:
    """A history of a ClosedLoopResult: an applied input, or a plant output including its output disturbance
    (the paper's output disturbance adds to the output, y = G u + d, and the controller rejects it); absolute or
    as a deviation from the trim."""
    if name not in result.outputs:
        return result.absolute(name) if absolute and name in result.trim_inputs else result.applied_inputs[name]
    y = result.absolute(name) if absolute and name in result.trim_states else np.asarray(result.outputs[name])
    if name in result.output_disturbances:
        y = y + np.asarray(result.output_disturbances[name])
    return y


def _reference_trace(result: ClosedLoopResult, channels: Sequence[str], absolute: bool) -> pl.Trace | None:
    """The references of a run on the plotted channels that have one (absolute: plus the trim value)."""
    vals = {}
    for ch in channels:
        if ch in result.references:
            vals[ch] = result.references[ch] + (result.trim_states.get(ch, 0.0) if absolute else 0.0)
    return pl.Trace("reference", result.t, vals) if vals else None


def nominal_sigma_figure(fam: SingularValueFamily, peaks: Sequence[tuple[float, float, float]],
                         title: str = "") -> pl.Figure:
    """Fig. 2: the singular values of the nominal model, with its two most prominent resonance peaks
    (``(rad/s, dB, prominence dB)``) marked."""
    markers = [pl.FrequencyMarker(p[0], "resonance peak", 10 ** (p[1] / 20)) for p in peaks[:2]]
    return pl.plot_singular_values([pl.SigmaCurve(fam.omega, fam.nominal, r"$\sigma_i(G)$, nominal", "nominal")],
                                   markers=markers, title=title)


def sigma_family_figure(fam: SingularValueFamily, title: str = "") -> pl.Figure:
    """Figs 3 and 4: the singular values of the mass-uncertain models, coloured by delta, nominal in black."""
    return pl.plot_sigma_family(fam.omega, fam.sigma, parameter=fam.delta_values, nominal=fam.nominal,
                                parameter_label=r"mass $\delta$", family_label="mass-uncertain models", title=title)


def sigma_condition_figure(rep: ConditionReport, which: str, title: str = "") -> pl.Figure:
    """Fig. 7 (``which="S"``) or Fig. 8 (``"KS"``): sigma_max against 1/|W| and gamma/|W|."""
    w = rep.omega
    if which == "S":
        sig, inv, check = rep.sigma_S, rep.sigma_W1inv, rep.check("S")
        lab, wlab = r"$\bar\sigma(S)$", "W_1"
    else:
        sig, inv, check = rep.sigma_KS, rep.sigma_W2inv, rep.check("KS")
        lab, wlab = r"$\bar\sigma(KS)$", "W_2"
    gamma = float(rep.gamma or 1.0)
    curves = [pl.SigmaCurve(w, sig, lab)]
    if inv is not None:
        curves += [pl.SigmaCurve(w, inv, rf"$\bar\sigma({wlab}^{{-1}})$ (as stated)", "bound"),
                   pl.SigmaCurve(w, gamma * inv, rf"$\gamma\,\bar\sigma({wlab}^{{-1}})$, $\gamma$ = {gamma:.3g}",
                                 "scaled_bound")]
    level = float(np.interp(np.log(check.frequency_rad_s), np.log(w), sig)) \
        if math.isfinite(check.frequency_rad_s) else None
    markers = [pl.FrequencyMarker(check.frequency_rad_s, "tightest margin", level)] \
        if math.isfinite(check.frequency_rad_s) else []
    return pl.plot_singular_values(curves, markers=markers, title=title)


def controller_figure(rep: ConditionReport, title: str = "") -> pl.Figure:
    """Fig. 9: the controller's singular values, with the loop crossover marked."""
    markers = [pl.FrequencyMarker(rep.loop_crossover_rad_s, "loop crossover")] \
        if math.isfinite(rep.loop_crossover_rad_s) else []
    return pl.plot_singular_values([pl.SigmaCurve(rep.omega, rep.controller.sigma, r"$\sigma_i(K)$")],
                                   markers=markers, title=title)


def family_figure(family: FamilyResult, channels: Sequence[str], scenario: Scenario, title: str = "",
                  airframe: Airframe | None = None) -> pl.Figure:
    """Fig. 14 or 20: the scenario's tracked outputs and control inputs for every family member, with the
    actuator limits on the inputs (with ``airframe``)."""
    absolute = bool(scenario.references_absolute)
    members = family.results
    nominal = next((i for i, d in enumerate(family.grid) if d == 0.0), None)
    traces = [pl.Trace("nominal (δ = 0)" if i == nominal else r.label, r.t,
                    {n: _signal(r, n, absolute) for n in channels}) for i, r in enumerate(members)]
    param = np.array([float(np.mean(list(r.deltas.values()))) if r.deltas else 0.0 for r in members])
    return pl.plot_time_family([_channel(n, absolute, airframe, members[0].trim_inputs) for n in channels], traces,
                               parameter=param,
                               parameter_label=r"mass $\delta$", nominal_index=nominal,
                               reference=_reference_trace(members[0], channels, absolute), events=_events(scenario),
                               title=title, ncols=2 if len(channels) > 2 else 1)


def step_figure(steps: StepResponses, metrics: Mapping[str, Mapping[str, float]],
                paper: Mapping[str, PaperStepMetrics], title: str = "") -> pl.Figure:
    """Fig. 15 or 21: each tracked channel's unit step with its metrics and the paper's Table 1 values."""
    panels = []
    for ch in steps.channels:
        r = steps.results[ch]
        m = metrics[ch]
        pm = paper.get(ch)
        note = (f"paper: $t_r$ = {pm.rise_time_s:g} s, $M_p$ = {pm.overshoot_pct:g} %, $t_p$ = {pm.peak_time_s:g} s"
                if pm is not None else "")
        # no peak marker on a response without overshoot: its maximum lies on the flat top and means nothing
        flat = not (finite(m["overshoot_pct"]) or 0.0) > NO_OVERSHOOT_PCT
        panels.append(pl.StepPanel(_channel(ch), r.t, r.outputs[ch], final_value=1.0, step_time=steps.step_time_s,
                                   rise_time_s=finite(m["rise_time_s"]), overshoot_pct=finite(m["overshoot_pct"]),
                                   peak_time_s=None if flat else finite(m["peak_time_s"]),
                                   settling_time_s=finite(m["settling_time_s"]), note=note))
    return pl.plot_step_responses(panels, title=title)


def history_figure(cmp: LinearNonlinearComparison, channels: Sequence[str], scenario: Scenario, title: str = "",
                   inputs: bool = False, airframe: Airframe | None = None) -> pl.Figure:
    """A time-history figure: the linear prediction and the nonlinear flight overlaid (:func:`runs_figure`)."""
    return runs_figure((("linear", cmp.linear), ("nonlinear", cmp.nonlinear)), channels, scenario, title=title,
                       inputs=inputs, airframe=airframe)


def runs_figure(runs: Sequence[tuple[str, ClosedLoopResult]], channels: Sequence[str], scenario: Scenario, *,
                title: str = "", inputs: bool = False, airframe: Airframe | None = None) -> pl.Figure:
    """Runs of one scenario overlaid (``(label, result)``, the first one's references drawn): the tracked
    outputs (and with ``inputs`` the applied inputs), the actuator limits on the inputs (with ``airframe``), the
    stretches where the first run or a nonlinear run is outside the model's validity shaded, and the stretch
    after a run that stopped early hatched (:func:`run_spans`)."""
    absolute = bool(scenario.references_absolute)
    first = runs[0][1]
    names = tuple(channels) + (tuple(first.applied_inputs.names) if inputs else ())
    traces = [pl.Trace(label, r.t, {n: _signal(r, n, absolute) for n in names}) for label, r in runs]
    end = max([float(scenario.duration_s)] + [float(r.t[-1]) for _, r in runs])
    spans = tuple(sp for k, (label, r) in enumerate(runs) if k == 0 or r.kind == "nonlinear"
                  for sp in run_spans(label, r, airframe, end))
    return pl.plot_time_histories([_channel(n, absolute, airframe, first.trim_inputs) for n in names], traces,
                                  reference=_reference_trace(first, names, absolute), events=_events(scenario),
                                  title=title, ncols=2 if len(names) > 2 else 1, spans=spans)


def _array(values: Sequence[float | None]) -> np.ndarray:
    """A list from JSON (None for a missing value) as floats, NaN where missing."""
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def analysis_figures(name: str, s: Mapping) -> dict[str, tuple[str, pl.Figure]]:
    """The mu sweep, the reduction table and the multiloop disk margins (with the gain and phase margins they
    guarantee) of H-infinity against the baselines, from an analysis.json content ``s``: ``{key: (file stem,
    figure)}`` for ``"mu"`` and ``"reduction"`` (when there is something to draw) and ``"comparison"``."""
    fd, figs = s["figures"], {}
    mu = fd["mu"]
    if mu["frequency_rad_s"]:
        g = s.get("mu_guarantee")
        note = (f"stable over the fitted ±{fmt(g['fitted_pct'])} % of mass" if g and g["holds_over_fitted_range"]
                else f"robust stability margin {fmt(s['robust_stability_margin_pct'])} % of mass")
        figs["mu"] = (f"analysis_{name}_mu", pl.plot_mu(
            _array(mu["frequency_rad_s"]), _array(mu["upper"]), _array(mu["lower"]), note=note,
            dc_upper=mu.get("dc_upper"), dc_lower=mu.get("dc_lower")))
    red = fd["reduction"]
    methods = [m for m in ("balanced", "coprime") if m in red]
    if methods and len(red[methods[0]]["orders"]) > 1:
        orders = red[methods[0]]["orders"]
        series = {f"H∞ norm ({m})": _array(red[m]["hinf_norm"]) for m in methods if red[m]["orders"] == orders}
        figs["reduction"] = (f"analysis_{name}_reduction", pl.plot_reduction(
            np.array(orders), series, ylabel="closed-loop H∞ norm", full_order=red["full_order"],
            limit=red["norm_limit"], limit_label="spec: full order + 5 %", chosen_order=red["lowest_order"]))
    cmp_ = fd["comparison"]
    figs["comparison"] = (f"analysis_{name}_disk_margins", pl.plot_disk_margins(
        ["plant input", "plant output"],
        {n: _array([cmp_["disk_margin_input"][i], cmp_["disk_margin_output"][i]])
         for i, n in enumerate(cmp_["controllers"])}, skew=float(s["margins"].get("skew", 0.0))))
    return figs




def schedule_points_figure(res: ScheduleResult):
    """A schedule against speed: gamma of each point, its own disk margin and the smallest on its neighbours'
    and the midpoints' models, and the slowest and fastest controller pole magnitudes."""
    sch = res.schedule_summary()
    pts = sch["points"]
    v = np.array([p["speed"] for p in pts])
    own = np.array([p["margins"]["disk_gain_db"] for p in pts])
    cross = np.array([min(r["disk_margin_db"] for r in sch["overlap"] if r["point"] == i) for i in range(len(pts))])
    mags = [np.hypot(*np.array(p["controller_poles"]).T) for p in pts]
    return pl.plot_against_parameter(v, (
        (r"$\gamma$", "", {"continuous": np.array([p["gamma"] for p in pts]),
                            "discrete": np.array([np.nan if p["gamma_discrete"] is None else p["gamma_discrete"]
                                                  for p in pts])}),
        ("disk gain margin", "dB", {"own model": own, "worst neighbour or midpoint": cross}),
        ("controller pole |s|", "rad/s", {"slowest": np.array([m.min() for m in mags]),
                                          "fastest": np.array([m.max() for m in mags])}),
    ), xlabel="design speed", xunit="m/s", title="Point designs of the schedule against speed")


def schedule_flights_figure(flights: Sequence[EnvelopeFlight], scenario: Scenario):
    """The envelope flights: u against its reference, v, and pitch attitude, one trace per controller and mass,
    and beside each completed nominal-mass flight its frozen-point linear prediction (the report's table has
    the prediction of every flight); where a flight's advance ratio passes the rotor model's
    :data:`~helirobust.heli.trim.MU_VALIDITY` shaded, and after a flight that stopped early hatched."""
    traces, spans = [], []
    end = max([float(scenario.duration_s)] + [float(f.result.t[-1]) for f in flights])
    for f in flights:
        r = f.result
        tag = f.label if f.mass_delta == 0 else f"{f.label}, {f.mass_kg:.2f} kg"
        mu = np.asarray(r.advance_ratio, dtype=float)
        spans += _mask_spans(np.asarray(r.t), np.nan_to_num(mu) > MU_VALIDITY,
                             f"a flight's advance ratio beyond the model's {MU_VALIDITY:g}")
        if r.status.value != "completed":   # on a second line: the figure legend keeps its width at any size
            tag += f"\n({r.status.value} at {r.t[-1]:.1f} s)"
            if end > r.t[-1]:
                spans.append(pl.TimeSpan(float(r.t[-1]), end, "not flown: after a flight stopped", "stopped"))
        traces.append(pl.Trace(tag, r.t, {"u": r.deviation("u"), "v": r.deviation("v"),
                                          "theta": np.asarray(r.states["theta"])}))
        if f.prediction is not None and f.mass_delta == 0 and r.status.value == "completed":
            p = f.prediction
            traces.append(pl.Trace(f"{f.label} (linear)", p["t"],
                                   {"u": p["u"], "v": p["v"], "theta": p["theta_abs"]}))
    ref = flights[0].result
    reference = pl.Trace("reference", ref.t, {ch: ref.references[ch] for ch in ref.references.names})
    return pl.plot_time_histories([_channel("u", True), _channel("v", True), _channel("theta", True)], traces,
                                  reference=reference, events=_events(scenario), spans=tuple(spans),
                                  title=f"Scenario '{scenario.name}' on the nonlinear helicopter")
