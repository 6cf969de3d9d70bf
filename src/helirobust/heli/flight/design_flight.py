"""A design's controller flown on the nonlinear model: its histories under the linear loop's names, the linear
sampled-data prediction beside it, and the check flights of the robustness analysis.

:func:`simulate_nonlinear_design` flies the controller of a :class:`~helirobust.heli.loop_model.LoopModel` on the
X-Cell's 6-DOF model (:func:`helirobust.heli.flight.simulate_nonlinear`: discrete at 100 Hz by default,
saturation, servos, noise, the heading-heave stabilizer) and returns its histories under the same names as
:func:`helirobust.heli.closed_loop.simulate_linear`; :func:`compare_linear_nonlinear` puts the linear
sampled-data prediction with the very same noise beside it; :func:`check_flight_hook` is the time-domain hook
of :func:`helirobust.heli.robustness.analyze_design`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ...errors import ConfigError, InputError, UnsupportedError
from ...robust.named_signals import named, readonly
from ...robust.plant import named_ss
from ..airframe import Airframe
from ..closed_loop import simulate_linear
from ..loop_model import LoopModel, loop_from_design, sample_time_of
from ..closed_loop_results import ClosedLoopResult
from ..robustness import TimeDomainCheck
from ..design import LoadedDesign
from ..scenarios import Scenario
from ..signals import INPUTS, NONLINEAR_STATES
from ..trim import TrimPoint, trim
from .api import simulate_nonlinear
from .controllers import LoopController
from .linear_comparison import LinearComparison, compare_with_linear
from .loop_setup import DEFAULT_CONTROLLER_RATE_HZ
from .results import NonlinearResult

__all__ = [
    "CHECK_FLIGHT_S",
    "sensor_delay_source",
    "DEFAULT_NONLINEAR_RATE_HZ",
    "NonlinearRun",
    "LinearNonlinearComparison",
    "simulate_nonlinear_design",
    "loop_at_mass",
    "compare_linear_nonlinear",
    "check_flight_hook",
    "default_check_scenario",
]

#: Default controller rate of the nonlinear bridge, Hz (the flight computer's 100 Hz).
DEFAULT_NONLINEAR_RATE_HZ = DEFAULT_CONTROLLER_RATE_HZ

#: Name of the design's controller inside the nonlinear loop (its outputs are ``K.<input>`` there).
_NL_CONTROLLER = "K"


@dataclass(frozen=True)
class NonlinearRun:
    """A nonlinear flight of the design: the histories under the linear run's names, and the simulator's own
    result (:class:`helirobust.heli.flight.NonlinearResult`: absolute states, commands, advance ratio)."""

    result: ClosedLoopResult
    raw: NonlinearResult


@dataclass(frozen=True)
class LinearNonlinearComparison:
    """The nonlinear flight beside the linear sampled-data prediction of the same loop, noise and scenario.

    Attributes
    ----------
    linear, nonlinear : ClosedLoopResult
    comparison : helirobust.heli.flight.LinearComparison
        Per channel (plant outputs and plant inputs), max and RMS of nonlinear minus linear over the nonlinear
        run's samples.
    raw : NonlinearResult
    """

    linear: ClosedLoopResult
    nonlinear: ClosedLoopResult
    comparison: LinearComparison
    raw: NonlinearResult

    def summary(self) -> list[dict]:
        return self.comparison.summary()


def _nonlinear_ready(loop: LoopModel) -> tuple[Airframe, TrimPoint]:
    if loop.airframe is None or loop.trim_point is None:
        raise InputError("loop", f"design {loop.name!r} has no airframe and trim point: the nonlinear simulation "
                                 "needs both (a design on a nonlinear airframe such as xcell60)")
    if loop.airframe.kind != "nonlinear":
        raise UnsupportedError("airframe", f"'{loop.airframe.name}' is a linear-only airframe: it has no nonlinear "
                                           "model to fly")
    for ch in loop.measured + loop.plant_outputs:
        if ch not in NONLINEAR_STATES:
            raise UnsupportedError("plant.outputs", f"{ch!r} is not a state of the nonlinear model "
                                                    f"({', '.join(NONLINEAR_STATES)})")
    for c in loop.plant_inputs:
        if c not in INPUTS:
            raise UnsupportedError("plant.inputs", f"{c!r} is not an airframe input ({', '.join(INPUTS)})")
    return loop.airframe, loop.trim_point


def _state_deviation(raw: NonlinearResult, name: str) -> np.ndarray:
    """A design-model state on the nonlinear flight: a model state, or a servo state of a design made with the
    servos (``servo_<input>``: the servo position, which the flight records as the applied input;
    ``servo_rate_<input>``: its rate, by central differences)."""
    if name.startswith("servo_rate_") and name[len("servo_rate_"):] in INPUTS:
        x = raw.deviation(name[len("servo_rate_"):])
        return np.gradient(x, raw.t) if x.size > 1 else np.zeros_like(x)
    if name.startswith("servo_") and name[len("servo_"):] in INPUTS:
        return raw.deviation(name[len("servo_"):])
    return raw.deviation(name)


def _from_nonlinear(loop: LoopModel, raw: NonlinearResult, n_requested: int,
                    label: str = "nonlinear") -> ClosedLoopResult:
    n = raw.n_samples
    ys, me, tr, ctl = loop.plant_outputs, loop.measured, loop.tracked, loop.plant_inputs
    cmd = tuple(loop.controller.output_labels)
    kname = _NL_CONTROLLER
    ref = np.column_stack([raw.references[ch] if ch in raw.references else np.zeros(n) for ch in tr]) \
        if tr else np.zeros((n, 0))
    meas = np.column_stack([raw.measurements[ch] for ch in me])
    ti = raw.trim.inputs
    states = tuple(loop.plant.state_labels) if loop.plant.nstates else ()
    return ClosedLoopResult(
        t=readonly(raw.t, copy=True), references=named(tr, ref, copy=True),
        outputs=named(ys, np.column_stack([raw.deviation(y) for y in ys]), copy=True),
        states=named(states, np.column_stack([_state_deviation(raw, s) for s in states]) if states
                      else np.zeros((n, 0)), copy=True),
        controls=named(cmd, np.column_stack([raw.controller_outputs[f"{kname}.{c}"] for c in cmd]), copy=True),
        applied_inputs=named(ctl, np.column_stack([raw.deviation(c) for c in ctl]), copy=True),
        measurements=named(me, meas, copy=True),
        errors=named(tr, ref - meas[:, [me.index(x) for x in tr]] if tr else np.zeros((n, 0)), copy=True),
        output_disturbances=named(me, np.column_stack([raw.output_disturbances[ch] for ch in me]), copy=True),
        noise=named(me, np.column_stack([raw.noise[ch] for ch in me]), copy=True),
        input_disturbances=named(ctl, np.column_stack([raw.input_disturbances[c] for c in ctl]), copy=True),
        saturated=named(ctl, np.column_stack([raw.saturated[c] for c in ctl]), copy=True),
        saturated_fraction={c: float(raw.saturated_fraction[c]) for c in ctl},
        status=raw.status, reason=raw.reason, kind="nonlinear", scenario=raw.scenario, label=label, deltas=None,
        dt=1.0 / raw.controller_rate_hz, sampled_data=True, controller_rate_hz=float(raw.controller_rate_hz),
        trim_states=dict(raw.trim.states), trim_inputs={c: float(ti[c]) for c in INPUTS},
        input_limits=dict(loop.input_limits), n_requested=int(n_requested), notes=(), design=loop.name)


def loop_at_mass(loop: LoopModel, mass_kg: float) -> LoopModel:
    """The same loop flown by a helicopter of mass ``mass_kg``, re-trimmed at the design's flight condition.

    The controller and its design model stay; the nonlinear airframe gets the new mass (inertias kept, as the
    paper's mass uncertainty) and the flight starts from, and measures deviations about, that airframe's own
    trim (:func:`helirobust.heli.trim.trim` at the design trim's speed, direction and climb rate).

    Raises
    ------
    InputError
        A nonpositive mass, or a loop without a nonlinear airframe and trim point.
    """
    af, tp = _nonlinear_ready(loop)
    if not (isinstance(mass_kg, (int, float)) and math.isfinite(mass_kg) and mass_kg > 0):
        raise InputError("mass_kg", f"must be a positive mass in kg, got {mass_kg!r}")
    af_m = af.with_mass(float(mass_kg))
    tp_m = trim(af_m, speed=tp.speed, direction=tp.direction_deg, climb=tp.climb)
    return dataclasses.replace(loop, airframe=af_m, trim_point=tp_m)


def sensor_delay_source(loop: LoopModel, scenario: Scenario, sensor_delay_s=None) -> tuple[object, str]:
    """The sensor delay a nonlinear flight of ``loop`` on ``scenario`` uses, and where it comes from.

    Precedence: the caller's ``sensor_delay_s`` (``simulate --sensor-delay``), else the scenario's
    ``[sensor_delay]`` when it names any delay, else the design file's ``[sensors] delay_s``
    (``loop.sensor_delay_s``), else none.

    Returns
    -------
    (delay, source)
        ``delay`` for :func:`helirobust.heli.flight.simulate_nonlinear` ``sensor_delay_s`` (None: the
        scenario's own, possibly none); ``source`` one of ``"caller"``, ``"scenario"``, ``"design"``, ``"none"``.
    """
    if sensor_delay_s is not None:
        return sensor_delay_s, "caller"
    sd = scenario.sensor_delay
    if sd.seconds > 0 or any(v > 0 for v in sd.channels.values()):
        return None, "scenario"
    if loop.sensor_delay_s is not None:
        return float(loop.sensor_delay_s), "design"
    return None, "none"


def simulate_nonlinear_design(loop: LoopModel, scenario: Scenario, rng: np.random.Generator | None = None, *,
                              controller_rate_hz: float = DEFAULT_NONLINEAR_RATE_HZ, **kwargs) -> NonlinearRun:
    """Fly the design's controller on the nonlinear 6-DOF model (the X-Cell) on a scenario.

    The controller runs as designed, in discrete time at ``controller_rate_hz`` (a continuous one as its ZOH
    equivalent, :class:`helirobust.heli.flight.LoopController`), on deviations about the design's trim,
    with saturation, second-order servos and sensor noise; the heading-heave channels get the simulator's
    stabilizer (the paper leaves them open).

    Parameters
    ----------
    loop : LoopModel
        With its ``airframe`` (nonlinear) and ``trim_point``.
    scenario : Scenario
    rng : numpy.random.Generator, optional
        Sensor noise (required when the scenario has noise, unless ``noise=False``).
    controller_rate_hz : float
        Default 100 Hz.
    **kwargs
        Passed to :func:`helirobust.heli.flight.simulate_nonlinear` (``saturate``, ``servo``,
        ``servo_lag``, ``noise``, ``step_s``, ``duration_s``, ``limits``, ``heading_heave``,
        ``initial_deviation``, ``sensor_delay_s``, ``velocity_hold``). Without ``sensor_delay_s`` (or with None)
        the delay is the scenario's, else the design's (:func:`sensor_delay_source`);
        ``raw.settings["sensor_delay"]["source"]`` says which. ``velocity_hold`` defaults to the loop's (the
        design's ``[velocity_hold]``); None flies the design's controller alone.

    Returns
    -------
    NonlinearRun
        ``result`` has the linear run's signal names (outputs are deviations of the same channels).
    """
    af, tp = _nonlinear_ready(loop)
    if not isinstance(scenario, Scenario):
        raise InputError("scenario", f"expected a Scenario, got {type(scenario).__name__}")
    untracked = [ch for ch in scenario.tracked if ch not in loop.tracked]
    if untracked:
        raise ConfigError("scenario.reference", f"scenario {scenario.name!r} has references on {untracked} but the "
                                                f"controller of {loop.name!r} tracks {list(loop.tracked)}")
    kdt = sample_time_of(loop.controller)
    K = loop.controller
    if kdt is True:
        K = named_ss(K.A, K.B, K.C, K.D, 1.0 / float(controller_rate_hz), inputs=K.input_labels,
                     outputs=K.output_labels, states=K.state_labels if K.nstates else None)
    ctrl = LoopController(K, name=_NL_CONTROLLER)
    delay, source = sensor_delay_source(loop, scenario, kwargs.pop("sensor_delay_s", None))
    kwargs.setdefault("velocity_hold", loop.velocity_hold)
    raw = simulate_nonlinear(af, scenario, ctrl, trim_point=tp, rng=rng, controller_rate_hz=controller_rate_hz,
                             sensor_delay_s=delay, **kwargs)
    raw = dataclasses.replace(raw, settings={**raw.settings,
                                             "sensor_delay": {**raw.settings["sensor_delay"], "source": source}})
    duration = float(kwargs.get("duration_s") or scenario.duration_s)
    n_requested = int(round(duration * float(controller_rate_hz))) + 1
    return NonlinearRun(result=_from_nonlinear(loop, raw, n_requested), raw=raw)


def compare_linear_nonlinear(loop: LoopModel, scenario: Scenario, rng: np.random.Generator | None = None, *,
                             controller_rate_hz: float = DEFAULT_NONLINEAR_RATE_HZ, noise: bool = True,
                             **kwargs) -> LinearNonlinearComparison:
    """The nonlinear flight and the linear sampled-data loop at the same rate, with the same noise realization.

    The linear prediction has no saturation and no servo: where the two part is where those (and the
    nonlinearity of the model) matter.

    Parameters
    ----------
    loop, scenario, rng, controller_rate_hz, noise, **kwargs
        As :func:`simulate_nonlinear_design`.

    Returns
    -------
    LinearNonlinearComparison
        Differences on every plant output and plant input.
    """
    run = simulate_nonlinear_design(loop, scenario, rng, controller_rate_hz=controller_rate_hz, noise=noise,
                                    **kwargs)
    duration = kwargs.get("duration_s")
    lin = simulate_linear(loop, scenario, None, controller_rate_hz=controller_rate_hz, duration_s=duration,
                          noise_signals=run.raw.noise if noise else None, noise=noise)
    n = run.raw.n_samples
    prediction = {}
    for name, col in {**lin.outputs.as_dict(), **lin.applied_inputs.as_dict()}.items():
        # same grid k / rate; a linear run that stopped first is compared where it exists (NaN beyond)
        full = np.full(max(n, col.size), np.nan)
        full[:col.size] = col
        prediction[name] = full[:n]
    cmp_ = compare_with_linear(run.raw, prediction)
    return LinearNonlinearComparison(linear=lin, nonlinear=run.result, comparison=cmp_, raw=run.raw)


# --------------------------------------------------------------------------------------------------------------
# Nonlinear check flights for the analysis (its time-domain hook)
# --------------------------------------------------------------------------------------------------------------

#: Length of the analysis's nonlinear check flights (s), quick and full.
CHECK_FLIGHT_S = {True: 8.0, False: 20.0}


def default_check_scenario(tracked) -> str:
    """The realistic scenario of a design's check flights: ``hover-small`` (attitude) or ``translation-small``
    (velocity).

    Raises
    ------
    InputError
        (field ``--scenario``) for tracked outputs that are neither attitudes nor velocities.
    """
    t = set(tracked)
    if t <= {"theta", "phi"}:
        return "hover-small"
    if t <= {"u", "v"}:
        return "translation-small"
    raise InputError("--scenario", f"no default scenario for a design tracking {sorted(t)}; name one")


def check_flight_hook(loaded: LoadedDesign, scenario: Scenario, *, quick: bool = False, seed: int = 0,
                      duration_s: float | None = None):
    """A :data:`helirobust.heli.robustness.TimeDomainHook` that flies each controller on the nonlinear model.

    Every controller (the reduced ones of the reduction table, the baselines) flies the same scenario with the
    same sensor noise (``numpy.random.default_rng(seed)`` for each flight: common random numbers), at the
    flight computer's 100 Hz, from the design's trim, with saturation and servos
    (:func:`simulate_nonlinear_design`).

    Parameters
    ----------
    loaded : LoadedDesign
        An airframe design (it gives the trim point and the airframe).
    scenario : Scenario
    quick : bool
        Flights of ``CHECK_FLIGHT_S[True]`` (8 s) instead of ``CHECK_FLIGHT_S[False]`` (20 s).
    seed : int
    duration_s : float, optional
        Length of each flight (s); default from ``quick``. Never longer than the scenario.
    """

    base = loop_from_design(loaded)
    length = min(CHECK_FLIGHT_S[bool(quick)] if duration_s is None else float(duration_s), scenario.duration_s)

    def hook(label: str, K) -> TimeDomainCheck:
        loop = LoopModel(plant=base.plant, controller=K, trim_point=base.trim_point, airframe=base.airframe,
                         name=f"{base.name} {label}")
        run = simulate_nonlinear_design(loop, scenario, np.random.default_rng(seed), duration_s=length)
        r = run.result
        rms, peak = {}, {}
        for ch in r.tracked:
            e = r.references[ch] - r.outputs[ch]
            rms[ch] = float(np.sqrt(np.mean(e ** 2))) if e.size else math.nan
            peak[ch] = float(np.max(np.abs(e))) if e.size else math.nan
        u = np.column_stack([r.controls[c] for c in r.controls.names]) if len(r.controls.names) else np.zeros((0, 0))
        sat = np.column_stack([r.saturated[c] for c in r.saturated.names]) if len(r.saturated.names) else None
        return TimeDomainCheck(scenario=scenario.name, kind="nonlinear", status=r.status.value, reason=r.reason,
                               duration_s=float(r.t[-1] - r.t[0]) if r.t.size else 0.0, tracking_rms=rms,
                               max_tracking_error=peak,
                               peak_control=float(np.max(np.abs(u))) if u.size else math.nan,
                               saturated_fraction=float(np.mean(np.any(sat, axis=1))) if sat is not None and sat.size
                               else 0.0)

    return hook
