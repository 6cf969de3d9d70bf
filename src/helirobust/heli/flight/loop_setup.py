"""Set-up of a nonlinear flight: timing grid, controller list, stacked discrete controller, actuators, limits.

Everything the compiled kernel (:mod:`helirobust.heli.flight._kernel`) needs that does not change from flight to
flight is gathered into one internal ``_Loop``; :class:`ExitLimits` are the bounds that end a flight. The
heading-heave stabilizer (:func:`helirobust.heli.baselines.heading_heave_stabilizer`) is added here when no
controller drives delta_e or delta_p. Actuator model: [G15] V. Gavrilets, "Dynamic Model for a Miniature
Aerobatic Helicopter", Handbook of Unmanned Aerial Vehicles, Springer 2015, ch. 15, 'Actuators'.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Mapping

import control
import numpy as np

from ...errors import InputError, LinearizationError
from ...robust.exit_status import ExitStatus
from ..airframe import Airframe
from ..baselines import heading_heave_stabilizer
from ..linearize import linearize
from ..model import Environment
from ..scenarios import Scenario, check_sensor_delay
from ..signals import INPUTS, NONLINEAR_STATES
from ..trim import MU_VALIDITY, TrimPoint
from ._kernel import _NU, _NX, _NZ, _R_MU, _R_NONE, _R_NONFINITE, _R_PHI, _R_RATE, _R_SPEED, _R_THETA
from .controllers import LoopController, _as_loop_controller
from .scheduled import ScheduledController
from .velocity_hold import VelocityHold

__all__ = ["ExitLimits", "DEFAULT_CONTROLLER_RATE_HZ", "DEFAULT_STEP_S", "MAX_STEP_S"]

#: Default controller (flight computer) rate, Hz: the issue's 100 Hz.
DEFAULT_CONTROLLER_RATE_HZ = 100.0
#: Default RK4 step, s. Well inside RK4's stability region for the fastest mode (servo, 36-44 rad/s; the
#: rotor-body modes near 20 rad/s): h |lambda| <= 0.25.
DEFAULT_STEP_S = 0.005
#: Largest accepted RK4 step, s ([G15] integrates at 0.01 s).
MAX_STEP_S = 0.01


@dataclass(frozen=True)
class ExitLimits:
    """Bounds that end a flight (checked at every controller sample).

    Parameters
    ----------
    max_attitude_deg : float
        |phi| or |theta| beyond it: DIVERGED (default 80 deg; the Euler kinematics are singular at 90 deg).
    max_speed_m_s : float
        Body speed sqrt(u^2 + v^2 + w^2) beyond it: DIVERGED (default 50 m/s, far beyond the model's validity).
    max_rate_rad_s : float
        max(|p|, |q|, |r|) beyond it: DIVERGED (default 20 rad/s, 1150 deg/s).
    max_advance_ratio : float or None
        Main-rotor advance ratio mu beyond it: LEFT_VALIDITY (default 0.15 [G15]); None disables the check.
    """

    max_attitude_deg: float = 80.0
    max_speed_m_s: float = 50.0
    max_rate_rad_s: float = 20.0
    max_advance_ratio: float | None = MU_VALIDITY

    def __post_init__(self):
        for f in ("max_attitude_deg", "max_speed_m_s", "max_rate_rad_s"):
            v = getattr(self, f)
            if not (isinstance(v, numbers.Real) and v > 0 and not math.isnan(v)):
                raise InputError(f"limits.{f}", f"must be a positive number, got {v!r}")
        if self.max_attitude_deg >= 90.0:
            raise InputError("limits.max_attitude_deg", "must be below 90 deg: the Euler-angle kinematics are "
                                                        "singular at theta = 90 deg")
        mu = self.max_advance_ratio
        if mu is not None and not (isinstance(mu, numbers.Real) and mu > 0 and not math.isnan(mu)):
            raise InputError("limits.max_advance_ratio", f"must be a positive number or None, got {mu!r}")

    def _vector(self) -> np.ndarray:
        mu = math.inf if self.max_advance_ratio is None else float(self.max_advance_ratio)
        return np.array([math.radians(self.max_attitude_deg), float(self.max_speed_m_s), float(self.max_rate_rad_s),
                         mu])


@dataclass
class _Loop:
    """Everything the kernel needs that does not change from flight to flight (internal)."""

    t: np.ndarray
    ts: float
    h: float
    n_sub: int
    controllers: tuple[LoopController, ...]
    controller_names: tuple[str, ...]
    controller_output_names: tuple[str, ...]
    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: np.ndarray
    in_kind: np.ndarray
    in_meas: np.ndarray
    out_inp: np.ndarray
    measured: tuple[str, ...]
    meas_chan: np.ndarray
    tracked: tuple[str, ...]
    d_out: np.ndarray
    d_in: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    wn2: np.ndarray
    twozw: np.ndarray
    lag_p: np.ndarray
    lag_r: np.ndarray
    servo_on: bool
    lim: np.ndarray
    limits: ExitLimits
    env: np.ndarray
    scenario: Scenario
    noise_on: bool
    #: Schedule arrays of the kernel (empty without a ScheduledController; see ``_kernel._flight``).
    sv: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sx: np.ndarray = field(default_factory=lambda: np.zeros((0, _NX)))
    su: np.ndarray = field(default_factory=lambda: np.zeros((0, _NU)))
    sgrp: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    smeas: int = 0
    srel: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    salpha: float = 1.0
    sinc: int = 0
    #: Sensor delay per measured channel, in controller samples, and in seconds as applied (rounded) and as asked.
    dly: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    delay_applied_s: dict = field(default_factory=dict)
    delay_requested_s: dict = field(default_factory=dict)
    #: Velocity hold of the kernel (empty: none): measured index of each axis's attitude and velocity, its gain,
    #: and [threshold, filter coefficient, washout coefficient]; the law itself (or None).
    hatt: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    hvel: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    hgain: np.ndarray = field(default_factory=lambda: np.zeros(0))
    hpar: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity_hold: VelocityHold | None = None

    def schedule_args(self) -> tuple:
        """The schedule arguments of the kernel, in its order."""
        return (self.sv, self.sx, self.su, self.sgrp, self.smeas, self.srel, self.salpha, self.sinc)

    def tail_args(self) -> tuple:
        """The kernel's arguments after the schedule's: the sensor delay and the velocity hold."""
        return (self.dly, self.hatt, self.hvel, self.hgain, self.hpar)


def _positive(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not (v > 0) \
            or not math.isfinite(float(v)):
        raise InputError(name, f"must be a positive finite number, got {v!r}")
    return float(v)


def _timing(controller_rate_hz, step_s, duration_s, scenario: Scenario) -> tuple[np.ndarray, float, float, int]:
    rate = _positive("controller_rate_hz", controller_rate_hz)
    h = _positive("step_s", step_s)
    if h > MAX_STEP_S * (1 + 1e-12):
        raise InputError("step_s", f"must be at most {MAX_STEP_S} s (fixed-step RK4 on the servo and rotor modes), "
                                   f"got {h:g}")
    ts = 1.0 / rate
    n_sub = int(round(ts / h))
    if n_sub < 1 or abs(n_sub * h - ts) > 1e-9 * ts:
        raise InputError("step_s", f"the controller period {ts:g} s must be a whole number of RK4 steps; "
                                   f"{h:g} s is not a divisor (try {ts / max(1, math.ceil(ts / MAX_STEP_S)):g} s)")
    dur = scenario.duration_s if duration_s is None else _positive("duration_s", duration_s)
    nt = int(round(dur / ts)) + 1
    if nt < 2:
        raise InputError("duration_s", f"{dur:g} s is shorter than one controller period ({ts:g} s)")
    return np.arange(nt) * ts, ts, ts / n_sub, n_sub


def _sensor_delays(sensor_delay_s, scenario: Scenario, measured: tuple[str, ...],
                   ts: float) -> tuple[np.ndarray, dict, dict]:
    """Per measured channel: the delay in controller samples (the requested delay rounded to the nearest whole
    sample, halves up), the delay applied (s) and the one asked for (s), from the scenario's ``[sensor_delay]``
    or, when given, ``sensor_delay_s`` (a number for every channel, or a mapping channel -> s that overrides
    the scenario's delay on those channels)."""
    asked = {ch: scenario.sensor_delay.of(ch) for ch in measured}
    if sensor_delay_s is not None:
        if isinstance(sensor_delay_s, Mapping):
            for ch, v in sensor_delay_s.items():
                if ch not in NONLINEAR_STATES:
                    raise InputError(f"sensor_delay_s.{ch}", f"unknown channel; channels are "
                                                             f"{', '.join(NONLINEAR_STATES)}")
                v = check_sensor_delay(v, f"sensor_delay_s.{ch}")
                if ch in asked:
                    asked[ch] = v
        else:
            v = check_sensor_delay(sensor_delay_s, "sensor_delay_s")
            asked = {ch: v for ch in measured}
    n = {ch: int(math.floor(d / ts + 0.5)) for ch, d in asked.items()}
    dly = np.array([n[ch] for ch in measured], dtype=np.int64)
    return dly, {ch: n[ch] * ts for ch in measured}, asked


def _controller_list(controllers, heading_heave, airframe: Airframe, trim_point: TrimPoint) -> list[LoopController]:
    if controllers is None:
        controllers = []
    elif isinstance(controllers, (LoopController, control.LTI)):
        controllers = [controllers]
    ctrls = [_as_loop_controller(c, i) for i, c in enumerate(controllers)]
    driven = {o for c in ctrls for o in c.mapping.outputs}
    if isinstance(heading_heave, LoopController):
        ctrls.append(heading_heave)
    elif heading_heave == "auto" or heading_heave is True:
        if heading_heave is True or not ({"delta_e", "delta_p"} & driven):
            try:
                lin = linearize(airframe, trim_point)
            except LinearizationError as exc:
                raise InputError("heading_heave", f"the heading-heave stabilizer is designed on the linearization "
                                                  f"at the trim point, which failed ({exc}); build one with "
                                                  "heading_heave_stabilizer on the nominal linearization and pass "
                                                  "it as heading_heave") from None
            ctrls.append(heading_heave_stabilizer(lin))
    elif heading_heave is not False and heading_heave is not None:
        raise InputError("heading_heave", f"must be 'auto', True, False or a LoopController, got {heading_heave!r}")
    return ctrls


def _build_loop(airframe: Airframe, scenario: Scenario, controllers, trim_point: TrimPoint, env: Environment,
                *, heading_heave, controller_rate_hz, step_s, duration_s, limits, saturate, servo, servo_lag,
                noise, sensor_delay_s=None, velocity_hold=None) -> _Loop:
    if not isinstance(scenario, Scenario):
        raise InputError("scenario", f"expected a Scenario (helirobust.heli.scenarios.load_scenario), got "
                                     f"{type(scenario).__name__}")
    if limits is None:
        limits = ExitLimits()
    if not isinstance(limits, ExitLimits):
        raise InputError("limits", f"expected an ExitLimits, got {type(limits).__name__}")
    t, ts, h, n_sub = _timing(controller_rate_hz, step_s, duration_s, scenario)
    schedule = controllers if isinstance(controllers, ScheduledController) else None
    if schedule is not None:  # every point's controllers, stacked; the schedule carries its own stabilizers
        ctrls = [c for pt in schedule.points for c in pt.controllers]
        point_of = [i for i, pt in enumerate(schedule.points) for _ in pt.controllers]
    else:
        ctrls = _controller_list(controllers, heading_heave, airframe, trim_point)

    # names of the controllers and of their outputs
    names = []
    for i, c in enumerate(ctrls):
        nm = c.name or f"controller{i}"
        if schedule is not None:
            nm = f"p{point_of[i]}.{nm}"
        if nm in names:
            nm = f"{nm}{i}"
        names.append(nm)
    out_names = tuple(f"{nm}.{lab}" for nm, c in zip(names, ctrls) for lab in c.sys.output_labels)
    if len(set(out_names)) != len(out_names):
        raise InputError("controllers", f"controller output names repeat: {out_names}; give the controllers "
                                        "distinct names")

    # discretize and stack block-diagonally
    mats = []
    for i, c in enumerate(ctrls):
        try:
            mats.append(c.discretized(ts))
        except InputError as exc:
            raise InputError(f"controllers[{i}].dt", exc.reason) from None
    nxc = sum(m[0].shape[0] for m in mats)
    nv = sum(m[1].shape[1] for m in mats)
    ny = sum(m[2].shape[0] for m in mats)
    Ad, Bd, Cd, Dd = np.zeros((nxc, nxc)), np.zeros((nxc, nv)), np.zeros((ny, nxc)), np.zeros((ny, nv))
    ix = iv = iy = 0
    for A_, B_, C_, D_ in mats:
        n_, m_, p_ = A_.shape[0], B_.shape[1], C_.shape[0]
        Ad[ix:ix + n_, ix:ix + n_] = A_
        Bd[ix:ix + n_, iv:iv + m_] = B_
        Cd[iy:iy + p_, ix:ix + n_] = C_
        Dd[iy:iy + p_, iv:iv + m_] = D_
        ix, iv, iy = ix + n_, iv + m_, iy + p_

    # measurement map
    ins = [ci for c in ctrls for ci in c.mapping.inputs]
    measured = tuple(dict.fromkeys(ci.channel for ci in ins))
    meas_index = {ch: j for j, ch in enumerate(measured)}
    in_kind = np.array([1 if ci.kind == "error" else 0 for ci in ins], dtype=np.int64)
    in_meas = np.array([meas_index[ci.channel] for ci in ins], dtype=np.int64)
    out_inp = np.array([INPUTS.index(o) for c in ctrls for o in c.mapping.outputs], dtype=np.int64)
    meas_chan = np.array([NONLINEAR_STATES.index(ch) for ch in measured], dtype=np.int64)
    errors = {ci.channel for ci in ins if ci.kind == "error"}
    untracked = [ch for ch in scenario.tracked if ch not in errors]
    if untracked:
        raise InputError("scenario.reference", f"scenario {scenario.name!r} has references on {untracked} but no "
                                               "controller input is a tracking error of "
                                               f"{'that channel' if len(untracked) == 1 else 'those channels'} "
                                               f"(inputs seen: {[ci.label for ci in ins]}); use a controller that "
                                               "tracks them, or a scenario without those references")
    unseen = sorted({d.channel for d in scenario.disturbances if d.entry == "output" and d.channel not in measured})
    if unseen:
        raise InputError("scenario.disturbance", f"scenario {scenario.name!r} has output disturbances on {unseen}, "
                                                 "which no controller measures: an output disturbance only changes "
                                                 "what the sensors see, so it would have no effect; measure the "
                                                 "channel or drop the disturbance")

    # actuators
    if airframe.actuators is None:
        raise InputError("airframe", f"'{airframe.name}' has no actuator block (limits and servos)")
    act = airframe.actuators
    lims = airframe.input_limits()
    lo = np.array([lims[n][0] for n in INPUTS]) if saturate else np.full(_NU, -np.inf)
    hi = np.array([lims[n][1] for n in INPUTS]) if saturate else np.full(_NU, np.inf)
    wn = np.array([act.servo_wn, act.servo_wn, act.servo_wn, act.tail_servo_wn])
    zeta = np.array([act.servo_zeta, act.servo_zeta, act.servo_zeta, act.tail_servo_zeta])
    if servo_lag:
        lag_p = np.array([act.servo_pole] * 3 + [0.0])
        lag_r = np.array([act.servo_pole / act.servo_zero] * 3 + [1.0])
    else:
        lag_p, lag_r = np.zeros(_NU), np.ones(_NU)

    d_out = np.ascontiguousarray(scenario.disturbance_matrix(t, measured, "output"))
    d_in = np.ascontiguousarray(scenario.disturbance_matrix(t, INPUTS, "input"))
    sched = {} if schedule is None else _schedule_arrays(schedule, ctrls, point_of, measured, scenario, ts)
    dly, applied, asked = _sensor_delays(sensor_delay_s, scenario, measured, ts)
    hold = _hold_arrays(velocity_hold, ins, measured, ts)
    return _Loop(t=t, ts=ts, h=h, n_sub=n_sub, controllers=tuple(ctrls), controller_names=tuple(names),
                 controller_output_names=out_names,
                 Ad=Ad, Bd=Bd, Cd=Cd, Dd=Dd, in_kind=in_kind, in_meas=in_meas, out_inp=out_inp, measured=measured,
                 meas_chan=meas_chan, tracked=scenario.tracked, d_out=d_out, d_in=d_in, lo=lo, hi=hi,
                 wn2=wn ** 2, twozw=2.0 * zeta * wn, lag_p=lag_p, lag_r=lag_r, servo_on=bool(servo),
                 lim=limits._vector(), limits=limits, env=env.to_vector(), scenario=scenario, noise_on=bool(noise),
                 dly=dly, delay_applied_s=applied, delay_requested_s=asked, **sched, **hold)


def _hold_arrays(hold: VelocityHold | None, ins, measured: tuple[str, ...], ts: float) -> dict:
    """The kernel's velocity-hold arrays (:mod:`.velocity_hold`): each axis's attitude must be a tracking
    error of some controller and its velocity measured by one."""
    if hold is None:
        return {}
    if not isinstance(hold, VelocityHold):
        raise InputError("velocity_hold", f"expected a VelocityHold, got {type(hold).__name__}")
    hold.check_signals(sorted({ci.channel for ci in ins if ci.kind == "error"}), measured)
    return {"hatt": np.array([measured.index(a.attitude) for a in hold.axes], dtype=np.int64),
            "hvel": np.array([measured.index(a.velocity) for a in hold.axes], dtype=np.int64),
            "hgain": np.array([a.gain for a in hold.axes], dtype=float),
            "hpar": hold.kernel_parameters(ts), "velocity_hold": hold}


def _schedule_arrays(schedule: ScheduledController, ctrls, point_of, measured, scenario: Scenario,
                     ts: float) -> dict:
    """The kernel's schedule arrays: point values, trims, the point of each controller output, the scheduling
    channel, and which channels are deviations from the scheduled trim (all but those with a reference)."""
    if schedule.variable not in measured:
        raise InputError("schedule.variable", f"the scheduling variable {schedule.variable!r} is not measured by "
                                              f"the point controllers (they measure {', '.join(measured)})")
    sgrp = np.array([point_of[i] for i, c in enumerate(ctrls) for _ in range(c.sys.noutputs)], dtype=np.int64)
    return {"sv": np.ascontiguousarray(schedule.values, dtype=float),
            "sx": np.ascontiguousarray(np.stack([p.trim.x for p in schedule.points]), dtype=float),
            "su": np.ascontiguousarray(np.stack([p.trim.u for p in schedule.points]), dtype=float),
            "sgrp": sgrp, "smeas": measured.index(schedule.variable),
            "srel": np.array([0 if ch in scenario.tracked else 1 for ch in measured], dtype=np.int64),
            "salpha": schedule.filter_alpha(ts), "sinc": int(schedule.blending == "increments")}


def _references(loop: _Loop, tp: TrimPoint) -> np.ndarray:
    """References on the measured channels (deviations from the trim), shape (nt, n_measured)."""
    return np.ascontiguousarray(loop.scenario.reference_matrix(loop.t, loop.measured, offsets=dict(tp.states)))


def _noise(loop: _Loop, rng) -> np.ndarray:
    nt, nm = loop.t.size, len(loop.measured)
    if not loop.noise_on or nm == 0 or not any(loop.scenario.noise.std.get(ch, 0.0) > 0 for ch in loop.measured):
        return np.zeros((nt, nm))
    if not isinstance(rng, np.random.Generator):
        raise InputError("rng", f"scenario {loop.scenario.name!r} has sensor noise: pass a numpy.random.Generator "
                                "(numpy.random.default_rng(seed)), or noise=False")
    return np.ascontiguousarray(loop.scenario.noise_matrix(loop.t, loop.measured, rng))


def _initial_state(tp: TrimPoint, initial_deviation: Mapping[str, float] | None) -> np.ndarray:
    z0 = np.zeros(_NZ)
    z0[:_NX] = tp.x
    for name, dv in dict(initial_deviation or {}).items():
        if name not in NONLINEAR_STATES:
            raise InputError(f"initial_deviation.{name}", f"unknown state; states are {', '.join(NONLINEAR_STATES)}")
        if not (isinstance(dv, numbers.Real) and math.isfinite(dv)):
            raise InputError(f"initial_deviation.{name}", f"must be a finite number, got {dv!r}")
        z0[NONLINEAR_STATES.index(name)] += float(dv)
    z0[_NX:_NX + _NU] = tp.u          # servo positions at the trim input
    z0[_NX + 2 * _NU:] = tp.u         # lead-lag states at rest
    return z0


def _reason(status: int, reason: int, value: float, t_exit: float, n_done: int, nt: int, loop: _Loop) -> str:
    lim = loop.limits
    at = f"at t = {t_exit:.4g} s"
    if reason == _R_NONE:
        return f"completed all {nt} controller samples (t = 0 to {loop.t[-1]:.6g} s)"
    if reason == _R_NONFINITE:
        return (f"the state became NaN or infinite {at}; histories end at the last sample, "
                f"t = {(n_done - 1) * loop.ts:.4g} s")
    if reason == _R_PHI:
        return f"roll angle phi = {math.degrees(value):.1f} deg beyond +-{lim.max_attitude_deg:g} deg {at}"
    if reason == _R_THETA:
        return f"pitch angle theta = {math.degrees(value):.1f} deg beyond +-{lim.max_attitude_deg:g} deg {at}"
    if reason == _R_SPEED:
        return f"body speed {value:.3g} m/s beyond {lim.max_speed_m_s:g} m/s {at}"
    if reason == _R_RATE:
        return f"body rate {value:.3g} rad/s beyond {lim.max_rate_rad_s:g} rad/s {at}"
    if reason == _R_MU:
        return (f"advance ratio mu = {value:.4f} above {lim.max_advance_ratio:g}, the validity limit of the model "
                f"[G15], {at}")
    return ExitStatus.from_code(status).value  # pragma: no cover - every kernel reason is listed above
