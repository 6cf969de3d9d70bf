"""Attitude command, velocity hold: the mode logic that brakes the helicopter while the stick is centred.

An attitude-command design tracks the stick's roll and pitch angles. In hover a held attitude accelerates the
helicopter, and once the stick is centred the speed it built decays only through the airframe's drag. The
attitude-command / velocity-hold response type of ADS-33E-PRF (US Army, Aeronautical Design Standard,
Performance Specification, Handling Qualities Requirements for Military Rotorcraft, 2000, sec. 3.2.6 and
3.2.9; Padfield, Helicopter Flight Dynamics, 2nd ed., 2007, sec. 6.3) switches an outer velocity loop in on
each axis whose stick is centred: the attitude reference given to the attitude controller is

* the stick's attitude command while it is deflected (``|r - r_trim| > threshold``), and
* while it is centred, a braking attitude from the measured body velocity of that axis,
  ``r_att = K v_axis``, through a first-order low-pass of time constant ``filter_s`` that starts from the
  stick's last command, so the switch is continuous, and a washout ``s / (s + washout_rad_s)`` that takes the
  outer loop out far below its bandwidth (where an attitude design that releases the attitude may answer a
  held attitude with the opposite speed).

In discrete time (the flight kernel and the exported code, sample time ``ts``), per axis and sample:
``b = K v``, ``l += beta (b - l)``, then ``f = r_stick`` while deflected, else ``f += alpha ((b - l) - f)``
and the reference is ``f``; ``alpha = 1 - exp(-ts / filter_s)``, ``beta = 1 - exp(-washout ts)`` (the poles
mapped by ``z = exp(s ts)``).

The pairing and the gain come from the design model's gravity terms (:func:`velocity_hold_law`): the
attitude ``a`` drives the body velocity ``v`` with the largest ``|dv'/da|`` (``u' = -g theta``,
``v' = +g phi`` in hover), and ``K = -bandwidth / (dv'/da)``, so with the attitude loop much faster than the
velocity loop the velocity decays as ``v' = -bandwidth v``. The outer loop is closed by the mode logic, not by
the synthesis: the design's controller is unchanged, and the same law runs in the nonlinear flight's kernel
(:mod:`helirobust.heli.flight._kernel`), in the exported code (:mod:`helirobust.heli.design.controller_code`)
and, for the linear margins with the hold engaged, as a prefilter on the controller's measurements
(:meth:`VelocityHold.prefilter`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import control
import numpy as np

from ...errors import ConfigError, InputError

__all__ = ["VelocityHoldSettings", "HoldAxis", "VelocityHold", "velocity_hold_law", "parse_velocity_hold",
           "HOLD_ATTITUDES", "HOLD_VELOCITIES"]

#: The attitude angles a hold acts on, and the body velocities it can brake with.
HOLD_ATTITUDES = ("phi", "theta")
HOLD_VELOCITIES = ("u", "v")

_KEYS = ("bandwidth_rad_s", "threshold_rad", "filter_s", "washout_rad_s")
#: The smallest gravity term accepted as a pairing (m/s^2 per rad): hover's is g = 9.81.
_MIN_GRAVITY_TERM = 1.0


@dataclass(frozen=True)
class VelocityHoldSettings:
    """The design file's ``[velocity_hold]`` table.

    Parameters
    ----------
    bandwidth_rad_s : float
        Closing rate of the velocity loop (rad/s): with the hold engaged the velocity decays as
        ``exp(-bandwidth t)``. Keep it well below the attitude loop's bandwidth (0.2-0.4 rad/s for a 1 s
        attitude rise time).
    threshold_rad : float
        The stick counts as centred on an axis while its attitude command is within this of the trim (rad).
    filter_s : float
        Time constant (s) of the low-pass on the braking attitude (0: none).
    washout_rad_s : float
        Corner (rad/s) of a washout ``s / (s + washout)`` on the braking attitude (0: none). An attitude design
        that releases the attitude at very low frequency (a washout in its tracking weight) can turn the sign of
        its attitude-to-velocity response there; the hold's washout takes the outer loop out below that
        frequency, far below its bandwidth.
    """

    bandwidth_rad_s: float
    threshold_rad: float
    filter_s: float = 0.0
    washout_rad_s: float = 0.0

    def to_dict(self) -> dict[str, float]:
        return {"bandwidth_rad_s": self.bandwidth_rad_s, "threshold_rad": self.threshold_rad,
                "filter_s": self.filter_s, "washout_rad_s": self.washout_rad_s}


def _number(table: Mapping, key: str, source, *, lo: float, hi: float, lo_open: bool) -> float:
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)):
        raise ConfigError(f"velocity_hold.{key}", f"must be a finite number, got {v!r}", source)
    v = float(v)
    if (v <= lo if lo_open else v < lo) or v > hi:
        raise ConfigError(f"velocity_hold.{key}", f"must be in {'(' if lo_open else '['}{lo:g}, {hi:g}], got {v:g}",
                          source)
    return v


def parse_velocity_hold(table: Mapping[str, Any] | None, source=None) -> VelocityHoldSettings | None:
    """Validate a ``[velocity_hold]`` table (None without one).

    ``bandwidth_rad_s`` in (0, 2] rad/s and ``threshold_rad`` in (0, 0.1] rad are required; ``filter_s`` in
    [0, 5] s and ``washout_rad_s`` in [0, bandwidth / 10] default to 0.

    Raises
    ------
    ConfigError
        Naming the field (``velocity_hold.<key>``) and the reason.
    """
    if table is None:
        return None
    if not isinstance(table, Mapping):
        raise ConfigError("velocity_hold", f"must be a table, got {type(table).__name__}", source)
    unknown = [k for k in table if k not in _KEYS]
    if unknown:
        raise ConfigError(f"velocity_hold.{unknown[0]}", f"unknown key; keys are {', '.join(_KEYS)}", source)
    for k in ("bandwidth_rad_s", "threshold_rad"):
        if k not in table:
            raise ConfigError(f"velocity_hold.{k}", "is required", source)
    bw = _number(table, "bandwidth_rad_s", source, lo=0.0, hi=2.0, lo_open=True)
    thr = _number(table, "threshold_rad", source, lo=0.0, hi=0.1, lo_open=True)
    tau = _number(table, "filter_s", source, lo=0.0, hi=5.0, lo_open=False) if "filter_s" in table else 0.0
    wo = (_number(table, "washout_rad_s", source, lo=0.0, hi=bw / 10.0, lo_open=False) if "washout_rad_s" in table
          else 0.0)
    return VelocityHoldSettings(bw, thr, tau, wo)


@dataclass(frozen=True)
class HoldAxis:
    """One axis of the hold: while its stick is centred, ``attitude`` is commanded to ``gain * velocity``
    (deviations from the trim; rad per m/s)."""

    attitude: str
    velocity: str
    gain: float
    gravity_term: float   # d(velocity')/d(attitude) of the design model, m/s^2 per rad


@dataclass(frozen=True)
class VelocityHold:
    """The resolved hold law of a design (:func:`velocity_hold_law`; in ``design.json`` as ``velocity_hold``)."""

    axes: tuple[HoldAxis, ...]
    bandwidth_rad_s: float
    threshold_rad: float
    filter_s: float
    washout_rad_s: float = 0.0

    def alpha(self, ts: float) -> float:
        """Coefficient of the discrete low-pass ``f += alpha (b - f)`` at sample time ``ts`` (s), the pole of
        ``1 / (filter_s s + 1)`` mapped by ``z = exp(s ts)``: ``1 - exp(-ts / filter_s)``; 1 without filter."""
        return 1.0 if self.filter_s <= 0 else 1.0 - math.exp(-float(ts) / self.filter_s)

    def beta(self, ts: float) -> float:
        """Coefficient of the washout's low-pass ``l += beta (b - l)`` (the washout's output is ``b - l``) at
        sample time ``ts`` (s): ``1 - exp(-washout ts)``; 0 without washout."""
        return 0.0 if self.washout_rad_s <= 0 else 1.0 - math.exp(-self.washout_rad_s * float(ts))

    def kernel_parameters(self, ts: float) -> np.ndarray:
        """``[threshold, alpha, beta]``, the law's parameters as the flight kernel and the exported code take
        them (each sample, per axis: ``b = gain v``, ``l += beta (b - l)``, then ``f = r`` while the stick is
        deflected, else ``f += alpha ((b - l) - f)`` and ``r = f``)."""
        return np.array([self.threshold_rad, self.alpha(ts), self.beta(ts)], dtype=float)

    def centred_thresholds(self) -> dict[str, float]:
        """``{attitude: threshold_rad}`` of every held axis: a reference within the threshold of the centre hands
        that axis to the hold (the ``held`` argument of :func:`helirobust.heli.closed_loop_metrics.metrics_json`)."""
        return {a.attitude: self.threshold_rad for a in self.axes}

    def summary(self) -> dict[str, Any]:
        return {"bandwidth_rad_s": self.bandwidth_rad_s, "threshold_rad": self.threshold_rad,
                "filter_s": self.filter_s, "washout_rad_s": self.washout_rad_s,
                "axes": [{"attitude": a.attitude, "velocity": a.velocity, "gain_rad_per_m_s": a.gain,
                          "gravity_term_m_s2_per_rad": a.gravity_term} for a in self.axes]}

    @classmethod
    def from_summary(cls, data: Mapping[str, Any] | None) -> "VelocityHold | None":
        """The hold recorded in ``design.json`` (None: the design has none)."""
        if not data:
            return None
        try:
            axes = tuple(HoldAxis(str(a["attitude"]), str(a["velocity"]), float(a["gain_rad_per_m_s"]),
                                  float(a["gravity_term_m_s2_per_rad"])) for a in data["axes"])
            return cls(axes, float(data["bandwidth_rad_s"]), float(data["threshold_rad"]), float(data["filter_s"]),
                       float(data.get("washout_rad_s", 0.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError("velocity_hold", f"design.json's velocity_hold is malformed ({exc!r}); run helirobust "
                                              "design again") from None

    def check_signals(self, references: Sequence[str], measured: Sequence[str]) -> None:
        """Refuse a loop that cannot run the hold: each axis's attitude must be among the controller's
        ``references`` (its tracking errors) and its velocity among the ``measured`` signals.

        Raises
        ------
        InputError
            (``velocity_hold``) naming the axis and the missing signal.
        """
        for a in self.axes:
            if a.attitude not in references:
                raise InputError("velocity_hold", f"holds {a.attitude}, which the controller does not track "
                                                  f"(it tracks {', '.join(references) or 'nothing'})")
            if a.velocity not in measured:
                raise InputError("velocity_hold", f"brakes {a.attitude} with {a.velocity}, which the controller does "
                                                  f"not measure (measured: {', '.join(measured) or 'nothing'})")

    def prefilter(self, signals: Sequence[str]) -> control.StateSpace:
        """The hold engaged, as a linear map of the controller's measured signals ``y`` (the attitude angles
        and velocities among them, deviations from trim) to what the controller's attitude error sees:
        ``y'_att = y_att - F(s) K y_vel`` (``F`` the low-pass times the washout), every other signal passed
        through. The loop with the hold engaged is the controller ``K_y`` (as ``u = K_y y``) in series with it.

        Raises
        ------
        InputError
            A hold axis whose attitude or velocity is not among ``signals``.
        """
        sig = list(signals)
        self.check_signals(sig, sig)
        n = len(sig)
        D = np.eye(n)
        A, B, C, names = [], [], [], []   # one row per state: lp (washout's low-pass) then f (the filter)
        for a in self.axes:
            ia, iv = sig.index(a.attitude), sig.index(a.velocity)
            lp = f = None
            if self.washout_rad_s > 0:
                lp = len(A)
                A.append({lp: -self.washout_rad_s})
                B.append({iv: self.washout_rad_s * a.gain})
                names.append(f"hold_washout_{a.attitude}")
            if self.filter_s > 0:
                f = len(A)
                A.append({f: -1.0 / self.filter_s, **({} if lp is None else {lp: -1.0 / self.filter_s})})
                B.append({iv: a.gain / self.filter_s})
                names.append(f"hold_filter_{a.attitude}")
                C.append((ia, f, 1.0))
            else:
                D[ia, iv] -= a.gain
                if lp is not None:
                    C.append((ia, lp, -1.0))
        nx = len(A)
        Am, Bm, Cm = np.zeros((nx, nx)), np.zeros((nx, n)), np.zeros((n, nx))
        for i, row in enumerate(A):
            for j, v in row.items():
                Am[i, j] = v
        for i, row in enumerate(B):
            for j, v in row.items():
                Bm[i, j] = v
        for ia, j, v in C:
            Cm[ia, j] -= v
        if nx == 0:
            return control.ss(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((n, 0)), D, inputs=sig, outputs=sig)
        return control.ss(Am, Bm, Cm, D, inputs=sig, outputs=sig, states=names)


def velocity_hold_law(settings: VelocityHoldSettings, model: control.StateSpace,
                      tracked: Sequence[str]) -> VelocityHold:
    """The hold law of a design: one axis per tracked attitude angle (phi, theta), each paired with the body
    velocity (u, v) its gravity term drives hardest in ``model`` (``A[v, att]``), with gain
    ``-bandwidth / A[v, att]`` (rad per m/s; module docstring).

    Raises
    ------
    ConfigError
        (``velocity_hold``) the design tracks no attitude angle, the model lacks the states, or no velocity
        depends on an attitude through gravity (at least 1 m/s^2 per rad).
    """
    atts = [a for a in HOLD_ATTITUDES if a in tracked]
    if not atts:
        raise ConfigError("velocity_hold", f"applies to a design that tracks roll or pitch attitude (it tracks "
                                           f"{', '.join(tracked)})")
    states = list(model.state_labels) if model.nstates else []
    missing = [s for s in atts + list(HOLD_VELOCITIES) if s not in states]
    if missing:
        raise ConfigError("velocity_hold", f"the design model has no state {missing[0]!r}: the hold's pairing and "
                                           "gain come from its gravity terms")
    A = np.asarray(model.A, dtype=float)
    axes = []
    for a in atts:
        terms = {vel: A[states.index(vel), states.index(a)] for vel in HOLD_VELOCITIES}
        vel = max(terms, key=lambda k: abs(terms[k]))
        g = float(terms[vel])
        if abs(g) < _MIN_GRAVITY_TERM:
            raise ConfigError("velocity_hold", f"no body velocity depends on {a} through gravity in the design model "
                                               f"(largest term {g:.3g} m/s^2 per rad)")
        axes.append(HoldAxis(a, vel, -settings.bandwidth_rad_s / g, g))
    return VelocityHold(tuple(axes), settings.bandwidth_rad_s, settings.threshold_rad, settings.filter_s,
                        settings.washout_rad_s)
