"""Nonlinear closed-loop simulation: the 6-DOF model flown by discrete-time linear controllers.

The loop (one flight)::

    scenario references r, output disturbances d_y, sensor noise n, input disturbances d_u
                    |
    state x(t_k) -> y_meas = (x - x_trim)[channels] + d_y + n      (sampled at the controller rate)
                 -> controller inputs: y_meas (direct) or r - y_meas (tracking error); with a velocity hold,
                    r on a centred attitude axis is the braking attitude from the measured velocity
                 -> x_c[k+1] = A_d x_c[k] + B_d v[k],  y_c[k] = C_d x_c[k] + D_d v[k]
                 -> command c = u_trim + (sum of y_c driving each input) + d_u,  held over [t_k, t_k+1) (ZOH)
                 -> saturation at the actuator limits -> servo (2nd order) -> mechanical stops -> model inputs
                 -> rigid body + flapping (14 states) and servo states integrated together by fixed-step RK4

* **Controllers** are linear :class:`control.StateSpace` systems. Continuous ones are discretized at the
  controller rate (default 100 Hz) with a zero-order hold, exactly (:func:`helirobust.robust.discretize.discretize`,
  Van Loan's block exponential); discrete ones must have that sample time. The output computed from the
  sample at ``t_k`` is applied from ``t_k`` on (no computational delay; a real flight computer's one-sample
  delay can be modelled inside the controller). Each controller comes with a :class:`MeasurementMap` naming,
  for each of its inputs, a channel (a state of :data:`~helirobust.heli.signals.NONLINEAR_STATES`, as a
  deviation from trim) and whether it sees the measurement itself or the tracking error, and for each output
  the airframe input it drives (a deviation from the trim input). Outputs of several controllers that drive
  the same input add up. Inputs no controller drives stay at trim.
* **Actuators** [G15, 'Actuators']: the command is clipped to :meth:`Airframe.input_limits` (the fraction of
  samples where it is clipped is reported per input); the swashplate servos (collective and both cyclics) are
  second order with ``servo_wn``/``servo_zeta`` (36 rad/s, 0.5 for the X-Cell), the tail servo with
  ``tail_servo_wn``/``tail_servo_zeta`` (44 rad/s, 0.6); the swashplate's lead-lag ``(s/104 + 1)/(s/33 + 1)``
  is optional (``servo_lag=True``). The servo position is limited again at the mechanical stops (a second-order
  servo overshoots a step by 16 % at zeta 0.5).
* **Integration**: the 14 states of :func:`helirobust.heli.model.rhs` and the 12 servo states by the classical
  fourth-order Runge-Kutta method with a fixed step (default 0.005 s, at most 0.01 s, a divisor of the
  controller period; [G15] uses RK4 at 0.01 s) (Butcher, Numerical Methods for Ordinary Differential
  Equations, 2nd ed., 2008, sec. 3.2). The whole loop (RK4, servos, saturation, controller update, checks)
  is one numba-compiled kernel calling the model's compiled kernel ``_model_eval`` (what ``rhs``
  evaluates): the physics has one definition. Batches of flights (different airframe parameter
  vectors, different noise) run in parallel with ``numba.prange``.
* **Exit status** (:class:`helirobust.robust.exit_status.ExitStatus`), checked at every controller sample (and
  finiteness after every integration step): NONFINITE (NaN or inf), DIVERGED (|phi| or |theta| beyond the
  attitude limit, 80 deg by default; speed or body rate beyond a bound), LEFT_VALIDITY (advance ratio above
  0.15, the limit of [G15]'s model). The histories up to and including the offending sample are returned,
  never an exception.

The heading-heave channels (w, r with delta_e, delta_p) are left open by the paper, whose H-infinity design
covers the lateral-longitudinal block only. The nonlinear model cannot be flown like that for long (heading
and height drift freely and the collective's torque yaws the aircraft), so
:func:`helirobust.heli.baselines.heading_heave_stabilizer` provides an LQI loop on the heading-heave subsystem,
added by default when no controller drives delta_e or delta_p. It is a departure from the paper, made because a
real small helicopter flies with a yaw-rate gyro and a collective (vertical speed) loop;
docs/nonlinear-simulation.md says so.

Sources: [G15] V. Gavrilets, "Dynamic Model for a Miniature Aerobatic Helicopter", Handbook of Unmanned
Aerial Vehicles, Springer 2015, ch. 15 (model, actuators, validity mu < 0.15, RK4 at 0.01 s); Franklin,
Powell & Workman, Digital Control of Dynamic Systems, 3rd ed., 1998, ch. 4 and 6 (ZOH equivalents,
sampled-data loops); Anderson & Moore, Optimal Control: Linear Quadratic Methods, 1990 (LQR), with the
integral augmentation of Young & Willems, Int. J. Control 15(5), 1972 (LQI) and Bryson's rule for the weights
(Bryson & Ho, Applied Optimal Control, 1975, sec. 5.4).
"""

from __future__ import annotations

import time
from typing import Mapping, Sequence

import numba
import numpy as np

from ...errors import InputError
from ...robust.exit_status import ExitStatus
from ...robust.named_signals import named, readonly
from ..airframe import Airframe
from ..model import Environment
from ..scenarios import Scenario
from ..signals import INPUTS, NONLINEAR_STATES
from ..trim import TrimPoint, trim
from ._kernel import _F_TEXIT, _F_VALUE, _NU, _NX, _S_NDONE, _S_REASON, _S_STATUS, _flight, _flight_batch
from .loop_setup import (DEFAULT_CONTROLLER_RATE_HZ, DEFAULT_STEP_S, ExitLimits, _build_loop, _initial_state,
                         _Loop, _noise, _reason, _references)
from .results import NonlinearBatchResult, NonlinearResult
from .velocity_hold import VelocityHold

__all__ = ["simulate_nonlinear", "simulate_nonlinear_batch"]


def _check_airframe(airframe, field_name: str = "airframe") -> Airframe:
    if not isinstance(airframe, Airframe):
        raise InputError(field_name, f"expected an Airframe (helirobust.heli.airframe.load_airframe), got "
                                     f"{type(airframe).__name__}")
    airframe.require_nonlinear("the nonlinear simulation")
    return airframe


def _trim_env(airframe: Airframe, trim_point, env) -> tuple[TrimPoint, Environment]:
    if env is not None and not isinstance(env, Environment):
        raise InputError("env", f"expected an Environment, got {type(env).__name__}")
    if trim_point is None:
        trim_point = trim(airframe, env=env)
    if not isinstance(trim_point, TrimPoint):
        raise InputError("trim_point", f"expected a TrimPoint (helirobust.heli.trim.trim), got "
                                       f"{type(trim_point).__name__}")
    return trim_point, (trim_point.env if env is None else env)


def simulate_nonlinear(airframe: Airframe, scenario: Scenario, controllers=None, *,
                       trim_point: TrimPoint | None = None, env: Environment | None = None,
                       rng: np.random.Generator | None = None, heading_heave="auto",
                       controller_rate_hz: float = DEFAULT_CONTROLLER_RATE_HZ, step_s: float = DEFAULT_STEP_S,
                       duration_s: float | None = None, limits: ExitLimits | None = None, saturate: bool = True,
                       servo: bool = True, servo_lag: bool = False, noise: bool = True,
                       initial_deviation: Mapping[str, float] | None = None,
                       sensor_delay_s: float | Mapping[str, float] | None = None,
                       velocity_hold: VelocityHold | None = None) -> NonlinearResult:
    """Fly one scenario on the nonlinear model with discrete-time linear controllers (see the module docstring).

    Parameters
    ----------
    airframe : Airframe
        A nonlinear airframe (e.g. ``load_airframe("xcell60")``), possibly with perturbed parameters.
    scenario : Scenario
        References (deviations, or absolute with the trim subtracted), disturbances and noise.
    controllers : LoopController, control.StateSpace, or a sequence of them, optional
        Bare state-space systems use the naming convention (:meth:`MeasurementMap.from_names`). None or an
        empty sequence flies open loop (all inputs at trim plus the input disturbances).
    trim_point : TrimPoint, optional
        Operating point: initial state, trim input and the origin of all deviations. Defaults to the hover trim
        of ``airframe``. A trim of another airframe (e.g. the nominal one for a perturbed mass) is allowed: the
        flight then starts out of equilibrium, as a fixed-trim flight computer would.
    env : Environment, optional
        Defaults to the trim point's environment.
    rng : numpy.random.Generator, optional
        Source of the sensor noise; required when the scenario has noise on a measured channel (unless
        ``noise=False``).
    heading_heave : {"auto", True, False} or LoopController
        The heading-heave stabilizer (:func:`helirobust.heli.baselines.heading_heave_stabilizer`, designed on the
        linearization at ``trim_point``): ``"auto"`` adds it when no controller drives delta_e or delta_p, True
        always, False never; or pass one already built (saves the linearization).
    controller_rate_hz : float
        Controller rate (Hz), default 100; the time grid of the results.
    step_s : float
        RK4 step (s), at most 0.01, a divisor of the controller period.
    duration_s : float, optional
        Defaults to the scenario's duration.
    limits : ExitLimits, optional
    saturate : bool
        Clip commands at the actuator limits (default). False for comparisons with linear models.
    servo : bool
        Second-order servo dynamics (default); False applies the command instantly.
    servo_lag : bool
        Add the swashplate servos' lead-lag ``(s/servo_zero + 1)/(s/servo_pole + 1)`` [G15].
    noise : bool
        Sensor noise from the scenario (default).
    initial_deviation : mapping, optional
        State offsets from the trim at t = 0 (state name -> value in SI units).
    sensor_delay_s : float or mapping, optional
        Transport delay on what the controller sees (s, at most
        :data:`~helirobust.heli.scenarios.MAX_SENSOR_DELAY_S`): a number for every measurement, or channel ->
        delay overriding the scenario's ``[sensor_delay]`` on those channels; default the scenario's (none
        unless it has one). Applied in whole controller samples, the nearest to the delay asked for
        (``settings["sensor_delay"]`` of the result says what was asked and what was applied).
    velocity_hold : VelocityHold, optional
        Attitude command, velocity hold (:mod:`helirobust.heli.flight.velocity_hold`): on each hold axis whose
        reference is within the threshold of the trim, the controller's attitude reference is the braking
        attitude from the measured velocity. The results' ``references`` stay the scenario's.

    Returns
    -------
    NonlinearResult
        With the exit status; divergence, non-finite states and leaving the model's validity are statuses,
        not exceptions.

    Raises
    ------
    InputError
        On a bad argument: unknown channel names, controller sample time different from the controller
        period, a step that does not divide it, a scenario reference that no controller tracks, noise without
        ``rng``.
    """
    return _fly(airframe, scenario, controllers, lambda loop: _flight, trim_point=trim_point, env=env, rng=rng,
                initial_deviation=initial_deviation, heading_heave=heading_heave,
                controller_rate_hz=controller_rate_hz, step_s=step_s, duration_s=duration_s, limits=limits,
                saturate=saturate, servo=servo, servo_lag=servo_lag, noise=noise, sensor_delay_s=sensor_delay_s,
                velocity_hold=velocity_hold)


def _fly(airframe: Airframe, scenario: Scenario, controllers, kernel_for, *, trim_point, env, rng, initial_deviation,
         **loop_kw) -> NonlinearResult:
    """One flight as :func:`simulate_nonlinear` flies it, with the kernel ``kernel_for(loop)`` (``_flight``, or
    one with its signature that runs another controller: :mod:`helirobust.heli.flight.external`)."""
    airframe = _check_airframe(airframe)
    tp, env_ = _trim_env(airframe, trim_point, env)
    loop = _build_loop(airframe, scenario, controllers, tp, env_, **loop_kw)
    ref = _references(loop, tp)
    nz = _noise(loop, rng)
    z0 = _initial_state(tp, initial_deviation)
    return _run_single(loop, airframe, tp, ref, nz, z0, kernel_for(loop))


def _run_single(loop: _Loop, airframe: Airframe, tp: TrimPoint, ref: np.ndarray, nz: np.ndarray, z0: np.ndarray,
                kernel) -> NonlinearResult:
    """Run one flight with ``kernel`` (``_flight`` or its ``py_func``) and package the result."""
    nt, nm, ny = loop.t.size, len(loop.measured), loop.Cd.shape[0]
    Xh = np.full((nt, _NX), np.nan)
    Uh = np.full((nt, _NU), np.nan)
    Ch = np.full((nt, _NU), np.nan)
    Sh = np.zeros((nt, _NU), dtype=np.int8)
    Yh = np.full((nt, ny), np.nan)
    Mh = np.full((nt, nm), np.nan)
    MUh = np.full(nt, np.nan)
    istat = np.zeros(3, dtype=np.int64)
    fstat = np.zeros(2)
    satc = np.zeros(_NU)
    peak = np.zeros(_NX)
    sqerr = np.zeros(nm)
    # writable copies of the trim: a read-only array is another numba signature, a second compilation
    kernel(airframe._vector, loop.env, z0, np.array(tp.u, dtype=float), np.array(tp.x, dtype=float), loop.Ad,
           loop.Bd, loop.Cd, loop.Dd, loop.in_kind, loop.in_meas,
           loop.out_inp, loop.meas_chan, ref, nz, loop.d_out, loop.d_in, loop.lo, loop.hi, loop.wn2, loop.twozw,
           loop.lag_p, loop.lag_r, loop.servo_on, loop.h, loop.n_sub, loop.lim, 1, *loop.schedule_args(),
           *loop.tail_args(),
           Xh, Uh, Ch, Sh, Yh, Mh, MUh, istat, fstat, satc, peak, sqerr)
    n = int(istat[_S_NDONE])
    code = int(istat[_S_STATUS])
    reason = _reason(code, int(istat[_S_REASON]), float(fstat[_F_VALUE]), float(fstat[_F_TEXIT]), n, nt, loop)
    tracked_idx = [loop.measured.index(ch) for ch in loop.tracked]
    return NonlinearResult(
        t=readonly(loop.t[:n].copy()),
        states=named(NONLINEAR_STATES, Xh[:n]),
        applied_inputs=named(INPUTS, Uh[:n]),
        commanded_inputs=named(INPUTS, Ch[:n]),
        saturated=named(INPUTS, Sh[:n].astype(bool)),
        saturated_fraction={u: float(satc[i] / max(n, 1)) for i, u in enumerate(INPUTS)},
        controller_outputs=named(loop.controller_output_names, Yh[:n]),
        measurements=named(loop.measured, Mh[:n]),
        references=named(loop.tracked, ref[:n][:, tracked_idx]),
        noise=named(loop.measured, nz[:n].copy()),
        output_disturbances=named(loop.measured, loop.d_out[:n].copy()),
        input_disturbances=named(INPUTS, loop.d_in[:n].copy()),
        advance_ratio=readonly(MUh[:n]),
        status=ExitStatus.from_code(code),
        reason=reason,
        exit_time_s=float(fstat[_F_TEXIT]),
        trim=tp,
        airframe=airframe.name,
        scenario=loop.scenario.name,
        controllers=loop.controller_names,
        controller_rate_hz=1.0 / loop.ts,
        step_s=loop.h,
        settings=_settings(loop),
    )


def _settings(loop: _Loop) -> dict:
    return {"saturate": bool(np.all(np.isfinite(loop.lo))), "servo": loop.servo_on,
            "servo_lag": bool(np.any(loop.lag_p > 0)), "noise": loop.noise_on,
            "limits": {"max_attitude_deg": loop.limits.max_attitude_deg, "max_speed_m_s": loop.limits.max_speed_m_s,
                       "max_rate_rad_s": loop.limits.max_rate_rad_s,
                       "max_advance_ratio": loop.limits.max_advance_ratio},
            "sensor_delay": _delay_settings(loop),
            "velocity_hold": None if loop.velocity_hold is None else loop.velocity_hold.summary()}


def _delay_settings(loop: _Loop) -> dict:
    """The sensor delay per measured channel with a delay: asked for and applied (s), and in samples."""
    ch = [c for c in loop.measured if loop.delay_requested_s.get(c, 0.0) > 0 or loop.delay_applied_s.get(c, 0.0) > 0]
    rounded = [c for c in ch if abs(loop.delay_applied_s[c] - loop.delay_requested_s[c]) > 1e-9 * loop.ts]
    return {"requested_s": {c: loop.delay_requested_s[c] for c in ch},
            "applied_s": {c: loop.delay_applied_s[c] for c in ch},
            "samples": {c: int(loop.dly[loop.measured.index(c)]) for c in ch},
            "note": (f"rounded to whole controller samples of {loop.ts:g} s on {', '.join(rounded)}" if rounded
                     else "")}


def simulate_nonlinear_batch(airframes: Airframe | Sequence[Airframe], scenario: Scenario, controllers=None, *,
                             n_flights: int | None = None, trim_point: TrimPoint | None = None,
                             trim_points: Sequence[TrimPoint] | None = None, env: Environment | None = None,
                             rng: np.random.Generator | Sequence[np.random.Generator] | None = None,
                             heading_heave="auto", controller_rate_hz: float = DEFAULT_CONTROLLER_RATE_HZ,
                             step_s: float = DEFAULT_STEP_S, duration_s: float | None = None,
                             limits: ExitLimits | None = None, saturate: bool = True, servo: bool = True,
                             servo_lag: bool = False, noise: bool = True, keep_histories: bool = True,
                             record_every: int = 1, chunk_size: int = 256,
                             sensor_delay_s: float | Mapping[str, float] | None = None,
                             velocity_hold: VelocityHold | None = None) -> NonlinearBatchResult:
    """Fly the same loop for many airframes (parameter vectors) and noise draws, in parallel.

    Flight ``i`` is the flight :func:`simulate_nonlinear` would fly with ``airframes[i]``, the same
    controllers and settings, its operating point, and the noise generator ``rngs[i]`` (below); the compiled
    per-flight kernel is the same, and the flights are distributed over numba's threads (``numba.prange``).

    Parameters
    ----------
    airframes : Airframe or sequence of Airframe
        One per flight (e.g. ``[af.with_mass(m) for m in masses]``), or one airframe for ``n_flights`` flights
        that differ by their noise only.
    scenario, controllers, env, heading_heave, controller_rate_hz, step_s, duration_s, limits, saturate, servo,
    servo_lag, noise, sensor_delay_s :
        As in :func:`simulate_nonlinear`; the controllers and the heading-heave stabilizer are shared.
    n_flights : int, optional
        Number of flights when ``airframes`` is a single airframe.
    trim_point : TrimPoint, optional
        Shared operating point (default: the hover trim of the first airframe). Flights whose airframe differs
        from it start out of equilibrium: a mass change then acts as a step at t = 0, as on a flight computer
        with a fixed trim.
    trim_points : sequence of TrimPoint, optional
        One operating point per flight instead (e.g. each airframe trimmed): each flight starts in its own
        equilibrium and adds its controllers' outputs to its own trim input.
    rng : numpy.random.Generator or sequence of them
        One generator per flight, or one from which ``N`` independent children are drawn
        (:meth:`numpy.random.Generator.spawn`). Required when the scenario has noise on a measured channel.
    keep_histories : bool
        Keep the state and applied-input histories (N x n_rec x 18 floats); False keeps the per-flight summary.
    record_every : int
        Keep every k-th controller sample of the histories.
    chunk_size : int
        Flights per call of the parallel kernel (bounds the memory of the noise arrays).

    Returns
    -------
    NonlinearBatchResult

    Raises
    ------
    InputError
        On bad arguments (as :func:`simulate_nonlinear`), or airframes, trim points and generators whose
        counts do not match.
    """
    if isinstance(airframes, Airframe):
        if n_flights is None:
            raise InputError("n_flights", "give the number of flights when one airframe is passed")
        if not (isinstance(n_flights, (int, np.integer)) and n_flights >= 1):
            raise InputError("n_flights", f"must be a positive integer, got {n_flights!r}")
        frames = [airframes] * int(n_flights)
    else:
        frames = list(airframes)
        if not frames:
            raise InputError("airframes", "is empty")
        if n_flights is not None and n_flights != len(frames):
            raise InputError("n_flights", f"is {n_flights} but {len(frames)} airframes were given")
    for i, af in enumerate(frames):
        _check_airframe(af, f"airframes[{i}]")
    N = len(frames)
    if not (isinstance(record_every, (int, np.integer)) and record_every >= 1):
        raise InputError("record_every", f"must be a positive integer, got {record_every!r}")
    if not (isinstance(chunk_size, (int, np.integer)) and chunk_size >= 1):
        raise InputError("chunk_size", f"must be a positive integer, got {chunk_size!r}")
    if trim_points is not None:
        tps = list(trim_points)
        if len(tps) != N:
            raise InputError("trim_points", f"has {len(tps)} entries for {N} flights")
        for i, tpi in enumerate(tps):
            if not isinstance(tpi, TrimPoint):
                raise InputError(f"trim_points[{i}]", f"expected a TrimPoint, got {type(tpi).__name__}")
        tp0, env_ = _trim_env(frames[0], tps[0] if trim_point is None else trim_point, env)
    else:
        tp0, env_ = _trim_env(frames[0], trim_point, env)
        tps = [tp0] * N
    loop = _build_loop(frames[0], scenario, controllers, tp0, env_, heading_heave=heading_heave,
                       controller_rate_hz=controller_rate_hz, step_s=step_s, duration_s=duration_s, limits=limits,
                       saturate=saturate, servo=servo, servo_lag=servo_lag, noise=noise,
                       sensor_delay_s=sensor_delay_s, velocity_hold=velocity_hold)
    needs_rng = loop.noise_on and any(scenario.noise.std.get(ch, 0.0) > 0 for ch in loop.measured)
    if isinstance(rng, np.random.Generator):
        rngs = rng.spawn(N) if needs_rng else [None] * N
    elif rng is None:
        if needs_rng:
            raise InputError("rng", f"scenario {scenario.name!r} has sensor noise: pass a numpy.random.Generator, "
                                    "or noise=False")
        rngs = [None] * N
    else:
        rngs = list(rng)
        if len(rngs) != N:
            raise InputError("rng", f"has {len(rngs)} generators for {N} flights")

    nt, nm, ny = loop.t.size, len(loop.measured), loop.Cd.shape[0]
    nrec = (nt - 1) // record_every + 1
    shared_tp = trim_points is None
    ref_shared = _references(loop, tp0) if shared_tp else None
    P_all = np.stack([af._vector for af in frames])
    XH = np.full((N, nrec, _NX), np.nan) if keep_histories else None
    UH = np.full((N, nrec, _NU), np.nan) if keep_histories else None
    ISTAT = np.zeros((N, 3), dtype=np.int64)
    FSTAT = np.zeros((N, 2))
    SATC = np.zeros((N, _NU))
    PEAK = np.zeros((N, _NX))
    SQERR = np.zeros((N, nm))
    wall = 0.0
    for start in range(0, N, int(chunk_size)):
        stop = min(N, start + int(chunk_size))
        n = stop - start
        noise_arr = np.stack([_noise(loop, rngs[i]) for i in range(start, stop)]) if nm else np.zeros((n, nt, 0))
        if shared_tp:
            ref = np.broadcast_to(ref_shared, (n,) + ref_shared.shape)
        else:  # absolute references have each flight's own trim value subtracted
            ref = np.stack([_references(loop, tps[i]) for i in range(start, stop)])
        Z0 = np.stack([_initial_state(tps[i], None) for i in range(start, stop)])
        UT = np.ascontiguousarray(np.stack([tps[i].u for i in range(start, stop)]), dtype=float)
        XOFF = np.ascontiguousarray(np.stack([tps[i].x for i in range(start, stop)]), dtype=float)
        xh = XH[start:stop] if keep_histories else np.zeros((n, 0, _NX))
        uh = UH[start:stop] if keep_histories else np.zeros((n, 0, _NU))
        t0 = time.perf_counter()
        _flight_batch(np.ascontiguousarray(P_all[start:stop]), loop.env, Z0, UT, XOFF, loop.Ad, loop.Bd, loop.Cd,
                      loop.Dd, loop.in_kind, loop.in_meas, loop.out_inp, loop.meas_chan, ref, noise_arr, loop.d_out,
                      loop.d_in, loop.lo, loop.hi, loop.wn2, loop.twozw, loop.lag_p, loop.lag_r, loop.servo_on,
                      loop.h, loop.n_sub, loop.lim, int(record_every), *loop.schedule_args(), *loop.tail_args(), xh, uh,
                      np.zeros((n, 0, _NU)), np.zeros((n, 0, _NU), dtype=np.int8), np.zeros((n, 0, ny)),
                      np.zeros((n, 0, nm)), np.zeros((n, 0)), ISTAT[start:stop], FSTAT[start:stop],
                      SATC[start:stop], PEAK[start:stop], SQERR[start:stop])
        wall += time.perf_counter() - t0
    n_done = ISTAT[:, _S_NDONE].copy()
    codes = ISTAT[:, _S_STATUS].copy()
    reasons = tuple(_reason(int(codes[i]), int(ISTAT[i, _S_REASON]), float(FSTAT[i, _F_VALUE]),
                            float(FSTAT[i, _F_TEXIT]), int(n_done[i]), nt, loop) for i in range(N))
    tracked_idx = [loop.measured.index(ch) for ch in loop.tracked]
    rms = np.sqrt(SQERR[:, tracked_idx] / np.maximum(n_done, 1)[:, None])
    return NonlinearBatchResult(
        t=readonly(loop.t[::record_every].copy()),
        states=named(NONLINEAR_STATES, XH) if keep_histories else None,
        applied_inputs=named(INPUTS, UH) if keep_histories else None,
        status=tuple(ExitStatus.from_code(int(c)) for c in codes),
        status_codes=readonly(codes),
        reasons=reasons,
        exit_time_s=readonly(FSTAT[:, _F_TEXIT].copy()),
        n_samples=readonly(n_done),
        saturated_fraction=named(INPUTS, SATC / np.maximum(n_done, 1)[:, None]),
        peak_deviation=named(NONLINEAR_STATES, PEAK),
        rms_tracking_error=named(loop.tracked, rms),
        trims=tuple(tps),
        airframes=tuple(af.name for af in frames),
        masses=readonly(np.array([af.mass.m for af in frames])),
        scenario=scenario.name,
        controllers=loop.controller_names,
        controller_rate_hz=1.0 / loop.ts,
        step_s=loop.h,
        record_every=int(record_every),
        wall_s=wall,
        threads=int(numba.get_num_threads()),
    )
