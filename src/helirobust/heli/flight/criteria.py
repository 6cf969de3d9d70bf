"""The flight criteria of a design, measured on its exported controller: what a flight design must meet.

Each criterion is measured on the nonlinear helicopter (:func:`helirobust.heli.flight.simulate_nonlinear`) at
the nominal mass and at each requested mass fraction, re-trimmed (:func:`~.design_flight.loop_at_mass`), or on
the design's linear model where it is a property of the loop:

* **No cancelled modes**: the exported design's closed-loop pole table (``design.json``,
  :mod:`helirobust.robust.pole_table`): no plant pole with damping below 0.5 kept in the closed loop.
* **Input disturbances**: a step of ``disturbance_rad`` (0.01 rad) on each cyclic, no references, no noise
  (the response to the disturbance alone); per attitude angle the peak deviation and the time to return within
  10 % of it (:func:`helirobust.robust.recovery.recovery_metrics`). Limits: 0.05 rad and 5 s.
* **Tracking**: a scenario (with its sensor noise, seeded) flown to the end; for every reference step the
  error at its end (mean of the true state over the last 0.5 s) relative to the step size. Limit 10 %.
* **Margins** at the plant input, loop at a time (classical gain and phase margins, :mod:`helirobust.robust.
  margins`), and the multiloop disk margins at input and output (Seiler, Packard & Gahinet 2020). Limits
  6 dB, 45 deg, alpha 0.4.
* **Delay**: the linear loop stays stable with ``delay_s`` (20 ms) on every measurement (5th-order Pade), and
  the tracking scenario flown on the nonlinear helicopter with that delay on every measurement (the loop's
  sensor delay, :func:`helirobust.heli.flight.simulate_nonlinear` ``sensor_delay_s``) completes at every mass
  with every reference step within 10 %.
* **Table 1** (designs that track an attitude angle): a ``attitude_step_rad`` (0.05 rad) step on each tracked
  attitude angle, alone, without noise: rise time (10-90 %) and overshoot of the true angle
  (:func:`helirobust.robust.step_metrics.step_metrics`, over the 10 s after the step), at least as good as the
  paper's hover design in its Table 1 (1.75 s and 14 %).
* **No drift** (designs that track an attitude angle): each tracked attitude angle commanded to
  ``attitude_step_rad`` for ``DRIFT_PULSE_S`` (3 s), then the stick centred and ``DRIFT_SETTLE_S`` (20 s) flown,
  without noise: the horizontal speed at the end (mean over the last 0.5 s) relative to its peak, and the
  distance drifted over the last 10 s. Limit: the speed back within 20 % of its peak. An attitude command alone
  accelerates the helicopter and, with the stick centred, leaves the speed to the airframe's drag; a design that
  holds the velocity (an outer velocity loop, or one design that feeds the velocity back) brings it back.
* **Velocity hold** (a design with ``[velocity_hold]``, :mod:`helirobust.heli.flight.velocity_hold`): every
  nonlinear flight flies it (the design's :class:`~helirobust.heli.loop_model.LoopModel` carries it), and the
  margin and delay criteria are met with the hold engaged too: the loop with the outer velocity loop closed
  (:func:`held_loop`), on the design model and at every mass.

Every flight but the delay criterion's has the sensor delay of :func:`~.design_flight.sensor_delay_source`: the
caller's ``sensor_delay_s``, else the scenario's, else the design file's ``[sensors] delay_s``, else none.

The loop properties (kept poles, margins, delay) are measured twice: on the exported design model (the
nominal mass, the design's own loop) and, per mass, on the design model re-linearized at that mass
(:func:`model_at_mass`: the same plant options, the airframe's mass replaced, re-trimmed), closed with the same
controller. A criterion is met when it holds on every one of them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import control
import numpy as np

from ...errors import InputError
from ...robust.margins import loop_at_a_time, multiloop_disk_margin
from ...robust.norms import spectral_abscissa
from ...robust.pole_table import pole_table
from ...robust.recovery import recovery_metrics
from ...robust.step_metrics import step_metrics
from ..loop_model import loop_from_design
from ..design import LoadedDesign, build_model
from ..design.config import AirframePlant
from ..scenarios import Disturbance, NoiseSpec, Reference, Scenario
from .design_flight import loop_at_mass, sensor_delay_source, simulate_nonlinear_design
from .velocity_hold import VelocityHold

__all__ = ["FlightCriteria", "LoopCriteria", "MassCriteria", "flight_criteria", "loop_criteria", "model_at_mass",
           "output_feedback", "held_loop", "LIMITS", "DRIFT_PULSE_S", "DRIFT_SETTLE_S"]

#: The limits of the flight criteria.
LIMITS = {"disturbance_peak_rad": 0.05, "recovery_s": 5.0, "step_error": 0.10, "gain_margin_db": 6.0,
          "phase_margin_deg": 45.0, "disk_alpha": 0.4, "kept_damping": 0.5,
          "rise_time_s": 1.75, "overshoot_pct": 14.0,   # these two: the paper's Table 1, hover theta and phi
          "drift_speed_ratio": 0.2}

#: The drift manoeuvre: the attitude command held this long (s), then the stick centred this long (s).
DRIFT_PULSE_S = 3.0
DRIFT_SETTLE_S = 20.0

_CYCLICS = ("delta_c", "delta_a")
_ATTITUDE = ("phi", "theta")


@dataclass(frozen=True)
class LoopCriteria:
    """The loop properties of the controller closed on one linear model of the plant."""

    kept_lightly_damped: tuple  # plant poles (summaries) with zeta < 0.5 found again in the closed loop
    loop_margins: dict          # control -> {"gain_margin_db", "phase_margin_deg"}
    disk_alpha_input: float
    disk_alpha_output: float
    delay_stable: bool
    #: The same with the design's velocity hold engaged (the outer loop closed, :func:`held_loop`): a
    #: LoopCriteria without kept poles and ``held`` None, or None for a design without a hold.
    held: "LoopCriteria | None" = None

    def passed(self) -> dict[str, bool | None]:
        """Criterion -> met, for the loop criteria (``disk_margins`` None when they were not computed); with a
        velocity hold, met with the hold engaged too."""
        L = LIMITS
        lat = all(v["gain_margin_db"] >= L["gain_margin_db"] and v["phase_margin_deg"] >= L["phase_margin_deg"]
                  for v in self.loop_margins.values())
        out = {"no_cancelled_modes": not self.kept_lightly_damped, "loop_at_a_time_margins": lat,
               "disk_margins": (None if math.isnan(self.disk_alpha_input) or math.isnan(self.disk_alpha_output)
                                else min(self.disk_alpha_input, self.disk_alpha_output) >= L["disk_alpha"]),
               "delay": self.delay_stable}
        if self.held is not None:
            h = self.held.passed()
            for k in ("loop_at_a_time_margins", "disk_margins", "delay"):
                out[k] = None if out[k] is None or h[k] is None else bool(out[k] and h[k])
        return out

    def summary(self) -> dict:
        return {"kept_lightly_damped": list(self.kept_lightly_damped), "loop_margins": self.loop_margins,
                "disk_alpha_input": self.disk_alpha_input, "disk_alpha_output": self.disk_alpha_output,
                "delay_stable": self.delay_stable,
                "velocity_hold_engaged": None if self.held is None else self.held.summary()}


@dataclass(frozen=True)
class MassCriteria:
    """The measurements at one mass: nonlinear flights, and the loop re-linearized at that mass."""

    mass_fraction: float
    mass_kg: float
    disturbance: dict          # control -> attitude -> {"peak", "recovery_time_s", "status"}
    tracking_status: str
    tracking_errors: dict      # "channel@t0" -> |error at the end| / |step|
    worst_step_error: float
    loop: LoopCriteria | None = None   # None where the plant cannot be re-linearized (a plant file)
    attitude_steps: dict = dataclasses.field(default_factory=dict)  # angle -> {"rise_time_s", "overshoot_pct"}
    delayed_status: str = "not flown"    # the tracking scenario with the sensor delay on every measurement
    delayed_worst_step_error: float = math.nan
    drift: dict = dataclasses.field(default_factory=dict)   # angle -> {"peak_speed_m_s", "end_speed_m_s", ...}

    def summary(self) -> dict:
        return {"mass_fraction": self.mass_fraction, "mass_kg": self.mass_kg, "disturbance": self.disturbance,
                "tracking_status": self.tracking_status, "tracking_errors": self.tracking_errors,
                "worst_step_error": self.worst_step_error,
                "loop": None if self.loop is None else self.loop.summary(), "attitude_steps": self.attitude_steps,
                "delayed_status": self.delayed_status, "delayed_worst_step_error": self.delayed_worst_step_error,
                "drift": self.drift}


@dataclass(frozen=True)
class FlightCriteria:
    """All criteria of one design (see the module docstring)."""

    design: str
    scenario: str
    kept_lightly_damped: tuple
    masses: tuple[MassCriteria, ...]
    loop_margins: dict         # control -> {"gain_margin_db", "phase_margin_deg"}
    disk_alpha_input: float
    disk_alpha_output: float
    delay_s: float
    delay_stable: bool
    sensor_delay: dict = dataclasses.field(default_factory=dict)   # the flights' sensor delay: seconds, source
    held: LoopCriteria | None = None   # the design model's loop with the velocity hold engaged (None: no hold)

    def passed(self) -> dict[str, bool | None]:
        """Criterion -> met (on the design model and at every mass); None: not measured (the multiloop disk
        margins with ``multiloop=False``)."""
        L = LIMITS
        dist = all(v["peak"] <= L["disturbance_peak_rad"] and v["recovery_time_s"] <= L["recovery_s"]
                   for m in self.masses for c in m.disturbance.values() for v in c.values())
        track = all(m.tracking_status == "completed" and m.worst_step_error <= L["step_error"] for m in self.masses)
        design = LoopCriteria(self.kept_lightly_damped, self.loop_margins, self.disk_alpha_input,
                              self.disk_alpha_output, self.delay_stable, self.held)
        loops = [design.passed()] + [m.loop.passed() for m in self.masses if m.loop is not None]
        out = {"no_cancelled_modes": True, "input_disturbance": dist, "tracking": track}
        for k in ("no_cancelled_modes", "loop_at_a_time_margins", "disk_margins", "delay"):
            vals = [p[k] for p in loops]
            out[k] = None if any(v is None for v in vals) else all(vals)
        out["delay"] = out["delay"] and all(m.delayed_status == "completed"
                                            and m.delayed_worst_step_error <= L["step_error"] for m in self.masses)
        steps = [v for m in self.masses for v in m.attitude_steps.values()]
        if steps:
            out["table1"] = all(v["rise_time_s"] <= L["rise_time_s"] and v["overshoot_pct"] <= L["overshoot_pct"]
                                for v in steps)
        drifts = [v for m in self.masses for v in m.drift.values()]
        if drifts:
            out["no_drift"] = all(v["status"] == "completed" and v["speed_ratio"] <= L["drift_speed_ratio"]
                                  for v in drifts)
        return out

    def summary(self) -> dict:
        return {"design": self.design, "scenario": self.scenario, "limits": dict(LIMITS), "passed": self.passed(),
                "kept_lightly_damped": list(self.kept_lightly_damped),
                "masses": [m.summary() for m in self.masses], "loop_margins": self.loop_margins,
                "disk_alpha_input": self.disk_alpha_input, "disk_alpha_output": self.disk_alpha_output,
                "delay_s": self.delay_s, "delay_stable": self.delay_stable, "sensor_delay": self.sensor_delay,
                "velocity_hold_engaged": None if self.held is None else self.held.summary()}


def output_feedback(design: LoadedDesign, model: control.StateSpace | None = None
                    ) -> tuple[control.StateSpace, control.StateSpace]:
    """The exported model (or ``model``, with the same signal names) restricted to what the controller measures,
    and the controller as ``u = +K_y y`` (the tracking errors ``e = r - y`` at ``r = 0``), with named channels."""
    K = design.controller
    G = design.model if model is None else model
    ins = list(K.input_labels)
    outs = [s[2:] if s.startswith("e_") else s for s in ins]
    sign = np.diag([-1.0 if s.startswith("e_") else 1.0 for s in ins])
    rows = [list(G.output_labels).index(s) for s in outs]
    Gy = control.ss(G.A, G.B, np.asarray(G.C)[rows], np.asarray(G.D)[rows], inputs=list(G.input_labels),
                    outputs=outs)
    Ky = control.ss(K.A, np.asarray(K.B) @ sign, K.C, np.asarray(K.D) @ sign, inputs=outs,
                    outputs=list(K.output_labels))
    return Gy, Ky


def model_at_mass(design: LoadedDesign, mass_kg: float) -> control.StateSpace:
    """The design model of ``design`` rebuilt for a helicopter of mass ``mass_kg``: the same airframe, flight
    condition and plant options (subsystem, servos, controls) with the mass replaced (inertias kept, as
    :func:`~.design_flight.loop_at_mass`), re-trimmed and re-linearized (:func:`helirobust.heli.design.
    build_model`).

    Raises
    ------
    InputError
        The design's plant is a plant file or an identified model (nothing to re-linearize), or the mass is not
        positive.
    """
    p = design.config.plant
    if not isinstance(p, AirframePlant) or p.identified:
        raise InputError("design", f"{design.directory}: the plant is not a trimmed airframe model, so it cannot "
                                   "be re-linearized at another mass")
    if not (isinstance(mass_kg, (int, float)) and math.isfinite(mass_kg) and mass_kg > 0):
        raise InputError("mass_kg", f"must be a positive mass in kg, got {mass_kg!r}")
    config = dataclasses.replace(design.config, plant=dataclasses.replace(p, mass=float(mass_kg)))
    return build_model(config)[0]


def loop_criteria(design: LoadedDesign, model: control.StateSpace | None = None, *, delay_s: float = 0.02,
                  multiloop: bool = True, hold_margins: bool = True) -> LoopCriteria:
    """Kept poles, margins and delay tolerance of the design's controller closed on ``model`` (default the
    exported design model; e.g. :func:`model_at_mass`).

    The kept poles are those of ``model`` found again among the loop's closed-loop poles within the relative
    distance of :func:`helirobust.robust.pole_table.pole_table` (1e-6), with damping below 0.5. ``multiloop``
    False leaves the multiloop disk margins NaN (they are mu sweeps). With ``hold_margins`` (default) a design
    with a velocity hold is measured with the hold engaged too (``held``).
    """
    Gy, Ky = output_feedback(design, model)
    cl = control.feedback(Gy, Ky, sign=+1)
    table = pole_table(np.linalg.eigvals(np.asarray(cl.A)), np.linalg.eigvals(np.asarray(Gy.A)))
    kept = tuple(p.summary() for p in table.kept_below(LIMITS["kept_damping"]))
    hold = VelocityHold.from_summary(design.summary.get("velocity_hold"))
    held = None if hold is None or not hold_margins else _margins(Gy, held_loop(Ky, hold), delay_s, multiloop, ())
    return _margins(Gy, Ky, delay_s, multiloop, kept, held)


def held_loop(Ky: control.StateSpace, hold: VelocityHold) -> control.StateSpace:
    """The controller ``u = K_y y`` of :func:`output_feedback` with the velocity hold engaged on every axis: in
    series after the hold's prefilter (:meth:`~helirobust.heli.flight.velocity_hold.VelocityHold.prefilter`),
    with the same signal names."""
    K = Ky * hold.prefilter(list(Ky.input_labels))
    return control.ss(K.A, K.B, K.C, K.D, inputs=list(Ky.input_labels), outputs=list(Ky.output_labels))


def _margins(Gy, Ky, delay_s: float, multiloop: bool, kept: tuple, held: LoopCriteria | None = None
             ) -> LoopCriteria:
    """Margins and delay tolerance of the loop (Gy, Ky); an unstable loop has no margins (all zero)."""
    if spectral_abscissa(control.feedback(Gy, Ky, sign=+1)) >= 0:
        zero = {c: {"gain_margin_db": 0.0, "phase_margin_deg": 0.0} for c in Gy.input_labels}
        return LoopCriteria(kept, zero, 0.0, 0.0, False, held)
    lat = {lm.channel: {"gain_margin_db": float(lm.classical.gain_margin_db),
                        "phase_margin_deg": float(lm.classical.phase_margin_deg)}
           for lm in loop_at_a_time(Gy, Ky, location="input", sign=+1)}
    a_in = a_out = math.nan
    if multiloop:
        a_in = float(multiloop_disk_margin(Gy, Ky, location="input", sign=+1).disk.alpha)
        a_out = float(multiloop_disk_margin(Gy, Ky, location="output", sign=+1).disk.alpha)
    return LoopCriteria(kept, lat, a_in, a_out, _delay_stable(Gy, Ky, delay_s), held)


def _delay_stable(Gy: control.StateSpace, Ky: control.StateSpace, delay_s: float) -> bool:
    num, den = control.pade(delay_s, 5)
    delay = control.append(*[control.ss(control.tf(num, den))] * Gy.noutputs)
    cl = control.feedback(delay * Gy, Ky, sign=+1)
    return bool(spectral_abscissa(cl) < 0)


def _attitude_steps(lm, flight: str, tracked, step_rad: float, sensor_delay_s=None) -> dict:
    """Table 1 of the paper for each tracked attitude angle: a ``step_rad`` step at 1 s, alone, no noise, 11 s
    flown; rise time (10-90 %) and overshoot of the true angle over the 10 s after the step (NaN rise time and
    infinite overshoot where the run stopped early)."""
    out = {}
    for a in _ATTITUDE:
        if a not in tracked:
            continue
        sc = Scenario(name=f"{a}-step", description="", flight=flight, duration_s=11.0, dt_s=0.01,
                      references=(Reference(a, (1.0,), (step_rad,)),), disturbances=(), noise=NoiseSpec())
        run = simulate_nonlinear_design(lm, sc, noise=False, sensor_delay_s=sensor_delay_s)
        if run.raw.status.value != "completed":
            out[a] = {"rise_time_s": math.nan, "overshoot_pct": math.inf, "status": run.raw.status.value}
            continue
        m = step_metrics(run.raw.t, run.raw.deviation(a), t0=1.0, y0=0.0, y_final_ref=step_rad, t_end=11.0)
        out[a] = {"rise_time_s": float(m.rise_time_s), "overshoot_pct": float(m.overshoot_pct),
                  "status": run.raw.status.value}
    return out


def _drift(lm, flight: str, tracked, step_rad: float, sensor_delay_s=None) -> dict:
    """The drift manoeuvre for each tracked attitude angle (module docstring): ``step_rad`` from 1 s for
    :data:`DRIFT_PULSE_S`, then centred for :data:`DRIFT_SETTLE_S`, no noise. Horizontal speed of the body
    velocities u, v (in hover the ground speed, to the tilt's cosine): its peak, its mean over the last 0.5 s and
    their ratio; the horizontal distance travelled over the last 10 s (m)."""
    out = {}
    t_off = 1.0 + DRIFT_PULSE_S
    duration = t_off + DRIFT_SETTLE_S
    for a in _ATTITUDE:
        if a not in tracked:
            continue
        sc = Scenario(name=f"{a}-pulse", description="", flight=flight, duration_s=duration, dt_s=0.01,
                      references=(Reference(a, (1.0, t_off), (step_rad, 0.0)),), disturbances=(), noise=NoiseSpec())
        raw = simulate_nonlinear_design(lm, sc, noise=False, sensor_delay_s=sensor_delay_s).raw
        if raw.status.value != "completed":
            out[a] = {"peak_speed_m_s": math.nan, "end_speed_m_s": math.nan, "speed_ratio": math.inf,
                      "drift_last_10s_m": math.nan, "status": raw.status.value}
            continue
        t = np.asarray(raw.t)
        speed = np.hypot(raw.deviation("u"), raw.deviation("v"))
        end = float(np.mean(speed[t > duration - 0.5]))
        k0 = int(np.searchsorted(t, duration - 10.0))
        dx, dy = (float(raw.deviation(c)[-1] - raw.deviation(c)[k0]) for c in ("x", "y"))
        peak = float(np.max(speed))
        out[a] = {"peak_speed_m_s": peak, "end_speed_m_s": end, "speed_ratio": end / peak if peak > 0 else 0.0,
                  "drift_last_10s_m": math.hypot(dx, dy), "status": raw.status.value}
    return out


def _step_errors(result, scenario: Scenario, t_stop: float) -> dict[str, float]:
    """``"channel@t0" -> |y - r| / |step|`` at the end of every reference step (means over its last 0.5 s),
    on deviations from the trim (so absolute references work too). A step ends at the next step of its channel
    or at ``t_stop`` (the first disturbance), whichever comes first; steps from ``t_stop`` on are not judged."""
    out = {}
    t = np.asarray(result.t)
    for ref in scenario.references:
        x = np.asarray(result.outputs[ref.channel])
        r = np.asarray(result.references[ref.channel])
        starts = list(ref.times_s)
        ends = [min(t1, t_stop) for t1 in starts[1:] + [t_stop]]
        for t0, t_end in zip(starts, ends):
            win = (t >= t_end - 0.5) & (t < t_end)  # half-open: the next step's first sample is not this step's
            before = t < t0
            if not np.any(win) or t_end <= t0:
                continue
            r1 = float(np.mean(r[win]))
            r0 = float(r[before][-1]) if np.any(before) else 0.0
            size = abs(r1 - r0)
            if size > 0:
                out[f"{ref.channel}@{t0:g}"] = float(abs(np.mean(x[win]) - r1) / size)
    return out


def flight_criteria(design: LoadedDesign, scenario: Scenario, *, mass_fractions=(1.0, 0.8, 1.2),
                    disturbance_rad: float = 0.01, delay_s: float | None = None, multiloop: bool = True,
                    seed: int = 0, relinearize: bool | None = None,
                    attitude_step_rad: float = 0.05, sensor_delay_s: float | None = None,
                    hold_margins: bool = True) -> FlightCriteria:
    """Measure the flight criteria of an exported design (see the module docstring).

    Parameters
    ----------
    design : LoadedDesign
        An exported design folder (:func:`helirobust.heli.design.load_design`) on a nonlinear airframe.
    scenario : Scenario
        The tracking scenario (references on the design's tracked outputs, absolute or deviations).
    mass_fractions : sequence of float
        Masses flown, as fractions of the airframe's (re-trimmed at each).
    disturbance_rad : float
        Size of the cyclic input step (rad).
    delay_s : float, optional
        Measurement delay the loop must tolerate (s): in the linear loop, and flown on the nonlinear helicopter.
        Default 20 ms, or the design's sensor delay (``[sensors] delay_s``) where that is longer.
    multiloop : bool
        Compute the multiloop disk margins (a mu sweep per location; NaN when False).
    seed : int
        Seed of the scenario's sensor noise.
    relinearize : bool, optional
        Also measure the loop criteria on the design model re-linearized at each mass (:func:`model_at_mass`);
        default: whenever the design's plant is a trimmed airframe model.
    attitude_step_rad : float
        Size of the attitude steps of the Table 1 check and of the drift manoeuvre (rad; only for designs
        tracking phi or theta).
    sensor_delay_s : float, optional
        Sensor delay (s) of every flight but the delay criterion's; default the scenario's where it names one,
        else the design's ``[sensors] delay_s``, else none (:func:`~.design_flight.sensor_delay_source`; the
        synthetic flights, which have no delay of their own, take the design's).
    hold_margins : bool
        For a design with a velocity hold, measure the loop criteria with the hold engaged too (default); False
        judges the loop of the design's controller alone (the flights fly the hold either way).
    """
    if not isinstance(design, LoadedDesign):
        raise InputError("design", f"expected a LoadedDesign (load_design), got {type(design).__name__}")
    pt = design.summary.get("closed_loop_poles")
    if pt is None:
        raise InputError("design", f"{design.directory}: design.json has no closed_loop_poles (written by an "
                                   "older version: run helirobust design again)")
    kept = tuple(p for p in pt["open_loop_kept"] if p["zeta"] < LIMITS["kept_damping"])
    if relinearize is None:
        p = design.config.plant
        relinearize = isinstance(p, AirframePlant) and not p.identified
    loop = loop_from_design(design, controller="continuous")
    if delay_s is None:
        delay_s = max(0.02, loop.sensor_delay_s or 0.0)
    sd = sensor_delay_source(loop, scenario, sensor_delay_s)
    m0 = loop.airframe.mass.m if loop.airframe is not None else math.nan
    t_stop = min((d.time_s for d in scenario.disturbances), default=scenario.duration_s)
    masses = []
    for f in mass_fractions:
        lm = loop_at_mass(loop, m0 * float(f))
        dist = {}
        for c in _CYCLICS:
            if c not in loop.plant_inputs:
                continue
            sc = Scenario(name=f"{c}-step", description="", flight=scenario.flight, duration_s=12.0, dt_s=0.01,
                          references=(), disturbances=(Disturbance(c, 1.0, disturbance_rad, entry="input"),),
                          noise=NoiseSpec())
            run = simulate_nonlinear_design(lm, sc, noise=False, sensor_delay_s=sensor_delay_s)
            dist[c] = {}
            for a in _ATTITUDE:
                x = run.raw.deviation(a)
                m = recovery_metrics(run.raw.t, x, 1.0)
                rec = m.recovery_time_s if run.raw.status.value == "completed" else math.inf
                dist[c][a] = {"peak": m.peak, "recovery_time_s": rec if not math.isnan(rec) else math.inf,
                              "status": run.raw.status.value}
        run = simulate_nonlinear_design(lm, scenario, np.random.default_rng(seed), sensor_delay_s=sensor_delay_s)
        errs = _step_errors(run.result, scenario, t_stop) if run.result.status.value == "completed" else {}
        at_mass = None
        if relinearize:
            at_mass = loop_criteria(design, model_at_mass(design, m0 * float(f)), delay_s=delay_s,
                                    multiloop=multiloop, hold_margins=hold_margins)
        steps = _attitude_steps(lm, scenario.flight, design.config.tracking.tracked, attitude_step_rad,
                                sensor_delay_s)
        drift = _drift(lm, scenario.flight, design.config.tracking.tracked, attitude_step_rad, sensor_delay_s)
        late = simulate_nonlinear_design(lm, scenario, np.random.default_rng(seed), sensor_delay_s=float(delay_s))
        late_errs = _step_errors(late.result, scenario, t_stop) if late.result.status.value == "completed" else {}
        masses.append(MassCriteria(float(f), m0 * float(f), dist, run.result.status.value, errs,
                                   max(errs.values(), default=math.inf), at_mass, steps, late.result.status.value,
                                   max(late_errs.values(), default=math.inf), drift))
    own = loop_criteria(design, delay_s=delay_s, multiloop=multiloop, hold_margins=hold_margins)
    return FlightCriteria(design=design.config.name, scenario=scenario.name, kept_lightly_damped=kept,
                          masses=tuple(masses), loop_margins=own.loop_margins, disk_alpha_input=own.disk_alpha_input,
                          disk_alpha_output=own.disk_alpha_output, delay_s=float(delay_s),
                          delay_stable=own.delay_stable,
                          sensor_delay={"seconds": sd[0], "source": sd[1]}, held=own.held)
