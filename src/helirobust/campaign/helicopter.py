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
  :func:`helirobust.heli.uncertainty.sweep_parameters`), and the trim inputs to the same first order. The
  uncertain model is normalized to the range the campaign samples (``PrepareContext.parameters``): each
  parameter is a ``UReal`` about ``p0`` whose ``delta in [-1, 1]`` covers the distribution's bounds
  (:meth:`HelicopterPrepared.affine_plant_terms`), so the prepared loop is an uncertainty model of every
  sampled helicopter (the flights do not depend on the normalization);
* nonlinear simulation: the nominal trim and the heading-heave stabilizer of the nominal linearization
  (:func:`helirobust.heli.nonlinear_sim.heading_heave_stabilizer`; the paper leaves those channels open).

``evaluate`` (per flight, cheap): the perturbed plant is the affine model at the sample's values (linear,
``affine``), the re-trimmed linearization of the perturbed airframe (linear, ``retrim``: exact and about 3
times dearer), or the 6-DOF model of the perturbed airframe (:meth:`Airframe.with_parameters`) flown by the
numba-compiled loop of :func:`helirobust.heli.nonlinear_sim.simulate_nonlinear`. What ``prepare`` returns is
plain data (matrices, names, the trim point and the airframe), so it pickles to any Dask worker; the
``control.StateSpace`` objects and the loop interconnection are rebuilt from it once per process and reused
for every later flight there. The flight's only randomness is the sensor noise, drawn from the engine's
generator of that (sample, scenario) (:func:`helirobust.campaign.spec.flight_seed_sequences`).

Nonlinear trim (``nonlinear_trim``)
    ``"nominal"`` (default): the flight computer holds the nominal trim (it does not know the sample's mass),
    so a perturbed helicopter starts out of equilibrium and its loops (the integral action of the design's
    W1 and of the heading-heave LQI) find the new trim. ``"perturbed"``: each flight starts in the
    equilibrium of its own airframe (one trim per flight).

Metrics
-------
Per tracked channel ``ch`` (``theta``, ``phi`` in hover; ``u``, ``v`` in translation), over the reference
steps of the scenario (step metrics of :func:`helirobust.robust.metrics.step_metrics`; Ogata, *Modern Control
Engineering*, 5th ed., Sec. 5-3), the worst step:

``overshoot_pct[ch]``
    Largest overshoot beyond the new reference, percent of the step.
``rise_time_s[ch]``
    Longest 10-90 % rise time, s (infinite: a step that never reaches 90 %).
``settling_time_s[ch]``
    Longest 2 % settling time (``settling_band``), s (infinite: not settled by the end of its window).
``steady_state_error[ch]``
    Largest ``|r - mean(y)|`` over the last 10 % of a step's window, channel unit.
``iae[ch]``
    ``integral |r - y| dt`` over the whole flight (trapezoidal rule with the reference held over each sample
    period), channel unit x s.

Without a channel: ``overshoot_pct``, ``rise_time_s``, ``settling_time_s`` are the worst over the tracked
channels, so one spec covers a hover and a translation design. A tracked channel the scenario never steps
has NaN step metrics (a spec on it fails; the campaign check refuses such a spec).

The measured output is the paper's ``y + d`` (plant output plus output disturbance, without sensor noise;
``measure = "true"`` takes ``y``), as in :mod:`helirobust.heli.metrics`. A step's window runs from the step to
the next reference change of that channel, and -- with ``windows = "undisturbed"`` (default) -- no further
than the next onset or end of a scenario disturbance: a disturbance is not part of the step response, and a
0.02 rad disturbance in the window of a 0.05 rad step would read as a 40 % overshoot. ``windows = "steps"``
keeps whole windows (the convention of :mod:`helirobust.heli.metrics`).

Per actuator input ``in`` (``delta_a``, ``delta_c``, ... ; the inputs the linear model has, all four in the
nonlinear one):

``peak_command[in]``
    Largest ``|command - trim|``, rad: the controller's command plus the input disturbance, before saturation.
``saturation_time_s[in]``
    Time the command is beyond the actuator limits, s (each controller sample held over one period). A linear
    flight has no limit: it says how long the real actuator would saturate, with the limits taken about the
    flown airframe's trim.
``longest_saturation_s[in]``
    Longest uninterrupted saturation, s.
``trim_input[in]``
    Trim input of the flown airframe at the design's flight condition, rad (linear ``affine``: to first order;
    ``retrim`` and nonlinear ``perturbed``: its own trim; not computed with nonlinear ``nominal`` trim).
``final_input[in]``
    Mean absolute input over the last 10 % of the flight, rad (where the loops have settled).

and ``saturation_time_s`` and ``longest_saturation_s`` without a channel (any input saturated),
``flight_time_s`` (time of the last valid sample, s), and ``gamma`` (the design's H-infinity level, the same
for every flight of a design point).

Exit status: ``completed``, or the simulator's (``diverged``, ``nonfinite``, ``left_validity``:
:class:`helirobust.robust.lsim.ExitStatus`); a flight that did not complete returns only ``flight_time_s``,
``gamma`` and the trim inputs. A trim that fails for a sampled airframe (``retrim``, nonlinear ``perturbed``)
is a :class:`~helirobust.errors.TrimError`: the row is kept with status ``error``.
"""

from __future__ import annotations

import difflib
import math
import numbers
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from ..config import resolve_preset
from ..errors import ConfigError, InputError, SimulationError
from ..heli.airframe import Airframe, load_airframe
from ..heli.design import (DESIGN_DIR, AirframePlant, DesignConfig, load_design, load_design_config,
                           parse_design_config, run_design)
from ..heli.linearize import linearize
from ..heli.nonlinear_sim import LoopController, heading_heave_stabilizer, simulate_nonlinear
from ..heli.scenarios import SCENARIO_DIR, Scenario, load_scenario
from ..heli.signals import INPUTS, NONLINEAR_STATES, R50_STATES
from ..heli.simulate import LoopModel, simulate_linear
from ..heli.trim import TrimPoint, trim
from ..heli.uncertainty import (element_name, model_parameter_names, resolve_parameter, select_subsystem,
                                sweep_parameters)
from ..robust.lsim import ExitStatus
from ..robust.metrics import piecewise_steps, step_metrics
from ..robust.plant import named_ss, reorder
from ..robust.uncertain import UncertainSystem, UReal
from .evaluators import EvaluationContext, Evaluator, PrepareContext

__all__ = [
    "DEFAULT_OPTIONS",
    "DESIGN_PARAMETERS",
    "SCENARIOS",
    "STEP_METRICS",
    "INPUT_METRICS",
    "METRICS",
    "HelicopterOptions",
    "FlightSignals",
    "HelicopterPrepared",
    "parse_options",
    "flight_metrics",
    "prepare",
    "evaluate",
    "check",
    "input_files",
    "HELICOPTER",
]

#: Options (``[options]`` table) and their defaults; ``design`` or ``design_dir`` is required.
DEFAULT_OPTIONS: Mapping[str, Any] = MappingProxyType({
    "design": None,                  # design preset name or absolute path of a design TOML (synthesized)
    "design_dir": None,              # absolute path of a folder written by `helirobust design` (not synthesized)
    "controller": "auto",            # auto | continuous | discrete
    "linear_model": "affine",        # affine | retrim
    "affine_fit_fraction": 0.1,      # relative half step of the central differences of the affine model
    "nonlinear_trim": "nominal",     # nominal | perturbed
    "controller_rate_hz": None,      # Hz: run a continuous controller at this rate (nonlinear default 100 Hz)
    "noise": True,                   # the scenario's sensor noise
    "nominal_noise": False,          # sensor noise on the nominal flight (sample 0) too
    "disturbances": True,            # the scenario's step disturbances
    "duration_s": None,              # s: shorten or lengthen the scenario
    "windows": "undisturbed",        # undisturbed | steps
    "measure": "disturbed",          # disturbed (y + d) | true (y)
    "settling_band": 0.02,           # relative band of the settling time
})

_CHOICES = {"controller": ("auto", "continuous", "discrete"), "linear_model": ("affine", "retrim"),
            "nonlinear_trim": ("nominal", "perturbed"), "windows": ("undisturbed", "steps"),
            "measure": ("disturbed", "true")}
_BOOLS = ("noise", "nominal_noise", "disturbances")

#: Design (sweep) parameters: name -> dotted design-file field (weights of paper Eqs 33-34).
DESIGN_PARAMETERS: Mapping[str, str] = MappingProxyType({
    "w0": "weights.S.w0", "M": "weights.S.M", "A": "weights.S.A",
    "KS_w0": "weights.KS.w0", "KS_M": "weights.KS.M", "KS_A": "weights.KS.A",
    "T_w0": "weights.T.w0", "T_M": "weights.T.M", "T_A": "weights.T.A",
})

#: The shipped scenario presets (by file name; read lazily).
SCENARIOS: tuple[str, ...] = tuple(sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))

#: Step metrics per tracked channel (worst step; ``iae`` over the whole flight).
STEP_METRICS: tuple[str, ...] = ("overshoot_pct", "rise_time_s", "settling_time_s", "steady_state_error", "iae")
#: Metrics per actuator input.
INPUT_METRICS: tuple[str, ...] = ("peak_command", "saturation_time_s", "longest_saturation_s", "trim_input",
                                  "final_input")
_AGGREGATE_STEP = ("overshoot_pct", "rise_time_s", "settling_time_s")
_AGGREGATE_INPUT = ("saturation_time_s", "longest_saturation_s")
_SCALARS = ("flight_time_s", "gamma")
_CHANNELS = tuple(dict.fromkeys(NONLINEAR_STATES + R50_STATES))

#: Every metric key the evaluator may return.
METRICS: tuple[str, ...] = (
    _AGGREGATE_STEP + _AGGREGATE_INPUT + _SCALARS
    + tuple(f"{m}[{c}]" for m in STEP_METRICS for c in _CHANNELS)
    + tuple(f"{m}[{u}]" for m in INPUT_METRICS for u in INPUTS)
)

_FINAL_FRACTION = 0.1            # share of the flight averaged by final_input
_HEADING_HEAVE_INPUTS = ("delta_e", "delta_p")


# ==============================================================================================================
# Options
# ==============================================================================================================


@dataclass(frozen=True)
class HelicopterOptions:
    """The evaluator's ``[options]``, validated, with defaults filled in (see :data:`DEFAULT_OPTIONS`)."""

    design: str | None
    design_dir: str | None
    controller: str
    linear_model: str
    affine_fit_fraction: float
    nonlinear_trim: str
    controller_rate_hz: float | None
    noise: bool
    nominal_noise: bool
    disturbances: bool
    duration_s: float | None
    windows: str
    measure: str
    settling_band: float


def parse_options(options: Mapping[str, Any], source: str | None = None) -> HelicopterOptions:
    """Validate the ``[options]`` table of a campaign for this evaluator.

    Raises
    ------
    ConfigError
        ``options.<key>``: an unknown key, a wrong type, an out-of-range value, neither or both of ``design`` and
        ``design_dir``, or a relative path (the workers of a cluster resolve paths on their own machine).
    """
    out = dict(DEFAULT_OPTIONS)
    for key, value in options.items():
        where = f"options.{key}"
        if key not in DEFAULT_OPTIONS:
            close = difflib.get_close_matches(key, list(DEFAULT_OPTIONS), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(where, f"unknown option of evaluator 'helicopter'{hint}; known: "
                                     f"{', '.join(DEFAULT_OPTIONS)}", source)
        if key in _CHOICES:
            if value not in _CHOICES[key]:
                raise ConfigError(where, f"must be one of {', '.join(_CHOICES[key])}, got {value!r}", source)
        elif key in _BOOLS:
            if not isinstance(value, bool):
                raise ConfigError(where, f"must be true or false, got {value!r}", source)
        elif key in ("design", "design_dir"):
            if not isinstance(value, str) or not value.strip():
                raise ConfigError(where, f"must be a non-empty string, got {value!r}", source)
        else:
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise ConfigError(where, f"must be a finite number, got {value!r}", source)
            value = float(value)
            if key == "affine_fit_fraction" and not 0.0 < value < 1.0:
                raise ConfigError(where, f"must lie strictly between 0 and 1 (0.1 for +-10 %), got {value:g}", source)
            if key == "settling_band" and not 0.0 < value < 1.0:
                raise ConfigError(where, f"must lie strictly between 0 and 1 (0.02 for 2 %), got {value:g}", source)
            if key in ("controller_rate_hz", "duration_s") and not value > 0.0:
                raise ConfigError(where, f"must be positive, got {value:g}", source)
        out[key] = value
    if (out["design"] is None) == (out["design_dir"] is None):
        raise ConfigError("options.design", "give exactly one of design (a design preset such as 'hover', or the "
                                            "absolute path of a design file: synthesized for the campaign) and "
                                            "design_dir (the absolute path of a folder written by "
                                            "'helirobust design --out DIR')", source)
    design = out["design"]
    if design is not None and ("/" in design or design.endswith(".toml")) and not Path(design).is_absolute():
        raise ConfigError("options.design", f"{design!r} is a relative path; give an absolute path (a cluster's "
                                            "workers resolve it on their own machine) or a preset name", source)
    if out["design_dir"] is not None and not Path(out["design_dir"]).is_absolute():
        raise ConfigError("options.design_dir", f"{out['design_dir']!r} is a relative path; give an absolute path "
                                                "(a cluster's workers resolve it on their own machine)", source)
    return HelicopterOptions(**out)


# ==============================================================================================================
# Metrics of one flight (pure arrays; no simulation)
# ==============================================================================================================


@dataclass(frozen=True)
class FlightSignals:
    """The histories of one flight that its metrics are computed from (deviations from the flown trim).

    Attributes
    ----------
    t : ndarray (n,)
        Sample times, s, uniform with step ``dt``; up to the last valid sample.
    dt : float
        Sample period, s. A command holds over one period (zero-order hold).
    t_final : float
        Intended end of the flight, s (the end of the last step's window).
    references : dict of str to ndarray (n,)
        Reference of each tracked channel (piecewise constant, 0 = trim before the first step).
    outputs : dict of str to ndarray (n,)
        The regulated output of each tracked channel (``y + d`` or ``y``).
    commands : dict of str to ndarray (n,)
        Command of each actuator input before saturation, deviation from the trim, rad.
    saturated : dict of str to ndarray of bool (n,)
        Whether the command is beyond the actuator limits.
    applied : dict of str to ndarray (n,)
        Absolute input the helicopter receives, rad (for ``final_input``).
    cuts : tuple of float
        Times that end a step's window early (disturbance onsets and ends), s.
    """

    t: np.ndarray
    dt: float
    t_final: float
    references: Mapping[str, np.ndarray]
    outputs: Mapping[str, np.ndarray]
    commands: Mapping[str, np.ndarray]
    saturated: Mapping[str, np.ndarray]
    applied: Mapping[str, np.ndarray]
    cuts: tuple[float, ...] = ()


def _longest_run(flags: np.ndarray) -> int:
    """Length of the longest run of True in a boolean array."""
    if not flags.any():
        return 0
    padded = np.concatenate([[False], flags, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return int((edges[1::2] - edges[0::2]).max())


def flight_metrics(signals: FlightSignals, *, settling_band: float = 0.02) -> dict[str, float]:
    """Metrics of one completed flight (definitions in the module docstring).

    Parameters
    ----------
    signals : FlightSignals
    settling_band : float
        Relative band of the settling time (0.02: 2 %).

    Returns
    -------
    dict of str to float
        Keys ``metric[channel]`` for every tracked channel and input of ``signals``, and the aggregates.
        Undefined values are NaN; "never" (a rise or a settling that does not happen in its window) is infinity.
    """
    t = np.asarray(signals.t, dtype=float)
    out: dict[str, float] = {}
    worst = {m: [] for m in _AGGREGATE_STEP}
    cuts = np.asarray(sorted(signals.cuts), dtype=float)
    for ch, r in signals.references.items():
        y = np.asarray(signals.outputs[ch], dtype=float)
        r = np.asarray(r, dtype=float)
        steps = piecewise_steps(t, r, initial=0.0)
        per = {m: [] for m in ("overshoot_pct", "rise_time_s", "settling_time_s", "steady_state_error")}
        for s in steps:
            t_end = signals.t_final if s.index == len(steps) - 1 else s.t_end
            inside = cuts[(cuts > s.t0) & (cuts <= t_end)]
            if inside.size:  # end on the last sample before the disturbance acts (it adds to y + d at once)
                before = t[t < inside[0]]
                t_end = float(before[-1])
            if t_end - s.t0 < 2.0 * signals.dt:  # no window to measure a response on
                continue
            m = step_metrics(t, y, t0=s.t0, y0=s.y0, y_final_ref=s.y_final, t_end=t_end, settling_band=settling_band)
            rise, settle = m.rise_time_s, m.settling_time_s
            if m.complete:  # undefined on a whole window means it never happened in it
                rise = math.inf if math.isnan(rise) else rise
                settle = math.inf if math.isnan(settle) else settle
            per["overshoot_pct"].append(m.overshoot_pct)
            per["rise_time_s"].append(rise)
            per["settling_time_s"].append(settle)
            per["steady_state_error"].append(abs(m.steady_state_error))
        for name, values in per.items():
            v = float(np.max(values)) if values else math.nan
            out[f"{name}[{ch}]"] = v
            if name in worst and values:
                worst[name].append(v)
        # the reference holds over each period (it steps at a sample), the output is continuous: trapezoids
        # of |r_k - y| over [t_k, t_k+1] with r_k held, exact for the reference's jumps
        r_held = r[:-1]
        out[f"iae[{ch}]"] = float(np.sum(0.5 * (np.abs(r_held - y[:-1]) + np.abs(r_held - y[1:])) * np.diff(t)))
    for name, values in worst.items():
        out[name] = float(np.max(values)) if values else math.nan
    any_sat = np.zeros(max(t.size - 1, 0), dtype=bool)
    for u, cmd in signals.commands.items():
        sat = np.asarray(signals.saturated[u], dtype=bool)[:-1]  # the last sample holds over no period
        any_sat |= sat
        out[f"peak_command[{u}]"] = float(np.max(np.abs(cmd))) if len(cmd) else math.nan
        out[f"saturation_time_s[{u}]"] = float(sat.sum()) * signals.dt
        out[f"longest_saturation_s[{u}]"] = _longest_run(sat) * signals.dt
    out["saturation_time_s"] = float(any_sat.sum()) * signals.dt
    out["longest_saturation_s"] = _longest_run(any_sat) * signals.dt
    n_final = max(1, int(round(_FINAL_FRACTION * t.size)))
    for u, a in signals.applied.items():
        out[f"final_input[{u}]"] = float(np.mean(np.asarray(a, dtype=float)[-n_final:]))
    return out


def _cuts(scenario: Scenario) -> tuple[float, ...]:
    times = set()
    for d in scenario.disturbances:
        times.add(float(d.time_s))
        if d.end_time_s is not None:
            times.add(float(d.end_time_s))
    return tuple(sorted(times))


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

    def heading_heave(self) -> LoopController | bool:
        if self.prep.heading_heave is None:
            return False
        if self._heading_heave is None:
            self._heading_heave = LoopController(self.prep.heading_heave.statespace(), name="heading_heave")
        return self._heading_heave


# ==============================================================================================================
# prepare
# ==============================================================================================================


def _design_config(opts: HelicopterOptions, point: Mapping[str, float]) -> DesignConfig:
    """The design file of a design point: the preset or file, the point's weights, and no discrete synthesis
    when only the continuous controller flies."""
    cfg = load_design_config(opts.design)
    if point:
        cfg = cfg.with_values({DESIGN_PARAMETERS[k]: float(v) for k, v in point.items()})
    if opts.controller == "continuous" and cfg.synthesis.sample_time_s is not None:
        data = cfg.to_dict()
        del data["synthesis"]["sample_time_s"]
        cfg = parse_design_config(data, source=cfg.source, base_dir=cfg.base_dir, default_name=cfg.name)
    return cfg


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


def _stacked(sys) -> np.ndarray:
    return np.block([[np.asarray(sys.A, float), np.asarray(sys.B, float)],
                     [np.asarray(sys.C, float), np.asarray(sys.D, float)]])


def prepare(design: Mapping[str, float], context: PrepareContext) -> HelicopterPrepared:
    """The design point's controller, plant, affine model and stabilizer (module docstring).

    Raises
    ------
    TrimError, LinearizationError, AssumptionError, SynthesisError, TimeLimitError
        The design point cannot be synthesized, or a perturbed airframe of the affine fit cannot be trimmed:
        the engine marks its flights ``design_failed``.
    """
    opts = parse_options(context.options)
    if opts.design_dir is not None:
        ld = load_design(opts.design_dir)
        cfg, G, tp = ld.config, ld.model, ld.trim_point()
        af = ld.airframe()
        K = _controller_choice(opts, ld.controller, ld.controller_discrete, cfg.name)
        gamma = float(ld.summary["discrete"]["gamma"] if K is ld.controller_discrete else ld.summary["gamma"])
    else:
        cfg = _design_config(opts, design)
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
                S_hi = _stacked(reorder(select_subsystem(hi.sys, subsystem), list(G.input_labels),
                                        list(G.output_labels)))
                S_lo = _stacked(reorder(select_subsystem(lo.sys, subsystem), list(G.input_labels),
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
    if context.simulation == "nonlinear" and not set(_HEADING_HEAVE_INPUTS) & set(K.output_labels):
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
                        cuts=_cuts(scenario) if opts.windows == "undisturbed" else ())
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
    raw = simulate_nonlinear(af, scenario, [rt.loop_controller()], trim_point=tp, rng=rng if noise else None,
                             heading_heave=rt.heading_heave(), controller_rate_hz=rate, noise=noise,
                             duration_s=opts.duration_s)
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
                        cuts=_cuts(scenario) if opts.windows == "undisturbed" else ())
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


# ==============================================================================================================
# check: everything a run would trip over, before any work
# ==============================================================================================================


def _channel_of(key: str) -> tuple[str, str | None]:
    metric, sep, rest = key.partition("[")
    return (metric, rest[:-1]) if sep else (metric, None)


def _check_metric(metric: str, channel: str | None, where: str, source, *, tracked, inputs, simulation: str,
                  opts: HelicopterOptions, trimmed: bool) -> None:
    if metric in STEP_METRICS and channel is not None and channel not in tracked:
        raise ConfigError(where, f"the design tracks {', '.join(tracked)}, not {channel!r}; step metrics exist for "
                                 "tracked channels only", source)
    if metric in INPUT_METRICS and channel is not None:
        if metric == "trim_input":
            if not trimmed:
                raise ConfigError(where, "the design's airframe has no trim (an identified model): no trim_input",
                                  source)
            if simulation == "nonlinear" and opts.nonlinear_trim == "nominal":
                raise ConfigError(where, "trim_input is the trim of the flown airframe, computed only with "
                                         "options.nonlinear_trim = 'perturbed' in a nonlinear campaign (use "
                                         "final_input for the settled input)", source)
        elif channel not in inputs:
            raise ConfigError(where, f"the {simulation} flights have the inputs {', '.join(inputs)}, not "
                                     f"{channel!r}", source)


def _has_step(scenario: Scenario, channel: str, offsets: Mapping[str, float] | None) -> bool:
    t = scenario.time_grid()
    r = scenario.reference_matrix(t, [channel], offsets=dict(offsets or {}))[:, 0]
    return len(piecewise_steps(t, r, initial=0.0)) > 0


def check(campaign) -> None:
    """Refuse, before any work, a campaign this evaluator cannot run as written.

    Checks the options (:func:`parse_options`), the design (readable, on an airframe, with a discrete
    controller where one is asked for), the uncertain parameters (each an airframe parameter by its element
    name, :func:`helirobust.heli.uncertainty.element_name`: ``mass``, ``I_xx``, ``K_beta``, ``main_rotor_R``, ...,
    once each, and every value its distribution can take a valid airframe), the scenarios (references only on tracked channels; in nonlinear flights, output disturbances
    only on measured channels), the specs and the sweep objective (channels the design tracks or inputs the
    flights have, a step of that channel in every scenario the spec applies to) and the sweep's design points
    (each a valid design file).

    Raises
    ------
    ConfigError
        Naming the campaign field: ``options.<key>``, ``parameters.<name>``, ``campaign.scenarios[i]``,
        ``campaign.simulation``, ``specs[i].channel``, ``sweep.grid.<name>`` / ``sweep.points[i].<name>``.
    """
    src = campaign.source
    opts = parse_options(campaign.options, src)
    if opts.design_dir is not None:
        if campaign.sweep is not None:
            raise ConfigError("sweep", "a sweep synthesizes each design point from a design file: give "
                                       "options.design, not options.design_dir", src)
        ld = load_design(opts.design_dir)
        cfg, has_discrete = ld.config, ld.controller_discrete is not None
    else:
        try:
            cfg = load_design_config(opts.design)
        except ConfigError as exc:
            raise ConfigError("options.design", f"{exc.field}: {exc.reason}", src) from None
        has_discrete = cfg.synthesis.sample_time_s is not None
    if opts.controller == "discrete" and not has_discrete:
        raise ConfigError("options.controller", f"design {cfg.name!r} has no discrete controller (no "
                                                "synthesis.sample_time_s); use 'continuous' or 'auto'", src)
    plant = cfg.plant
    af = None
    if isinstance(plant, AirframePlant):
        af = load_airframe(plant.airframe)
        af = af.with_mass(plant.mass) if plant.mass is not None else af
    sim = campaign.simulation
    if sim == "nonlinear" and (af is None or af.kind != "nonlinear"):
        raise ConfigError("campaign.simulation", f"design {cfg.name!r} is not on a nonlinear airframe (it is on "
                                                 f"{'a plant file' if af is None else af.name!r}); fly it with "
                                                 "simulation = 'linear'", src)
    will_be_discrete = opts.controller == "discrete" or (opts.controller == "auto" and has_discrete)
    if opts.controller_rate_hz is not None and will_be_discrete:
        dt = cfg.synthesis.sample_time_s
        if not math.isclose(1.0 / opts.controller_rate_hz, dt, rel_tol=1e-9):
            raise ConfigError("options.controller_rate_hz", f"the discrete controller runs at {1 / dt:g} Hz, not "
                                                            f"{opts.controller_rate_hz:g}; drop the option or use "
                                                            "controller = 'continuous'", src)
    # uncertain parameters
    seen: dict[str, str] = {}
    for par in campaign.parameters:
        where = f"parameters.{par.name}"
        if af is None:
            raise ConfigError(where, f"design {cfg.name!r} is on a plant file: it has no airframe parameters to "
                                     "perturb", src)
        try:
            dotted = resolve_parameter(af, par.name, where, src)
        except ConfigError as exc:
            known = [element_name(af, p) for p in model_parameter_names(af)]
            close = difflib.get_close_matches(par.name, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(where, f"{exc.reason}{hint}", src) from None
        if dotted in seen:
            raise ConfigError(where, f"{dotted} is already uncertain as {seen[dotted]!r}", src)
        seen[dotted] = par.name
        for bound in (par.lower, par.upper):
            if not math.isfinite(bound):
                raise ConfigError(where, f"the distribution reaches {bound:g}; a physical parameter needs a "
                                         "bounded range (truncate the normal distribution)", src)
            try:
                af.with_parameter(dotted, bound)
            except InputError as exc:
                raise ConfigError(where, f"the range reaches {bound:g}, which the airframe rejects: {exc.reason}",
                                  src) from None
        if sim == "linear" and opts.linear_model == "affine":
            p0 = af.parameter(dotted)
            if p0 == 0.0:
                raise ConfigError(where, f"{dotted} is 0 on the design's airframe, so the affine model's relative "
                                         "step is empty; use options.linear_model = 'retrim'", src)
            for s in (-1.0, 1.0):
                v = p0 + s * abs(p0) * opts.affine_fit_fraction
                try:
                    af.with_parameter(dotted, v)
                except InputError as exc:
                    raise ConfigError("options.affine_fit_fraction", f"takes {dotted} to {v:g}, which the "
                                                                     f"airframe rejects ({exc.reason}); use a "
                                                                     "smaller fraction", src) from None
    if len(campaign.parameters) > 1:
        dotted_all = {resolve_parameter(af, p.name): p for p in campaign.parameters}
        for corner in ("lower", "upper"):
            try:
                af.with_parameters({d: getattr(p, corner) for d, p in dotted_all.items()})
            except InputError as exc:
                raise ConfigError(f"parameters.{campaign.parameters[0].name}",
                                  f"with every parameter at its {corner} bound the airframe is not physical: "
                                  f"{exc.reason}", src) from None
    # scenarios
    tracked = tuple(cfg.tracking.tracked)
    measured = set(tracked) | set(cfg.tracking.measurements)
    scenarios = {}
    for i, name in enumerate(campaign.scenarios):
        sc = load_scenario(name)
        scenarios[name] = sc
        extra = [ch for ch in sc.tracked if ch not in tracked]
        if extra:
            raise ConfigError(f"campaign.scenarios[{i}]", f"scenario {name!r} has references on {', '.join(extra)} "
                                                          f"but design {cfg.name!r} tracks {', '.join(tracked)}; "
                                                          "choose a scenario made for the design", src)
        if sim == "nonlinear" and opts.disturbances:
            unseen = sorted({d.channel for d in sc.disturbances if d.entry == "output" and d.channel not in measured})
            if unseen:
                raise ConfigError(f"campaign.scenarios[{i}]", f"scenario {name!r} has output disturbances on "
                                                              f"{', '.join(unseen)}, which design {cfg.name!r} does "
                                                              "not measure; set options.disturbances = false or "
                                                              "choose another scenario", src)
    # specs and objective
    inputs = tuple(INPUTS) if sim == "nonlinear" else tuple(plant.controls)
    trimmed = af is not None and af.kind == "nonlinear"
    offsets_cache: dict[str, float] | None = None

    def offsets() -> dict[str, float]:
        nonlocal offsets_cache
        if offsets_cache is None:
            tp = trim(af, speed=plant.speed, direction=plant.direction_deg, climb=plant.climb) if trimmed else None
            offsets_cache = dict(tp.states) if tp is not None else {}
        return offsets_cache

    def needs_steps(metric: str, channel: str | None, applies, where: str) -> None:
        if metric not in STEP_METRICS or metric == "iae":
            return
        for name in applies:
            sc = scenarios[name]
            chans = [channel] if channel is not None else [c for c in tracked if c in sc.tracked]
            off = offsets() if sc.references_absolute else None
            if not any(c in sc.tracked and _has_step(sc, c, off) for c in chans):
                what = f"a step of {channel}" if channel else "a reference step"
                raise ConfigError(where, f"scenario {name!r} has no {what}, so {metric} is undefined there; "
                                         "restrict the spec with scenarios = [...]", src)

    for i, s in enumerate(campaign.specs):
        if s.is_status:
            continue
        kw = dict(tracked=tracked, inputs=inputs, simulation=sim, opts=opts, trimmed=trimmed)
        _check_metric(s.metric, s.channel, f"specs[{i}].channel", src, **kw)
        needs_steps(s.metric, s.channel, s.scenarios or campaign.scenarios, f"specs[{i}].metric")
    if campaign.sweep is not None:
        obj = campaign.sweep.objective
        _check_metric(obj.metric, obj.channel, "sweep.objective.channel", src, tracked=tracked, inputs=inputs,
                      simulation=sim, opts=opts, trimmed=trimmed)
        needs_steps(obj.metric, obj.channel, campaign.scenarios, "sweep.objective.metric")
        sw = campaign.sweep
        for k in range(len(sw.points)):
            point = sw.point(k)
            try:
                _design_config(opts, point)
            except ConfigError as exc:
                name = next((n for n, f in DESIGN_PARAMETERS.items() if f == exc.field and n in point),
                            next(iter(point)))
                where = f"sweep.grid.{name}" if sw.kind == "grid" else f"sweep.points[{k}].{name}"
                raise ConfigError(where, f"design point {k} {point} gives an invalid design: {exc.field}: "
                                         f"{exc.reason}", src) from None


#: Files of a folder written by ``helirobust design --out DIR`` that :func:`helirobust.heli.design.load_design`
#: reads (the optional ones when present).
_DESIGN_FOLDER_FILES = ("design.toml", "design.json", "controller.json", "plant.json", "model.json", "trim.json",
                        "controller_discrete.json", "plant_discrete.json")


def input_files(campaign) -> dict[str, Path]:
    """The files whose content determines the rows besides the campaign file (``Evaluator.input_files``).

    The design file (``options.design``: a preset's file or the given path) or the files of the design folder
    (``options.design_dir``), the airframe file (or plant file) the design names, and the file of each of the
    campaign's scenarios. The engine hashes their contents into the fingerprint, so a resume after one of
    them was edited is refused.

    Returns
    -------
    dict of str to Path
        Label (for messages) -> file.
    """
    opts = parse_options(campaign.options, campaign.source)
    files: dict[str, Path] = {}
    if opts.design_dir is not None:
        folder = Path(opts.design_dir)
        for name in _DESIGN_FOLDER_FILES:
            if (folder / name).is_file():
                files[f"design folder file {name} (options.design_dir)"] = folder / name
        cfg = load_design_config(folder / "design.toml")
    else:
        try:
            path = resolve_preset(opts.design, DESIGN_DIR, "design")
        except ConfigError as exc:
            raise ConfigError("options.design", exc.reason, campaign.source) from None
        files["design file (options.design)"] = path
        cfg = load_design_config(path)
    if isinstance(cfg.plant, AirframePlant):
        files["airframe file (plant.airframe of the design)"] = Path(load_airframe(cfg.plant.airframe).path)
    else:
        files["plant file (plant.file of the design)"] = Path(cfg.plant.path)
    for name in campaign.scenarios:
        files[f"scenario file {name!r}"] = resolve_preset(name, SCENARIO_DIR, "scenario")
    return files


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
