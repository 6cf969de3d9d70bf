"""Robustness of a design and its baselines over several airframe parameters at once, with the worst case flown.

Mass alone is not the uncertainty that matters for a small helicopter: every controller of the study survives
it. Here the uncertain plant is the multi-parameter one of :func:`helirobust.heli.uncertain_plant.
multi_parameter_plant` (mass, roll and pitch inertia, hub stiffness, stabilizer-bar Lock number, each +-20 %,
plus the input-multiplicative unmodelled servo dynamics), and each controller (the H-infinity design, the LQI
and the cascade PID of :mod:`helirobust.heli.baselines`) gets, on the same plant:

* **robust stability**: mu of the uncertain loop over the uncertainty structure alone (real repeated parameter
  blocks and the full complex block; D-G upper bound, power-iteration lower bound, ``omega = 0`` added):
  stable for every plant of the set while the peak is below 1, and for the set shrunk by ``1 / mu`` otherwise;
* **robust performance**: the exact-structure check of :func:`helirobust.heli.mu_design.robust_performance_check`
  at the design's gamma (the same level for every controller), with its worst perturbation;
* **the time-delay margin**: the phase margin over its crossover frequency, the smallest over the loops
  broken one at a time at the plant input (:func:`helirobust.heli.robustness.loop_margins`);
* **the worst case flown**: the real-parameter part of the robust-performance worst case, as an airframe
  (:func:`helirobust.heli.worst_case_flight.worst_case_parameters`), flown on the nonlinear 6-DOF model with the
  servos at the slow end of the covered range (:func:`helirobust.heli.worst_case_flight.worst_case_flight`), each
  controller at the H-infinity design's worst case (and, in full mode, at its own).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Sequence

import control
import numpy as np

from ..errors import HelirobustError, InputError
from ..robust.mu import MuResult, mu_analysis
from .baselines import Baseline, attempt_baselines
from .loop_model import loop_from_design
from .design import AirframePlant, LoadedDesign
from .flight.design_flight import CHECK_FLIGHT_S, default_check_scenario
from .mu_design import RobustPerformanceCheck, robust_performance_check
from .robustness import design_spec, loop_margins, uncertain_generalized_plant, uncertain_loop
from .scenarios import load_scenario
from .uncertain_plant import DEFAULT_PARAMETERS, MultiUncertainPlant, multi_parameter_plant
from .worst_case_flight import WorstCaseFlight, worst_case_flight, worst_case_parameters

__all__ = ["N_FREQUENCIES", "ControllerRobustness", "MultiParameterAnalysis", "multi_parameter_analysis"]

#: Log-spaced frequencies (1e-3 to 1e2 rad/s) of the mu sweeps, with omega = 0 added; quick mode keeps them (on a
#: coarser grid the hover peaks near 22 rad/s are missed and the three controllers look alike).
N_FREQUENCIES = 24


@dataclass(frozen=True)
class ControllerRobustness:
    """One controller on the multi-parameter uncertain plant.

    Attributes
    ----------
    name, kind : str
    order : int
    rs : MuResult
        Robust-stability mu over the uncertainty structure.
    rp : RobustPerformanceCheck or None
        None for a baseline when ``baseline_performance`` is off (:func:`multi_parameter_analysis`).
    delay_margin_s : float
        Smallest ``PM / w_c`` over the loops at the plant input (s; inf if no loop crosses over).
    worst_deltas : dict of str to float
        Normalized real-parameter deltas of the robust-performance worst case.
    flights : tuple of WorstCaseFlight
    """

    name: str
    kind: str
    order: int
    rs: MuResult
    rp: RobustPerformanceCheck | None
    delay_margin_s: float
    worst_deltas: dict
    flights: tuple[WorstCaseFlight, ...] = ()

    @property
    def rs_margin(self) -> float:
        """``1 / mu_peak``: the fraction of the uncertainty set (every range scaled alike) that is stable."""
        return math.inf if self.rs.peak_upper <= 0 else 1.0 / float(self.rs.peak_upper)

    def summary(self) -> dict:
        return {"name": self.name, "kind": self.kind, "order": self.order,
                "robust_stability": {"peak_upper": self.rs.peak_upper, "peak_lower": self.rs.peak_lower,
                                     "peak_frequency_rad_s": self.rs.peak_frequency_rad_s,
                                     "margin": self.rs_margin, "holds": bool(self.rs.peak_upper < 1.0)},
                "robust_performance": None if self.rp is None else self.rp.summary(),
                "delay_margin_s": self.delay_margin_s,
                "worst_deltas": dict(self.worst_deltas), "flights": [f.summary() for f in self.flights]}


@dataclass(frozen=True)
class MultiParameterAnalysis:
    """The multi-parameter robustness of a design and its baselines.

    Attributes
    ----------
    design : str
    plant : MultiUncertainPlant
    level : float
        The performance level of the robust-performance checks (the design's gamma).
    scenario : str
        The scenario of the worst-case flights.
    controllers : tuple of ControllerRobustness
        H-infinity first.
    notes : tuple of str
    time_s : float
    """

    design: str
    plant: MultiUncertainPlant
    level: float
    scenario: str
    controllers: tuple[ControllerRobustness, ...]
    notes: tuple[str, ...]
    time_s: float

    def summary(self) -> dict:
        return {"design": self.design, "plant": self.plant.describe(), "level": self.level,
                "scenario": self.scenario, "controllers": [c.summary() for c in self.controllers],
                "notes": list(self.notes), "time_s": self.time_s}


def _delay_margin(G: control.StateSpace, K: control.StateSpace) -> float:
    """Smallest ``PM / w_c`` (s) over the loops broken one at a time at the plant input."""
    m = loop_margins(G, K, omega=np.logspace(-3, 2, 4), classical_omega=np.logspace(-4, 3, 400), refine=False)
    out = math.inf
    for lm in m.input_loops:
        c = lm.classical
        if math.isfinite(c.phase_margin_deg) and math.isfinite(c.phase_margin_frequency_rad_s) \
                and c.phase_margin_frequency_rad_s > 0:
            out = min(out, math.radians(c.phase_margin_deg) / c.phase_margin_frequency_rad_s)
    return out


def multi_parameter_analysis(design: LoadedDesign, *, rng: np.random.Generator, quick: bool = False,
                             baselines: Sequence[Baseline] | None = None, fly: bool = True, seed: int = 0,
                             parameters=None, baseline_performance: bool = True) -> MultiParameterAnalysis:
    """The multi-parameter robustness of ``design`` and its baselines (see the module docstring).

    Parameters
    ----------
    design : LoadedDesign
        A design on a nonlinear airframe, with its trim.
    rng : numpy.random.Generator
        The random starts of the mu lower bounds.
    quick : bool
        Re-trims at three deltas per parameter instead of nine, and only the H-infinity design flown (at its own
        worst case, 8 s); the frequency grid is the same (:data:`N_FREQUENCIES`).
    baselines : sequence of Baseline, optional
        Default :func:`helirobust.heli.baselines.attempt_baselines` (one that cannot be tuned is left out, with a
        note).
    fly : bool
        Fly the worst cases on the nonlinear model.
    seed : int
        Sensor noise of the flights (common to every controller).
    parameters : mapping, optional
        Of :func:`multi_parameter_plant` (default its five parameters at +-20 %).
    baseline_performance : bool
        The robust-performance check of the baselines too (about a third of the cost, with the robust-stability
        mu of each controller taking most of the rest); without it each baseline has robust stability, its delay
        margin and its flight at the H-infinity design's worst case, but no robust performance and no worst case
        of its own.
    """
    if not isinstance(design, LoadedDesign):
        raise InputError("design", f"expected a LoadedDesign (load_design), got {type(design).__name__}")
    p = design.config.plant
    if not isinstance(p, AirframePlant) or p.identified or design.trim is None:
        raise InputError("design", f"design {design.config.name!r} is not on a nonlinear airframe with a trim: the "
                                   "multi-parameter uncertainty re-trims the airframe")
    t0 = time.perf_counter()
    af = design.airframe()
    grid = (-1.0, 0.0, 1.0) if quick else None
    plant = multi_parameter_plant(af, dict(DEFAULT_PARAMETERS if parameters is None else parameters),
                                  speed=p.speed, direction=p.direction_deg, climb=p.climb, subsystem=p.subsystem,
                                  controls=p.controls, grid=grid)
    spec = design_spec(design)
    gamma = float(design.summary.get("gamma", math.nan))
    level = gamma if math.isfinite(gamma) and gamma > 0 else 1.0
    omega = np.union1d([0.0], np.logspace(-3, 2, N_FREQUENCIES))
    notes: list[str] = []
    if baselines is None:
        bls, failed = attempt_baselines(design)
        notes += [f"the {k.upper()} baseline could not be tuned for this design: {e}" for k, e in failed]
    else:
        bls = tuple(baselines)
    ctrls = [("hinf", "hinf", design.controller)] + [(b.name, b.kind, b.controller) for b in bls]
    Pu = uncertain_generalized_plant(plant.system, spec)
    rows = []
    for name, kind, K in ctrls:
        loop = uncertain_loop(Pu, K, spec)
        if not loop.nominally_stable:
            notes.append(f"{name}: the nominal loop is unstable on the multi-parameter plant's nominal model")
            continue
        rs = mu_analysis(loop.M, loop.structure, omega, method="dg", refine=False, rng=rng, n_random_starts=1)
        rp = (robust_performance_check(plant.system, spec, K, level, omega, rng=rng)
              if name == "hinf" or baseline_performance else None)
        rows.append(ControllerRobustness(name, kind, int(K.nstates), rs, rp, _delay_margin(design.model, K),
                                         {} if rp is None else worst_case_parameters(rp, plant)))
    scen_name = default_check_scenario(design.tracked)
    if fly and rows:
        base = loop_from_design(design)
        sc = load_scenario(scen_name)
        length = min(CHECK_FLIGHT_S[bool(quick)], sc.duration_s)
        cases = [("hinf worst case", rows[0].worst_deltas)]
        servo_range = plant.unmodelled.servo_range if plant.unmodelled is not None else 0.0
        flown = []
        for r in (rows[:1] if quick else rows):
            K = design.controller if r.name == "hinf" else next(b.controller for b in bls if b.name == r.name)
            own = [] if r.name == "hinf" or quick or r.rp is None else [("own worst case", r.worst_deltas)]
            flights = []
            for case, deltas in cases + own:
                try:
                    f = worst_case_flight(r.name, K, base, plant, deltas, sc, servo_range=servo_range, seed=seed,
                                          duration_s=length)
                except HelirobustError as exc:   # e.g. the worst-case airframe has no trim
                    notes.append(f"{r.name} at the {case}: not flown ({exc})")
                    continue
                flights.append(dataclasses.replace(f, label=f"{r.name} at the {case}"))
            flown.append(dataclasses.replace(r, flights=tuple(flights)))
        rows = flown + rows[len(flown):]
    return MultiParameterAnalysis(design.config.name, plant, float(level), scen_name, tuple(rows), tuple(notes),
                                  time.perf_counter() - t0)
