"""A nonlinear flight at the worst case of a robust-performance mu analysis.

The mixed-mu lower bound of :func:`helirobust.heli.mu_design.robust_performance_check` comes with the perturbation
that reaches it (:attr:`helirobust.robust.mu.MuResult.worst_delta_blocks`). Its real-parameter part is a direction
in the parameter box; scaled by the lower bound (so its largest entry would sit on the boundary of a set of size
``1 / mu``) and clipped to the modelled range ``[-1, 1]``, it gives the airframe
``p_i = p0_i + |p0_i| r_i delta_i``. The unmodelled-dynamics block has no such physical reading; its physical
counterpart, the servo bandwidth, is taken at the slow end of the range its weight covers
(``servo_wn (1 - servo_range)``).

:func:`worst_case_flight` flies a controller on that airframe, on the nonlinear 6-DOF model with servos,
saturation and sensor noise (:func:`helirobust.heli.flight.design_flight.simulate_nonlinear_design`), from the
perturbed airframe's own trim at the design's flight condition (the simulator needs a trim of the airframe it
flies): the flight tests the perturbed dynamics about their equilibrium; the shift of the trim itself, which
integral action removes, is not part of it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Mapping

import control
import numpy as np

from ..errors import InputError
from .airframe import Airframe
from .loop_model import LoopModel, loop_from_design
from .design import DesignResult
from .flight.design_flight import CHECK_FLIGHT_S, default_check_scenario, simulate_nonlinear_design
from .mu_design import RobustPerformanceCheck
from .scenarios import Scenario, load_scenario
from .trim import trim

__all__ = ["WorstCaseFlight", "worst_case_parameters", "worst_case_flight", "design_worst_case_flights"]


def worst_case_parameters(check: RobustPerformanceCheck, plant) -> dict[str, float]:
    """Normalized deltas of the real parameters at the worst perturbation of ``check`` (see the module
    docstring); an element the check found no worst perturbation for gets 0."""
    wd = check.rp.worst_delta_blocks or {}
    scale = check.peak_lower if check.peak_lower > 0 else 0.0
    out = {}
    for p in plant.model.parameters:
        v = wd.get(p.name)
        out[p.name] = float(np.clip(scale * float(np.real(v)), -1.0, 1.0)) if v is not None else 0.0
    return out


@dataclass(frozen=True)
class WorstCaseFlight:
    """One controller flown on the worst-case airframe.

    Attributes
    ----------
    label : str
    deltas : dict of str to float
        Normalized parameter deltas of the airframe flown.
    parameters : dict of str to float
        Their physical values (airframe units).
    servo_wn_rad_s : float
    status, reason : str
        Exit status of the simulation.
    tracking_rms, max_tracking_error : dict of str to float
        Per tracked channel, in the channel's unit (:data:`helirobust.heli.signals.UNITS`: rad, rad/s, m/s, m).
    saturated_fraction : dict of str to float
    """

    label: str
    deltas: dict
    parameters: dict
    servo_wn_rad_s: float
    status: str
    reason: str
    tracking_rms: dict
    max_tracking_error: dict
    saturated_fraction: dict

    def summary(self) -> dict:
        return {"label": self.label, "deltas": dict(self.deltas), "parameters": dict(self.parameters),
                "servo_wn_rad_s": self.servo_wn_rad_s, "status": self.status, "reason": self.reason,
                "tracking_rms": dict(self.tracking_rms), "max_tracking_error": dict(self.max_tracking_error),
                "saturated_fraction": dict(self.saturated_fraction)}


def worst_case_flight(label: str, K: control.StateSpace, base: LoopModel, plant, deltas: Mapping[str, float],
                      scenario: Scenario, *, servo_range: float, seed: int = 0,
                      duration_s: float | None = None) -> WorstCaseFlight:
    """Fly ``K`` on the airframe at ``deltas`` (normalized, per element of ``plant.model.parameters``).

    Parameters
    ----------
    label : str
    K : control.StateSpace
        Controller in the design form.
    base : LoopModel
        The design's loop (plant, trim point, nominal airframe).
    plant : MultiUncertainPlant
    deltas : mapping
        Element name to normalized delta in ``[-1, 1]``.
    scenario : Scenario
    servo_range : float
        The servo natural frequency is flown at ``(1 - servo_range)`` times its nominal.
    seed : int
        Sensor noise (common random numbers across controllers).
    duration_s : float, optional
    """
    af: Airframe = base.airframe
    if af is None or base.trim_point is None:
        raise InputError("base", "the worst-case flight needs the design's airframe and trim point")
    values = {}
    for p in plant.model.parameters:
        d = float(deltas.get(p.name, 0.0))
        if not (-1.0 <= d <= 1.0):
            raise InputError(f"deltas.{p.name}", f"must be in [-1, 1], got {d}")
        values[p.parameter] = p.value(d)
    wn = af.actuators.servo_wn * (1.0 - float(servo_range))
    values["actuators.servo_wn"] = wn
    af_wc = af.with_parameters(values)
    tp = base.trim_point
    tp_wc = trim(af_wc, speed=tp.speed, direction=tp.direction_deg, climb=tp.climb)
    loop = LoopModel(plant=base.plant, controller=K, trim_point=tp_wc, airframe=af_wc,
                     name=f"{base.name} {label} worst case")
    kw = {} if duration_s is None else {"duration_s": float(duration_s)}
    run = simulate_nonlinear_design(loop, scenario, np.random.default_rng(seed), **kw)
    r = run.result
    rms, peak = {}, {}
    for ch in r.tracked:
        e = r.references[ch] - r.outputs[ch]
        rms[ch] = float(np.sqrt(np.mean(e ** 2))) if e.size else math.nan
        peak[ch] = float(np.max(np.abs(e))) if e.size else math.nan
    return WorstCaseFlight(label=label, deltas={k: float(v) for k, v in deltas.items()},
                           parameters={k: float(v) for k, v in values.items()}, servo_wn_rad_s=float(wn),
                           status=r.status.value, reason=r.reason, tracking_rms=rms, max_tracking_error=peak,
                           saturated_fraction=dict(r.saturated_fraction))


def design_worst_case_flights(result: DesignResult, *, seed: int = 0, quick: bool = False) -> DesignResult:
    """The worst-case flights of a mu design: the H-infinity and the mu controller each flown on the worst-case
    airframe of the H-infinity design's verification and on that of the mu design's, on the scenario of
    ``[synthesis.musyn] flight_scenario`` or else the design's realistic scenario (``hover-small`` or
    ``translation-small``), 20 s (8 s with ``quick``), with common sensor noise.

    Returns the result with the flights in ``result.mu.worst_case_flights`` (``design.json["musyn"]``).
    """
    md = result.mu
    if md is None:
        raise InputError("result", "is not a mu design (synthesis.method = 'musyn')")
    base = loop_from_design(result)
    name = md.settings.flight_scenario or default_check_scenario(result.config.tracking.tracked)
    sc = load_scenario(name)
    length = min(CHECK_FLIGHT_S[bool(quick)], sc.duration_s)
    flights = []
    for case, check in (("hinf_worst_case", md.hinf_check), ("mu_worst_case", md.mu_check)):
        deltas = worst_case_parameters(check, md.plant)
        for label, K in (("hinf", result.hinf_controller), ("mu", result.controller)):
            f = worst_case_flight(label, K, base, md.plant, deltas, sc, servo_range=md.settings.servo_range,
                                  seed=seed, duration_s=length)
            flights.append(dataclasses.replace(f, label=f"{label} at {case}"))
    return dataclasses.replace(result, mu=dataclasses.replace(md, worst_case_flights=tuple(flights)))
