"""A controller from outside the package flown on the nonlinear helicopter: the compiled C code of
``helirobust export --format c`` through ctypes (:class:`CompiledController`), the Python module of
``--format python``, or any object with the same step function.

:func:`simulate_nonlinear_external` flies the loop of :func:`helirobust.heli.flight.simulate_nonlinear` (same
set-up, heading-heave stabilizer, servos, saturation, noise, RK4 of the same compiled model derivative
``_loop_deriv``, same checks and exit statuses, same result) with the design controller's block replaced by
calls to ``controller.step(meas, ref)`` once per sample. The loop around those calls runs in Python (numpy):
it is the software-in-the-loop check of the exported code, not a fast simulator. The state checks and the RK4
steps are the kernel's own compiled functions (``_check_state``, ``_advance``).

An external controller has

* ``measured``, ``references``, ``commands``: tuples of channel names (states of
  :data:`~helirobust.heli.signals.NONLINEAR_STATES`; airframe inputs for the commands), and optionally
  ``inputs``, the controller's input names (``e_<ch>``, ``<ch>``) in its order;
* ``reset()``: back to the trim;
* ``step(meas, ref)``: absolute measurements and references (SI) in, absolute actuator commands out;
* for a scheduled controller, ``scheduling_variable`` (a measured channel) and ``step(meas, ref, sched)`` with
  the measured value of that channel (absolute).
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import shutil
import subprocess
from pathlib import Path

import control
import numpy as np

from ...errors import InputError, UnsupportedError
from ..design.code_render import render_c
from ..design.controller_code import ControllerCode
from ..model import AUX_INDEX, N_AUX
from ._kernel import (_F_TEXIT, _F_VALUE, _NX, _NZ, _R_MU, _R_NONE, _R_NONFINITE, _S_NDONE, _S_REASON, _S_STATUS,
                      _ST_COMPLETED, _ST_LEFT_VALIDITY, _ST_NONFINITE, _advance, _check_state, _loop_deriv)
from .api import _fly
from .controllers import LoopController
from .loop_setup import DEFAULT_CONTROLLER_RATE_HZ, DEFAULT_STEP_S
from .results import NonlinearResult

__all__ = ["CompiledController", "simulate_nonlinear_external", "EXTERNAL_NAME"]

#: Name of the external controller in the flight's results (its outputs are ``K.<command>``, as a design's).
EXTERNAL_NAME = "K"


class CompiledController:
    """The C code of a :class:`~helirobust.heli.design.controller_code.ControllerCode`, compiled with the system
    C compiler into a shared library and called through ctypes.

    Parameters
    ----------
    code : ControllerCode
    folder : path
        Where the sources and the library are written.
    precision : {"double", "float"}
    anti_windup : bool
        Value of the state's ``anti_windup`` flag after each ``reset`` (the code's default is off).
    compiler : str, optional
        Defaults to ``cc``, else ``gcc``, from the PATH.

    Raises
    ------
    UnsupportedError
        No C compiler, or the code does not compile (the compiler's message).
    """

    def __init__(self, code: ControllerCode, folder, *, precision: str = "double", anti_windup: bool = False,
                 compiler: str | None = None):
        cc = compiler or shutil.which("cc") or shutil.which("gcc")
        if cc is None:
            raise UnsupportedError("compiler", "no C compiler (cc or gcc) on the PATH")
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        files = render_c(code, precision=precision)
        for name, text in files.items():
            (folder / name).write_text(text)
        # named by its source: the dynamic loader keeps a library loaded under its path, so new code written
        # to the same folder must get a new name to be loaded at all
        digest = hashlib.sha256("".join(files.values()).encode("utf-8")).hexdigest()[:16]
        lib = folder / f"libhelirobust_controller_{precision}_{digest}.so"
        run = subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-shared", "-fPIC", "-o",
                              str(lib), str(folder / "helirobust_controller.c")], capture_output=True, text=True)
        if run.returncode != 0:
            raise UnsupportedError("compiler", f"{cc} failed: {run.stderr.strip()[:400]}")
        self._lib = ctypes.CDLL(str(lib))
        self._real = ctypes.c_double if precision == "double" else ctypes.c_float

        fields = [("x", self._real * max(code.nx, 1))]
        if code.schedule is not None:
            fields += [("y_prev", self._real * len(code.outputs)), ("u_sum", self._real * len(code.commands)),
                       ("sched", self._real), ("started", ctypes.c_int)]
        if code.hold is not None:
            fields += [("hold_f", self._real * code.hold.naxes), ("hold_l", self._real * code.hold.naxes)]

        class _State(ctypes.Structure):
            _fields_ = fields + [("anti_windup", ctypes.c_int)]

        self._state = _State()
        self.measured, self.references, self.commands = code.measured, code.references, code.commands
        self.inputs = tuple(n for n, _, _ in code.inputs)
        if code.schedule is not None:
            self.scheduling_variable = code.schedule.variable
        self.precision, self.anti_windup, self.library = precision, bool(anti_windup), lib
        self._meas_t = self._real * len(self.measured)
        self._ref_t = self._real * max(len(self.references), 1)
        self._cmd_t = self._real * len(self.commands)
        self.reset()

    def reset(self) -> None:
        """``hr_init``: the state at the trim, then the anti-windup flag."""
        self._lib.hr_init(ctypes.byref(self._state))
        self._state.anti_windup = int(self.anti_windup)

    def step(self, meas, ref, sched=None) -> np.ndarray:
        """``hr_step`` on absolute measurements and references (and the measured scheduling variable of a
        scheduled controller); the clipped absolute commands."""
        cmd = self._cmd_t()
        extra = () if sched is None else (self._real(sched),)
        self._lib.hr_step(ctypes.byref(self._state), self._meas_t(*meas), self._ref_t(*ref), *extra, cmd)
        return np.array(list(cmd), dtype=float)


def _wiring(controller) -> LoopController:
    """A zero-state LoopController with the external controller's inputs and outputs: it gives the flight's
    measurement map (references, measured channels, driven inputs) and its result names."""
    try:
        meas, refs, cmds = (tuple(str(n) for n in getattr(controller, a)) for a in ("measured", "references",
                                                                                     "commands"))
    except (AttributeError, TypeError):
        raise InputError("controller", "an external controller needs measured, references and commands (names), "
                                       "reset() and step(meas, ref)") from None
    if not callable(getattr(controller, "step", None)) or not callable(getattr(controller, "reset", None)):
        raise InputError("controller", "an external controller needs reset() and step(meas, ref)")
    labels = getattr(controller, "inputs", None)
    labels = list(dict.fromkeys(str(n) for n in labels)) if labels is not None else \
        [f"e_{c}" for c in refs] + [c for c in meas if c not in refs]
    sys = control.ss(np.zeros((0, 0)), np.zeros((0, len(labels))), np.zeros((len(cmds), 0)),
                     np.zeros((len(cmds), len(labels))), inputs=labels, outputs=list(cmds), name=EXTERNAL_NAME)
    return LoopController(sys, name=EXTERNAL_NAME)


def _external_kernel(controller, loop):
    """A function with the signature of the compiled kernel ``_flight`` that runs the same loop in numpy with
    the first controller's outputs taken from ``controller.step``."""
    if loop.sv.shape[0]:
        raise UnsupportedError("controller", "a scheduled loop cannot fly an external controller")
    n_ext = len(controller.commands)
    measured = loop.measured
    mi = np.array([measured.index(c) for c in controller.measured], dtype=int)
    ri = np.array([measured.index(c) for c in controller.references], dtype=int)
    svar = getattr(controller, "scheduling_variable", None)
    si = None if svar is None else measured.index(svar)
    mu_slot = AUX_INDEX["mu"]
    # a per-channel sensor delay in controller samples, where the loop has one (the measurement of t_(k - d))
    dly = getattr(loop, "dly", None)
    delay = np.asarray(dly if dly is not None and len(dly) == len(measured) else np.zeros(len(measured)), dtype=int)

    def kernel(p, e, z0, u_trim, x_off, Ad, Bd, Cd, Dd, in_kind, in_meas, out_inp, meas_chan, ref, noise, d_out,
               d_in, lo, hi, wn2, twozw, lag_p, lag_r, servo_on, h, n_sub, lim, stride, *rest):
        # rest: the schedule's arguments (unused: no schedule here) and any the kernel adds after them, then the
        # twelve history and statistics arrays
        Xh, Uh, Ch, Sh, Yh, Mh, MUh, istat, fstat, satc, peak, sqerr = rest[-12:]
        raw = []
        nt, ts = ref.shape[0], h * n_sub
        z, xc = z0.copy(), np.zeros(Ad.shape[0])
        ubuf, aux = np.zeros(4), np.zeros(N_AUX)
        k1, k2, k3, k4, zt = (np.zeros(_NZ) for _ in range(5))

        status, reason, value, t_exit, n_done = _ST_COMPLETED, _R_NONE, 0.0, (nt - 1) * ts, 0
        peak[:] = 0.0
        satc[:] = 0.0
        sqerr[:] = 0.0
        controller.reset()
        for k in range(nt):
            status, reason, value = _check_state(z, lim)
            raw.append(z[meas_chan] - x_off[meas_chan] + d_out[k] + noise[k])
            meas = np.array([raw[k - dj][j] if k >= dj else raw[0][j] for j, dj in enumerate(delay)])
            v = np.where(in_kind == 1, ref[k, in_meas] - meas[in_meas], meas[in_meas])
            yc = Cd @ xc + Dd @ v
            xc = Ad @ xc + Bd @ v
            args = (x_off[meas_chan[mi]] + meas[mi], x_off[meas_chan[ri]] + ref[k, ri])
            if si is not None:  # the measured scheduling variable, absolute (as the kernel's schedule sees it)
                args += (x_off[meas_chan[si]] + meas[si],)
            cmd_ext = np.asarray(controller.step(*args), dtype=float)
            yc[:n_ext] = cmd_ext - u_trim[out_inp[:n_ext]]
            craw = u_trim + d_in[k]
            for i in range(yc.shape[0]):
                craw[out_inp[i]] += yc[i]
            cmd = np.clip(craw, lo, hi)
            clipped = (craw < lo) | (craw > hi)
            satc += clipped
            ua = np.clip(z[_NX:_NX + 4], lo, hi) if servo_on else cmd
            mu = math.nan
            if status == _ST_COMPLETED:
                _loop_deriv(z, cmd, p, e, lo, hi, wn2, twozw, lag_p, lag_r, servo_on, ubuf, aux, k1)
                mu = aux[mu_slot]
                if mu > lim[3]:
                    status, reason, value = _ST_LEFT_VALIDITY, _R_MU, mu
            if k % stride == 0:
                row = k // stride
                if row < Xh.shape[0]:
                    Xh[row] = z[:_NX]
                if row < Uh.shape[0]:
                    Uh[row] = ua
                if row < Ch.shape[0]:
                    Ch[row], Sh[row], Yh[row], Mh[row], MUh[row] = craw, clipped, yc, meas, mu
            np.maximum(peak, np.abs(z[:_NX] - x_off), out=peak)
            sqerr += (ref[k] - (z[meas_chan] - x_off[meas_chan])) ** 2
            n_done = k + 1
            if status != _ST_COMPLETED:
                t_exit = k * ts
                break
            if k == nt - 1:
                break
            blown = _advance(z, cmd, p, e, lo, hi, wn2, twozw, lag_p, lag_r, servo_on, ubuf, aux, h, n_sub, k1, k2,
                             k3, k4, zt)
            if blown > 0:
                t_exit = k * ts + blown * h
                status, reason, value = _ST_NONFINITE, _R_NONFINITE, math.nan
                break
        istat[_S_STATUS], istat[_S_REASON], istat[_S_NDONE] = status, reason, n_done
        fstat[_F_TEXIT], fstat[_F_VALUE] = t_exit, value

    return kernel


def simulate_nonlinear_external(airframe, scenario, controller, *, trim_point=None, env=None, rng=None,
                                heading_heave="auto", controller_rate_hz: float = DEFAULT_CONTROLLER_RATE_HZ,
                                step_s: float = DEFAULT_STEP_S, duration_s: float | None = None, limits=None,
                                saturate: bool = True, servo: bool = True, servo_lag: bool = False,
                                noise: bool = True, initial_deviation=None, sensor_delay_s=None) -> NonlinearResult:
    """Fly an external controller (see the module docstring) as :func:`helirobust.heli.flight.simulate_nonlinear`
    flies a design's controller; the arguments are those of that function.

    The controller's outputs appear in the result as ``K.<command>`` deviations from the trim command, as the
    design controller's do in :func:`helirobust.heli.flight.design_flight.simulate_nonlinear_design`.
    """
    wiring = _wiring(controller)
    return _fly(airframe, scenario, wiring, lambda loop: _external_kernel(controller, loop), trim_point=trim_point,
                env=env, rng=rng, initial_deviation=initial_deviation, heading_heave=heading_heave,
                controller_rate_hz=controller_rate_hz, step_s=step_s, duration_s=duration_s, limits=limits,
                saturate=saturate, servo=servo, servo_lag=servo_lag, noise=noise, sensor_delay_s=sensor_delay_s)
