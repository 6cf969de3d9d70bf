"""The bilinear (w-plane) map between a discrete system and a continuous one, with signal names and frequencies.

A discrete system ``Gd(z)`` of sample time ``dt`` and the continuous ``Gw(s) = Gd((a + s)/(a - s))``,
``a = 2/dt``, are the same operator seen on two boundaries: the unit circle maps onto the imaginary axis,
``Gw(j nu) = Gd(exp(j omega dt))`` with ``nu = a tan(omega dt / 2)`` (the frequency *warping*), the unit disc
onto the open left half-plane, and every norm on the boundary, stability and every linear-fractional
interconnection are preserved (Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, 3rd ed., 1998,
Sec. 6.3.2; Zhou, Doyle & Glover, *Robust and Optimal Control*, 1996, Sec. 21.1). So a continuous-time design or
analysis method run on ``Gw`` designs or analyses the sampled system exactly: synthesize ``Kw`` for ``Pw``, map it
back, and ``Fl(Pd, Kd)`` maps to ``Fl(Pw, Kw)``. :func:`helirobust.robust.hinf.hinfsyn` does so for discrete
plants; :func:`helirobust.robust.musyn.musyn` and :func:`helirobust.robust.mu.mu_analysis` use this module.

The matrices are :func:`helirobust.robust.norms.bilinear_to_continuous` and its inverse; here they keep the
signal and state names, and the grids of frequencies are warped and unwarped.
"""

from __future__ import annotations

import math

import control
import numpy as np

from helirobust.errors import InputError
from helirobust.robust.freqresp import ss_data
from helirobust.robust.norms import bilinear_to_continuous, bilinear_to_discrete

__all__ = ["to_w_plane", "from_w_plane", "warp", "unwarp"]


def _named_like(sys: control.StateSpace, matrices, dt: float) -> control.StateSpace:
    """``matrices`` (A, B, C, D) with the signal and state names of ``sys``, sample time ``dt`` (0: continuous)."""
    names = {"states": list(sys.state_labels)} if sys.nstates else {}
    return control.ss(*matrices, dt, inputs=list(sys.input_labels), outputs=list(sys.output_labels),
                      name=sys.name, **names)


def to_w_plane(sys: control.StateSpace) -> control.StateSpace:
    """The continuous ``Gw(s) = Gd((a + s)/(a - s))``, ``a = 2/dt``, of a discrete ``sys``, names kept.

    Raises
    ------
    InputError
        ``sys`` is continuous or has no definite sample time.
    NumericalError
        ``sys`` has a pole at ``z = -1`` (it maps to infinity).
    """
    dt = sys.dt
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not dt > 0:
        raise InputError("sys", f"must be discrete with a definite sample time, got dt = {dt!r}")
    return _named_like(sys, bilinear_to_continuous(*ss_data(sys)[:4], float(dt)), 0)


def from_w_plane(sys: control.StateSpace, dt: float) -> control.StateSpace:
    """The discrete ``Gd(z) = Gw(a (z - 1)/(z + 1))``, sample time ``dt`` (s), of a continuous ``sys``, names kept
    (Tustin's method without prewarping; the inverse of :func:`to_w_plane`)."""
    if sys.dt not in (0, None) and sys.dt is not False:
        raise InputError("sys", f"must be continuous, got dt = {sys.dt!r}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise InputError("dt", f"must be a positive sample time (s), got {dt!r}")
    return _named_like(sys, bilinear_to_discrete(*ss_data(sys)[:4], float(dt)), float(dt))


def warp(omega, dt: float) -> np.ndarray:
    """w-plane frequencies ``nu = (2/dt) tan(omega dt / 2)`` (rad/s) of the discrete frequencies ``omega``
    (rad/s, in ``[0, pi/dt)``: the Nyquist frequency maps to infinity)."""
    w = np.asarray(omega, dtype=float)
    if np.any(w < 0) or np.any(w >= math.pi / dt) or not np.all(np.isfinite(w)):
        raise InputError("omega", f"must lie in [0, pi/dt) = [0, {math.pi / dt:.4g}) rad/s, the frequencies below "
                                  f"the Nyquist frequency of the sample time {dt:g} s")
    return (2.0 / dt) * np.tan(w * dt / 2.0)


def unwarp(nu, dt: float) -> np.ndarray:
    """The discrete frequencies ``omega = (2/dt) atan(nu dt / 2)`` (rad/s) of w-plane frequencies ``nu``."""
    return (2.0 / dt) * np.arctan(np.asarray(nu, dtype=float) * dt / 2.0)
