"""Mu over frequency: the sweep of ``M11(j omega)`` with peak refinement and the worst-case perturbation."""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.optimize

from helirobust.errors import InputError
from helirobust.robust._ss import rightmost_eigenvalue
from helirobust.robust.freqresp import default_grid
from helirobust.robust.mu._layout import _Layout, _layout, _pad, _unpad_delta, structured_norm
from helirobust.robust.mu._upper import UpperMethod, _DGProblem
from helirobust.robust.mu.bounds import MuResult, _assemble, _bounds_one, _check_method, _PointResult
from helirobust.robust.mu.crossing import _freqresp11, destabilizing_scale, partitioned
from helirobust.robust.structure import BlockStructure
from helirobust.robust.uncertain import UncertainSystem
from helirobust.robust.w_plane import to_w_plane, unwarp, warp

__all__ = ["mu_analysis"]


def _directions(structure: BlockStructure, lay: _Layout, pts: list[_PointResult], order: np.ndarray,
                n_top: int) -> list[np.ndarray]:
    """Candidate perturbation directions (unit structured norm) for the destabilizing-scale scans: ``+-I`` for
    a single real block, else the lower-bound directions at the ``n_top`` frequencies of largest upper bound
    and their negatives."""
    if len(structure) == 1 and structure.blocks[0].kind == "real":
        k = structure.blocks[0].repeat
        return [np.eye(k), -np.eye(k)]
    dirs = []
    for idx in order[:n_top]:
        p = pts[idx]
        if p.direction is None:
            continue
        d = _project_real(_unpad_delta(p.direction, lay), structure)
        nrm = structured_norm(d, structure)
        if nrm > 0:
            dirs += [d / nrm, -d / nrm]
    return dirs


def _project_real(d: np.ndarray, structure: BlockStructure) -> np.ndarray:
    d = d.copy()
    for b in structure:
        if b.kind == "real":
            rs, cs = structure.offsets()[b.name]
            d[rs, cs] = np.real(d[rs, cs])
    return d


def mu_analysis(M, structure: BlockStructure | None = None, omega=None, *, method: UpperMethod = "auto",
                refine: bool = True, rng: np.random.Generator | None = None, n_random_starts: int = 2,
                n_directions: int = 3) -> MuResult:
    """Mu of ``M11(j omega)`` over frequency, with peak refinement and the worst-case perturbation.

    Parameters
    ----------
    M : UncertainSystem or control.StateSpace
        An :class:`~helirobust.robust.uncertain.UncertainSystem` (its ``M`` and ``structure`` are used), or:
        System in the upper-LFT form ``Fu(M, Delta)``: its first ``structure.rows`` inputs are
        driven by Delta and its first ``structure.cols`` outputs feed Delta; further channels (performance
        inputs and outputs) are ignored. Only ``M11`` enters mu. A discrete ``M`` (sample time ``dt``) is analysed
        on the unit circle, ``M11(exp(j omega dt))``, through its bilinear (w-plane) equivalent
        (:mod:`helirobust.robust.w_plane`): the same bounds at the warped frequencies, reported at ``omega``.
    structure : BlockStructure or None
        None (or the same structure) when ``M`` is an UncertainSystem.
    omega : array_like, optional
        Frequency grid (rad/s, >= 0; ``inf`` evaluates ``M11(j inf) = D11``); default 200 points of
        :func:`~helirobust.robust.freqresp.default_grid` (``n=200``) of M. For a discrete ``M`` below the
        Nyquist frequency ``pi/dt`` (default: the grid of its w-plane equivalent, unwarped).
    method : {"auto", "ab13md", "dg"}
        Upper-bound method, see :func:`mu_bounds`.
    refine : bool
        Refine the peak: maximize the upper bound between the grid neighbours of its peak and, for structures
        with real blocks, add the imaginary-axis crossings found by :func:`destabilizing_scale` along the
        candidate directions (see the module docstring). The added frequencies are flagged in
        ``MuResult.refined``. Needs a stable ``A``; skipped otherwise.
    rng : numpy.random.Generator, optional
        Extra random starts for the lower bound.
    n_random_starts : int
        Random starts per frequency when ``rng`` is given.
    n_directions : int
        Number of grid frequencies (highest upper bound first) whose lower-bound directions are scanned.

    Returns
    -------
    MuResult
    """
    _check_method(method)
    sys = M.M if isinstance(M, UncertainSystem) else M
    dt = getattr(sys, "dt", 0)
    if not isinstance(dt, bool) and isinstance(dt, (int, float)) and dt > 0:
        return _discrete_analysis(M, structure, omega, float(dt), method=method, refine=refine, rng=rng,
                                  n_random_starts=n_random_starts, n_directions=n_directions)
    M, structure, A, _, _, _ = partitioned(M, structure)
    lay = _layout(structure)
    dgp = _DGProblem(lay)
    if omega is None:
        omega = default_grid(M, n=200)
    omega = np.asarray(omega, dtype=float).ravel()
    if omega.size == 0 or np.any(omega < 0) or np.any(np.isnan(omega)):
        raise InputError("omega", "must be a non-empty array of frequencies >= 0 (rad/s; inf evaluates D11)")
    omega = np.unique(omega)
    stable = bool(rightmost_eigenvalue(A)[0] < 0) if A.size else True
    nr = n_random_starts if rng is not None else 0

    Mf = _freqresp11(M, structure, omega)
    Mp = _pad(Mf, lay)
    pts: list[_PointResult] = []
    x_warm, vecs = None, None
    for k in range(len(omega)):
        p = _bounds_one(Mp[k], lay, dgp, method, x_warm, [vecs] if vecs is not None else [], rng, nr)
        x_warm, vecs = p.x, p.vecs
        pts.append(p)
    w_all = list(omega)
    M_all = list(Mf)
    ref = [False] * len(omega)

    def evaluate(w, extra_delta=None):
        Mw = _freqresp11(M, structure, np.array([w]))[0]
        p = _bounds_one(_pad(Mw, lay), lay, dgp, method, None, [], rng, nr)
        if extra_delta is not None:
            res = float(np.linalg.svd(np.eye(structure.cols) - Mw @ extra_delta, compute_uv=False)[-1])
            lb = 1.0 / structured_norm(extra_delta, structure)
            scale = max(1.0, float(np.linalg.norm(Mw, 2)) * structured_norm(extra_delta, structure))
            if res <= 1e-6 * scale and lb > p.lower:
                Dp = np.zeros((lay.n, lay.n), dtype=complex)
                Dp[np.ix_(lay.in_pos, lay.out_pos)] = extra_delta
                p = _PointResult(p.upper, lb, p.D, p.G, Dp, p.vecs, p.x, p.direction)
        w_all.append(w)
        M_all.append(Mw)
        pts.append(p)
        ref.append(True)
        return p

    if refine:
        upper = np.array([p.upper for p in pts])
        iu = int(np.argmax(upper))
        if 0 < iu < len(omega) - 1 and omega[iu - 1] > 0 and np.isfinite(omega[iu + 1]):
            lo, hi = np.log(omega[iu - 1]), np.log(omega[iu + 1])
            cache = {}

            def negup(lw):
                p = evaluate(float(np.exp(lw)))
                cache[lw] = p
                return -p.upper

            scipy.optimize.minimize_scalar(negup, bounds=(lo, hi), method="bounded",
                                           options={"xatol": 1e-4, "maxiter": 20})
        if lay.has_real and stable:
            upper = np.array([p.upper for p in pts])
            order = np.argsort(-upper)
            peak = float(upper.max())
            t_max = 1e3 / peak if peak > 0 else 1e6
            for d0 in _directions(structure, lay, pts, order, n_directions):
                d0 = _project_real(d0, structure)
                if structured_norm(d0, structure) == 0:
                    continue
                ds = destabilizing_scale(M, structure, d0, t_max=t_max, n_grid=300)
                if ds.cause != "imaginary-axis eigenvalue":
                    continue
                w = ds.frequency_rad_s
                dl = ds.delta if w >= 0 else np.conj(ds.delta)
                evaluate(abs(w), dl)

    order = np.argsort(np.array(w_all), kind="stable")
    w_sorted = np.array(w_all)[order]
    pts_sorted = [pts[i] for i in order]
    M_sorted = np.array(M_all)[order]
    ref_sorted = np.array(ref)[order]
    return _assemble(structure, lay, w_sorted, pts_sorted, M_sorted, ref_sorted, method, stable)


def _discrete_analysis(M, structure, omega, dt: float, **kw) -> MuResult:
    """:func:`mu_analysis` of a discrete ``M`` on its w-plane equivalent, frequencies reported unwarped."""
    if isinstance(M, UncertainSystem):
        M = dataclasses.replace(M, M=to_w_plane(M.M))
    else:
        M = to_w_plane(M)
    nu = None if omega is None else warp(np.asarray(omega, dtype=float).ravel(), dt)
    res = mu_analysis(M, structure, nu, **kw)

    def back(w):
        return None if w is None else float(unwarp(w, dt))

    return dataclasses.replace(res, omega=None if res.omega is None else unwarp(res.omega, dt),
                               peak_frequency_rad_s=back(res.peak_frequency_rad_s),
                               worst_frequency_rad_s=back(res.worst_frequency_rad_s))
