"""Loop-shaping (Glover-McFarlane) as a generalized plant at the plant's own signals, and the verified design.

:func:`helirobust.robust.loopshaping.loopshaping_synthesis` works on the shaped plant ``Gs = W2 G W1``. A design
that the rest of the package handles like a mixed-sensitivity one (conditions, closed loop, design folder) needs
the same problem as a generalized plant ``P`` whose control is the plant input ``u`` and whose measurements are
the plant's signals, so that ``Fl(P, K)`` for the plant controller ``K = W1 Ks W2`` is the normalized coprime
factor "gang" of the shaped loop (Skogestad & Postlethwaite, Multivariable Feedback Control, 2nd ed., 2005,
Eq. 9.65, positive feedback ``u_s = Ks y_s``)::

    [y_s; u_s] = [I; Ks] (I - Gs Ks)^-1 [I, Gs] [v; d]

With ``u = W1 u_s`` and ``y_s = W2 y + v`` at the plant's signals:

    z1 = y_s = W2 G (u + W1 d) + v,    z2 = u_s = W1^-1 u,    y = G (u + W1 d) + W2^-1 v

(``y`` is what the plant's sensors give; ``W2^-1 v`` is the shaped output disturbance seen there). So
``||Fl(P, K)||_inf = 1 / b(Gs, Ks)`` for every ``K = W1 Ks W2``, which needs invertible shaping weights:
biproper (nonzero high-frequency gain) and minimum phase (stable inverse), as every design weight is.

The tracked outputs enter the controller as errors ``e = r - y_t`` (the convention of
:func:`helirobust.robust.mixsyn.mixsyn_plant`), the further measurements as they are: the columns of ``K`` on the
tracked outputs change sign (``u = K_t y_t = -K_t e`` with the reference at zero).

:func:`loopshaping_design` returns a :class:`~helirobust.robust.hinf.HinfResult` whose controller is the central
Glover-McFarlane controller and whose ``gamma_opt`` is the closed form ``sqrt(1 + rho(X Z))``, verified on
``Fl(P, K)`` by :func:`helirobust.robust.norms.hinf_norm` like :func:`helirobust.robust.hinf.hinfsyn`'s designs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import control
import numpy as np

from helirobust.errors import SynthesisError, WeightError
from helirobust.robust.freqresp import ss_data
from helirobust.robust.hinf import HinfChecks, HinfResult, HinfTiming, check_assumptions
from helirobust.robust.loopshaping import LoopShapingResult, loopshaping_synthesis
from helirobust.robust.norms import hinf_norm
from helirobust.robust.plant import GeneralizedPlant, named_ss, reorder

__all__ = ["LoopShapingSpec", "ncf_generalized_plant", "loopshaping_design"]


@dataclass(frozen=True)
class LoopShapingSpec:
    """What :func:`ncf_generalized_plant` was built from (``GeneralizedPlant.spec``).

    Attributes
    ----------
    G : control.StateSpace
        The plant (all inputs are controls).
    tracked, measurements : tuple of str
        Outputs of ``G`` the controller sees, the tracked ones as errors ``e_<t>``.
    W1, W2 : control.StateSpace
        Pre- (on the controls) and postcompensator (on ``tracked + measurements``), square and diagonal.
    shaping : LoopShapingResult or None
        The Glover-McFarlane synthesis (set by :func:`loopshaping_design`): ``epsilon_max``, ``epsilon``.
    """

    G: control.StateSpace
    tracked: tuple[str, ...]
    measurements: tuple[str, ...]
    W1: control.StateSpace
    W2: control.StateSpace
    shaping: LoopShapingResult | None = None


def _inverse(W: control.StateSpace, field: str) -> tuple[np.ndarray, ...]:
    A, B, C, D, _ = ss_data(W)
    if np.linalg.cond(D) > 1e12:
        raise WeightError(field, "a shaping weight must be biproper (nonzero gain at high frequency on every "
                                 "channel): the loop-shaping plant needs its inverse")
    Di = np.linalg.inv(D)
    return A - B @ Di @ C, B @ Di, -Di @ C, Di


def _blkdiag(*mats):
    rows = sum(m.shape[0] for m in mats)
    cols = sum(m.shape[1] for m in mats)
    out = np.zeros((rows, cols))
    r = c = 0
    for m in mats:
        out[r:r + m.shape[0], c:c + m.shape[1]] = m
        r, c = r + m.shape[0], c + m.shape[1]
    return out


def ncf_generalized_plant(G: control.StateSpace, tracked: Sequence[str], measurements: Sequence[str],
                      W1: control.StateSpace, W2: control.StateSpace, *, name: str = "P") -> GeneralizedPlant:
    """The loop-shaping problem at the plant's signals (see the module docstring).

    Signals: ``w = [v_<s>..., d_<c>...]`` (shaped output and input disturbances), ``u`` = the plant's inputs,
    ``z = [ys_<s>..., us_<c>...]``, ``y = [e_<t>..., <measurement>...]``, with ``s`` over ``tracked +
    measurements`` and ``c`` over the controls.
    """
    tracked, measurements = tuple(tracked), tuple(measurements)
    sensed = list(tracked) + list(measurements)
    controls = list(G.input_labels)
    Gy = reorder(G, controls, sensed, field_name="plant")
    Ag, Bg, Cg, Dg, _ = ss_data(Gy)
    A1, B1, C1, D1, _ = ss_data(W1)
    A2, B2, C2, D2, _ = ss_data(W2)
    A1i, B1i, C1i, D1i = _inverse(W1, "weights.pre")
    A2i, B2i, C2i, D2i = _inverse(W2, "weights.post")
    m, p = len(controls), len(sensed)
    if D1.shape != (m, m) or D2.shape != (p, p):
        raise WeightError("weights", f"the shaping weights must be {m}x{m} (controls) and {p}x{p} (sensed "
                                     f"signals), got {D1.shape} and {D2.shape}")
    ng, n1, n2, n1i, n2i = (M.shape[0] for M in (Ag, A1, A2, A1i, A2i))
    # states [x_G, x_W1 (filters d), x_W2 (filters y_G), x_W1^-1 (filters u), x_W2^-1 (filters v)]
    # G's input: u + W1 d = u + C1 x1 + D1 d;  y_G = Cg xg + Dg (u + C1 x1 + D1 d)
    A = _blkdiag(Ag, A1, A2, A1i, A2i)
    A[:ng, ng:ng + n1] = Bg @ C1
    A[ng + n1:ng + n1 + n2, :ng] = B2 @ Cg
    A[ng + n1:ng + n1 + n2, ng:ng + n1] = B2 @ Dg @ C1
    Bv = np.zeros((A.shape[0], p))
    Bv[ng + n1 + n2 + n1i:, :] = B2i
    Bd = np.vstack([Bg @ D1, B1, B2 @ Dg @ D1, np.zeros((n1i, m)), np.zeros((n2i, m))])
    Bu = np.vstack([Bg, np.zeros((n1, m)), B2 @ Dg, B1i, np.zeros((n2i, m))])
    CyG = np.hstack([Cg, Dg @ C1, np.zeros((p, n2 + n1i + n2i))])  # y_G without the feedthrough of d, u
    Cz1 = D2 @ CyG
    Cz1[:, ng + n1:ng + n1 + n2] += C2
    Cz2 = np.zeros((m, A.shape[0]))
    Cz2[:, ng + n1 + n2:ng + n1 + n2 + n1i] = C1i
    Cy = CyG.copy()
    Cy[:, ng + n1 + n2 + n1i:] += C2i
    C = np.vstack([Cz1, Cz2, Cy])
    D = np.block([[np.eye(p), D2 @ Dg @ D1, D2 @ Dg],
                  [np.zeros((m, p)), np.zeros((m, m)), D1i],
                  [D2i, Dg @ D1, Dg]])
    sign = np.ones(p)
    sign[:len(tracked)] = -1.0  # e = r - y_t
    C[-p:] *= sign[:, None]
    D[-p:] *= sign[:, None]
    w = [f"v_{s}" for s in sensed] + [f"d_{c}" for c in controls]
    z = [f"ys_{s}" for s in sensed] + [f"us_{c}" for c in controls]
    y = [f"e_{t}" for t in tracked] + list(measurements)
    B = np.hstack([Bv, Bd, Bu])
    sys = named_ss(A, B, C, D, 0.0, inputs=w + controls, outputs=z + y, name=name)
    return GeneralizedPlant(sys, w, controls, z, y, spec=LoopShapingSpec(G, tracked, measurements, W1, W2))


def loopshaping_design(G: control.StateSpace, tracked: Sequence[str], measurements: Sequence[str],
                       W1: control.StateSpace, W2: control.StateSpace, *, gamma_rel: float = 1.1,
                       norm_tol: float = 1e-6, name: str = "P") -> HinfResult:
    """The Glover-McFarlane design of ``G`` with shaping weights ``W1``, ``W2``, verified on its generalized plant.

    Returns
    -------
    HinfResult
        ``controller``: ``K = W1 Ks W2`` with the tracked columns as errors (inputs ``P.y``, outputs the
        controls); ``gamma_opt = gamma_lower``: the closed form ``gamma_min = 1/epsilon_max``; ``gamma =
        gamma_rel * gamma_min``; ``checks.achieved_norm``: ``||Fl(P, K)||_inf = 1/b(Gs, Ks)``; ``method``
        ``"loop-shaping"``; ``plant.spec``: a :class:`LoopShapingSpec` with the synthesis.

    Raises
    ------
    WeightError
        Shaping weights that are not biproper or not of the plant's size.
    SynthesisError
        No stabilizing Riccati solution, or the verification fails.
    """
    t0 = time.perf_counter()
    P = ncf_generalized_plant(G, tracked, measurements, W1, W2, name=name)
    t1 = time.perf_counter()
    assumptions = check_assumptions(P, raise_on_failure=False)
    sensed = list(tracked) + list(measurements)
    Gy = reorder(G, list(G.input_labels), sensed, field_name="plant")
    t2 = time.perf_counter()
    ls = loopshaping_synthesis(Gy, W1=W1, W2=W2, gamma_rel=gamma_rel)
    Ak, Bk, Ck, Dk, _ = ss_data(ls.controller)
    sign = np.ones(len(sensed))
    sign[:len(tracked)] = -1.0
    K = named_ss(Ak, Bk * sign[None, :], Ck, Dk * sign[None, :], 0.0, inputs=list(P.y), outputs=list(P.u),
                 states=[f"xK{i}" for i in range(Ak.shape[0])] if Ak.size else None, name="K")
    t3 = time.perf_counter()
    CL = P.close(K)
    eig = np.linalg.eigvals(np.asarray(CL.A)) if CL.nstates else np.zeros(0)
    sa = float(np.max(eig.real)) if eig.size else float("-inf")
    if not sa < -1e-12:
        raise SynthesisError(f"loop-shaping: the closed loop Fl(P, K) is not stable (max Re(pole) = {sa:.3g})")
    nr = hinf_norm(CL, tol=norm_tol)
    if not nr.value <= ls.gamma * (1.0 + 10 * norm_tol):
        raise SynthesisError(f"loop-shaping: ||Fl(P, K)||_inf = {nr.value:.6g} exceeds gamma = {ls.gamma:.6g}; "
                             "the verification failed")
    kpoles = np.linalg.eigvals(Ak) if Ak.size else np.zeros(0)
    t4 = time.perf_counter()
    checks = HinfChecks(assumptions=assumptions, closed_loop_stable=True, closed_loop_spectral_abscissa=sa,
                        achieved_norm=float(nr.value), achieved_norm_peak_rad_s=float(nr.peak_frequency_rad_s),
                        norm_within_gamma=True, controller_stable=bool(np.all(kpoles.real < 0)),
                        controller_order=int(Ak.shape[0]), time_domain="continuous")
    timing = HinfTiming(total_s=t4 - t0, assumptions_s=t2 - t1, bisection_s=0.0, final_s=t3 - t2,
                        verification_s=t4 - t3, solves=1)
    spec = LoopShapingSpec(G, tuple(tracked), tuple(measurements), W1, W2, ls)
    P = GeneralizedPlant(P.system, P.w, P.u, P.z, P.y, spec=spec)
    return HinfResult(controller=K, closed_loop=CL, gamma_opt=ls.gamma_min, gamma_lower=ls.gamma_min,
                      gamma=ls.gamma, checks=checks, timing=timing, method="loop-shaping", dt=0.0, iterations=1,
                      history=((ls.gamma, True),), plant=P)
