"""The helicopter campaign evaluator: a design's controller flown on perturbed helicopters, linear or nonlinear.

A campaign names this evaluator as ``evaluator = "helicopter"``. Each flight flies one scenario of
:mod:`helirobust.heli.scenarios` with the controller of an H-infinity design (:mod:`helirobust.heli.design`)
on the helicopter whose airframe parameters (mass, inertias, rotor parameters, ...) are the sample's, and
returns the step metrics of the tracked channels, the actuator saturation and the trim inputs. With a
``[sweep]`` over the weight parameters (``w0``, ``M``, ``A`` of the S weight, ``KS_w0``, ... of the others)
each design point is synthesized first, so the campaign ranks weights by their worst case.

What runs where
---------------
``prepare`` (once per design point, the expensive part):

* the design: synthesized from ``options.design`` (a preset or a design file, with the design point's weights;
  :func:`helirobust.heli.design.run_design`), or read from a folder written by ``helirobust design``
  (``options.design_dir``, no synthesis);
* linear simulation with ``linear_model = "affine"`` (default): the first-order model of the plant in each
  uncertain parameter ``p``, ``[[A, B], [C, D]](p) = S0 + sum_i (p_i - p0_i) dS_i/dp_i`` about the design's
  nominal airframe (paper Eq. 11, ``A + delta A_hat``), each slope the central difference of two re-trimmed
  linearizations at ``p0 (1 +- f)`` with ``f = affine_fit_fraction`` (default 0.1;
  :func:`helirobust.heli.parameter_sweep.sweep_parameters`), and the trim inputs to the same first order. The
  uncertain model is normalized to the range the campaign samples (``PrepareContext.parameters``): each
  parameter is a ``UReal`` about ``p0`` whose ``delta in [-1, 1]`` covers the distribution's bounds
  (:meth:`HelicopterPrepared.affine_plant_terms`), so the prepared loop is an uncertainty model of every
  sampled helicopter (the flights do not depend on the normalization);
* nonlinear simulation: the nominal trim and the heading-heave stabilizer of the nominal linearization
  (:func:`helirobust.heli.baselines.heading_heave_stabilizer`; the paper leaves those channels open).

``evaluate`` (per flight, cheap): the perturbed plant is the affine model at the sample's values (linear,
``affine``), the re-trimmed linearization of the perturbed airframe (linear, ``retrim``: exact and about 3
times dearer), or the 6-DOF model of the perturbed airframe (:meth:`Airframe.with_parameters`) flown by the
numba-compiled loop of :func:`helirobust.heli.flight.api.simulate_nonlinear`. What ``prepare`` returns is
plain data (matrices, names, the trim point and the airframe), so it pickles to any Dask worker; the
``control.StateSpace`` objects and the loop interconnection are rebuilt from it once per process and reused
for every later flight there. The flight's only randomness is the sensor noise, drawn from the engine's
generator of that (sample, scenario) (:func:`helirobust.campaign.spec.flight_seed_sequences`).

Nonlinear trim (``nonlinear_trim``)
    ``"nominal"`` (default): the flight computer holds the nominal trim (it does not know the sample's mass),
    so a perturbed helicopter starts out of equilibrium and its loops (the integral action of the design's
    W1 and of the heading-heave LQI) find the new trim. ``"perturbed"``: each flight starts in the
    equilibrium of its own airframe (one trim per flight).

The metrics of a flight are defined in :mod:`helirobust.campaign.flight_metrics`, the options in
:mod:`helirobust.campaign.helicopter_options`, and what is checked before any work in
:mod:`helirobust.campaign.helicopter_check`.

Exit status: ``completed``, or the simulator's (``diverged``, ``nonfinite``, ``left_validity``:
:class:`helirobust.robust.exit_status.ExitStatus`); a flight that did not complete returns only ``flight_time_s``,
``gamma`` and the trim inputs. A trim that fails for a sampled airframe (``retrim``, nonlinear ``perturbed``)
is a :class:`~helirobust.errors.TrimError`: the row is kept with status ``error``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np

from ..errors import ConfigError, InputError, SimulationError
from ..heli.airframe import Airframe, load_airframe
from ..heli.design import AirframePlant, load_design, run_design
from ..heli.linearize import linearize
from ..heli.baselines import heading_heave_stabilizer
from ..heli.flight.api import simulate_nonlinear
from ..heli.flight.controllers import LoopController
from ..heli.scenarios import Scenario, load_scenario
from ..heli.schedule import load_schedule, retrimmed
from ..heli.flight.scheduled import ScheduledController
from ..heli.signals import INPUTS
from ..heli.closed_loop import simulate_linear
from ..heli.loop_model import LoopModel
from ..heli.trim import TrimPoint, trim
from ..heli.parameter_sweep import sweep_parameters
from ..heli.parameter_uncertainty import select_subsystem
from ..heli.uncertain_parameters import resolve_parameter
from ..robust.exit_status import ExitStatus
from ..robust.affine import system_matrix
from ..robust.plant import named_ss, reorder
from ..robust.uncertain import UncertainSystem, UReal
from .evaluators import EvaluationContext, Evaluator, PrepareContext
from .flight_metrics import METRICS, FlightSignals, disturbance_cuts, flight_metrics
from .helicopter_check import check, input_files
from .helicopter_options import DESIGN_PARAMETERS, SCENARIOS, HelicopterOptions, design_config, parse_options

__all__ = ["HelicopterPrepared", "prepare", "evaluate", "HELICOPTER"]

_HEADING_HEAVE_INPUTS = ("delta_e", "delta_p")


# ==============================================================================================================
# Prepared design point (plain, picklable data) and its per-process runtime
# ==============================================================================================================


@dataclass(frozen=True, eq=False)
class _Matrices:
    """A named state-space system as plain arrays (``control.StateSpace`` does not pickle)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    states: tuple[str, ...]
    name: str

    @classmethod
    def of(cls, sys) -> "_Matrices":
        dt = 0.0 if sys.isctime(strict=True) or sys.dt is None else float(sys.dt)
        states = tuple(sys.state_labels) if sys.nstates else ()
        return cls(np.array(sys.A, dtype=float), np.array(sys.B, dtype=float), np.array(sys.C, dtype=float),
                   np.array(sys.D, dtype=float), dt, tuple(sys.input_labels), tuple(sys.output_labels), states,
                   str(sys.name))

    def statespace(self):
        return named_ss(self.A, self.B, self.C, self.D, self.dt, inputs=self.inputs, outputs=self.outputs,
                        states=self.states or None, name=self.name)


@dataclass(frozen=True, eq=False)
class _AffineParameter:
    """One uncertain parameter of a prepared design point.

    ``name`` is the campaign's, ``dotted`` the airframe's (``mass.m``); ``p0`` its nominal value (the design's
    airframe); ``slope`` is ``dS/dp`` of the stacked ``[[A, B], [C, D]]`` of the plant per unit of ``p``
    (central difference at ``p0 (1 +- fraction)``), ``trim_slope`` ``du_trim/dp`` per input (rad per unit),
    both None for nonlinear-only use. ``scale`` is the change of ``p`` per unit of its normalized delta,
    ``max(upper - p0, p0 - lower)`` over the sampled range ``[lower, upper]`` (``|p0| fraction`` when the
    range is not known), so that ``delta = (p - p0) / scale`` lies in [-1, 1] for every sample.
    """

    name: str
    dotted: str
    p0: float
    fraction: float
    slope: np.ndarray | None
    trim_slope: np.ndarray | None
    scale: float = math.nan

    @property
    def delta_scale(self) -> float:
        return self.scale if math.isfinite(self.scale) and self.scale > 0 else abs(self.p0) * self.fraction


@dataclass(frozen=True, eq=False)
class HelicopterPrepared:
    """What :func:`prepare` computes for one design point: plain data that pickles to any Dask worker.

    Attributes
    ----------
    design_name : str
    gamma : float
        The design's H-infinity level (continuous, or discrete for a discrete controller).
    options : HelicopterOptions
    simulation : {"linear", "nonlinear"}
    plant : _Matrices
        The design's plant ``G`` (continuous, deviations from trim).
    controller : _Matrices
        The controller flown.
    parameters : tuple of _AffineParameter
        In the campaign's order.
    airframe : Airframe or None
        The design's nominal airframe (None for a plant-file design).
    trim_point : TrimPoint or None
        The design's trim.
    speed, direction_deg, climb : float
        The flight condition (m/s, deg, m/s).
    subsystem : str
    heading_heave : _Matrices or None
        The stabilizer added in nonlinear flights when the design does not drive delta_e and delta_p.
    """

    design_name: str
    gamma: float
    options: HelicopterOptions
    simulation: str
    plant: _Matrices
    controller: _Matrices
    parameters: tuple[_AffineParameter, ...]
    airframe: Airframe | None
    trim_point: TrimPoint | None
    speed: float
    direction_deg: float
    climb: float
    subsystem: str
    heading_heave: _Matrices | None

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop("_runtime", None)  # rebuilt on first use in each process
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)

    def runtime(self) -> "_Runtime":
        """The objects built from this data in this process (loop models, controllers, scenarios)."""
        rt = self.__dict__.get("_runtime")
        if rt is None:
            rt = _Runtime(self)
            self.__dict__["_runtime"] = rt
        return rt

    def affine_plant_terms(self):
        """``(element, dA, dB, dC, dD)`` per parameter, per unit of its normalized delta
        ``(p - p0) / scale`` (for :meth:`UncertainSystem.from_affine`): the element is
        ``UReal(name, p0, plusminus=scale)``, whose ``delta in [-1, 1]`` covers the sampled range."""
        n, m = self.plant.A.shape[0], self.plant.B.shape[1]
        terms = []
        for p in self.parameters:
            scale = p.delta_scale
            S = p.slope * scale
            terms.append((UReal(p.name, p.p0, plusminus=scale), S[:n, :n], S[:n, n:n + m], S[n:, :n],
                          S[n:, n:n + m]))
        return terms

    def deltas(self, values: Mapping[str, float]) -> dict[str, float]:
        """Normalized deltas of the affine model for parameter values by campaign name."""
        return {p.name: (values[p.name] - p.p0) / p.delta_scale for p in self.parameters}

    def affine_trim_inputs(self, values: Mapping[str, float]) -> dict[str, float] | None:
        """Trim inputs (rad) of the airframe at ``values``, to first order (None without a trim)."""
        if self.trim_point is None:
            return None
        u = np.array(self.trim_point.u, dtype=float)
        for p in self.parameters:
            if p.trim_slope is not None:
                u = u + (values[p.name] - p.p0) * p.trim_slope
        return {n: float(v) for n, v in zip(INPUTS, u)}


class _Runtime:
    """Per-process objects of a prepared design point (never pickled; deterministic functions of its data)."""

    def __init__(self, prep: HelicopterPrepared):
        self.prep = prep
        self.controller = prep.controller.statespace()
        self.plant = prep.plant.statespace()
        self._scenarios: dict[str, Scenario] = {}
        self._loop: LoopModel | None = None
        self._loop_controller: LoopController | None = None
        self._heading_heave: LoopController | None = None
        self._schedule: ScheduledController | None = None

    def scenario(self, name: str) -> Scenario:
        sc = self._scenarios.get(name)
        if sc is None:
            sc = load_scenario(name)
            if not self.prep.options.disturbances:
                sc = replace(sc, disturbances=())
            self._scenarios[name] = sc
        return sc

    def affine_loop(self) -> LoopModel:
        """The loop on the affine uncertain plant (its interconnection is cached inside)."""
        if self._loop is None:
            prep = self.prep
            U = None
            if prep.parameters:
                U = UncertainSystem.from_affine(self.plant, prep.affine_plant_terms(), rtol=1e-12,
                                                name=f"{prep.design_name}_affine").system
                if not U.structure.names:  # no parameter changes this plant (e.g. I_zz on lat-long)
                    U = None
            self._loop = LoopModel(plant=self.plant, controller=self.controller, uncertain=U,
                                   trim_point=prep.trim_point, airframe=prep.airframe, name=prep.design_name)
        return self._loop

    def loop_controller(self) -> LoopController:
        if self._loop_controller is None:
            self._loop_controller = LoopController(self.controller, name="K")
        return self._loop_controller

    def schedule(self) -> ScheduledController:
        """The scheduled controller of ``options.schedule_dir`` on its nominal trims."""
        if self._schedule is None:
            self._schedule = load_schedule(self.prep.options.schedule_dir).controller()
        return self._schedule

    def heading_heave(self) -> LoopController | bool:
        if self.prep.heading_heave is None:
            return False
        if self._heading_heave is None:
            self._heading_heave = LoopController(self.prep.heading_heave.statespace(), name="heading_heave")
        return self._heading_heave


# ==============================================================================================================
# prepare
# ==============================================================================================================


def _controller_choice(opts: HelicopterOptions, Kc, Kd, name: str):
    if opts.controller == "continuous" or (opts.controller == "auto" and Kd is None):
        return Kc
    if Kd is None:
        raise ConfigError("options.controller", f"design {name!r} has no discrete controller (its synthesis has no "
                                                "sample_time_s); use 'continuous' or 'auto'")
    return Kd


def _plant_model(af: Airframe, speed: float, direction_deg: float, climb: float, subsystem: str, G):
    """Trim (nonlinear airframes), linearize and reduce ``af`` to the plant ``G``'s signals, in its order.

    Returns (StateSpace, TrimPoint or None)."""
    if af.kind == "linear":
        tp, lin = None, linearize(af)
    else:
        tp = trim(af, speed=speed, direction=direction_deg, climb=climb)
        lin = linearize(af, tp)
    sub = select_subsystem(lin.sys, subsystem)
    P = reorder(sub, list(G.input_labels), list(G.output_labels), field_name="plant")
    if P.nstates != G.nstates or (G.nstates and tuple(sub.state_labels) != tuple(G.state_labels)):
        raise SimulationError(f"the re-linearized plant has states {list(sub.state_labels)}, the design's "
                              f"{list(G.state_labels)}")
    return P, tp


def prepare(design: Mapping[str, float], context: PrepareContext) -> HelicopterPrepared:
    """The design point's controller, plant, affine model and stabilizer (module docstring).

    Raises
    ------
    TrimError, LinearizationError, AssumptionError, SynthesisError, TimeLimitError
        The design point cannot be synthesized, or a perturbed airframe of the affine fit cannot be trimmed:
        the engine marks its flights ``design_failed``.
    """
    opts = parse_options(context.options)
    if opts.schedule_dir is not None:  # flown as a whole (the runtime loads it); its hover point stands for it here
        ls = load_schedule(opts.schedule_dir)
        ld = ls.points[0]
        cfg, G, tp, K = ld.config, ld.model, ld.trim_point(), ld.controller
        af = ls.airframe()
        gamma = max(float(p["gamma"]) for p in ls.summary["schedule"]["points"])
    elif opts.design_dir is not None:
        ld = load_design(opts.design_dir)
        cfg, G, tp = ld.config, ld.model, ld.trim_point()
        af = ld.airframe()
        K = _controller_choice(opts, ld.controller, ld.controller_discrete, cfg.name)
        gamma = float(ld.summary["discrete"]["gamma"] if K is ld.controller_discrete else ld.summary["gamma"])
    else:
        cfg = design_config(opts, design)
        res = run_design(cfg)
        G, tp = res.model, res.trim
        Kd = res.discrete.controller if res.discrete is not None else None
        K = _controller_choice(opts, res.controller, Kd, cfg.name)
        gamma = float(res.discrete.synthesis.gamma) if K is Kd else float(res.gamma)
        af = None
        if isinstance(cfg.plant, AirframePlant):
            af = load_airframe(cfg.plant.airframe)
            af = af.with_mass(cfg.plant.mass) if cfg.plant.mass is not None else af
    plant = cfg.plant
    speed = float(getattr(plant, "speed", 0.0))
    direction_deg = float(getattr(plant, "direction_deg", 0.0))
    climb = float(getattr(plant, "climb", 0.0))
    subsystem = str(getattr(plant, "subsystem", "full"))
    specs = {p.name: p for p in context.parameters}
    names = list(specs) if specs else list(context.nominal)
    params: list[_AffineParameter] = []
    if names:
        dotted = [resolve_parameter(af, n, f"parameters.{n}") for n in names]
        r = opts.affine_fit_fraction
        slopes: list[np.ndarray | None] = [None] * len(names)
        trim_slopes: list[np.ndarray | None] = [None] * len(names)
        if context.simulation == "linear" and opts.linear_model == "affine":
            sw = sweep_parameters(af, {d: r for d in dotted}, speed=speed, direction=direction_deg, climb=climb,
                                  grid=(-1.0, 1.0))
            for i, up in enumerate(sw.parameters):
                hi, lo = sw.at(up.name, 1.0), sw.at(up.name, -1.0)
                step = 2.0 * abs(up.nominal) * r
                S_hi = system_matrix(reorder(select_subsystem(hi.sys, subsystem), list(G.input_labels),
                                        list(G.output_labels)))
                S_lo = system_matrix(reorder(select_subsystem(lo.sys, subsystem), list(G.input_labels),
                                        list(G.output_labels)))
                slopes[i] = (S_hi - S_lo) / step
                if hi.trim is not None and lo.trim is not None:
                    trim_slopes[i] = (np.asarray(hi.trim.u, float) - np.asarray(lo.trim.u, float)) / step
        for i, (n, d) in enumerate(zip(names, dotted)):
            p0 = float(af.parameter(d))
            scale = math.nan  # the range is unknown to a context built with the nominal values only
            if n in specs and math.isfinite(specs[n].lower) and math.isfinite(specs[n].upper):
                scale = max(float(specs[n].upper) - p0, p0 - float(specs[n].lower))
            params.append(_AffineParameter(n, d, p0, r, slopes[i], trim_slopes[i], scale))
    hh = None
    if context.simulation == "nonlinear" and opts.schedule_dir is None and \
            not set(_HEADING_HEAVE_INPUTS) & set(K.output_labels):
        hh = _Matrices.of(heading_heave_stabilizer(linearize(af, tp)).sys)
    return HelicopterPrepared(design_name=cfg.name, gamma=gamma, options=opts, simulation=context.simulation,
                              plant=_Matrices.of(G), controller=_Matrices.of(K), parameters=tuple(params),
                              airframe=af, trim_point=tp, speed=speed, direction_deg=direction_deg, climb=climb,
                              subsystem=subsystem, heading_heave=hh)


# ==============================================================================================================
# evaluate
# ==============================================================================================================


def _row(status: ExitStatus, t_last: float, prep: HelicopterPrepared, trim_inputs: Mapping[str, float] | None,
         metrics: Mapping[str, float] | None = None) -> dict[str, float | str]:
    """One evaluation row: exit status, flight time, gamma, the flight's metrics (completed flights), trim inputs."""
    out: dict[str, float | str] = {"exit_status": status.value, "flight_time_s": float(t_last), "gamma": prep.gamma}
    out.update(metrics or {})
    for u, v in (trim_inputs or {}).items():
        out[f"trim_input[{u}]"] = float(v)
    return out


def _airframe_at(prep: HelicopterPrepared, params: Mapping[str, float]) -> Airframe:
    if not prep.parameters:
        return prep.airframe
    try:
        return prep.airframe.with_parameters({p.dotted: float(params[p.name]) for p in prep.parameters})
    except InputError as exc:  # a sample the airframe rejects (checked at the ends of each range beforehand)
        raise SimulationError(f"the sampled airframe is not physical: {exc}") from None


def _linear_flight(prep: HelicopterPrepared, rt: _Runtime, params, rng, scenario: Scenario, noise: bool):
    opts = prep.options
    rate = opts.controller_rate_hz if prep.controller.dt == 0.0 else None
    if opts.linear_model == "affine":
        loop = rt.affine_loop()
        # elements whose slope is zero on this plant have no Delta block
        delta = {k: v for k, v in prep.deltas(params).items() if k in loop.elements} or None
        trim_inputs = prep.affine_trim_inputs(params)
    else:
        if prep.parameters:
            af = _airframe_at(prep, params)
            G, tp = _plant_model(af, prep.speed, prep.direction_deg, prep.climb, prep.subsystem, rt.plant)
        else:
            af, G, tp = prep.airframe, rt.plant, prep.trim_point
        loop = LoopModel(plant=G, controller=rt.controller, trim_point=tp, airframe=af, name=prep.design_name)
        delta = None
        trim_inputs = None if tp is None else {n: float(tp.inputs[n]) for n in INPUTS}
    res = simulate_linear(loop, scenario, rng if noise else None, delta=delta, noise=noise,
                          controller_rate_hz=rate, duration_s=opts.duration_s)
    t_last = float(res.t[-1]) if res.t.size else 0.0
    if res.status is not ExitStatus.COMPLETED:
        return _row(res.status, t_last, prep, trim_inputs)
    limits = prep.airframe.input_limits() if prep.airframe is not None else {}
    commands, saturated, applied = {}, {}, {}
    for u in res.applied_inputs.names:
        dev = np.asarray(res.applied_inputs[u], dtype=float)
        commands[u] = dev
        base = (trim_inputs or {}).get(u)
        lo, hi = limits.get(u, (-math.inf, math.inf))
        if base is None:
            saturated[u] = np.zeros(dev.size, dtype=bool)
        else:
            saturated[u] = (dev + base < lo) | (dev + base > hi)
            applied[u] = dev + base
    outputs = {}
    for ch in res.references.names:
        y = np.asarray(res.outputs[ch], dtype=float)
        if opts.measure == "disturbed" and ch in res.output_disturbances:
            y = y + res.output_disturbances[ch]
        outputs[ch] = y
    duration = float(opts.duration_s if opts.duration_s is not None else scenario.duration_s)
    sig = FlightSignals(t=res.t, dt=float(res.dt), t_final=min(duration, float(res.t[-1])),
                        references={ch: res.references[ch] for ch in res.references.names}, outputs=outputs,
                        commands=commands, saturated=saturated, applied=applied,
                        cuts=disturbance_cuts(scenario) if opts.windows == "undisturbed" else ())
    return _row(ExitStatus.COMPLETED, t_last, prep, trim_inputs, flight_metrics(sig, settling_band=opts.settling_band))


def _nonlinear_flight(prep: HelicopterPrepared, rt: _Runtime, params, rng, scenario: Scenario, noise: bool):
    opts = prep.options
    af = _airframe_at(prep, params)
    trim_inputs = None
    if opts.nonlinear_trim == "perturbed" and prep.parameters:
        tp = trim(af, speed=prep.speed, direction=prep.direction_deg, climb=prep.climb)
        trim_inputs = {n: float(tp.inputs[n]) for n in INPUTS}
    else:
        tp = prep.trim_point
        if not prep.parameters:
            trim_inputs = {n: float(tp.inputs[n]) for n in INPUTS}
    if prep.controller.dt:
        rate = 1.0 / prep.controller.dt
    else:
        rate = opts.controller_rate_hz or 100.0
    if opts.schedule_dir is not None:
        # the schedule's trims: the nominal ones held by the flight computer, or the sampled airframe's (the
        # flight starts in that airframe's hover trim, computed above)
        perturbed = opts.nonlinear_trim == "perturbed" and prep.parameters
        controllers, hh = (retrimmed(rt.schedule(), af) if perturbed else rt.schedule()), False
    else:
        controllers, hh = [rt.loop_controller()], rt.heading_heave()
    raw = simulate_nonlinear(af, scenario, controllers, trim_point=tp, rng=rng if noise else None,
                             heading_heave=hh, controller_rate_hz=rate, noise=noise, duration_s=opts.duration_s)
    t_last = float(raw.t[-1]) if raw.t.size else 0.0
    if raw.status is not ExitStatus.COMPLETED:
        return _row(raw.status, t_last, prep, trim_inputs)
    u_trim = np.asarray(tp.u, dtype=float)
    commands = {u: np.asarray(raw.commanded_inputs[u], float) - u_trim[j] for j, u in enumerate(INPUTS)}
    saturated = {u: np.asarray(raw.saturated[u], dtype=bool) for u in INPUTS}
    applied = {u: np.asarray(raw.applied_inputs[u], float) for u in INPUTS}
    tracked = [ci.channel for ci in rt.loop_controller().mapping.inputs if ci.kind == "error"]
    n = raw.t.size
    references = {ch: (np.asarray(raw.references[ch], float) if ch in raw.references else np.zeros(n))
                  for ch in tracked}
    outputs = {}
    for ch in tracked:
        y = np.asarray(raw.deviation(ch), dtype=float)
        if opts.measure == "disturbed" and ch in raw.output_disturbances:
            y = y + raw.output_disturbances[ch]
        outputs[ch] = y
    duration = float(opts.duration_s if opts.duration_s is not None else scenario.duration_s)
    sig = FlightSignals(t=raw.t, dt=1.0 / float(raw.controller_rate_hz), t_final=min(duration, t_last),
                        references=references, outputs=outputs, commands=commands,
                        saturated=saturated, applied=applied,
                        cuts=disturbance_cuts(scenario) if opts.windows == "undisturbed" else ())
    return _row(ExitStatus.COMPLETED, t_last, prep, trim_inputs, flight_metrics(sig, settling_band=opts.settling_band))


def evaluate(params: Mapping[str, float], rng: np.random.Generator, scenario: str,
             context: EvaluationContext) -> dict[str, float | str]:
    """One flight of the design point's controller on the sampled helicopter (module docstring).

    Raises
    ------
    TrimError
        The sampled airframe cannot be trimmed (``retrim``, nonlinear ``perturbed``).
    SimulationError
        The sampled airframe is not physical.
    """
    prep: HelicopterPrepared = context.prepared
    rt = prep.runtime()
    sc = rt.scenario(scenario)
    noise = prep.options.noise and (not context.nominal or prep.options.nominal_noise)
    if prep.simulation == "linear":
        return _linear_flight(prep, rt, params, rng, sc, noise)
    return _nonlinear_flight(prep, rt, params, rng, sc, noise)



#: The registered evaluator ``"helicopter"``.
HELICOPTER = Evaluator(
    name="helicopter",
    evaluate=evaluate,
    prepare=prepare,
    parameters=None,          # checked against the design's airframe by `check` (with a "did you mean")
    design_parameters=tuple(DESIGN_PARAMETERS),
    scenarios=SCENARIOS,
    metrics=METRICS,
    check=check,
    cost_s={"linear": 0.02, "nonlinear": 0.08},   # s per flight, measured (docs/campaigns.md)
    description="H-infinity design flown on perturbed helicopters: linear (affine or re-trimmed) or nonlinear 6-DOF",
    input_files=input_files,
)
