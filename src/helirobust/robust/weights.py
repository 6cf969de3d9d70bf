"""Weighting functions for mixed-sensitivity H-infinity design.

* :func:`performance_weight`, :func:`control_weight`: the standard first-order forms
  ``W1 = (s/M + w0)/(s + w0 A)`` (the performance weight on the sensitivity S: gain ``1/A`` at low frequency,
  ``1/M`` at high frequency, crossing 1 near ``w0``; Skogestad & Postlethwaite, Sec. 2.8.2) and its high-pass
  mirror ``W2 = (s + w0/M)/(A s + w0)`` (on the control sensitivity KS: ``1/M`` at low frequency, ``1/A`` at
  high frequency);
* :func:`makeweight`: MATLAB's ``makeweight(dcgain, [freq, mag], hfgain)`` for first order;
* :func:`diagonal_weight`: per-channel weights assembled into a named diagonal system;
* :func:`validate_weight`: the checks every weight passes (finite, proper, stable, minimum phase, no zero on
  the stability boundary, not identically zero), each failure a :class:`helirobust.errors.WeightError`
  that says what to change.

A weight must be stable and minimum phase because it is a frequency-dependent bound, not part of the loop:
an unstable weight is an unstabilizable mode of the generalized plant (assumption A1 of H-infinity
synthesis), and its inverse (the bound ``|S| < |W^-1|``) must be stable too (Skogestad & Postlethwaite,
Multivariable Feedback Control, 2nd ed., 2005, Sec. 3.4.6 and 9.3).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from numbers import Real

import control
import numpy as np
import scipy.linalg

from helirobust.errors import WeightError
from helirobust.robust.freqresp import evaluate, freqresp, ss_data

__all__ = [
    "performance_weight",
    "control_weight",
    "makeweight",
    "as_weight",
    "validate_weight",
    "diagonal_weight",
    "weight_gains",
]


def _finite_positive(field: str, value, *, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise WeightError(field, f"must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise WeightError(field, f"must be finite, got {v}")
    if v < 0 or (v == 0 and not allow_zero):
        need = "non-negative" if allow_zero else "positive"
        raise WeightError(field, f"must be {need}, got {v}")
    return v


def _discretize(W: control.StateSpace, dt: float | None, prewarp: float | None, field: str):
    if dt is None or dt == 0:
        return W
    dt = _finite_positive(f"{field}.dt", dt)
    if prewarp is not None and prewarp >= math.pi / dt:
        raise WeightError(f"{field}.dt", f"the frequency {prewarp} rad/s is above the Nyquist frequency "
                          f"pi/dt = {math.pi / dt:.6g} rad/s; use a shorter sample time or a lower frequency")
    return control.sample_system(W, dt, method="tustin", prewarp_frequency=prewarp)


def _first_order(num, den, dt: float | None, prewarp: float, name: str) -> control.StateSpace:
    """SISO weight ``num(s)/den(s)`` named ``name``, Tustin-discretized (prewarped at ``prewarp`` rad/s) when
    ``dt`` is given.

    The same coefficients give the same (shared) system: a design checks its weights when it is read and builds
    them again for the synthesis, and the studio rebuilds every weight on each change while only one has
    changed; python-control's transfer-function conversion is most of a weight's cost (about 15 ms). The
    systems are values: nothing in the package changes a weight in place.
    """
    return _first_order_cached(tuple(map(float, num)), tuple(map(float, den)),
                               None if dt is None else float(dt), float(prewarp), str(name))


@functools.lru_cache(maxsize=256)
def _first_order_cached(num: tuple, den: tuple, dt: float | None, prewarp: float, name: str) -> control.StateSpace:
    W = control.ss(control.tf(list(num), list(den)))
    W = _discretize(W, dt, prewarp, name)
    return control.ss(W, inputs=1, outputs=1, name=name)


def _bound_weight(M, w0, A, dt: float | None, name: str, zero_a: str, why_below: str,
                  coefficients) -> control.StateSpace:
    """A first-order ``(M, w0, A)`` weight with the checks both forms share; ``zero_a`` and ``why_below`` explain
    why ``A`` must be positive and below ``M``, ``coefficients(M, w0, A)`` gives ``(num, den)``."""
    M = _finite_positive(f"{name}.M", M)
    w0 = _finite_positive(f"{name}.w0", w0)
    if isinstance(A, Real) and float(A) == 0.0:
        raise WeightError(f"{name}.A", f"must be positive: {zero_a}")
    A = _finite_positive(f"{name}.A", A)
    if A >= M:
        raise WeightError(f"{name}.A", f"must be below M (got A = {A}, M = {M}): {why_below}")
    num, den = coefficients(M, w0, A)
    return _first_order(num, den, dt, w0, name)


def performance_weight(M: float, w0: float, A: float, *, dt: float | None = None,
                       name: str = "W1") -> control.StateSpace:
    """Performance weight on the sensitivity, ``W1(s) = (s/M + w0)/(s + w0 A)`` (Skogestad & Postlethwaite,
    Multivariable Feedback Control, 2nd ed., Sec. 2.8.2).

    ``1/|W1|`` is the bound on ``sigma_max(S)``: ``A`` at low frequency (the allowed
    steady-state error), ``M`` at high frequency (the allowed peak of S), crossing 1 near ``w0``.

    Parameters
    ----------
    M : float
        High-frequency bound on the sensitivity, ``M > A`` (typically 1.5-2, i.e. 3.5-6 dB).
    w0 : float
        Desired closed-loop bandwidth (rad/s), ``w0 > 0``.
    A : float
        Low-frequency bound on the sensitivity (attenuation of disturbances within the bandwidth),
        ``0 < A < M`` (typically 1e-4-1e-2). ``A = 0`` would put an integrator on the imaginary axis, which
        violates the H-infinity assumptions: use a small positive value.
    dt : float, optional
        Sample time (s): returns the Tustin discretization prewarped at ``w0``.
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        First-order SISO weight.
    """
    return _bound_weight(M, w0, A, dt, name,
                         "A = 0 puts the pole of W1 at s = 0 (an integrator on the imaginary axis), which "
                         "H-infinity synthesis cannot handle; use a small A such as 1e-4 (steady-state error bound "
                         "1e-4)",
                         "W1 bounds S by A at low frequency and by M at high frequency, so A < M (typically "
                         "A <= 0.01, M about 2)",
                         lambda M, w0, A: ([1.0 / M, w0], [1.0, w0 * A]))


def control_weight(M: float, w0: float, A: float, *, dt: float | None = None,
                   name: str = "W2") -> control.StateSpace:
    """High-pass weight on the control sensitivity, ``W2(s) = (s + w0/M)/(A s + w0)``.

    Gain ``1/M`` at low frequency and ``1/A`` at high frequency, so ``1/|W2|`` allows ``M`` at low
    frequency and limits the weighted signal to ``A`` above about ``w0/A``: the mirror image of
    :func:`performance_weight`, with the usual form of a complementary-sensitivity weight.

    Parameters
    ----------
    M : float
        Low-frequency bound (``M > A``).
    w0 : float
        Corner frequency (rad/s), ``w0 > 0``.
    A : float
        High-frequency bound, ``0 < A < M``. ``A = 0`` makes the weight improper (a pure derivative).
    dt : float, optional
        Sample time (s): Tustin discretization prewarped at ``w0``.
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        First-order SISO weight.
    """
    return _bound_weight(M, w0, A, dt, name,
                         "A = 0 makes W2 = (s + w0/M)/w0 improper (gain growing without bound); use a small A "
                         "such as 0.01 (high-frequency gain 100)",
                         "W2 has gain 1/M at low frequency and 1/A at high frequency, so A < M makes it the "
                         "intended high-pass weight",
                         lambda M, w0, A: ([1.0, w0 / M], [A, w0]))


def makeweight(dc: float, crossover, hf: float, *, dt: float | None = None,
               name: str = "W") -> control.StateSpace:
    """First-order weight with given low-frequency, crossover and high-frequency gains (MATLAB ``makeweight``).

    ``W(s) = (hf s + p dc)/(s + p)`` with ``|W(0)| = dc``, ``|W(j freq)| = mag``, ``|W(j inf)| = hf``, which
    fixes ``p = freq sqrt((mag^2 - hf^2)/(dc^2 - mag^2))``. Gains are absolute (not dB); MATLAB's
    ``db2mag`` converts.

    Parameters
    ----------
    dc : float
        Gain at zero frequency, ``dc > 0``.
    crossover : float or (float, float)
        ``(freq, mag)``: the gain ``mag`` at ``freq`` rad/s; a bare ``freq`` means ``mag = 1``. ``mag`` must lie
        strictly between ``dc`` and ``hf``.
    hf : float
        Gain at infinite frequency, ``hf >= 0`` (0 gives a strictly proper low-pass weight).
    dt : float, optional
        Sample time (s): Tustin discretization prewarped at ``freq``, so the three gains hold at 0, ``freq``
        and the Nyquist frequency.
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        First-order SISO weight.

    Raises
    ------
    WeightError
        Non-finite or negative gains, ``dc == 0`` (a zero at s = 0 on the imaginary axis), or ``mag`` not
        strictly between ``dc`` and ``hf``.
    """
    if isinstance(crossover, Real):
        freq, mag = float(crossover), 1.0
    else:
        try:
            freq, mag = (float(x) for x in crossover)
        except (TypeError, ValueError):
            raise WeightError(f"{name}.crossover",
                              f"must be a frequency or a pair (freq, mag), got {crossover!r}") from None
    freq = _finite_positive(f"{name}.crossover.freq", freq)
    mag = _finite_positive(f"{name}.crossover.mag", mag)
    dc = _finite_positive(f"{name}.dc", dc, allow_zero=True)
    hf = _finite_positive(f"{name}.hf", hf, allow_zero=True)
    if dc == 0:
        raise WeightError(f"{name}.dc", "must be positive: a zero DC gain puts a zero of the weight at s = 0, on "
                          "the imaginary axis, which H-infinity synthesis cannot handle; use a small value")
    if not (dc < mag < hf or dc > mag > hf):
        raise WeightError(f"{name}.crossover", f"the gain at the crossover ({mag}) must lie strictly between the "
                          f"DC gain ({dc}) and the high-frequency gain ({hf}) for a first-order weight")
    p = freq * math.sqrt((mag * mag - hf * hf) / (dc * dc - mag * mag))
    return _first_order([hf, p * dc], [1.0, p], dt, freq, name)


def as_weight(w, *, name: str = "W", dt: float | None = None) -> control.StateSpace:
    """Convert a number, a transfer function or a state-space system to a state-space weight.

    A number becomes a static gain (with sample time ``dt`` when given). The result is validated with
    :func:`validate_weight`.
    """
    if isinstance(w, Real):
        v = float(w)
        if not math.isfinite(v):
            raise WeightError(name, f"must be finite, got {v}")
        W = control.ss([], [], [], [[v]], dt=0 if dt is None else dt)
    elif isinstance(w, control.TransferFunction):
        _check_tf_proper(w, name)
        W = control.ss(w)
    elif isinstance(w, control.StateSpace):
        W = w
    else:
        raise WeightError(name, f"must be a number, a control.TransferFunction or a control.StateSpace, "
                          f"got {type(w).__name__}")
    validate_weight(W, name=name)
    return W


def _check_tf_proper(tf: control.TransferFunction, name: str) -> None:
    for i in range(tf.noutputs):
        for j in range(tf.ninputs):
            num = np.trim_zeros(np.atleast_1d(np.asarray(tf.num[i][j], dtype=float)), "f")
            den = np.trim_zeros(np.atleast_1d(np.asarray(tf.den[i][j], dtype=float)), "f")
            if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
                raise WeightError(name, "has non-finite coefficients")
            if num.size > den.size:
                raise WeightError(name, f"is improper (numerator degree {num.size - 1} > denominator degree "
                                  f"{den.size - 1}): its gain grows without bound; add a pole above the "
                                  "frequency range of interest, e.g. multiply by 1/(s/(100 w) + 1)")


def validate_weight(W, *, name: str = "W") -> control.StateSpace:
    """Check that a weight is usable and return it as a state-space system.

    Checks, in order: finite matrices; square (a weight maps a signal to its weighted version); not
    identically zero; stable (all poles strictly in the left half-plane, or strictly inside the unit circle
    for a discrete weight); minimum phase (all transmission zeros strictly in the open left half-plane /
    inside the unit circle; a zero on the boundary is reported as such).

    Parameters
    ----------
    W : control.StateSpace or control.TransferFunction
        The weight. Transfer functions are checked for properness first.
    name : str
        Name used in messages (e.g. ``"W1"``).

    Returns
    -------
    control.StateSpace

    Raises
    ------
    WeightError
        Naming the failed property and what to change.
    """
    if isinstance(W, control.TransferFunction):
        _check_tf_proper(W, name)
        W = control.ss(W)
    if not isinstance(W, control.StateSpace):
        raise WeightError(name, f"must be a control.StateSpace or control.TransferFunction, got {type(W).__name__}")
    A, B, C, D = (np.asarray(m, dtype=float) for m in (W.A, W.B, W.C, W.D))
    for label, m in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(m)):
            raise WeightError(name, f"has non-finite entries in its {label} matrix")
    if W.ninputs != W.noutputs:
        raise WeightError(name, f"must be square (one weighted output per input), got {W.noutputs} outputs "
                          f"and {W.ninputs} inputs")
    discrete = ss_data(W)[4] > 0
    n = A.shape[0]
    tol = 1e-12 * max(1.0, float(np.linalg.norm(A, 1))) if n else 0.0
    if n:
        poles = np.linalg.eigvals(A)
        bad = np.abs(poles) >= 1.0 - tol if discrete else poles.real >= -tol
        if bad.any():
            p = poles[bad][0]
            region = "on or outside the unit circle" if discrete else "in the closed right half-plane"
            hint = (" (an integrator: move it slightly into the left half-plane, e.g. s + 1e-4 instead of s)"
                    if abs(p) <= 1e-9 * max(1.0, float(np.max(np.abs(poles)))) and not discrete else "")
            raise WeightError(name, f"is unstable: pole at {_fmt(p)} lies {region}{hint}; a weight must be stable")
    # Identically zero (all Markov parameters vanish) or singular (the bound W^-1 would not exist).
    markov = [D] + [C @ np.linalg.matrix_power(A, j) @ B for j in range(n)]
    if not any(np.any(mk != 0) for mk in markov):
        raise WeightError(name, "is identically zero; give it a nonzero gain (or leave the weight out)")
    if W.ninputs > 1:
        dtw = ss_data(W)[4]
        probe = np.array([0.0137, 0.731, 1.39, 2.71]) / dtw if discrete else np.array([0.0137, 0.731, 13.9, 271.0])
        H = freqresp(W, probe)
        sv = np.linalg.svd(H, compute_uv=False)
        if np.all(sv[:, -1] <= 1e-12 * sv[:, 0]):
            raise WeightError(name, "is singular (rank deficient at every frequency): some combination of "
                              "channels gets zero weight; give every channel a nonzero gain")
    zeros = _zeros(A, B, C, D)
    if zeros.size:
        ztol = 1e-9 * max(1.0, float(np.max(np.abs(zeros))))
        bad = np.abs(zeros) >= 1.0 - 1e-9 if discrete else zeros.real >= -ztol
        if bad.any():
            z = zeros[bad][0]
            on = (abs(abs(z) - 1.0) <= 1e-9) if discrete else (abs(z.real) <= ztol)
            where = ("on the unit circle" if discrete else "on the imaginary axis") if on else (
                "outside the unit circle" if discrete else "in the right half-plane")
            fix = ("move it slightly into the stable region (e.g. s + 1e-4 instead of s)" if on else
                   "reflect the zero into the stable region (same gain, stable inverse)")
            raise WeightError(name, f"is not minimum phase: zero at {_fmt(z)} lies {where}; the bound 1/W would "
                              f"be unstable: {fix}")
    return W


def _zeros(A, B, C, D) -> np.ndarray:
    """Invariant zeros of a square system (finite generalized eigenvalues of the Rosenbrock pencil)."""
    n = A.shape[0]
    if n == 0:
        return np.zeros(0, dtype=complex)
    L = np.block([[A, B], [C, D]])
    Mm = np.zeros_like(L)
    Mm[:n, :n] = np.eye(n)
    ev = scipy.linalg.eigvals(L, Mm)
    ev = ev[np.isfinite(ev)]
    # Very large finite values are infinite zeros perturbed by rounding.
    big = 1e8 * max(1.0, float(np.linalg.norm(A, 1)))
    return ev[np.abs(ev) < big].astype(complex)


def _fmt(z: complex) -> str:
    re = z.real + 0.0  # no "-0"
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{re:.6g}"
    return f"{re:.6g}{z.imag:+.6g}j"


def diagonal_weight(weights, *, inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None,
                    n: int | None = None, name: str = "W", dt: float | None = None) -> control.StateSpace:
    """Assemble per-channel weights into one diagonal, named state-space weight.

    Parameters
    ----------
    weights : weight, sequence of weights, or mapping of channel name to weight
        Each weight is a number, a SISO ``TransferFunction`` or a SISO ``StateSpace``. One weight with ``n``
        (or with ``inputs``) is repeated on every channel. A mapping's keys name the channels and order them.
        An already square MIMO ``StateSpace`` is accepted as is (validated, then renamed).
    inputs, outputs : sequence of str, optional
        Signal names of the result. Defaults: ``"<name>_in[i]"`` and ``"<name>_out[i]"``; for a mapping, the
        keys as input names and ``"<name>_<key>"`` as output names.
    n : int, optional
        Number of channels when a single weight is repeated and no names are given.
    name : str
        System name (and prefix of default signal names and of the states).
    dt : float, optional
        Sample time for static-gain entries when every weight is a number; otherwise taken from the weights
        (they must agree).

    Returns
    -------
    control.StateSpace
        Block-diagonal weight with the given signal names.
    """
    if isinstance(weights, Mapping):
        keys = [str(k) for k in weights]
        items = list(weights.values())
        if inputs is None:
            inputs = keys
        if outputs is None:
            outputs = [f"{name}_{k}" for k in keys]
    elif isinstance(weights, (list, tuple)):
        items = list(weights)
    else:
        if isinstance(weights, control.StateSpace) and weights.ninputs > 1:
            W = validate_weight(weights, name=name)
            k = W.ninputs
            return control.ss(W.A, W.B, W.C, W.D, W.dt, inputs=_names(inputs, k, f"{name}_in"),
                              outputs=_names(outputs, k, f"{name}_out"), name=name)
        count = n if n is not None else (len(inputs) if inputs is not None else
                                         len(outputs) if outputs is not None else 1)
        items = [weights] * count
    k = len(items)
    if k == 0:
        raise WeightError(name, "needs at least one channel")
    inputs = _names(inputs, k, f"{name}_in")
    outputs = _names(outputs, k, f"{name}_out")
    sdt = None
    for it in items:
        if isinstance(it, (control.StateSpace, control.TransferFunction)):
            d = it.dt
            if d not in (None, 0) and d is not False:
                if sdt is not None and sdt != d:
                    raise WeightError(name, f"channel weights have different sample times ({sdt} and {d})")
                sdt = d
    if sdt is None:
        sdt = 0 if dt is None else dt
    chans = []
    for i, it in enumerate(items):
        W = as_weight(it, name=f"{name}[{outputs[i]}]", dt=sdt if isinstance(it, Real) else None)
        if W.ninputs != 1:
            raise WeightError(f"{name}[{outputs[i]}]", f"a channel weight must be SISO, got {W.noutputs}x{W.ninputs}")
        if W.nstates == 0 and not isinstance(it, Real):
            W = control.ss([], [], [], W.D, sdt)
        chans.append(W)
    Ablocks, Bblocks, Cblocks = [], [], []
    D = np.zeros((k, k))
    states = []
    for i, W in enumerate(chans):
        Ablocks.append(np.asarray(W.A, dtype=float))
        Bblocks.append(np.asarray(W.B, dtype=float))
        Cblocks.append(np.asarray(W.C, dtype=float))
        D[i, i] = float(np.asarray(W.D)[0, 0])
        states += [f"{outputs[i]}_x{j}" for j in range(W.nstates)]
    ns = sum(a.shape[0] for a in Ablocks)
    A = np.zeros((ns, ns))
    B = np.zeros((ns, k))
    C = np.zeros((k, ns))
    off = 0
    for i, (a, b, c) in enumerate(zip(Ablocks, Bblocks, Cblocks)):
        m = a.shape[0]
        A[off:off + m, off:off + m] = a
        B[off:off + m, i:i + 1] = b
        C[i:i + 1, off:off + m] = c
        off += m
    if ns == 0:
        return control.ss([], [], [], D, sdt, inputs=inputs, outputs=outputs, name=name)
    return control.ss(A, B, C, D, sdt, inputs=inputs, outputs=outputs, states=states, name=name)


def _names(names: Sequence[str] | None, k: int, prefix: str) -> list[str]:
    if names is None:
        return [f"{prefix}[{i}]" for i in range(k)]
    names = [str(s) for s in names]
    if len(names) != k:
        raise WeightError(prefix, f"{len(names)} signal names given for {k} channels")
    if len(set(names)) != k:
        raise WeightError(prefix, f"signal names must be unique, got {names}")
    return names


def weight_gains(W) -> tuple[np.ndarray, np.ndarray]:
    """Low- and high-frequency gains of each channel of a diagonal weight.

    Returns
    -------
    dc, hf : numpy.ndarray
        ``|W_ii(0)|`` (``inf`` at a pole at the origin) and ``|W_ii(inf)| = |D_ii|`` for continuous weights;
        for discrete weights, the gains at ``z = 1`` and ``z = -1`` (Nyquist).
    """
    A, B, C, D, dt = ss_data(W)
    if dt > 0:
        H0 = evaluate((A, B, C, D), [1.0])[0]
        Hh = evaluate((A, B, C, D), [-1.0])[0]
    else:
        H0 = evaluate((A, B, C, D), [0.0])[0]
        Hh = D
    return np.abs(np.diag(H0)), np.abs(np.diag(Hh))
