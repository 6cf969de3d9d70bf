"""An independent reference for gamma_opt (imported as a plain module: tests/ is on sys.path).

Plain geometric bisection in which a gamma counts as achievable only when a controller for it is verified
independently: the closed loop (its matrices assembled here) has all poles in the open left half-plane and
SLICOT ``AB13DD``'s H-infinity norm is below gamma. The controllers tried are SLICOT ``SB10AD``'s (``job = 4``:
Glover & Doyle's formulas with SLICOT's own Riccati solver) and, where SB10AD's own tests refuse a gamma that is
achievable (its PSD test misfires on the same near-defective weight poles), helirobust's ``hinf_suboptimal``.
A verified controller proves that its gamma is achievable whoever built it, so every feasible gamma of the
bisection is a proven upper bound on the optimum; helirobust's gamma search and existence test are not used.
"""

from __future__ import annotations

import numpy as np
import slycot


def _closed_loop(A, B, C, D, nmeas, ncon, K):
    Ak, Bk, Ck, Dk = K
    nw, nz = B.shape[1] - ncon, C.shape[0] - nmeas
    B1, B2, C1, C2 = B[:, :nw], B[:, nw:], C[:nz], C[nz:]
    D11, D12, D21, D22 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:]
    Z = np.linalg.inv(np.eye(ncon) - Dk @ D22)
    Acl = np.block([[A + B2 @ Z @ Dk @ C2, B2 @ Z @ Ck],
                    [Bk @ (C2 + D22 @ Z @ Dk @ C2), Ak + Bk @ D22 @ Z @ Ck]])
    Bcl = np.vstack([B1 + B2 @ Z @ Dk @ D21, Bk @ (D21 + D22 @ Z @ Dk @ D21)])
    Ccl = np.hstack([C1 + D12 @ Z @ Dk @ C2, D12 @ Z @ Ck])
    return Acl, Bcl, Ccl, D11 + D12 @ Z @ Dk @ D21


def closed_loop_norm(A, B, C, D, nmeas, ncon, K) -> float:
    """SLICOT ``AB13DD``'s H-infinity norm of ``Fl(P, K)`` (closed loop assembled here), ``inf`` when the
    controller ``K = (Ak, Bk, Ck, Dk)`` does not stabilize."""
    Acl, Bcl, Ccl, Dcl = _closed_loop(A, B, C, D, nmeas, ncon, K)
    if not np.all(np.isfinite(Acl)) or np.max(np.linalg.eigvals(Acl).real) >= 0:
        return float("inf")
    nc = Acl.shape[0]
    return float(slycot.ab13dd("C", "I", "N", "D", nc, Bcl.shape[1], Ccl.shape[0], Acl, np.eye(nc), Bcl, Ccl,
                               Dcl)[0])


def verified(A, B, C, D, nmeas, ncon, K, gamma) -> bool:
    """Whether the controller ``K = (Ak, Bk, Ck, Dk)`` stabilizes and achieves an AB13DD norm below ``gamma``
    (to 1e-8 relative)."""
    # The central controller at gamma achieves a norm just below gamma (all-pass-like near the optimum); 1e-8 of
    # slack for the rounding of AB13DD keeps every bracket end within 1e-8 of a proven bound.
    return bool(closed_loop_norm(A, B, C, D, nmeas, ncon, K) < gamma * (1.0 + 1e-8))


def achievable(P, gamma) -> bool:
    """Whether SB10AD's or helirobust's suboptimal controller at ``gamma`` is verified on ``P``."""
    from helirobust.robust.hinf import hinf_suboptimal

    A, B, C, D = (np.asarray(M, dtype=float) for M in (P.system.A, P.system.B, P.system.C, P.system.D))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    try:
        out = slycot.sb10ad(n, m, p, P.ncon, P.nmeas, gamma, A, B, C, D, job=4)
        if verified(A, B, C, D, P.nmeas, P.ncon, out[1:5], gamma):
            return True
    except Exception:  # SlycotArithmeticError and friends: SB10AD found no controller at this gamma
        pass
    try:
        K = hinf_suboptimal(P, gamma, method="dgkf")
    except Exception:  # SynthesisError: no controller from the existence test's Riccati solutions either
        return False
    return verified(A, B, C, D, P.nmeas, P.ncon, (K.A, K.B, K.C, K.D), gamma)


def reference_gamma(P, *, lo: float, hi: float, rtol: float = 1e-6) -> tuple[float, float]:
    """Bisection of ``[lo, hi]`` to ``hi/lo - 1 <= rtol`` on :func:`verified_sb10ad`; returns ``(lo, hi)``.

    ``P`` is a GeneralizedPlant (its continuous matrices are used as they are); ``hi`` must be verified.
    """
    assert achievable(P, hi), "the upper end of the reference bracket must verify"
    while hi / lo - 1.0 > rtol:
        g = float(np.sqrt(lo * hi))
        if achievable(P, g):
            hi = g
        else:
            lo = g
    return lo, hi
