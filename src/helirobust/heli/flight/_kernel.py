"""The compiled closed loop: fixed-step RK4 of the 6-DOF model with servos, saturation and the controller update.

One numba-compiled kernel per flight (:func:`_flight`) and a parallel batch over flights (:func:`_flight_batch`,
``numba.prange``). The kernel calls the model's compiled right-hand side ``_model_eval`` (what
:func:`helirobust.heli.model.rhs` evaluates), so the physics has one definition. Integration: the classical
fourth-order Runge-Kutta method (Butcher, Numerical Methods for Ordinary Differential Equations, 2nd ed., 2008,
sec. 3.2). Private to :mod:`helirobust.heli.flight`: the array layouts below are the contract with
:mod:`helirobust.heli.flight.loop_setup`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ...robust.exit_status import ExitStatus
from ..model import AUX_INDEX, N_AUX, N_INPUTS, N_STATES, _model_eval
from ..signals import NONLINEAR_STATES

_NX = N_STATES                  # 14 rigid-body + flapping states
_NU = N_INPUTS                  # 4 inputs
_NZ = _NX + 3 * _NU             # + servo position, servo rate, lead-lag state per input
_I_U, _I_V, _I_W = (NONLINEAR_STATES.index(n) for n in ("u", "v", "w"))
_I_P, _I_Q, _I_R = (NONLINEAR_STATES.index(n) for n in ("p", "q", "r"))
_I_PHI, _I_THETA = NONLINEAR_STATES.index("phi"), NONLINEAR_STATES.index("theta")
_AUX_MU = AUX_INDEX["mu"]

# ExitStatus codes used inside the kernels (stable by ExitStatus's contract).
_ST_COMPLETED = ExitStatus.COMPLETED.code
_ST_DIVERGED = ExitStatus.DIVERGED.code
_ST_NONFINITE = ExitStatus.NONFINITE.code
_ST_LEFT_VALIDITY = ExitStatus.LEFT_VALIDITY.code

# Reason codes of the kernels.
_R_NONE, _R_NONFINITE, _R_PHI, _R_THETA, _R_SPEED, _R_RATE, _R_MU = range(7)

# Slots of the per-flight float statistics.
_F_TEXIT, _F_VALUE = 0, 1
# Slots of the per-flight integer statistics.
_S_STATUS, _S_REASON, _S_NDONE = 0, 1, 2


@numba.njit(cache=True)
def _clip(x, lo, hi):
    """``x`` limited to [lo, hi]; NaN stays NaN (so a corrupted command is not hidden by the limits)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@numba.njit(cache=True)
def _loop_deriv(z, cmd, p, e, lo, hi, wn2, twozw, lag_p, lag_r, servo_on, ubuf, aux, dz):
    """Derivative of the loop state z = [x (14), servo position (4), servo rate (4), lead-lag state (4)].

    Command ``cmd`` (4, already saturated) is held. Servo of input i:
    ``s'' = wn^2 (d - s) - 2 zeta wn s'`` driven by the lead-lag output ``d = r c + (1 - r) l``,
    ``l' = p (c - l)`` (``r = p/z`` of the corner frequencies: ``(s/z + 1)/(s/p + 1)``; ``r = 1``, ``p = 0``
    without lag). The model sees the servo position limited to [lo, hi]; without servos, the command itself.
    The model's auxiliary outputs (advance ratio, ...) land in ``aux``.
    """
    for i in range(4):
        if servo_on:
            s = z[_NX + i]
            ubuf[i] = _clip(s, lo[i], hi[i])
            drive = lag_r[i] * cmd[i] + (1.0 - lag_r[i]) * z[_NX + 8 + i]
            dz[_NX + i] = z[_NX + 4 + i]
            dz[_NX + 4 + i] = wn2[i] * (drive - s) - twozw[i] * z[_NX + 4 + i]
            dz[_NX + 8 + i] = lag_p[i] * (cmd[i] - z[_NX + 8 + i])
        else:
            ubuf[i] = cmd[i]
            dz[_NX + i] = 0.0
            dz[_NX + 4 + i] = 0.0
            dz[_NX + 8 + i] = 0.0
    # The model itself (helirobust.heli.model, the one definition of the physics), with a scratch aux array
    # passed in so that the loop allocates nothing and reads the advance ratio.
    _model_eval(z[:_NX], ubuf, p, e, dz[:_NX], aux)


@numba.njit(cache=True)
def _check_state(z, lim):
    """``(status, reason, value)`` of the loop state ``z`` at a controller sample: NONFINITE, DIVERGED on the
    attitude (``lim[0]``, rad), the body speed (``lim[1]``, m/s) or the body rates (``lim[2]``, rad/s), else
    COMPLETED (the advance ratio is checked with the first RK4 stage)."""
    for j in range(_NZ):
        if not math.isfinite(z[j]):
            return _ST_NONFINITE, _R_NONFINITE, math.nan
    if abs(z[_I_PHI]) > lim[0]:
        return _ST_DIVERGED, _R_PHI, z[_I_PHI]
    if abs(z[_I_THETA]) > lim[0]:
        return _ST_DIVERGED, _R_THETA, z[_I_THETA]
    speed = math.sqrt(z[_I_U] ** 2 + z[_I_V] ** 2 + z[_I_W] ** 2)
    rate = max(abs(z[_I_P]), max(abs(z[_I_Q]), abs(z[_I_R])))
    if speed > lim[1]:
        return _ST_DIVERGED, _R_SPEED, speed
    if rate > lim[2]:
        return _ST_DIVERGED, _R_RATE, rate
    return _ST_COMPLETED, _R_NONE, 0.0


@numba.njit(cache=True)
def _advance(z, cmd, p, e, lo, hi, wn2, twozw, lag_p, lag_r, servo_on, ubuf, aux, h, n_sub, k1, k2, k3, k4, zt):
    """Integrate ``z`` in place over one controller period with ``cmd`` held: ``n_sub`` classical RK4 steps of
    ``h`` (``k1`` holds the derivative at ``z`` on entry). Returns the number of the step after which the state
    was no longer finite (the integration stops there), or 0."""
    for s in range(n_sub):
        if s > 0:
            _loop_deriv(z, cmd, p, e, lo, hi, wn2, twozw, lag_p, lag_r, servo_on, ubuf, aux, k1)
        for j in range(_NZ):
            zt[j] = z[j] + 0.5 * h * k1[j]
        _loop_deriv(zt, cmd, p, e, lo, hi, wn2, twozw, lag_p, lag_r, servo_on, ubuf, aux, k2)
        for j in range(_NZ):
            zt[j] = z[j] + 0.5 * h * k2[j]
        _loop_deriv(zt, cmd, p, e, lo, hi, wn2, twozw, lag_p, lag_r, servo_on, ubuf, aux, k3)
        for j in range(_NZ):
            zt[j] = z[j] + h * k3[j]
        _loop_deriv(zt, cmd, p, e, lo, hi, wn2, twozw, lag_p, lag_r, servo_on, ubuf, aux, k4)
        for j in range(_NZ):
            z[j] += (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        for j in range(_NZ):
            if not math.isfinite(z[j]):
                return s + 1
    return 0


@numba.njit(cache=True)
def _schedule(s, sv, sx, su, wpt, xs, us):
    """Weights ``wpt`` of the design points at the scheduling value ``s`` (piecewise linear between the two
    neighbouring points of the increasing ``sv``, held at the end points outside), and the trim state ``xs`` and
    input ``us`` interpolated with them."""
    n = sv.shape[0]
    for i in range(n):
        wpt[i] = 0.0
    if not math.isfinite(s) or s <= sv[0]:
        wpt[0] = 1.0
    elif s >= sv[n - 1]:
        wpt[n - 1] = 1.0
    else:
        i = 0
        while sv[i + 1] < s:
            i += 1
        a = (s - sv[i]) / (sv[i + 1] - sv[i])
        wpt[i] = 1.0 - a
        wpt[i + 1] = a
    for j in range(xs.shape[0]):
        acc = 0.0
        for i in range(n):
            acc += wpt[i] * sx[i, j]
        xs[j] = acc
    for j in range(us.shape[0]):
        acc = 0.0
        for i in range(n):
            acc += wpt[i] * su[i, j]
        us[j] = acc


@numba.njit(cache=True)
def _flight(p, e, z0, u_trim, x_off, Ad, Bd, Cd, Dd, in_kind, in_meas, out_inp, meas_chan,
            ref, noise, d_out, d_in, lo, hi, wn2, twozw, lag_p, lag_r, servo_on,
            h, n_sub, lim, stride, sv, sx, su, sgrp, smeas, srel, salpha, sinc, dly, hatt, hvel, hgain, hpar,
            Xh, Uh, Ch, Sh, Yh, Mh, MUh, istat, fstat, satc, peak, sqerr):
    """One closed-loop flight on the controller grid of ``ref.shape[0]`` samples (see the module docstring).

    At each sample t_k: check the state (finite, attitude, speed, rates), sample the measurements, update the
    controller, form and saturate the command, evaluate the loop derivative at (z_k, command) (the first RK4
    stage, which also gives the advance ratio for the validity check), record, then integrate to t_k+1 with
    the command held.

    Histories are written at rows ``k // stride`` for samples ``k`` that are multiples of ``stride``, as far
    as each history array has rows (a 0-row array records nothing). Statistics: ``istat`` = [status code,
    reason code, samples done], ``fstat`` = [exit time (s), offending value], ``satc`` = saturated samples per
    input, ``peak`` = max |x - x_off| per state, ``sqerr`` = sum over samples of (r - (x - x_off))^2 per measured
    channel.

    Scheduling (``sv.shape[0] > 0``, see :mod:`helirobust.heli.flight.scheduled`): ``sv`` (n_pts) are the
    values of the scheduling variable at the design points (increasing), ``sx`` (n_pts, 14) and ``su``
    (n_pts, 4) their trim states and inputs, ``sgrp`` the design point of each controller output (-1: not
    blended), ``smeas`` the measured channel that is the scheduling variable, ``srel`` (per measured channel)
    1 where the controller works on the deviation from the scheduled trim (0: from ``x_off``, the channels with
    an absolute reference) and ``salpha`` the coefficient of the first-order low-pass on the scheduling
    variable. Each sample: the filtered variable gives piecewise-linear weights of the two neighbouring points,
    the trim is interpolated with them, and the outputs of each point's controller are summed with its weight
    (output blending). With ``sinc`` = 1 the weights blend the *increments* of the point outputs, summed into
    a held command (the velocity implementation, Kaminer et al., Automatica 31(8), 1995): with frozen weights
    the two forms are the same, while the weights move only the increments are blended, so a point whose
    state drifted while it was out of use brings no step with it. With ``sv`` empty none of this runs.

    Sensor delay: ``dly`` (per measured channel, whole controller samples) is a transport delay on what the
    controller sees: at t_k it gets the measurement sampled at t_(k - dly) (a ring buffer of the last
    ``max(dly) + 1`` samples), and before the first ``dly`` samples the one taken at t_0. ``Mh`` records the
    delayed measurement, as the controller saw it; the statistics are on the true state.

    Velocity hold (``hatt.shape[0] > 0``, :mod:`helirobust.heli.flight.velocity_hold`): per hold axis ``i`` the
    measured channel of the attitude ``hatt[i]`` and of the velocity ``hvel[i]``, the gain ``hgain[i]`` (rad
    per m/s) and ``hpar`` = [threshold (rad), filter coefficient alpha, washout coefficient beta]. Each sample
    ``b = hgain v_meas`` and ``l += beta (b - l)``; while ``|ref| <= threshold`` on the attitude the
    controller's reference there is ``f += alpha ((b - l) - f)``; while the stick is deflected it is the
    stick's and ``f`` follows it (so the switch is continuous). ``sqerr`` stays
    on the scenario's reference.
    """
    nt = ref.shape[0]
    nxc = Ad.shape[0]
    nv = Bd.shape[1]
    ny = Cd.shape[0]
    nm = meas_chan.shape[0]
    ts = h * n_sub
    z = z0.copy()
    xc = np.zeros(nxc)
    xcn = np.zeros(nxc)
    v = np.zeros(nv)
    yc = np.zeros(ny)
    meas = np.zeros(nm)
    cmd = np.zeros(4)
    craw = np.zeros(4)
    ua = np.zeros(4)
    ubuf = np.zeros(4)
    aux = np.zeros(N_AUX)
    k1 = np.zeros(_NZ)
    k2 = np.zeros(_NZ)
    k3 = np.zeros(_NZ)
    k4 = np.zeros(_NZ)
    zt = np.zeros(_NZ)
    npts = sv.shape[0]
    nbuf = 1
    for j in range(nm):
        if dly[j] + 1 > nbuf:
            nbuf = dly[j] + 1
    mbuf = np.zeros((nbuf, nm))
    wpt = np.zeros(max(npts, 1))
    xs = x_off.copy()
    us = u_trim.copy()
    yprev = np.zeros(ny)
    yacc = np.zeros(4)
    sval = 0.0
    nh = hatt.shape[0]
    hf = np.zeros(max(nh, 1))
    hl = np.zeros(max(nh, 1))
    rk = np.zeros(nm)
    status = _ST_COMPLETED
    reason = _R_NONE
    value = 0.0
    t_exit = (nt - 1) * ts
    n_done = 0
    for j in range(_NX):
        peak[j] = 0.0
    for i in range(4):
        satc[i] = 0.0
    for j in range(nm):
        sqerr[j] = 0.0
    for k in range(nt):
        # ---- checks on the state at t_k -----------------------------------------------------------------
        status, reason, value = _check_state(z, lim)
        # ---- measurement and controller -------------------------------------------------------------------
        kb = k % nbuf
        for j in range(nm):
            c = meas_chan[j]
            mbuf[kb, j] = z[c] - x_off[c] + d_out[k, j] + noise[k, j]
            meas[j] = mbuf[(k - dly[j]) % nbuf, j] if k >= dly[j] else mbuf[0, j]
        for j in range(nm):
            rk[j] = ref[k, j]
        for i in range(nh):
            ja = hatt[i]
            b = hgain[i] * meas[hvel[i]]
            hl[i] += hpar[2] * (b - hl[i])
            if abs(rk[ja]) > hpar[0]:
                hf[i] = rk[ja]
            else:
                hf[i] += hpar[1] * ((b - hl[i]) - hf[i])
                rk[ja] = hf[i]
        if npts > 0:
            s_meas = meas[smeas] + x_off[meas_chan[smeas]]
            sval = s_meas if k == 0 else sval + salpha * (s_meas - sval)
            _schedule(sval, sv, sx, su, wpt, xs, us)
        for i in range(nv):
            m = meas[in_meas[i]]
            if npts > 0 and srel[in_meas[i]] == 1:
                c = meas_chan[in_meas[i]]
                m -= xs[c] - x_off[c]
            v[i] = rk[in_meas[i]] - m if in_kind[i] == 1 else m
        for i in range(ny):
            acc = 0.0
            for j in range(nxc):
                acc += Cd[i, j] * xc[j]
            for j in range(nv):
                acc += Dd[i, j] * v[j]
            yc[i] = acc
        for i in range(nxc):
            acc = 0.0
            for j in range(nxc):
                acc += Ad[i, j] * xc[j]
            for j in range(nv):
                acc += Bd[i, j] * v[j]
            xcn[i] = acc
        for i in range(nxc):
            xc[i] = xcn[i]
        if npts > 0:
            for i in range(4):
                craw[i] = us[i] + d_in[k, i]
            for i in range(ny):
                if sgrp[i] < 0:
                    craw[out_inp[i]] += yc[i]
                elif sinc == 1:
                    yacc[out_inp[i]] += wpt[sgrp[i]] * (yc[i] - yprev[i])
                    yprev[i] = yc[i]
                else:
                    yc[i] *= wpt[sgrp[i]]
                    craw[out_inp[i]] += yc[i]
            if sinc == 1:
                for i in range(4):
                    craw[i] += yacc[i]
        else:
            for i in range(4):
                craw[i] = u_trim[i] + d_in[k, i]
            for i in range(ny):
                craw[out_inp[i]] += yc[i]
        for i in range(4):
            cmd[i] = _clip(craw[i], lo[i], hi[i])
            if craw[i] < lo[i] or craw[i] > hi[i]:
                satc[i] += 1.0
        # applied input at t_k: the servo position at its stops, or the new command without servos
        for i in range(4):
            ua[i] = _clip(z[_NX + i], lo[i], hi[i]) if servo_on else cmd[i]
        # ---- first RK4 stage at (z_k, command): also the advance ratio at t_k --------------------------------
        mu = math.nan
        if status == _ST_COMPLETED:
            _loop_deriv(z, cmd, p, e, lo, hi, wn2, twozw, lag_p, lag_r, servo_on, ubuf, aux, k1)
            mu = aux[_AUX_MU]
            if mu > lim[3]:
                status, reason, value = _ST_LEFT_VALIDITY, _R_MU, mu
        # ---- record -------------------------------------------------------------------------------------
        if k % stride == 0:
            row = k // stride
            if row < Xh.shape[0]:
                for j in range(_NX):
                    Xh[row, j] = z[j]
            if row < Uh.shape[0]:
                for i in range(4):
                    Uh[row, i] = ua[i]
            if row < Ch.shape[0]:
                for i in range(4):
                    Ch[row, i] = craw[i]
                    Sh[row, i] = 1 if (craw[i] < lo[i] or craw[i] > hi[i]) else 0
                for i in range(ny):
                    Yh[row, i] = yc[i]
                for j in range(nm):
                    Mh[row, j] = meas[j]
                MUh[row] = mu
        for j in range(_NX):
            dv = abs(z[j] - x_off[j])
            if dv > peak[j]:
                peak[j] = dv
        for j in range(nm):
            c = meas_chan[j]
            err = ref[k, j] - (z[c] - x_off[c])
            sqerr[j] += err * err
        n_done = k + 1
        if status != _ST_COMPLETED:
            t_exit = k * ts
            break
        if k == nt - 1:
            break
        # ---- integrate to t_{k+1} with the command held (ZOH), classical RK4 --------------------------------
        blown = _advance(z, cmd, p, e, lo, hi, wn2, twozw, lag_p, lag_r, servo_on, ubuf, aux, h, n_sub,
                         k1, k2, k3, k4, zt)
        if blown > 0:
            t_exit = k * ts + blown * h
            status, reason, value = _ST_NONFINITE, _R_NONFINITE, math.nan
            break
    istat[_S_STATUS] = status
    istat[_S_REASON] = reason
    istat[_S_NDONE] = n_done
    fstat[_F_TEXIT] = t_exit
    fstat[_F_VALUE] = value


@numba.njit(cache=True, parallel=True)
def _flight_batch(P, e, Z0, UT, XOFF, Ad, Bd, Cd, Dd, in_kind, in_meas, out_inp, meas_chan,
                  REF, NOISE, d_out, d_in, lo, hi, wn2, twozw, lag_p, lag_r, servo_on,
                  h, n_sub, lim, stride, sv, sx, su, sgrp, smeas, srel, salpha, sinc, dly, hatt, hvel, hgain, hpar,
                  XH, UH, CH, SH, YH, MH, MUH, ISTAT, FSTAT, SATC, PEAK, SQERR):
    """:func:`_flight` for every row of ``P`` (parameter vectors), in parallel (``numba.prange``)."""
    for i in numba.prange(P.shape[0]):
        _flight(P[i], e, Z0[i], UT[i], XOFF[i], Ad, Bd, Cd, Dd, in_kind, in_meas, out_inp, meas_chan,
                REF[i], NOISE[i], d_out, d_in, lo, hi, wn2, twozw, lag_p, lag_r, servo_on,
                h, n_sub, lim, stride, sv, sx, su, sgrp, smeas, srel, salpha, sinc, dly, hatt, hvel, hgain, hpar,
                XH[i], UH[i], CH[i], SH[i],
                YH[i], MH[i], MUH[i],
                ISTAT[i], FSTAT[i], SATC[i], PEAK[i], SQERR[i])
