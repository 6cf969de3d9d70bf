"""Linear simulation of state-space models on a uniform time grid: exact discretization and a fast recursion.

One system (:func:`simulate`) or a batch of many systems of the same size (:func:`simulate_batch`,
:func:`iter_simulate_batch`) is simulated on a uniform grid ``t_k = t_0 + k dt``:

1. **Exact discretization.** The continuous model ``x' = A x + B u``, ``y = C x + D u`` is sampled exactly
   for an input that is held constant over each step (zero-order hold, ``method="zoh"``) or that varies
   linearly between samples (first-order / triangle hold, ``method="foh"``). Both use one matrix exponential
   of a block matrix (Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23(3), 1978;
   Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, 3rd ed., Sec. 6.3):

   * ZOH: ``expm([[A, B], [0, 0]] dt) = [[Phi, Gamma], [0, I]]`` and
     ``x[k+1] = Phi x[k] + Gamma u[k]``;
   * FOH: ``expm([[A dt, B dt, 0], [0, 0, I], [0, 0, 0]]) = [[Phi, Gamma0, Gamma1], ...]`` and
     ``x[k+1] = Phi x[k] + (Gamma0 - Gamma1) u[k] + Gamma1 u[k+1]`` (the recursion is written in the
     original state coordinates; :meth:`Discretization.statespace` gives the equivalent discrete
     ``StateSpace`` in the shifted coordinates ``xi = x - Gamma1 u`` used by MATLAB's ``c2d(..., 'foh')`` and
     ``scipy.signal.cont2discrete``).

   The batch path evaluates the exponential by scaling and squaring of a degree-16 Taylor polynomial, with the
   number of squarings set by the norms of the matrix's third and fourth powers rather than by its norm
   (Al-Mohy & Higham, SIAM J. Matrix Anal. Appl. 31(3), 2009), which for non-normal closed loops saves
   squarings. A discrete-time model is simulated as it is, on a grid whose step equals its sample time.

2. **Recursion without a Python loop per step.** The recursion runs in numba-compiled code. A batch is cut into
   chunks of ``chunk_size`` samples (bounded memory); inside a chunk, ranges of samples run in parallel threads
   (the compiled kernels release the GIL, so this needs no numba threading layer and is safe inside thread
   and process pools). Two exact formulations are used and chosen by an operation count:

   * *direct*: one step at a time, ``x[k+1] = Phi x[k] + ...``;
   * *lifted* (block) form: with ``L`` steps per block, the state is advanced from block start to block start
     with ``Phi^L`` and the outputs inside a block come from the observability rows ``C Phi^i`` and the
     Markov parameters ``C Phi^i Gamma`` (the lifting technique of Bamieh & Pearson, IEEE TAC 37(4), 1992,
     used here only as an exact rearrangement of the same recursion). It needs about ``n^2 / L`` instead of
     ``n^2`` multiply-adds per step for the state, which is what dominates for closed loops of 10-30 states,
     and the outputs of all blocks of a sample come from one matrix product. Its set-up per model is
     ``log2 L`` squarings (``P^2, P^4, ..., P^L``) from which the rows ``C Phi^i`` and the columns
     ``Phi^i Gamma`` follow by doubling; the block rows of an input shared by the whole batch are formed once.

3. **Explicit termination.** A run that diverges or becomes non-finite stops with an :class:`ExitStatus`
   and a reason, and returns the histories up to that point; it never raises for that. The state is checked
   against ``divergence_bound`` (infinity norm) at every sample in the direct form; the lifted form checks
   every block start, and runs step by step the block at whose end a check failed and the grid's last block,
   so that the history ends at the first offending sample in both forms. (A transient that exceeds the bound
   and falls back below it within one block of ``L`` samples is therefore only flagged by the direct form.)

Signals keep their names: results carry the ``StateSpace``'s output, state and input names, and
:class:`~helirobust.robust.named_signals.NamedSignals` selects columns by name. The exit status lives in
:mod:`helirobust.robust.exit_status`, the named-signal arrays in :mod:`helirobust.robust.named_signals`, the
reference discretization of one model in :mod:`helirobust.robust.discretize`.

One idea, linear simulation (its compiled kernels, algorithm choice, one-system and batch paths), which is why
the module is longer than the others.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Iterator, Literal, Sequence

import control
import numba as nb
import numpy as np

from helirobust.errors import InputError, SimulationError, UnsupportedError
from helirobust.robust.discretize import (Method, as_statespace, check_finite, check_sample_time,
                                          is_foh, signal_names)
from helirobust.robust.exit_status import ExitStatus, RunStatus
from helirobust.robust.named_signals import NamedSignals, index_of, readonly

__all__ = [
    "DEFAULT_DIVERGENCE_BOUND",
    "time_step",
    "LsimResult",
    "simulate",
    "StateSpaceBatch",
    "BatchLsimResult",
    "simulate_batch",
    "iter_simulate_batch",
    "batch_memory_bytes",
]

#: Default bound on the infinity norm of the state beyond which a run is declared diverged. It is far above any
#: physical state of a flight-control loop in SI units (m/s, rad, rad/s) and far below overflow, so a truly
#: unstable loop is stopped a few time constants after it leaves its physical range.
DEFAULT_DIVERGENCE_BOUND = 1e8

Recursion = Literal["auto", "direct", "lifted"]


_COMPLETED, _DIVERGED, _NONFINITE = 0, 1, 2  # ExitStatus codes used by the compiled kernels


# --------------------------------------------------------------------------------------------------------------
# Time grid and input checks
# --------------------------------------------------------------------------------------------------------------


def time_step(t: np.ndarray, *, rtol: float = 1e-6) -> float:
    """Step of a uniform, strictly increasing time grid (s).

    Parameters
    ----------
    t : array_like, shape (nt,)
        Time grid (s), ``nt >= 2``.
    rtol : float
        Largest accepted deviation of a step from the mean step, relative to it.

    Returns
    -------
    float
        ``(t[-1] - t[0]) / (nt - 1)``.

    Raises
    ------
    InputError
        If ``t`` is not 1-D, has fewer than 2 samples, is not finite, or is not uniform and increasing.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise InputError("t", f"must be a 1-D grid of at least 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise InputError("t", "contains NaN or infinite times")
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not dt > 0:
        raise InputError("t", "must be strictly increasing")
    steps = np.diff(t)
    worst = float(np.max(np.abs(steps - dt)))
    if worst > rtol * dt:
        k = int(np.argmax(np.abs(steps - dt)))
        raise InputError("t", f"must be uniform: step {k} is {steps[k]:.6g} s but the mean step is {dt:.6g} s; "
                              "resample the inputs on a uniform grid (np.linspace)")
    return float(dt)


def _bound(divergence_bound) -> float:
    if divergence_bound is None:
        return math.inf
    b = float(divergence_bound)
    if not b > 0:
        raise InputError("divergence_bound", f"must be positive (or None to disable), got {divergence_bound!r}")
    return b


def _check_discrete(isdtime: bool, sys_dt, dt: float, foh: bool) -> None:
    """Check that a discrete-time model (``isdtime``) is asked for no hold and sampled at the grid step ``dt`` (s)."""
    if isdtime:
        if foh:
            raise UnsupportedError("method", "a discrete-time model has no hold to choose; use method='zoh'")
        check_sample_time(sys_dt, dt)


def _grid(t, method: str, divergence_bound, isdtime: bool, sys_dt) -> tuple[np.ndarray, float, bool, float]:
    """Validated time grid ``t`` (s), its step (s), whether the hold is first-order, and the divergence bound."""
    t = np.asarray(t, dtype=float)
    dt = time_step(t)
    foh = is_foh(method)
    bound = _bound(divergence_bound)
    _check_discrete(isdtime, sys_dt, dt, foh)
    return t, dt, foh, bound


# --------------------------------------------------------------------------------------------------------------
# Compiled kernels
# --------------------------------------------------------------------------------------------------------------

# No 'nnan'/'ninf': the finiteness checks of the recursion must survive optimization.
_FASTMATH = {"contract", "reassoc", "nsz", "arcp"}
_FMAX = float(np.finfo(np.float64).max)
_OUT_BLOCK = 64  # samples per block of the direct form's output computation

# Taylor polynomial of degree 16 for expm, evaluated by Paterson-Stockmeyer with blocks of 4 (6 products), on
# X = E / 2^s, then s squarings. The scaling is chosen from alpha_3(E) = max(||E^3||^(1/3), ||E^4||^(1/4)) (1-norms
# of the powers the polynomial needs anyway, computed before scaling: scaling them by 2^(-s k) is exact), not from
# ||E||: by Al-Mohy & Higham's bound (SIAM J. Matrix Anal. Appl. 31(3), 2009, Thm. 4.2(a) with p = 3, valid for a
# tail starting at degree 17 >= p (p - 1)) the truncation error is at most sum_{k>=17} theta^k / k! < 7e-17 when
# alpha_3(X) <= theta = 0.8, below the unit roundoff 1.1e-16. For the non-normal closed loops simulated here
# alpha_3 is several times smaller than the norm (hover loop at 10 ms: ||E||_1 = 4.3, alpha_3 = 1.5), which saves
# squarings: each one is a product and also doubles the rounding error carried from the polynomial. (Moler & Van
# Loan, "Nineteen dubious ways to compute the exponential of a matrix, twenty-five years later", SIAM Review
# 45(1), 2003, Sec. 3-4; Paterson & Stockmeyer, SIAM J. Comput. 2(1), 1973.)
_TAYLOR_THETA = 0.8
_TAYLOR_COEF = np.array([1.0 / math.factorial(k) for k in range(17)])


@nb.njit(cache=True, nogil=True)
def _mm(A, B, out):
    """out = A @ B (BLAS dgemm through numba; 2-D float64 arrays, out not aliasing A or B)."""
    np.dot(A, B, out)


@nb.njit(cache=True, nogil=True)
def _mm_rows(A, B, out):
    """out = A @ B in blocks of rows small enough that BLAS stays on the calling thread (OpenBLAS multithreads
    products above about 2.6e5 multiply-adds, which would oversubscribe the CPUs already used by our threads)."""
    rows = max(8, 131072 // max(1, A.shape[1] * B.shape[1]))
    for r0 in range(0, A.shape[0], rows):
        r1 = min(A.shape[0], r0 + rows)
        _mm(A[r0:r1], B, out[r0:r1])


@nb.njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _mm_small(A, B, out):
    """out = A @ B by compiled loops (row of out += A[i, q] * row q of B, vectorized over the columns): for the
    products of a few rows of 10-40 columns, where a BLAS call costs more than its arithmetic."""
    r = A.shape[0]
    k = A.shape[1]
    c = B.shape[1]
    for i in range(r):
        for j in range(c):
            out[i, j] = 0.0
        for q in range(k):
            a = A[i, q]
            for j in range(c):
                out[i, j] += a * B[q, j]


@nb.njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _mm_bt(A, B, out):
    """out = A @ B.T by compiled loops (dot products of rows of A and rows of B)."""
    r = A.shape[0]
    k = A.shape[1]
    c = B.shape[0]
    for i in range(r):
        for j in range(c):
            acc = 0.0
            for q in range(k):
                acc += A[i, q] * B[j, q]
            out[i, j] = acc


@nb.njit(cache=True, nogil=True)
def _norm1(M):
    """The 1-norm (largest absolute column sum) of a square matrix."""
    k = M.shape[0]
    nrm = 0.0
    for j in range(k):
        col = 0.0
        for i in range(k):
            col += abs(M[i, j])
        if col > nrm:
            nrm = col
    return nrm


@nb.njit(cache=True, nogil=True)
def _expm_taylor(E, F, X2, X3, X4, T, W):
    """F = expm(E) by scaling and squaring of a degree-16 Taylor polynomial (see _TAYLOR_THETA); E is overwritten
    by the scaled matrix X = E / 2^s. Returns the number of squarings s."""
    k = E.shape[0]
    c = _TAYLOR_COEF
    s0 = 0
    nrm = _norm1(E)
    if nrm > 2.0 ** 64:  # E^4 could overflow: scale by the norm first (alpha_3 <= ||E|| always)
        s0 = int(math.ceil(math.log2(nrm / _TAYLOR_THETA)))
        f = 0.5 ** s0
        for i in range(k):
            for j in range(k):
                E[i, j] *= f
    _mm(E, E, X2)
    _mm(X2, E, X3)
    _mm(X2, X2, X4)
    alpha = max(_norm1(X3) ** (1.0 / 3.0), _norm1(X4) ** 0.25)
    s1 = 0
    if alpha > _TAYLOR_THETA:
        s1 = int(math.ceil(math.log2(alpha / _TAYLOR_THETA)))
    s = s0 + s1
    if s1 > 0:
        f = 0.5 ** s1
        f2 = f * f
        f3 = f2 * f
        f4 = f2 * f2
        for i in range(k):
            for j in range(k):
                E[i, j] *= f
                X2[i, j] *= f2
                X3[i, j] *= f3
                X4[i, j] *= f4
    # T = B3 + c16 X4, with B_q = c[4q] I + c[4q+1] X + c[4q+2] X2 + c[4q+3] X3
    for i in range(k):
        for j in range(k):
            T[i, j] = c[16] * X4[i, j]
    for q in (3, 2, 1, 0):
        if q < 3:
            _mm(X4, T, W)
            T, W = W, T
        for i in range(k):
            for j in range(k):
                T[i, j] += c[4 * q + 1] * E[i, j] + c[4 * q + 2] * X2[i, j] + c[4 * q + 3] * X3[i, j]
            T[i, i] += c[4 * q]
    for _ in range(s):
        _mm(T, T, W)
        T, W = W, T
    for i in range(k):
        for j in range(k):
            F[i, j] = T[i, j]
    return s


@nb.njit(cache=True, nogil=True)
def _discretize_one(A, B, dt, foh, Phi, Gn, Gx, E, F, X2, X3, X4, T, W):
    """Phi, Gn, Gx of one model (see the module notes); E .. W are (kd, kd) work arrays, kd = n + m (+ m for
    FOH)."""
    n = A.shape[0]
    m = B.shape[1]
    for i in range(E.shape[0]):
        for j in range(E.shape[1]):
            E[i, j] = 0.0
    for i in range(n):
        for j in range(n):
            E[i, j] = A[i, j] * dt
        for j in range(m):
            E[i, n + j] = B[i, j] * dt
    if foh:
        for j in range(m):
            E[n + j, n + m + j] = 1.0
    _expm_taylor(E, F, X2, X3, X4, T, W)
    for i in range(n):
        for j in range(n):
            Phi[i, j] = F[i, j]
        for j in range(m):
            if foh:
                Gx[i, j] = F[i, n + m + j]
                Gn[i, j] = F[i, n + j] - F[i, n + m + j]
            else:
                Gn[i, j] = F[i, n + j]
                Gx[i, j] = 0.0


@nb.njit(cache=True, nogil=True)
def _discretize_range(A, B, dt, foh, Phi, Gn, Gx, lo, hi):
    """Discretize samples lo..hi-1 (releases the GIL: threads may run disjoint ranges at once)."""
    n = A.shape[1]
    m = B.shape[2]
    kd = n + 2 * m if foh else n + m
    work = np.empty((7, kd, kd))  # allocated once for the range
    for s in range(lo, hi):
        _discretize_one(A[s], B[s], dt, foh, Phi[s], Gn[s], Gx[s], work[0], work[1], work[2], work[3], work[4],
                        work[5], work[6])


@nb.njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _state_update(P, Gn, Gx, uk, uk1, foh, x, xn):
    """xn = P x + Gn uk (+ Gx uk1): rows four at a time, each a vectorized dot product."""
    n = P.shape[0]
    m = Gn.shape[1]
    i = 0
    while i + 4 <= n:
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        for j in range(n):
            xj = x[j]
            a0 += P[i, j] * xj
            a1 += P[i + 1, j] * xj
            a2 += P[i + 2, j] * xj
            a3 += P[i + 3, j] * xj
        for j in range(m):
            uj = uk[j]
            a0 += Gn[i, j] * uj
            a1 += Gn[i + 1, j] * uj
            a2 += Gn[i + 2, j] * uj
            a3 += Gn[i + 3, j] * uj
        if foh:
            for j in range(m):
                uj = uk1[j]
                a0 += Gx[i, j] * uj
                a1 += Gx[i + 1, j] * uj
                a2 += Gx[i + 2, j] * uj
                a3 += Gx[i + 3, j] * uj
        xn[i] = a0
        xn[i + 1] = a1
        xn[i + 2] = a2
        xn[i + 3] = a3
        i += 4
    while i < n:
        a0 = 0.0
        for j in range(n):
            a0 += P[i, j] * x[j]
        for j in range(m):
            a0 += Gn[i, j] * uk[j]
        if foh:
            for j in range(m):
                a0 += Gx[i, j] * uk1[j]
        xn[i] = a0
        i += 1


@nb.njit(cache=True, nogil=True)
def _state_check(x, bound):
    """(code, norm) of one state: _NONFINITE, _DIVERGED (norm > bound) or _COMPLETED."""
    amax = 0.0
    finite = True
    for i in range(x.shape[0]):
        a = abs(x[i])
        if not (a <= _FMAX):
            finite = False
        elif a > amax:
            amax = a
    if not finite:
        return _NONFINITE, math.nan
    if amax > bound:
        return _DIVERGED, amax
    return _COMPLETED, amax


@nb.njit(cache=True, nogil=True)
def _direct_ws_size(n, m):
    """Length of the float64 workspace of :func:`_sim_direct`."""
    return n * _OUT_BLOCK + 3 * _OUT_BLOCK + 2 * m + 2 * n


@nb.njit(cache=True, nogil=True)
def _sim_direct(P, Gn, Gx, C, D, UT, x_start, k_start, xidx, bound, foh, Y, X, ws):
    """Step-by-step recursion from sample k_start (state x_start) to the end of the grid.

    Writes Y[k] (and X[k] for the kept states) for k >= k_start up to the stop sample; returns
    (status code, index of the last valid sample, state norm at the stop). ws: a workspace of
    :func:`_direct_ws_size` values (allocated once per range of samples).
    """
    n = P.shape[0]
    m = Gn.shape[1]
    ny = C.shape[0]
    nt = Y.shape[0]
    nxk = xidx.shape[0]
    K = _OUT_BLOCK
    buf = ws[:n * K].reshape((n, K))
    o = n * K
    ybuf = ws[o:o + K]
    amax = ws[o + K:o + 2 * K]
    tot = ws[o + 2 * K:o + 3 * K]
    o += 3 * K
    uk = ws[o:o + m]
    uk1 = ws[o + m:o + 2 * m]
    o += 2 * m
    x = ws[o:o + n]
    xn = ws[o + n:o + 2 * n]
    x[:] = x_start
    status = _COMPLETED
    stop = nt - 1
    snorm = 0.0
    k0 = k_start
    while k0 < nt:
        kb = min(K, nt - k0)
        for kk in range(kb):
            for i in range(n):
                buf[i, kk] = x[i]
            k = k0 + kk
            if k < nt - 1:
                for j in range(m):
                    uk[j] = UT[j, k]
                    uk1[j] = UT[j, k + 1]
                _state_update(P, Gn, Gx, uk, uk1, foh, x, xn)
                x, xn = xn, x
        # checks, vectorized over the block's samples
        for kk in range(kb):
            amax[kk] = 0.0
            tot[kk] = 0.0
        for i in range(n):
            for kk in range(kb):
                a = abs(buf[i, kk])
                tot[kk] += a
                amax[kk] = max(amax[kk], a)
        nval = kb
        for kk in range(kb):
            if not (tot[kk] <= _FMAX):  # a NaN/inf entry, or finite entries whose sum overflows
                finite = True
                for i in range(n):
                    if not (abs(buf[i, kk]) <= _FMAX):
                        finite = False
                if not finite:
                    status, stop, snorm, nval = _NONFINITE, k0 + kk - 1, math.nan, kk
                    break
            if amax[kk] > bound:
                status, stop, snorm, nval = _DIVERGED, k0 + kk, amax[kk], kk + 1
                break
        for i in range(ny):
            for kk in range(nval):
                ybuf[kk] = 0.0
            for j in range(n):
                c = C[i, j]
                for kk in range(nval):
                    ybuf[kk] += c * buf[j, kk]
            for j in range(m):
                d = D[i, j]
                if d != 0.0:
                    for kk in range(nval):
                        ybuf[kk] += d * UT[j, k0 + kk]
            for kk in range(nval):
                Y[k0 + kk, i] = ybuf[kk]
        for q in range(nxk):
            r = xidx[q]
            for kk in range(nval):
                X[k0 + kk, q] = buf[r, kk]
        if status != _COMPLETED:
            break
        k0 += kb
    for k in range(stop + 1, nt):
        for i in range(ny):
            Y[k, i] = math.nan
        for q in range(nxk):
            X[k, q] = math.nan
    return status, stop, snorm


@nb.njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _matvec_add(M, x, w, out):
    """out = M x + w: rows four at a time, each a vectorized dot product."""
    n = M.shape[0]
    k = M.shape[1]
    i = 0
    while i + 4 <= n:
        a0 = w[i]
        a1 = w[i + 1]
        a2 = w[i + 2]
        a3 = w[i + 3]
        for j in range(k):
            xj = x[j]
            a0 += M[i, j] * xj
            a1 += M[i + 1, j] * xj
            a2 += M[i + 2, j] * xj
            a3 += M[i + 3, j] * xj
        out[i] = a0
        out[i + 1] = a1
        out[i + 2] = a2
        out[i + 3] = a3
        i += 4
    while i < n:
        a0 = w[i]
        for j in range(k):
            a0 += M[i, j] * x[j]
        out[i] = a0
        i += 1


@nb.njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _block_outputs(Xb, MO, Yu, rep, Yv):
    """Yv[b] = Xb[b] @ MO + Yu[rep[b]] for the blocks b of Yv (compiled loops, vectorized over the columns)."""
    k = MO.shape[0]
    c = MO.shape[1]
    for b in range(Yv.shape[0]):
        rb = rep[b]
        for j in range(c):
            Yv[b, j] = Yu[rb, j]
        for q in range(k):
            a = Xb[b, q]
            for j in range(c):
                Yv[b, j] += a * MO[q, j]


@nb.njit(cache=True, nogil=True)
def _lifted_inputs(UT, L, Ud, rep):
    """The block input rows u_b = [u[bL], ..., u[bL+L]] of the input history UT (m, nt), zero beyond the grid.

    Blocks whose input samples repeat the previous block's (a step, a zero or any constant input) share its
    row: the distinct rows go to Ud[0..nd-1] and rep[b] is the row of block b. Returns nd. The rows depend on
    the input alone, so an input shared by a batch is split once for all its models.
    """
    m = UT.shape[0]
    nt = UT.shape[1]
    mu = (L + 1) * m
    nd = 0
    for b in range(rep.shape[0]):
        for jj in range(L + 1):
            k = b * L + jj
            for l in range(m):
                Ud[nd, jj * m + l] = UT[l, k] if k < nt else 0.0
        same = nd > 0
        if same:
            for j in range(mu):
                if Ud[nd, j] != Ud[nd - 1, j]:
                    same = False
                    break
        if same:
            rep[b] = nd - 1
        else:
            rep[b] = nd
            nd += 1
    return nd


@nb.njit(cache=True, nogil=True)
def _log2(L):
    """log2 of a power of two."""
    nl = 0
    while (1 << nl) < L:
        nl += 1
    return nl


@nb.njit(cache=True, nogil=True)
def _lifted_ws_size(n, m, ny, L, nbnd):
    """Length of the float64 workspace of :func:`_sim_lifted` (blocks of L steps, nbnd block starts): the powers
    P^(2^j), C P^q, (P^q Gamma)^T, the Markov parameters, the output and input matrices, the input parts of the
    block starts, the block start states and the input part of the outputs."""
    mu = (L + 1) * m
    return ((_log2(L) + 1) * n * n + L * ny * n + 2 * L * m * n + 2 * L * ny * m + n * L * ny + mu * L * ny
            + mu * n + 2 * nbnd * n + nbnd * L * ny)


@nb.njit(cache=True, nogil=True)
def _sim_lifted(P, Gn, Gx, C, D, Ud, rep, x0, L, bound, foh, Y, x_fallback, ws):
    """Lifted recursion with blocks of L steps (L a power of two); outputs only.

    With u_b = [u[bL], ..., u[bL+L]] (L+1 input samples, zero beyond the grid; its distinct rows Ud and the row
    rep[b] of each block from :func:`_lifted_inputs`):
    x[(b+1)L] = P^L x[bL] + R u_b and, for 0 <= i < L,
    y[bL+i] = C P^i x[bL] + sum_{j<i} C P^(i-1-j) (Gn u[bL+j] + Gx u[bL+j+1]) + D u[bL+i].
    The outputs of all blocks come from one matrix product [x[bL], u_b] @ M per sample, M stacking the
    observability rows C P^i and the block-Toeplitz matrix of Markov parameters, written straight into Y. The
    powers P^(2^j) are formed once and give P^L, the rows C P^i and the columns P^i Gamma by doubling (log2 L
    products each). The block start states are checked against the bound. Returns the sample from which the
    direct recursion must continue, with the state there in x_fallback: the start of the last block (so that
    the last samples are checked one by one too), or of the block at whose end a check failed (re-run step by
    step to find the first offending sample). ws: a workspace of :func:`_lifted_ws_size` values (allocated
    once per range of samples).
    """
    n = P.shape[0]
    m = Gn.shape[1]
    ny = C.shape[0]
    mu = (L + 1) * m
    nl = _log2(L)
    nbnd = rep.shape[0]
    nd = Ud.shape[0]
    # the work arrays, carved from ws in the order of _lifted_ws_size
    o = 0
    Pw = ws[o:o + (nl + 1) * n * n].reshape((nl + 1, n, n))
    o += (nl + 1) * n * n
    Of = ws[o:o + L * ny * n].reshape((L * ny, n))
    o += L * ny * n
    ZT = ws[o:o + L * m * n].reshape((L * m, n))
    o += L * m * n
    ZXT = ws[o:o + L * m * n].reshape((L * m, n))
    o += L * m * n
    H = ws[o:o + L * ny * m].reshape((L * ny, m))
    o += L * ny * m
    HX = ws[o:o + L * ny * m].reshape((L * ny, m))
    o += L * ny * m
    MO = ws[o:o + n * L * ny].reshape((n, L * ny))
    o += n * L * ny
    MU = ws[o:o + mu * L * ny].reshape((mu, L * ny))
    o += mu * L * ny
    RT = ws[o:o + mu * n].reshape((mu, n))
    o += mu * n
    Wd = ws[o:o + nd * n].reshape((nd, n))
    o += nbnd * n
    Xb = ws[o:o + nbnd * n].reshape((nbnd, n))
    o += nbnd * n
    Yu = ws[o:o + nbnd * L * ny].reshape((nbnd, L * ny))
    # Pw[j] = P^(2^j); Pw[nl] = P^L
    Pw[0] = P
    for j in range(1, nl + 1):
        _mm(Pw[j - 1], Pw[j - 1], Pw[j])
    # Of rows q*ny .. q*ny+ny-1: C P^q; ZT rows q*m .. q*m+m-1: (P^q Gn)^T (and ZXT: (P^q Gx)^T), by doubling:
    # the rows of q < h times P^h are those of q + h
    for i in range(ny):
        for j in range(n):
            Of[i, j] = C[i, j]
    for i in range(n):
        for j in range(m):
            ZT[j, i] = Gn[i, j]
            ZXT[j, i] = Gx[i, j]
    h = 1
    j = 0
    while h < L:
        _mm_small(Of[:h * ny], Pw[j], Of[h * ny:2 * h * ny])
        _mm_bt(ZT[:h * m], Pw[j], ZT[h * m:2 * h * m])
        if foh:
            _mm_bt(ZXT[:h * m], Pw[j], ZXT[h * m:2 * h * m])
        h *= 2
        j += 1
    # H row q*ny+i: C P^q Gn (HX: C P^q Gx)
    _mm(Of, Gn, H)
    if foh:
        _mm(Of, Gx, HX)
    else:
        HX[:] = 0.0
    # y row-block of block b = x[bL] @ MO + u_b @ MU
    for i in range(L * ny):
        for j in range(n):
            MO[j, i] = Of[i, j]
    MU[:] = 0.0
    for kk in range(L):
        for i in range(ny):
            col = kk * ny + i
            for l in range(m):
                MU[kk * m + l, col] += D[i, l]
            for jj in range(kk):
                hq = kk - 1 - jj
                for l in range(m):
                    MU[jj * m + l, col] += H[hq * ny + i, l]
                    if foh:
                        MU[(jj + 1) * m + l, col] += HX[hq * ny + i, l]
    # RT (mu, n): x[(b+1)L] = P^L x[bL] + (u_b @ RT)
    RT[:] = 0.0
    for jj in range(L):
        zq = L - 1 - jj
        for l in range(m):
            for i in range(n):
                RT[jj * m + l, i] += ZT[zq * m + l, i]
                if foh:
                    RT[(jj + 1) * m + l, i] += ZXT[zq * m + l, i]
    PL = Pw[nl]
    _mm_rows(Ud, RT, Wd)  # input part of the next block start, per distinct input row
    for i in range(n):
        Xb[0, i] = x0[i]
    bad = -1
    for b in range(nbnd - 1):
        _matvec_add(PL, Xb[b], Wd[rep[b]], Xb[b + 1])
        code, nrm = _state_check(Xb[b + 1], bound)
        if code != _COMPLETED:
            bad = b
            break
    # blocks before the last block start (or before the failing one) are complete: their outputs in BLAS, the
    # product written into Y's rows of those blocks (nfull L samples of ny outputs are nfull rows of L ny)
    nfull = nbnd - 1 if bad < 0 else bad
    if nfull > 0:
        Yv = Y[:nfull * L].reshape((nfull, L * ny))
        nu_rows = rep[nfull - 1] + 1
        _mm_small(Ud[:nu_rows], MU, Yu[:nu_rows])
        _block_outputs(Xb, MO, Yu, rep, Yv)
    # the caller runs the rest (the last block, or the failing one onwards) with the direct recursion
    for i in range(n):
        x_fallback[i] = Xb[nfull, i]
    return nfull * L


@nb.njit(cache=True, nogil=True)
def _sim_range(P, Gn, Gx, C, D, UT, X0, xidx, bound, foh, L, Y, X, status, stop, snorm, lo, hi):
    """Simulate samples lo..hi-1 (releases the GIL: threads may run disjoint ranges at once).

    UT and X0 have a leading axis of 1 (shared by all samples) or N.
    """
    shared_u = UT.shape[0] == 1
    shared_x = X0.shape[0] == 1
    lifted = L > 1 and xidx.shape[0] == 0
    n = P.shape[1]
    nt = Y.shape[1]
    nbnd = (nt + L - 1) // L
    Ud = np.empty((nbnd if lifted else 0, (L + 1) * Gn.shape[2]))
    rep = np.empty(nbnd if lifted else 0, dtype=np.int64)
    nd = 0
    if lifted and shared_u:  # one input for the whole batch: its block rows once
        nd = _lifted_inputs(UT[0], L, Ud, rep)
    x_direct = np.empty(n)
    m = Gn.shape[2]
    ws_lifted = np.empty(_lifted_ws_size(n, m, C.shape[1], L, nbnd) if lifted else 0)
    ws_direct = np.empty(_direct_ws_size(n, m))
    for s in range(lo, hi):
        us = UT[0] if shared_u else UT[s]
        xs = X0[0] if shared_x else X0[s]
        k_direct = 0
        if lifted:
            if not shared_u:
                nd = _lifted_inputs(us, L, Ud, rep)
            k_direct = _sim_lifted(P[s], Gn[s], Gx[s], C[s], D[s], Ud[:nd], rep, xs, L, bound, foh, Y[s], x_direct,
                                   ws_lifted)
        else:
            x_direct[:] = xs
        st, sp, sn = _sim_direct(P[s], Gn[s], Gx[s], C[s], D[s], us, x_direct, k_direct, xidx, bound, foh, Y[s],
                                 X[s], ws_direct)
        status[s] = st
        stop[s] = sp
        snorm[s] = sn


def _n_threads(threads: int | None) -> int:
    if threads is None:
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except AttributeError:  # not on Linux
            return max(1, os.cpu_count() or 1)
    threads = int(threads)
    if threads < 1:
        raise InputError("threads", f"must be a positive number of threads (or None for one per CPU), got {threads}")
    return threads


def _run_ranges(kernel, args: tuple, n: int, threads: int) -> None:
    """Call ``kernel(*args, lo, hi)`` over [0, n), split across ``threads`` threads (in this thread if 1).

    Read-only arrays (frozen results, cached discretizations) are passed as writable copies: numba compiles
    one specialization per read-only flag, so mixing both would compile every kernel twice.
    """
    args = tuple(a.copy() if isinstance(a, np.ndarray) and not a.flags.writeable else a for a in args)
    if threads == 1 or n < 2:
        kernel(*args, 0, n)
        return
    ntasks = min(n, 4 * threads)  # a few ranges per thread balances samples that stop early
    bounds = np.linspace(0, n, ntasks + 1).astype(np.int64)
    with ThreadPoolExecutor(max_workers=threads) as pool:
        futures = [pool.submit(kernel, *args, int(lo), int(hi)) for lo, hi in zip(bounds[:-1], bounds[1:]) if hi > lo]
        for f in futures:
            f.result()


# --------------------------------------------------------------------------------------------------------------
# Algorithm choice
# --------------------------------------------------------------------------------------------------------------

_LIFT_BLOCKS = (4, 8, 16, 32)


def _choose_block(n: int, m: int, ny: int, nt: int, foh: bool, keep_states: bool, recursion: str) -> int:
    """Block length of the lifted recursion (1 = direct), from multiply-add counts per sample."""
    if recursion not in ("auto", "direct", "lifted"):
        raise InputError("recursion", f"must be 'auto', 'direct' or 'lifted', got {recursion!r}")
    if recursion == "direct" or keep_states:
        if recursion == "lifted" and keep_states:
            raise UnsupportedError("recursion", "the lifted recursion computes outputs only; use keep_states=False "
                                                "or recursion='direct'")
        return 1
    h = 2 if foh else 1
    direct = nt * (n * n + h * n * m + ny * n + ny * m)
    best_L, best = 1, direct
    for L in _LIFT_BLOCKS:
        if L >= nt:
            continue
        # precomputation (C P^q, P^q Gamma, Markov parameters, P^L), then per step: block-start update,
        # its input part, and the output product [x, u_b] @ M
        # Weights calibrated on measured times (docs/performance.md): the precomputation's matrix-matrix
        # products and the BLAS output product run at about twice the speed per multiply-add of the
        # sample-by-sample matrix-vector loops.
        pre = 0.5 * (L * ny * n * n + h * L * n * n * m + int(math.log2(L)) * n ** 3 + h * L * ny * n * m)
        per_step = n * n / L + (L + 1) * m * n / L + 0.5 * (n + (L + 1) * m) * ny
        cost = pre + nt * per_step
        if cost < best:
            best_L, best = L, cost
    if recursion == "lifted":
        return best_L if best_L > 1 else min((L for L in _LIFT_BLOCKS if L < nt), default=1)
    # the lifted form pays off only when it saves at least a quarter of the work
    return best_L if best < 0.75 * direct else 1


# --------------------------------------------------------------------------------------------------------------
# One system
# --------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Histories:
    """Histories and signal names shared by :class:`LsimResult` and :class:`BatchLsimResult` (see theirs)."""

    t: np.ndarray
    y: np.ndarray
    x: np.ndarray
    u: np.ndarray
    output_names: tuple[str, ...]
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]

    @property
    def outputs(self) -> NamedSignals:
        return NamedSignals(self.output_names, self.y)

    @property
    def states(self) -> NamedSignals:
        return NamedSignals(self.state_names, self.x)

    def output(self, name: str) -> np.ndarray:
        """History of output ``name``: shape (nv,) for one run, (N, nt) for a batch."""
        return self.outputs[name]

    def state(self, name: str) -> np.ndarray:
        return self.states[name]


@dataclass(frozen=True)
class LsimResult(_Histories, RunStatus):
    """Histories of one linear simulation.

    Arrays end at the last valid sample: for a run that diverged, at the first sample whose state norm exceeded
    the bound; for a run that became non-finite, at the last finite sample.

    Attributes
    ----------
    t : ndarray, shape (nv,)
        Time (s).
    y : ndarray, shape (nv, ny)
        Outputs, columns named by ``output_names``.
    x : ndarray, shape (nv, nx)
        States kept (``state_names``), possibly none.
    u : ndarray, shape (nv, m)
        Inputs, columns named by ``input_names``.
    output_names, state_names, input_names : tuple of str
    status : ExitStatus
    reason : str
        Human-readable explanation of ``status``.
    dt : float
        Step (s).
    method : str
        ``"zoh"`` or ``"foh"``.
    n_requested : int
        Number of samples of the requested grid.
    divergence_bound : float
    """

    status: ExitStatus
    reason: str
    dt: float
    method: str
    n_requested: int
    divergence_bound: float

    @property
    def inputs(self) -> NamedSignals:
        return NamedSignals(self.input_names, self.u)

    def input(self, name: str) -> np.ndarray:
        return self.inputs[name]

    def columns(self, prefixed: bool = True) -> dict[str, np.ndarray]:
        """All histories as ``{column name: 1-D array}``, starting with ``"t"``.

        With ``prefixed`` (default) the names are ``"y.<output>"``, ``"u.<input>"``, ``"x.<state>"``, which never
        collide; without, the bare names are used and a name present in two groups raises
        :class:`~helirobust.errors.InputError`.
        """
        out: dict[str, np.ndarray] = {"t": self.t}
        for tag, sig in (("y", self.outputs), ("u", self.inputs), ("x", self.states)):
            for name, col in sig.as_dict().items():
                key = f"{tag}.{name}" if prefixed else name
                if key in out:
                    raise InputError("prefixed", f"column {key!r} appears twice; use prefixed=True")
                out[key] = col
        return out


def _reason(code: int, stop: int, norm: float, t0: float, dt: float, nt: int, bound: float) -> str:
    if code == _COMPLETED:
        return f"completed all {nt} samples (t = {t0:.6g} to {t0 + (nt - 1) * dt:.6g} s)"
    if code == _DIVERGED:
        return (f"diverged: |x|_inf = {norm:.3g} exceeded divergence_bound = {bound:.3g} at t = {t0 + stop * dt:.6g} s "
                f"(sample {stop} of {nt}); histories end there")
    if code == _NONFINITE:
        return (f"the state became NaN or infinite at t = {t0 + (stop + 1) * dt:.6g} s (sample {stop + 1} of {nt}); "
                f"histories end at the last finite sample, t = {t0 + stop * dt:.6g} s")
    return ExitStatus.from_code(code).value


def _selection(names: tuple[str, ...], wanted, field_name: str, default_all: bool) -> list[int]:
    if wanted is None:
        return list(range(len(names))) if default_all else []
    if wanted is True:
        return list(range(len(names)))
    if wanted is False:
        return []
    if isinstance(wanted, str):
        wanted = [wanted]
    return index_of(names, list(wanted), field_name)


@dataclass(frozen=True)
class _Inputs:
    """Validated inputs: one history shared by all samples, (1, m, nt) contiguous, or per-sample histories as
    given, (N, nt, m), transposed and checked chunk by chunk so that they are never copied whole."""

    shared: np.ndarray | None
    per_sample: np.ndarray | None

    def chunk(self, sl: slice) -> np.ndarray:
        """The (1 or c, m, nt) contiguous input array of the samples ``sl``."""
        if self.shared is not None:
            return self.shared
        Uc = self.per_sample[sl]
        if not np.all(np.isfinite(Uc)):
            bad = np.argwhere(~np.isfinite(Uc))[0]
            idx = (int(bad[0]) + (sl.start or 0), int(bad[1]), int(bad[2]))
            raise InputError("U", f"contains a non-finite value at index {idx}; inputs and initial states must be "
                                  "finite")
        return np.ascontiguousarray(Uc.transpose(0, 2, 1))


def _input_array(U, nt: int, m: int, n_samples: int | None) -> _Inputs:
    if U is None:
        return _Inputs(np.zeros((1, m, nt)), None)
    U = np.asarray(U, dtype=float)
    if U.ndim == 1 and m == 1 and U.shape[0] == nt:
        U = U[:, None]
    if U.ndim == 2:
        if U.shape != (nt, m):
            hint = " (python-control's (m, nt) layout: pass U.T)" if U.shape == (m, nt) else ""
            raise InputError("U", f"must have shape (nt, m) = ({nt}, {m}), got {U.shape}{hint}")
        check_finite("U", U)
        return _Inputs(np.ascontiguousarray(U.T)[None], None)
    if U.ndim == 3 and n_samples is not None:
        if U.shape != (n_samples, nt, m):
            raise InputError("U", f"per-sample inputs must have shape (N, nt, m) = ({n_samples}, {nt}, {m}), "
                                  f"got {U.shape}")
        return _Inputs(None, U)
    shapes = f"({nt}, {m})" + (f" or ({n_samples}, {nt}, {m})" if n_samples is not None else "")
    raise InputError("U", f"must have shape {shapes}, got {U.shape}")


def _x0_array(x0, n: int, n_samples: int | None, bound: float) -> np.ndarray:
    if x0 is None:
        return np.zeros((1, n))
    x0 = np.asarray(x0, dtype=float)
    if x0.shape == (n,):
        x0 = x0[None]
    elif not (n_samples is not None and x0.shape == (n_samples, n)):
        shapes = f"({n},)" + (f" or ({n_samples}, {n})" if n_samples is not None else "")
        raise InputError("x0", f"must have shape {shapes}, got {x0.shape}")
    check_finite("x0", x0)
    if x0.size and np.abs(x0).max() > bound:
        raise InputError("x0", f"|x0|_inf = {np.abs(x0).max():.3g} already exceeds divergence_bound = {bound:.3g}")
    return np.ascontiguousarray(x0)


def simulate(sys, t, U=None, x0=None, *, method: Method = "zoh", outputs: Sequence[str] | None = None,
             keep_states: bool | Sequence[str] = True, divergence_bound: float | None = DEFAULT_DIVERGENCE_BOUND,
             recursion: Recursion = "auto") -> LsimResult:
    """Simulate one linear model on a uniform time grid.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous model (discretized exactly) or discrete model whose sample time equals the grid step. Its
        signal names name the result's columns.
    t : array_like, shape (nt,)
        Uniform, increasing time grid (s), ``nt >= 2``.
    U : array_like, shape (nt, m), optional
        Input history, one row per time (1-D allowed for one input). Zero when omitted.
    x0 : array_like, shape (n,), optional
        Initial state at ``t[0]``; zero when omitted.
    method : {"zoh", "foh"}
        Hold between input samples (see :func:`discretize`).
    outputs : sequence of str, optional
        Outputs to keep, by name (default: all).
    keep_states : bool or sequence of str
        Keep all states (True, default), none (False), or the named ones.
    divergence_bound : float or None
        Bound on ``|x|_inf``; None disables it (only non-finite states stop the run).
    recursion : {"auto", "direct", "lifted"}
        Formulation of the recursion (see the module notes); "auto" picks the cheaper one. Both are exact.

    Returns
    -------
    LsimResult
        With ``status`` COMPLETED, DIVERGED or NONFINITE and the histories up to the stop.

    Raises
    ------
    InputError
        For a bad grid, input shape, non-finite input or initial state, or unknown signal names.
    """
    sys = as_statespace(sys)
    t, dt, foh, bound = _grid(t, method, divergence_bound, sys.isdtime(), sys.dt)
    states, inputs, outs = signal_names(sys)
    batch = StateSpaceBatch(np.asarray(sys.A, float)[None], np.asarray(sys.B, float)[None],
                            np.asarray(sys.C, float)[None], np.asarray(sys.D, float)[None],
                            dt=0.0 if sys.isctime() else (dt if sys.dt is True else float(sys.dt)),
                            state_names=states, input_names=inputs, output_names=outs)
    plan = _plan(batch, t, dt, foh, bound, U, x0, outputs, keep_states, n_samples=None, chunk_size=1,
                 dtype=np.float64)
    y, x, status, stop, snorm = plan.run(slice(0, 1), recursion, 1)
    # the one run's histories are copies of the grid and the inputs, never views of the caller's arrays
    return plan.result(y, x, status, stop, snorm, t=t.copy(), u=plan.u_store.copy()).sample(0)


# --------------------------------------------------------------------------------------------------------------
# Batches
# --------------------------------------------------------------------------------------------------------------


def _default_names(prefix: str, k: int) -> tuple[str, ...]:
    return tuple(f"{prefix}[{i}]" for i in range(k))


@dataclass(frozen=True)
class StateSpaceBatch:
    """``N`` state-space models of the same size and signal names, as stacked matrices.

    Attributes
    ----------
    A : ndarray, shape (N, n, n)
    B : ndarray, shape (N, n, m)
    C : ndarray, shape (N, ny, n)
    D : ndarray, shape (N, ny, m)
        A matrix shared by all models may be given without the leading axis (or with a leading axis of 1);
        it is broadcast without copying.
    dt : float
        0 for continuous models, the sample time (s) for discrete ones.
    state_names, input_names, output_names : tuple of str
        Defaults ``x[i]``, ``u[i]``, ``y[i]`` (python-control's).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float = 0.0
    state_names: tuple[str, ...] | None = None
    input_names: tuple[str, ...] | None = None
    output_names: tuple[str, ...] | None = None

    def __post_init__(self):
        mats = {k: np.asarray(getattr(self, k), dtype=float) for k in "ABCD"}
        N = max(M.shape[0] if M.ndim == 3 else 1 for M in mats.values())
        shapes = {}
        for k, M in mats.items():
            if M.ndim == 2:
                M = M[None]
            if M.ndim != 3 or M.shape[0] not in (1, N):
                raise InputError(f"{k}", f"must have shape (N, rows, cols) or (rows, cols), got {M.shape}")
            shapes[k] = M.shape[1:]
            mats[k] = np.broadcast_to(M, (N,) + M.shape[1:])
        n, m, ny = shapes["A"][0], shapes["B"][1], shapes["C"][0]
        expected = {"A": (n, n), "B": (n, m), "C": (ny, n), "D": (ny, m)}
        for k, shp in expected.items():
            if shapes[k] != shp:
                raise InputError(k, f"has shape {shapes[k]} per model, expected {shp} from A {shapes['A']}, "
                                    f"B {shapes['B']} and C {shapes['C']}")
        for k, M in mats.items():
            check_finite(k, M)
            object.__setattr__(self, k, readonly(M))
        dt = float(self.dt) if self.dt is not True else True
        if dt is not True and not (dt >= 0 and math.isfinite(dt)):
            raise InputError("dt", f"must be 0 (continuous) or a positive sample time, got {self.dt!r}")
        object.__setattr__(self, "dt", dt)
        for attr, prefix, k in (("state_names", "x", n), ("input_names", "u", m), ("output_names", "y", ny)):
            names = getattr(self, attr)
            names = _default_names(prefix, k) if names is None else tuple(str(s) for s in names)
            if len(names) != k:
                raise InputError(attr, f"has {len(names)} names for {k} signals")
            if len(set(names)) != k:
                raise InputError(attr, "names must be unique")
            object.__setattr__(self, attr, names)

    @classmethod
    def from_systems(cls, systems: Sequence) -> "StateSpaceBatch":
        """Stack a sequence of ``control.StateSpace`` models (same sizes, names and sample time)."""
        systems = [as_statespace(s) for s in systems]
        if not systems:
            raise InputError("systems", "is empty")
        first = systems[0]
        names0 = signal_names(first)
        for i, s in enumerate(systems[1:], start=1):
            if (s.nstates, s.ninputs, s.noutputs) != (first.nstates, first.ninputs, first.noutputs):
                raise InputError(f"systems[{i}]", f"has {s.nstates} states, {s.ninputs} inputs, {s.noutputs} outputs; "
                                                  f"systems[0] has {first.nstates}, {first.ninputs}, {first.noutputs}")
            if signal_names(s) != names0:
                raise InputError(f"systems[{i}]", "signal names differ from those of systems[0]")
            if s.dt != first.dt:
                raise InputError(f"systems[{i}]", f"sample time {s.dt} differs from systems[0]'s {first.dt}")
        stack = [np.stack([np.asarray(getattr(s, k), dtype=float) for s in systems]) for k in "ABCD"]
        return cls(*stack, dt=0.0 if first.isctime() else first.dt, state_names=names0[0], input_names=names0[1],
                   output_names=names0[2])

    def __len__(self) -> int:
        return self.A.shape[0]

    @property
    def nstates(self) -> int:
        return self.A.shape[1]

    @property
    def ninputs(self) -> int:
        return self.B.shape[2]

    @property
    def noutputs(self) -> int:
        return self.C.shape[1]

    @property
    def isdtime(self) -> bool:
        return self.dt is True or self.dt > 0

    def __getitem__(self, i: int) -> control.StateSpace:
        """Model ``i`` as a named ``control.StateSpace``."""
        return control.ss(self.A[i], self.B[i], self.C[i], self.D[i], self.dt, states=list(self.state_names),
                          inputs=list(self.input_names), outputs=list(self.output_names))


def _as_batch(systems) -> StateSpaceBatch:
    if isinstance(systems, StateSpaceBatch):
        return systems
    if isinstance(systems, tuple) and len(systems) == 4 and all(isinstance(M, np.ndarray) for M in systems):
        return StateSpaceBatch(*systems)
    if isinstance(systems, control.LTI):
        return StateSpaceBatch.from_systems([systems])
    return StateSpaceBatch.from_systems(list(systems))


def _simulate_chunk(batch: StateSpaceBatch, t, dt, UT, X0, foh, bound, out_idx, x_idx, recursion, dtype, threads,
                    sl: slice | None = None, Y=None, X=None):
    """Discretize and simulate samples ``sl`` of ``batch``; write into Y, X (allocated when None)."""
    sl = slice(0, len(batch)) if sl is None else sl
    A = np.ascontiguousarray(batch.A[sl])
    B = np.ascontiguousarray(batch.B[sl])
    C = np.ascontiguousarray(batch.C[sl][:, out_idx, :])
    D = np.ascontiguousarray(batch.D[sl][:, out_idx, :])
    c, n, m = B.shape
    nt = t.size
    _check_discrete(batch.isdtime, batch.dt, dt, foh)
    if batch.isdtime:
        P, Gn, Gx = A, B, np.zeros_like(B)
    elif n == 0:
        P, Gn, Gx = A, B, B
    else:
        P = np.empty((c, n, n))
        Gn = np.empty((c, n, m))
        Gx = np.empty((c, n, m))
        _run_ranges(_discretize_range, (A, B, dt, foh, P, Gn, Gx), c, threads)
        if not np.all(np.isfinite(P)):
            bad = int(np.argwhere(~np.isfinite(P).all(axis=(1, 2)))[0, 0]) + sl.start
            raise SimulationError(f"the matrix exponential of A*dt overflowed for sample {bad}; use a smaller step")
    UTc = UT.chunk(sl)
    X0c = X0 if X0.shape[0] == 1 else np.ascontiguousarray(X0[sl])
    xidx = np.asarray(x_idx, dtype=np.int64)
    L = _choose_block(n, m, len(out_idx), nt, foh, len(xidx) > 0, recursion)
    # the kernels always compute in float64; other storage types get a copy of the chunk
    Yw = Y if Y is not None and Y.dtype == np.float64 else np.empty((c, nt, len(out_idx)))
    Xw = X if X is not None and X.dtype == np.float64 else np.empty((c, nt, len(xidx)))
    status = np.empty(c, dtype=np.int8)
    stop = np.empty(c, dtype=np.int64)
    snorm = np.empty(c)
    if n == 0:  # a static gain: y = D u
        Yw[...] = np.matmul(D, UTc).transpose(0, 2, 1)
        status[:], stop[:], snorm[:] = _COMPLETED, nt - 1, 0.0
    else:
        _run_ranges(_sim_range, (P, Gn, Gx, C, D, UTc, X0c, xidx, bound, foh, L, Yw, Xw, status, stop, snorm), c,
                    threads)
    if Y is None:
        Y = Yw if np.dtype(dtype) == np.float64 else Yw.astype(dtype)
    elif Y is not Yw:
        Y[...] = Yw
    if X is None:
        X = Xw if np.dtype(dtype) == np.float64 else Xw.astype(dtype)
    elif X is not Xw:
        X[...] = Xw
    return Y, X, status, stop, snorm


@dataclass(frozen=True)
class BatchLsimResult(_Histories):
    """Histories of a batch of linear simulations on one time grid.

    Samples that stopped early (diverged, non-finite) hold NaN after their last valid sample
    ``stop_index[i]``.

    Attributes
    ----------
    t : ndarray, shape (nt,)
        Time (s).
    y : ndarray, shape (N, nt, ny)
        Kept outputs (``output_names``).
    x : ndarray, shape (N, nt, nx)
        Kept states (``state_names``), possibly none.
    u : ndarray, shape (nt, m) or (N, nt, m)
        Inputs as given: shared by all samples or per sample.
    output_names, state_names, input_names : tuple of str
    status_codes : ndarray of int8, shape (N,)
        :attr:`ExitStatus.code` of each sample.
    stop_index : ndarray of int64, shape (N,)
        Index of each sample's last valid time sample.
    stop_norm : ndarray, shape (N,)
        ``|x|_inf`` at the stop of diverged samples (0 for completed, NaN for non-finite ones).
    dt : float
    method : str
    divergence_bound : float
    offset : int
        Index of the first sample of this result in the whole batch (nonzero for the chunks of
        :func:`iter_simulate_batch`).
    chunk_size : int
    recursion_block : int
        Lifted block length used (1: direct recursion).
    workspace_bytes : int
        Estimate of the working memory of one chunk, beyond the result arrays (see :func:`batch_memory_bytes`).
    """

    status_codes: np.ndarray
    stop_index: np.ndarray
    stop_norm: np.ndarray
    dt: float
    method: str
    divergence_bound: float
    offset: int = 0
    chunk_size: int = 0
    recursion_block: int = 1
    workspace_bytes: int = 0

    def __len__(self) -> int:
        return self.y.shape[0]

    @property
    def n_samples(self) -> int:
        return self.y.shape[0]

    @property
    def statuses(self) -> tuple[ExitStatus, ...]:
        return tuple(ExitStatus.from_code(c) for c in self.status_codes)

    @property
    def completed(self) -> np.ndarray:
        """Boolean mask of the samples that completed."""
        return self.status_codes == ExitStatus.COMPLETED.code

    @property
    def output_bytes(self) -> int:
        return int(self.y.nbytes + self.x.nbytes)

    def reason(self, i: int) -> str:
        """Explanation of sample ``i``'s status."""
        return _reason(int(self.status_codes[i]), int(self.stop_index[i]), float(self.stop_norm[i]),
                       float(self.t[0]), self.dt, self.t.size, self.divergence_bound)

    @property
    def reasons(self) -> tuple[str, ...]:
        return tuple(self.reason(i) for i in range(self.n_samples))

    def sample(self, i: int) -> LsimResult:
        """Sample ``i`` as a single-run result (histories truncated at its stop)."""
        k = int(self.stop_index[i]) + 1
        u = self.u if self.u.ndim == 2 else self.u[i]
        code = int(self.status_codes[i])
        return LsimResult(t=self.t[:k], y=self.y[i, :k], x=self.x[i, :k], u=u[:k], output_names=self.output_names,
                          state_names=self.state_names, input_names=self.input_names,
                          status=ExitStatus.from_code(code), reason=self.reason(i), dt=self.dt, method=self.method,
                          n_requested=self.t.size, divergence_bound=self.divergence_bound)


def batch_memory_bytes(n_samples: int, nt: int, nstates: int, ninputs: int, noutputs: int, *,
                       chunk_size: int = 1024, method: Method = "zoh", kept_states: int = 0,
                       per_sample_input: bool = False, itemsize: int = 8, threads: int | None = None) -> dict[str, int]:
    """Estimated memory of a batch simulation, in bytes.

    Parameters
    ----------
    n_samples, nt, nstates, ninputs, noutputs : int
        Batch size, time samples, and the model's sizes (``noutputs``: the outputs kept).
    chunk_size, method, kept_states, per_sample_input, threads
        As passed to :func:`simulate_batch`.
    itemsize : int
        Bytes per stored value (8 for float64, 4 for float32).

    Returns
    -------
    dict
        ``"outputs"``: the result arrays (``N nt (ny + kept states) itemsize``); ``"workspace"``: the per-chunk
        working arrays (the chunk's model and discretized matrices, its transposed per-sample inputs, a float64
        copy of its histories when they are stored in float32, and each thread's recursion buffers, counted for
        the largest lifted block); ``"total"``: their sum. The workspace does not grow with ``N``. With
        :func:`iter_simulate_batch` only one chunk of outputs is alive at a time.
    """
    c = min(chunk_size, n_samples)
    n, m, ny = nstates, ninputs, noutputs
    h = 2 if method == "foh" else 1
    k = n + h * m
    mats = c * (2 * n * n + 4 * n * m + 2 * ny * n + 2 * ny * m)
    inputs = c * nt * m if per_sample_input else nt * m
    convert = c * nt * (ny + kept_states) if itemsize != 8 else 0
    L = max(_LIFT_BLOCKS)
    nbnd = -(-nt // L)
    per_thread = (7 * k * k  # matrix exponential
                  + _direct_ws_size(n, m) + n  # direct recursion
                  + _lifted_ws_size(n, m, ny, L, nbnd) + nbnd * ((L + 1) * m + 1))  # lifted recursion, its inputs
    workspace = 8 * (mats + inputs + convert + _n_threads(threads) * per_thread)
    outputs = n_samples * nt * (ny + kept_states) * itemsize
    return {"outputs": int(outputs), "workspace": int(workspace), "total": int(outputs + workspace)}


@dataclass(frozen=True)
class _Plan:
    """Validated arguments of a simulation (:func:`_plan`): the models, the grid, the inputs and the kept signals."""

    batch: StateSpaceBatch
    t: np.ndarray
    dt: float
    foh: bool
    bound: float
    UT: _Inputs
    X0: np.ndarray
    out_idx: list[int]
    x_idx: list[int]
    chunk_size: int
    dtype: np.dtype
    u_store: np.ndarray

    def chunks(self) -> Iterator[slice]:
        """The samples of each chunk, in order."""
        N = len(self.batch)
        for start in range(0, N, self.chunk_size):
            yield slice(start, min(N, start + self.chunk_size))

    def run(self, sl: slice, recursion: str, threads: int, Y=None, X=None):
        """:func:`_simulate_chunk` of the samples ``sl``."""
        return _simulate_chunk(self.batch, self.t, self.dt, self.UT, self.X0, self.foh, self.bound, self.out_idx,
                               self.x_idx, recursion, self.dtype, threads, sl, Y, X)

    def block(self, recursion: str) -> int:
        """Lifted block length :func:`_choose_block` picks for these models and this grid (1: direct)."""
        return _choose_block(self.batch.nstates, self.batch.ninputs, len(self.out_idx), self.t.size, self.foh,
                             len(self.x_idx) > 0, recursion)

    def workspace(self, threads: int) -> int:
        """Working memory of one chunk (bytes), from :func:`batch_memory_bytes`."""
        return batch_memory_bytes(len(self.batch), self.t.size, self.batch.nstates, self.batch.ninputs,
                                  len(self.out_idx), chunk_size=self.chunk_size, method="foh" if self.foh else "zoh",
                                  kept_states=len(self.x_idx), per_sample_input=self.UT.per_sample is not None,
                                  itemsize=self.dtype.itemsize, threads=threads)["workspace"]

    def result(self, Y, X, status, stop, snorm, *, t, u, offset: int = 0, recursion_block: int = 1,
               workspace_bytes: int = 0) -> BatchLsimResult:
        """The :class:`BatchLsimResult` of histories ``Y``, ``X`` and statuses, on grid ``t`` with inputs ``u``."""
        return BatchLsimResult(
            t=readonly(t), y=readonly(Y), x=readonly(X), u=readonly(u),
            output_names=tuple(self.batch.output_names[i] for i in self.out_idx),
            state_names=tuple(self.batch.state_names[i] for i in self.x_idx), input_names=self.batch.input_names,
            status_codes=readonly(status), stop_index=readonly(stop), stop_norm=readonly(snorm), dt=self.dt,
            method="foh" if self.foh else "zoh", divergence_bound=self.bound, offset=offset,
            chunk_size=self.chunk_size, recursion_block=recursion_block, workspace_bytes=workspace_bytes)


def _plan(batch: StateSpaceBatch, t: np.ndarray, dt: float, foh: bool, bound: float, U, x0, outputs, keep_states,
          n_samples: int | None, chunk_size, dtype) -> _Plan:
    """Check the inputs, initial states, kept signals, chunk size and storage type of a simulation of ``batch``.

    ``n_samples`` is None for one system (:func:`simulate`: no per-sample arrays, all states kept by default)
    and the batch size otherwise (no states kept by default).
    """
    UT = _input_array(U, t.size, batch.ninputs, n_samples)
    X0 = _x0_array(x0, batch.nstates, n_samples, bound)
    out_idx = _selection(batch.output_names, outputs, "outputs", True)
    x_idx = _selection(batch.state_names, keep_states, "keep_states", n_samples is None)
    chunk_size = int(chunk_size)
    if chunk_size < 1:
        raise InputError("chunk_size", f"must be a positive number of samples, got {chunk_size}")
    dtype = np.dtype(dtype)
    if dtype not in (np.float64, np.float32):
        raise InputError("dtype", f"must be float64 or float32, got {dtype}")
    if U is None:
        u_store = np.zeros((t.size, batch.ninputs))
    else:
        u_store = np.asarray(U, dtype=float)
        if u_store.ndim == 1:
            u_store = u_store[:, None]
    return _Plan(batch, t, dt, foh, bound, UT, X0, out_idx, x_idx, chunk_size, dtype, u_store)


def _prepare_batch(systems, t, U, x0, method, outputs, keep_states, divergence_bound, chunk_size, dtype) -> _Plan:
    """Check the arguments of :func:`simulate_batch` and :func:`iter_simulate_batch`."""
    batch = _as_batch(systems)
    t, dt, foh, bound = _grid(t, method, divergence_bound, batch.isdtime, batch.dt)
    return _plan(batch, t, dt, foh, bound, U, x0, outputs, keep_states, len(batch), chunk_size, dtype)


def iter_simulate_batch(systems, t, U=None, x0=None, *, method: Method = "zoh", outputs: Sequence[str] | None = None,
                        keep_states: bool | Sequence[str] = False,
                        divergence_bound: float | None = DEFAULT_DIVERGENCE_BOUND, chunk_size: int = 1024,
                        dtype=np.float64, threads: int | None = None,
                        recursion: Recursion = "auto") -> Iterator[BatchLsimResult]:
    """Simulate a batch chunk by chunk, yielding one :class:`BatchLsimResult` per chunk.

    Same parameters as :func:`simulate_batch`. Each result's ``offset`` is the index of its first sample in the
    batch. Memory stays bounded by one chunk whatever the number of samples: reduce each chunk (e.g. to step
    metrics) and drop it.
    """
    plan = _prepare_batch(systems, t, U, x0, method, outputs, keep_states, divergence_bound, chunk_size, dtype)
    nthreads = _n_threads(threads)
    ws = plan.workspace(nthreads)
    L = plan.block(recursion)
    for sl in plan.chunks():
        u = plan.u_store if plan.u_store.ndim == 2 else plan.u_store[sl]
        yield plan.result(*plan.run(sl, recursion, nthreads), t=plan.t, u=u, offset=sl.start, recursion_block=L,
                          workspace_bytes=ws)


def simulate_batch(systems, t, U=None, x0=None, *, method: Method = "zoh", outputs: Sequence[str] | None = None,
                   keep_states: bool | Sequence[str] = False, divergence_bound: float | None = DEFAULT_DIVERGENCE_BOUND,
                   chunk_size: int = 1024, dtype=np.float64, threads: int | None = None,
                   recursion: Recursion = "auto") -> BatchLsimResult:
    """Simulate many linear models of the same size on one time grid, in parallel compiled code.

    Parameters
    ----------
    systems : StateSpaceBatch, sequence of control.StateSpace, or tuple (A, B, C, D) of stacked arrays
        The models; continuous ones are discretized exactly (each its own matrix exponential).
    t : array_like, shape (nt,)
        Uniform time grid (s).
    U : array_like, shape (nt, m) or (N, nt, m), optional
        One input history shared by all samples, or one per sample. Zero when omitted.
    x0 : array_like, shape (n,) or (N, n), optional
        Initial state, shared or per sample; zero when omitted.
    method : {"zoh", "foh"}
    outputs : sequence of str, optional
        Outputs to keep, by name (default all). Only these are computed and stored.
    keep_states : bool or sequence of str
        States to store (default none; storing states uses the direct recursion).
    divergence_bound : float or None
        Bound on ``|x|_inf`` (see the module notes).
    chunk_size : int
        Samples discretized and simulated together; bounds the working memory (:func:`batch_memory_bytes`).
    dtype : float64 or float32
        Storage type of the histories (the arithmetic is always float64).
    threads : int, optional
        Threads that run the samples of a chunk in parallel (the compiled kernels release the GIL). Default:
        one per available CPU. 1 runs in the calling thread (use it inside a thread or process pool that
        already occupies every CPU).
    recursion : {"auto", "direct", "lifted"}
        Formulation of the recursion; "auto" picks the cheaper exact one by an operation count.

    Returns
    -------
    BatchLsimResult
        Histories of shape (N, nt, ny) with each sample's status.

    Notes
    -----
    The output arrays for all samples are allocated once; for campaigns too large for that, use
    :func:`iter_simulate_batch` and reduce each chunk.
    """
    plan = _prepare_batch(systems, t, U, x0, method, outputs, keep_states, divergence_bound, chunk_size, dtype)
    nthreads = _n_threads(threads)
    N, nt = len(plan.batch), plan.t.size
    Y = np.empty((N, nt, len(plan.out_idx)), dtype=plan.dtype)
    X = np.empty((N, nt, len(plan.x_idx)), dtype=plan.dtype)
    status = np.empty(N, dtype=np.int8)
    stop = np.empty(N, dtype=np.int64)
    snorm = np.empty(N)
    for sl in plan.chunks():
        _, _, status[sl], stop[sl], snorm[sl] = plan.run(sl, recursion, nthreads, Y[sl], X[sl])
    return plan.result(Y, X, status, stop, snorm, t=plan.t, u=plan.u_store, recursion_block=plan.block(recursion),
                       workspace_bytes=plan.workspace(nthreads))
