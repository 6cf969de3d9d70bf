"""Mu-synthesis by D-K iteration: robust performance against structured uncertainty.

Problem
-------
An uncertain generalized plant ``P`` maps ``[v; w; u]`` to ``[e; z; y]``: ``e -> v`` is closed by the
structured uncertainty ``v = Delta e`` (``Delta = diag(blocks)``, ``||Delta|| <= 1``, the upper-LFT convention of
docs/architecture.md), ``w -> z`` are the weighted performance channels and ``u = K y`` the controller. Robust
performance, ``||Fu(Fl(P, K), Delta)||_inf < 1`` for every admissible ``Delta``, holds iff
``sup_omega mu_{Delta_RP}(N(j omega)) < 1`` for ``N = Fl(P, K)`` and ``Delta_RP = diag(Delta, Delta_P)`` with a
full complex performance block ``Delta_P`` (main loop theorem; Packard & Doyle, "The complex structured
singular value", Automatica 29(1), 1993, Theorem 9.9; Skogestad & Postlethwaite, *Multivariable Feedback
Control*, 2nd ed., 2005, Sec. 8.10). Mu-synthesis looks for the ``K`` minimizing that peak. No method is known
to solve it exactly; D-K iteration (Doyle, "Structured uncertainty in control system design", CDC 1985;
Packard & Doyle 1993, Sec. 11; Skogestad & Postlethwaite 2005, Sec. 8.12) minimizes its upper bound

    min_K min_{D(s)} || D N(K) D^-1 ||_inf,   D(s) = diag(d_1(s) I, ..., d_m(s) I, I)

alternately in ``K`` and in ``D``, each step convex on its own (the joint problem is not, so the iteration
finds a local optimum).

Algorithm
---------
1. **Start** from an H-infinity design on the unscaled plant (``D = I``; :func:`helirobust.robust.hinf.hinfsyn`),
   or from a given one.
2. **D-step.** The complex-mu upper bound ``min_D sigma_max(D N D^-1)`` of ``N(j omega)`` on the frequency grid
   with its optimal scalings ``d_i(omega)`` (:func:`pointwise_dscales`: L-BFGS on the smoothed largest singular
   value, warm-started along the grid; normalized to ``d = 1`` on the performance block), and, at the
   frequencies of the largest bounds, SLICOT AB13MD and the power-iteration lower bound
   (:func:`helirobust.robust.mu.mu_bounds`).
3. **Fit.** Each ``d_i(omega)`` is fitted with a stable, minimum-phase rational ``D_i(s)`` of the chosen order
   (:func:`helirobust.robust.dscale.fit_dscale`; the weight ``(mu(omega) / mu_peak)^2`` favours the frequencies
   near the peak). The fit is **checked**: the scaled bound ``max_omega sigma_max(D(j omega) N D(j omega)^-1)``
   must be within ``fit_tol`` (default 5 %) of the pointwise peak ``max_omega mu_upper(omega)``. With
   ``order="auto"`` the order is raised from 0 until the check passes (up to ``max_order``), MATLAB
   ``musyn``'s automatic order selection in spirit; ``order="per-block"`` raises one block's order at a time,
   the block fitted worst where the check fails, so only the scalings that shape the peak get dynamics; a fixed
   order records whether it passed.
4. **K-step.** H-infinity synthesis on the scaled plant ``diag(D, I) P diag(D^-1, I)`` (``D`` on ``e`` and ``z``,
   ``D^-1`` on ``v`` and ``w``; ``y`` and ``u`` unscaled), so the new controller minimizes
   ``||D N D^-1||_inf``; its order is the plant's plus twice the D-scales' orders times their channels.
5. **Stop** when the peak mu upper bound no longer improves by more than ``tol`` (relative), or after
   ``max_iter`` iterations. The best controller seen (lowest peak upper bound) is returned.

Real parameters
---------------
The D-step treats every block as **complex** and every repeated scalar ``delta I_k`` as ``k`` independent
scalars, each with its own ``d``: a relaxation to a larger uncertainty set (``relaxed_structure``), whose mu
bounds that of the true structure from above, so every number the iteration reports is a valid,
conservative upper bound for the real, repeated parameters. This is D-K iteration with complex mu; the
conservatism is that of complex against real mu (a real parameter's destabilizing phase is restricted to 0
or pi; Young, "Controller design for mixed uncertainties", Automatica 32(8), 1996, gives the D-G-K iteration
that fits the G-scales of mixed mu as well, not done here). It is measured, not guessed: the caller analyses
the final closed loop with the exact mixed structure (:func:`helirobust.robust.mu.robust_performance`), which
reports the real-parameter mu, and compares.

Sampled-data plants
-------------------
A **discrete** ``P`` (sample time ``dt``: a continuous plant sampled for the flight computer, e.g. by
:meth:`GeneralizedPlant.sample` with a zero-order hold) is designed on its bilinear (w-plane) equivalent
``Pw(s) = Pd((2/dt + s)/(2/dt - s))`` (:mod:`helirobust.robust.w_plane`): the unit circle maps onto the imaginary
axis with ``nu = (2/dt) tan(omega dt / 2)``, and norms, stability, mu and the LFTs are preserved, so the D-K
iteration on ``Pw`` (D-step grid warped, D-scales fitted in ``nu``) is the D-K iteration of the sampled loop; the
controller is mapped back, ``Kd(z) = Kw((2/dt)(z - 1)/(z + 1))``, and the result is discrete, its frequencies
(grid, peaks) in rad/s of the sampled system, below the Nyquist frequency ``pi/dt``. The same route as
:func:`helirobust.robust.hinf.hinfsyn` takes for discrete plants (Zhou, Doyle & Glover, *Robust and Optimal
Control*, 1996, Sec. 21.1).

Cost: per iteration one H-infinity synthesis (gamma search on the Riccati existence test), one pointwise
D-scale optimization per frequency (tens of SVDs of ``N(j omega)``), one AB13MD call and power iteration at each
of three frequencies, and the fits.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Literal

import control
import numpy as np

from helirobust.errors import InputError, NumericalError, SynthesisError
from helirobust.robust.dscale import constant_dscale, fit_dscale
from helirobust.robust.freqresp import default_grid, freqresp, singular_values, ss_balance, ss_data
from helirobust.robust.hinf import HinfResult, hinfsyn
from helirobust.robust.mu import MuResult, mu_bounds
from helirobust.robust.norms import hinf_norm
from helirobust.robust.plant import GeneralizedPlant, named_ss
from helirobust.robust.structure import Block, BlockStructure
from helirobust.robust.w_plane import from_w_plane, to_w_plane, unwarp, warp

__all__ = ["DKIteration", "DStep", "MusynResult", "d_step", "fitted_scaling_bound", "musyn", "pointwise_dscales",
           "relaxed_structure", "scaled_plant"]

#: Name of the full complex performance block appended over ``w -> z``.
PERFORMANCE_BLOCK = "performance"
#: Number of frequencies (those of the largest upper bounds) at which each D-step computes the lower bound.
LOWER_BOUND_POINTS = 3


@dataclass(frozen=True)
class DKIteration:
    """One D-K iteration: the K-step with the scalings of the previous D-step, then the D-step.

    Attributes
    ----------
    iteration : int
        1 for the start (H-infinity design with ``D = I``), then 2, 3, ...
    gamma : float
        ``||D N D^-1||_inf`` achieved by the K-step (the verified closed-loop norm of the scaled plant).
    gamma_opt : float
        The optimal H-infinity norm of the K-step's scaled plant (within the search tolerance); NaN for a given
        starting controller (then ``gamma`` is ``||N||_inf``).
    gamma_rel : float
        Back-off of the K-step's controller actually used (``gamma / gamma_opt`` requested; larger when the
        K-step fell back, see :func:`musyn`).
    peak_upper, peak_lower : float
        Peak over the grid of the mu upper and lower bounds of the unscaled closed loop ``N = Fl(P, K)``, for
        the relaxed (complex) robust-performance structure.
    peak_frequency_rad_s : float
        Frequency of ``peak_upper`` (rad/s).
    controller_order : int
        States of the controller of this iteration.
    dscale_orders : dict of str to int
        Order of the rational D-scale of each block used by this iteration's K-step (0 in the first).
    fit_ratio : float or None
        Check of the D-scales fitted from this iteration's D-step (used by the next K-step):
        ``max sigma_max(D N D^-1) / max mu_upper`` over the grid; None when none were fitted (last iteration).
    fit_orders : dict of str to int or None
        Orders of those fitted D-scales.
    time_s : float
        Wall-clock time of the iteration (synthesis, mu sweep and fit), s.
    """

    iteration: int
    gamma: float
    gamma_opt: float
    gamma_rel: float
    peak_upper: float
    peak_lower: float
    peak_frequency_rad_s: float
    controller_order: int
    dscale_orders: dict
    fit_ratio: float | None
    fit_orders: dict | None
    time_s: float

    def summary(self) -> dict:
        """JSON-friendly record of the iteration."""
        return {
            "iteration": self.iteration, "gamma": self.gamma, "gamma_opt": self.gamma_opt,
            "gamma_rel": self.gamma_rel, "peak_upper": self.peak_upper,
            "peak_lower": self.peak_lower, "peak_frequency_rad_s": self.peak_frequency_rad_s,
            "controller_order": self.controller_order, "dscale_orders": dict(self.dscale_orders),
            "fit_ratio": self.fit_ratio, "fit_orders": None if self.fit_orders is None else dict(self.fit_orders),
            "time_s": self.time_s,
        }


@dataclass(frozen=True)
class DStep:
    """The D-step of one iteration: the complex-mu upper bound of the relaxed structure with its D-scales on
    the grid, and the lower bound where the upper bound is largest.

    Attributes
    ----------
    omega : numpy.ndarray
        Frequencies (rad/s).
    upper : numpy.ndarray
        Upper bound ``sigma_max(D M D^-1)`` at the optimal pointwise ``D`` (:func:`pointwise_dscales`).
    dscales : numpy.ndarray, shape (nf, nblocks)
        The pointwise ``d_i(omega)``, 1 on the performance block.
    lower : MuResult
        :func:`helirobust.robust.mu.mu_bounds` (AB13MD and the power-iteration lower bound) at the frequencies
        of the largest upper bounds (``LOWER_BOUND_POINTS``).
    peak_upper, peak_lower : float
    peak_frequency_rad_s : float
    """

    omega: np.ndarray
    upper: np.ndarray
    dscales: np.ndarray
    lower: MuResult
    peak_upper: float
    peak_lower: float
    peak_frequency_rad_s: float


@dataclass(frozen=True)
class MusynResult:
    """Result of :func:`musyn`.

    Attributes
    ----------
    controller : control.StateSpace
        The best controller found (lowest peak mu upper bound), ``y -> u`` named as ``P.y`` and ``P.u``.
    closed_loop : control.StateSpace
        ``Fl(P, K)``: ``[v; w] -> [e; z]`` with ``P``'s signal names.
    peak_upper, peak_lower : float
        Mu bounds (relaxed structure) of the best iteration.
    best_iteration : int
        Its number in ``iterations``.
    iterations : tuple of DKIteration
        Every iteration in order.
    dstep : DStep
        The D-step of the best iteration (relaxed structure, on ``omega``).
    dscales : dict of str to DScaleFit
        The D-scales of the best iteration's K-step (order 0, value 1, for the first).
    omega : numpy.ndarray
        Frequency grid (rad/s).
    structure : BlockStructure
        The uncertainty structure (as given, without the performance block).
    relaxed_structure : BlockStructure
        The structure of the D-step: every block complex, repeated scalars split, performance block appended.
    hinf : HinfResult or None
        The K-step of the best iteration (None when it is a given starting controller).
    stop_reason : str
        Why the iteration stopped.
    time_s : float
        Total wall-clock time (s).
    sample_time_s : float or None
        For a discrete plant: its sample time; ``controller`` and ``closed_loop`` are then discrete, ``omega``,
        ``dstep.omega`` and the iterations' peak frequencies are rad/s of the sampled system, while ``hinf`` and
        ``dscales`` belong to the w-plane design (their frequency is the warped ``nu``).
    """

    controller: control.StateSpace
    closed_loop: control.StateSpace
    peak_upper: float
    peak_lower: float
    best_iteration: int
    iterations: tuple[DKIteration, ...]
    dstep: DStep
    dscales: dict
    omega: np.ndarray
    structure: BlockStructure
    relaxed_structure: BlockStructure
    hinf: HinfResult | None
    stop_reason: str
    time_s: float
    sample_time_s: float | None = None

    def summary(self) -> dict:
        """JSON-friendly summary: the history, the best iteration, the D-scales and the stop reason."""
        return {
            "sample_time_s": self.sample_time_s,
            "domain": ("continuous" if self.sample_time_s is None else
                       "sampled: D-K iteration on the bilinear (w-plane) equivalent of the discrete plant"),
            "peak_upper": self.peak_upper, "peak_lower": self.peak_lower, "best_iteration": self.best_iteration,
            "controller_order": self.controller.nstates, "stop_reason": self.stop_reason, "time_s": self.time_s,
            "iterations": [it.summary() for it in self.iterations],
            "dscales": {k: v.summary() for k, v in self.dscales.items()},
            "structure": list(self.structure.describe()),
            "relaxed_structure": list(self.relaxed_structure.describe()),
            "frequency_grid_rad_s": {"min": float(self.omega.min()), "max": float(self.omega.max()),
                                     "n": int(self.omega.size)},
            "mu_treatment": "complex mu on the relaxed structure (real blocks as complex, repeated scalars split)",
        }


# --------------------------------------------------------------------------------------------------------------
# Structure and scaled plant
# --------------------------------------------------------------------------------------------------------------


def relaxed_structure(structure: BlockStructure, n_w: int, n_z: int) -> BlockStructure:
    """The D-step structure: each scalar block ``delta I_k`` (real or complex) becomes ``k`` complex scalars
    named ``<name>[i]`` (``<name>`` when ``k = 1``), full blocks are kept, and a full ``n_w x n_z``
    performance block is appended.

    Its mu bounds the mu of ``structure`` plus the performance block from above (a larger set of perturbations).
    """
    blocks = []
    for b in structure:
        if b.is_scalar:
            names = [b.name] if b.repeat == 1 else [f"{b.name}[{i}]" for i in range(b.repeat)]
            blocks += [Block.complex(n) for n in names]
        else:
            blocks.append(b)
    blocks.append(Block.full(PERFORMANCE_BLOCK, n_w, n_z))
    return BlockStructure(tuple(blocks))


def _channel_scales(relaxed: BlockStructure, values) -> tuple[list, list]:
    """Per-channel factors (left: Delta's inputs = M's outputs; right: Delta's outputs = M's inputs)."""
    left, right = [], []
    for b, v in zip(relaxed, values):
        left += [v] * b.cols
        right += [v] * b.rows
    return left, right


def fitted_scaling_bound(M_freq: np.ndarray, relaxed: BlockStructure, omega, fits) -> np.ndarray:
    """``sigma_max(D(j omega) M D(j omega)^-1)`` on the grid for rational D-scales (the check of a fit).

    Parameters
    ----------
    M_freq : numpy.ndarray, shape (nf, cols, rows)
        The closed loop on the grid (Delta's inputs by Delta's outputs, performance channels included).
    relaxed : BlockStructure
        The D-step structure (performance block last, scaled by 1).
    omega : array_like
        Frequencies (rad/s).
    fits : sequence of DScaleFit
        One per block of ``relaxed`` except the performance block.
    """
    mags = [f.magnitude(omega) for f in fits] + [np.ones(len(omega))]
    left, right = _channel_scales(relaxed, mags)
    L = np.stack(left, axis=1)
    R = np.stack(right, axis=1)
    S = L[:, :, None] * M_freq / R[:, None, :]
    return singular_values(S)[:, 0]


#: Bounds of the pointwise log D-scales (relative to the performance block's, which is 1).
_LOG_D_MAX = math.log(1e6)
#: Temperatures (relative to sigma_max) of the smoothed maximum singular value of the pointwise D-step.
_D_TEMPERATURES = (1e-2, 1e-3)


def _scaled_sigma(M: np.ndarray, x: np.ndarray, lidx: np.ndarray, ridx: np.ndarray, temp: float):
    """Smoothed ``sigma_max(D M D^-1)`` and its gradient in ``x = ln d`` (one value per uncertainty block).

    With ``X = D_L M D_R^-1`` and the singular triplets ``(sigma_k, u_k, v_k)``, ``d sigma_k / d x_i =
    sigma_k (||u_k on block i's rows||^2 - ||v_k on block i's columns||^2)``; the smoothed maximum is
    ``t ln sum exp(sigma_k / t)``, whose gradient is the softmax-weighted sum.
    """
    xl = np.append(x, 0.0)[lidx]
    xr = np.append(x, 0.0)[ridx]
    X = np.exp(xl)[:, None] * M * np.exp(-xr)[None, :]
    U, sv, Vh = np.linalg.svd(X)
    k = min(X.shape)
    sv = sv[:k]
    z = (sv - sv[0]) / temp
    p = np.exp(z)
    p /= p.sum()
    f = sv[0] + temp * math.log(np.sum(np.exp(z)))
    au = np.abs(U[:, :k]) ** 2  # (rows, k)
    av = np.abs(Vh[:k, :].conj().T) ** 2  # (cols, k)
    nb = x.size
    gl = np.zeros(nb + 1)
    gr = np.zeros(nb + 1)
    np.add.at(gl, lidx, au @ (p * sv))
    np.add.at(gr, ridx, av @ (p * sv))
    return f, (gl - gr)[:nb], sv[0]


def _smoothed_objective(x, M, lidx, ridx, temp):
    f, g, _ = _scaled_sigma(M, x, lidx, ridx, temp)
    return f, g


def pointwise_dscales(M_freq: np.ndarray, relaxed: BlockStructure) -> tuple[np.ndarray, np.ndarray]:
    """Complex-mu upper bound and its optimal D-scales at each frequency (the D-step).

    For a structure of complex scalars and full blocks (:func:`relaxed_structure`), ``mu(M) <= min_D
    sigma_max(D M D^-1)`` over ``D = diag(d_i I)`` (Doyle 1982; Packard & Doyle 1993, Sec. 9), a convex problem
    in ``ln d``. It is solved by L-BFGS-B on the smoothed maximum singular value (temperatures 1e-2 and 1e-3 of
    ``sigma_max``), warm-started from the previous frequency, with ``ln d`` bounded by ``ln 1e6``; the bound
    reported is the exact ``sigma_max(D M D^-1)`` at the scalings found, a valid upper bound whatever the
    convergence.

    Parameters
    ----------
    M_freq : numpy.ndarray, shape (nf, cols, rows)
        The closed loop on the grid.
    relaxed : BlockStructure
        Complex scalars and full blocks, the performance block last (scaled by 1).

    Returns
    -------
    upper : numpy.ndarray, shape (nf,)
        The upper bound at each frequency.
    d : numpy.ndarray, shape (nf, nblocks)
        The D-scales, 1 on the performance block.
    """
    import scipy.optimize

    nb = len(relaxed) - 1
    lidx = np.array([i for i, b in enumerate(relaxed) for _ in range(b.cols)])
    ridx = np.array([i for i, b in enumerate(relaxed) for _ in range(b.rows)])
    nf = M_freq.shape[0]
    upper = np.zeros(nf)
    d = np.ones((nf, nb + 1))
    x = np.zeros(nb)
    bounds = [(-_LOG_D_MAX, _LOG_D_MAX)] * nb
    for k in range(nf):
        M = M_freq[k]
        s0 = float(np.linalg.norm(M, 2))
        if s0 == 0.0 or nb == 0:
            upper[k] = s0
            continue
        for t in _D_TEMPERATURES:
            sol = scipy.optimize.minimize(_smoothed_objective, x, args=(M, lidx, ridx, t * s0), jac=True,
                                          method="L-BFGS-B", bounds=bounds, options={"maxiter": 200, "gtol": 1e-9})
            x = sol.x
        xs = np.append(x, 0.0)
        X = np.exp(xs[lidx])[:, None] * M * np.exp(-xs[ridx])[None, :]
        upper[k] = float(np.linalg.norm(X, 2))
        if upper[k] > s0:  # never worse than D = I
            x = np.zeros(nb)
            upper[k] = s0
        d[k, :nb] = np.exp(x)
    return upper, d


def d_step(M_freq: np.ndarray, relaxed: BlockStructure, omega) -> DStep:
    """The D-step: :func:`pointwise_dscales` on the grid, and the lower bound (with AB13MD's upper bound, the
    smaller of the two upper bounds kept) at the ``LOWER_BOUND_POINTS`` frequencies of the largest bounds."""
    omega = np.asarray(omega, dtype=float)
    upper, d = pointwise_dscales(M_freq, relaxed)
    top = np.sort(np.argsort(upper)[-LOWER_BOUND_POINTS:])
    low = mu_bounds(M_freq[top], relaxed, omega=omega[top], method="ab13md")
    upper = upper.copy()
    upper[top] = np.minimum(upper[top], low.upper)
    if not np.all(np.isfinite(upper)):
        raise NumericalError("the D-step's mu upper bound is not finite")
    k = int(np.argmax(upper))
    return DStep(omega=omega, upper=upper, dscales=d, lower=low, peak_upper=float(upper[k]),
                 peak_lower=float(min(low.peak_lower, upper[k])), peak_frequency_rad_s=float(omega[k]))


def _append_siso(systems: list[control.StateSpace]) -> tuple[np.ndarray, ...]:
    """Block-diagonal state space of SISO systems (each a ``control.StateSpace``)."""
    parts = [ss_data(s)[:4] for s in systems]
    n = sum(p[0].shape[0] for p in parts)
    m = len(parts)
    A, B, C, D = np.zeros((n, n)), np.zeros((n, m)), np.zeros((m, n)), np.zeros((m, m))
    off = 0
    for i, (a, b, c, d) in enumerate(parts):
        k = a.shape[0]
        A[off:off + k, off:off + k] = a
        B[off:off + k, i:i + 1] = b
        C[i:i + 1, off:off + k] = c
        D[i, i] = d[0, 0]
        off += k
    return A, B, C, D


def scaled_plant(P: GeneralizedPlant, relaxed: BlockStructure, fits) -> GeneralizedPlant:
    """``diag(D, I_y) P diag(D^-1, I_u)`` with the rational D-scales ``fits`` (one per block of ``relaxed``
    except the performance block, which is scaled by 1): the plant of the K-step.

    The D-scale states are named ``dl_<j>`` (output side) and ``dr_<j>`` (input side); the realization is
    balanced by a diagonal state scaling (:func:`helirobust.robust.freqresp.ss_balance`).
    """
    one = control.ss([], [], [], [[1.0]])
    left_sys, right_sys = _channel_scales(relaxed, [(f.system(), f.inverse()) for f in fits] + [(one, one)])
    left = [s[0] for s in left_sys] + [one] * P.nmeas
    right = [s[1] for s in right_sys] + [one] * P.ncon
    Al, Bl, Cl, Dl = _append_siso(left)
    Ar, Br, Cr, Dr = _append_siso(right)
    A, B, C, D, dt = ss_data(P.system)
    # Series: inputs -> right -> P -> left -> outputs.
    nl, nr, n = Al.shape[0], Ar.shape[0], A.shape[0]
    As = np.block([
        [Ar, np.zeros((nr, n)), np.zeros((nr, nl))],
        [B @ Cr, A, np.zeros((n, nl))],
        [Bl @ D @ Cr, Bl @ C, Al],
    ])
    Bs = np.vstack([Br, B @ Dr, Bl @ D @ Dr])
    Cs = np.hstack([Dl @ D @ Cr, Dl @ C, Cl])
    Ds = Dl @ D @ Dr
    As, Bs, Cs, _ = ss_balance(As, Bs, Cs)  # the D-scales' corners span decades: keep the realization scaled
    states = [f"dr_{j}" for j in range(nr)] + list(P.states) + [f"dl_{j}" for j in range(nl)]
    sysn = named_ss(As, Bs, Cs, Ds, dt, inputs=list(P.w + P.u), outputs=list(P.z + P.y), states=states,
                    name=f"{P.system.name}_scaled")
    return GeneralizedPlant(sysn, P.w, P.u, P.z, P.y, P.spec)


# --------------------------------------------------------------------------------------------------------------
# The iteration
# --------------------------------------------------------------------------------------------------------------


def _fit_weight(rel: np.ndarray) -> np.ndarray:
    """Weight of each frequency in the D-scale fit: ``(mu / mu_peak)^2`` plus a floor of 1e-3."""
    return rel ** 2 + 1e-3


def _check_order(value, field: str):
    if value == "auto" or (value == "per-block" and field == "order"):
        return value
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        choices = "'auto' or 'per-block'" if field == "order" else "'auto'"
        raise InputError(field, f"must be a non-negative integer or {choices}, got {value!r}")
    return int(value)


def _k_step(Ps: GeneralizedPlant, gamma_rel: float, rtol: float, time_left: float) -> HinfResult:
    """H-infinity synthesis with fallbacks: near the optimum the central controller is badly conditioned and the
    independent verification of :func:`hinfsyn` can fail by rounding; then the other solver, then a larger
    back-off (``gamma_rel`` times 1.01, 1.03, 1.1) are tried. (The existence test's false "feasible" answers on
    badly conditioned scaled plants, once worked around here, are fixed in :func:`hinfsyn` itself:
    docs/synthesis.md, "Decisions and their tolerances".)"""
    t0 = time.perf_counter()
    last = None
    for factor in (1.0, 1.01, 1.03, 1.1):
        for method in ("slycot", "dgkf"):
            try:
                return hinfsyn(Ps, gamma_rel=gamma_rel * factor, rtol=rtol, method=method,
                               time_limit_s=max(1.0, time_left - (time.perf_counter() - t0)))
            except SynthesisError as exc:
                last = exc
    raise last


def _fit_per_block(omega, dpts, weight, relaxed, M_freq, peak, max_order, fit_tol, warm):
    """Per-block order selection: every block starts at order 0; while the check fails, the block whose fit is
    worst (largest ``|ln |D_i| - ln d_i|``) at the frequencies where the fitted bound exceeds ``1 + fit_tol``
    times the pointwise peak gets one order more (refitted from its lower-order fit), until the check passes or
    every block is at ``max_order``. Only the blocks that need a dynamic scaling at the peak get one, so the
    scaled plant, and the controller, stay smaller than with one order for all."""
    nb = dpts.shape[1] - 1
    logd = np.log(dpts[:, :nb])

    def fit(i, n, lower):
        w_i = warm[i] if warm is not None and warm[i].order == n else None
        return fit_dscale(omega, dpts[:, i], n, weight=weight, warm=w_i, lower=lower)

    fits = [fit(i, 0, None) for i in range(nb)]
    best = None
    while True:
        bound = fitted_scaling_bound(M_freq, relaxed, omega, fits)
        ratio = float(bound.max() / peak) if peak > 0 else 1.0
        if best is None or ratio < best[1]:
            best = (list(fits), ratio)
        if ratio <= 1.0 + fit_tol:
            return fits, ratio
        bad = bound > (1.0 + fit_tol) * peak
        err = np.array([float(np.max(np.abs(np.log(f.magnitude(omega[bad])) - logd[bad, i])))
                        if f.order < max_order else -1.0 for i, f in enumerate(fits)])
        i = int(np.argmax(err))
        if err[i] < 0.0:
            return best
        fits[i] = fit(i, fits[i].order + 1, fits[i])


def _fit_all(omega, dpts, weight, relaxed, M_freq, peak, order, max_order, fit_tol, warm):
    """Fit every block's D-scale (all at one order); raise the order for 'auto' until the check passes;
    'per-block' selects each block's order (:func:`_fit_per_block`)."""
    if order == "per-block":
        return _fit_per_block(omega, dpts, weight, relaxed, M_freq, peak, max_order, fit_tol, warm)
    nb = dpts.shape[1] - 1
    if order == "auto":
        orders = range(0, max_order + 1)
    else:
        orders = [order]
    lower = [None] * nb
    best = None
    for n in orders:
        fits = []
        for i in range(nb):
            w_i = warm[i] if warm is not None and warm[i].order == n else None
            f = fit_dscale(omega, dpts[:, i], n, weight=weight, warm=w_i, lower=lower[i])
            fits.append(f)
        lower = fits
        bound = fitted_scaling_bound(M_freq, relaxed, omega, fits)
        ratio = float(bound.max() / peak) if peak > 0 else 1.0
        if best is None or ratio < best[1]:
            best = (fits, ratio)
        if ratio <= 1.0 + fit_tol:
            return fits, ratio
    return best


def musyn(P: GeneralizedPlant, structure: BlockStructure, *, omega=None,
          order: int | Literal["auto", "per-block"] = 4,
          max_order: int = 6, max_iter: int = 10, tol: float = 5e-3, fit_tol: float = 0.05,
          gamma_rel: float = 1.01, hinf_rtol: float = 1e-3, initial: HinfResult | None = None,
          time_limit_s: float = 300.0) -> MusynResult:
    """Mu-synthesis by D-K iteration (see the module docstring).

    Parameters
    ----------
    P : GeneralizedPlant
        Uncertain generalized plant, continuous or discrete (see "Sampled-data plants" in the module
        docstring). The first ``structure.rows`` entries of ``P.w`` are Delta's
        outputs ``v`` and the first ``structure.cols`` entries of ``P.z`` are Delta's inputs ``e``; the
        remaining ``w`` and ``z`` are the weighted performance channels (at least one of each).
    structure : BlockStructure
        Uncertainty structure (without the performance block).
    omega : array_like, optional
        Frequency grid of the D-steps (rad/s, positive; below ``pi/dt`` for a discrete plant); default
        :func:`helirobust.robust.freqresp.default_grid` of ``P`` (of its w-plane equivalent, unwarped, for a
        discrete plant) with 60 points.
    order : int, "auto" or "per-block"
        Order of every rational D-scale; "auto" picks, per iteration, the lowest order up to ``max_order``
        whose fit passes the check (``fit_tol``), the same for every block; "per-block" picks each block's
        order, raising the worst-fitted block at the failing frequencies one order at a time.
    max_order : int
        Highest order tried by "auto" and "per-block".
    max_iter : int
        Largest number of iterations (the first, unscaled H-infinity design included).
    tol : float
        Stop when the peak mu upper bound improves by less than this fraction of the best so far.
    fit_tol : float
        Tolerance of the fit check: fitted scaled bound within ``1 + fit_tol`` of the pointwise peak.
    gamma_rel, hinf_rtol : float
        Back-off and gamma-search tolerance of every K-step (:func:`helirobust.robust.hinf.hinfsyn`). When the
        verification of a near-optimal controller fails by rounding, the K-step retries with the other solver
        and then with a larger back-off (up to 1.1 times ``gamma_rel``).
    initial : HinfResult or control.StateSpace, optional
        An H-infinity design of ``P``, or any stabilizing controller ``y -> u`` of it, to start from (iteration 1);
        default: an H-infinity design of ``P`` made here. For a discrete plant a controller with its sample time.
    time_limit_s : float
        Wall-clock limit (s), checked after every iteration; reaching it stops the iteration (``stop_reason``).

    Returns
    -------
    MusynResult

    Raises
    ------
    InputError
        Bad arguments or partition.
    SynthesisError, NumericalError
        The first H-infinity design or a mu sweep failed.
    """
    t0 = time.perf_counter()
    if not isinstance(P, GeneralizedPlant):
        raise InputError("P", f"must be a GeneralizedPlant, got {type(P).__name__}")
    if not isinstance(structure, BlockStructure):
        raise InputError("structure", f"must be a BlockStructure, got {type(structure).__name__}")
    if P.is_discrete:
        return _sampled_musyn(P, structure, omega=omega, order=order, max_order=max_order, max_iter=max_iter,
                              tol=tol, fit_tol=fit_tol, gamma_rel=gamma_rel, hinf_rtol=hinf_rtol, initial=initial,
                              time_limit_s=time_limit_s)
    n_w, n_z = P.nw - structure.rows, P.nz - structure.cols
    if n_w < 1 or n_z < 1:
        raise InputError("P", f"needs Delta's {structure.rows} outputs first in w and its {structure.cols} inputs "
                         f"first in z, plus at least one performance channel each (w has {P.nw}, z has {P.nz})")
    order = _check_order(order, "order")
    max_order = _check_order(max_order, "max_order")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise InputError("max_iter", f"must be a positive integer, got {max_iter!r}")
    for name, v in (("tol", tol), ("fit_tol", fit_tol), ("time_limit_s", time_limit_s)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(name, f"must be a positive number, got {v!r}")
    if omega is None:
        omega = default_grid(P.system, n=60)
    omega = np.asarray(omega, dtype=float).ravel()
    if omega.size < 2 or not np.all(np.isfinite(omega)) or np.any(omega <= 0):
        raise InputError("omega", "needs at least two positive, finite frequencies (rad/s)")
    omega = np.sort(omega)
    if initial is not None and not isinstance(initial, (HinfResult, control.StateSpace)):
        raise InputError("initial", f"must be a HinfResult or a controller StateSpace, got {type(initial).__name__}")
    relaxed = relaxed_structure(structure, n_w, n_z)
    unc_blocks = [b.name for b in relaxed.blocks[:-1]]

    fits = [constant_dscale(1.0) for _ in unc_blocks]
    iterations: list[DKIteration] = []
    best = None
    stop = f"reached max_iter = {max_iter}"
    warm = None
    for it in range(1, max_iter + 1):
        ti = time.perf_counter()
        if it == 1 and isinstance(initial, control.StateSpace):
            hres = None
            K = P.controller_order(initial)
            gam = hinf_norm(P.close(K)).value
            gam_opt = gam_rel = float("nan")
        elif it == 1 and initial is not None:
            hres = initial
        else:
            Ps = P if it == 1 else scaled_plant(P, relaxed, fits)
            try:
                hres = _k_step(Ps, gamma_rel, hinf_rtol, time_limit_s - (time.perf_counter() - t0))
            except SynthesisError as exc:
                if it == 1:
                    raise
                stop = f"the K-step of iteration {it} failed ({exc})"
                break
        if hres is not None:
            K = hres.controller
            gam, gam_opt, gam_rel = hres.checks.achieved_norm, hres.gamma_opt, hres.gamma / hres.gamma_opt
        N = P.close(K)
        Mf = freqresp(N, omega)
        if not np.all(np.isfinite(Mf)):
            raise NumericalError(f"iteration {it}: the closed loop has a pole on the imaginary axis of the grid")
        mu = d_step(Mf, relaxed, omega)
        improved = best is None or mu.peak_upper < best[0].peak_upper * (1.0 - tol)
        better = best is None or mu.peak_upper < best[0].peak_upper
        used = {n: f.order for n, f in zip(unc_blocks, fits)}
        if better:
            best = (mu, hres, N, dict(zip(unc_blocks, fits)), it, K)
        fit_ratio, fit_orders = None, None
        last = it == max_iter or not improved or time.perf_counter() - t0 > time_limit_s
        if not last:
            dpts = mu.dscales
            weight = _fit_weight(mu.upper / mu.peak_upper)
            fits, fit_ratio = _fit_all(omega, dpts, weight, relaxed, Mf, mu.peak_upper, order, max_order,
                                       fit_tol, warm)
            warm = fits
            fit_orders = {n: f.order for n, f in zip(unc_blocks, fits)}
        iterations.append(DKIteration(
            iteration=it, gamma=float(gam), gamma_opt=float(gam_opt), gamma_rel=float(gam_rel),
            peak_upper=float(mu.peak_upper), peak_lower=float(mu.peak_lower),
            peak_frequency_rad_s=float(mu.peak_frequency_rad_s),
            controller_order=int(K.nstates), dscale_orders=used, fit_ratio=fit_ratio, fit_orders=fit_orders,
            time_s=time.perf_counter() - ti))
        if not improved:
            stop = (f"the peak mu upper bound did not improve by more than {tol:g} (relative) in iteration {it}")
            break
        if time.perf_counter() - t0 > time_limit_s:
            stop = f"reached the time limit of {time_limit_s:g} s after iteration {it}"
            break
    mu_b, h_b, N_b, d_b, it_b, K_b = best
    return MusynResult(controller=K_b, closed_loop=N_b, peak_upper=float(mu_b.peak_upper),
                       peak_lower=float(mu_b.peak_lower), best_iteration=it_b, iterations=tuple(iterations),
                       dstep=mu_b, dscales=d_b, omega=omega, structure=structure, relaxed_structure=relaxed,
                       hinf=h_b, stop_reason=stop, time_s=time.perf_counter() - t0)


def _sampled_musyn(P: GeneralizedPlant, structure: BlockStructure, *, omega, initial, **kw) -> MusynResult:
    """:func:`musyn` of a discrete plant: the D-K iteration on its w-plane equivalent, the controller mapped back
    (module docstring, "Sampled-data plants")."""
    dt = float(P.dt)
    Pw = GeneralizedPlant(to_w_plane(P.system), P.w, P.u, P.z, P.y, P.spec)
    if omega is None:
        nu = default_grid(Pw.system, n=60)
    else:
        w = np.asarray(omega, dtype=float).ravel()
        if w.size < 2 or not np.all(np.isfinite(w)) or np.any(w <= 0) or np.any(w >= math.pi / dt):
            raise InputError("omega", f"needs at least two frequencies in (0, pi/dt) = (0, {math.pi / dt:.4g}) rad/s "
                                      f"for the sample time {dt:g} s")
        nu = warp(w, dt)
    if initial is not None:
        K0 = initial.controller if isinstance(initial, HinfResult) else initial
        if not isinstance(K0, control.StateSpace):
            raise InputError("initial", f"must be a HinfResult or a controller StateSpace, got {type(K0).__name__}")
        if K0.dt != P.dt:
            raise InputError("initial", f"must be a discrete controller with the plant's sample time {dt:g} s, got "
                                        f"dt = {K0.dt!r}")
        initial = to_w_plane(K0)
    res = musyn(Pw, structure, omega=nu, initial=initial, **kw)
    K = from_w_plane(res.controller, dt)
    its = tuple(dataclasses.replace(it, peak_frequency_rad_s=float(unwarp(it.peak_frequency_rad_s, dt)))
                for it in res.iterations)
    low = res.dstep.lower
    low = dataclasses.replace(low, omega=None if low.omega is None else unwarp(low.omega, dt),
                              peak_frequency_rad_s=None if low.peak_frequency_rad_s is None
                              else float(unwarp(low.peak_frequency_rad_s, dt)))
    dstep = dataclasses.replace(res.dstep, omega=unwarp(res.dstep.omega, dt), lower=low,
                                peak_frequency_rad_s=float(unwarp(res.dstep.peak_frequency_rad_s, dt)))
    return dataclasses.replace(res, controller=K, closed_loop=P.close(K), omega=unwarp(res.omega, dt),
                               iterations=its, dstep=dstep, sample_time_s=dt)
