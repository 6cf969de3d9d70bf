"""H-infinity synthesis on a badly conditioned plant: the existence test gives no false "feasible".

The plant (tests/data/hinf_dscaled_hover.npz) is the D-scaled generalized plant of the second K-step of the
``hover-musyn`` D-K iteration (the X-Cell hover plant with its servos, D-scales of order up to 4 on the mass,
inertia, hub-stiffness, stabilizer-bar and unmodelled-dynamics blocks): 72 states with poles from -2.7e-3 to
-1e3 rad/s, 18 disturbance and 2 control inputs, 14 errors and 8 measurements, its states balanced as the
K-step passes it. Saved once from ``helirobust design --config hover-musyn``; its Hamiltonians have 1-norms
around 1e6, and the cheap rounding estimate of the X solution reached 0.6 of ``||X||_2``: the PSD test, which
used that estimate as its pass tolerance, accepted X with ``lambda_min`` down to -1.2e3, and the gamma search
reported gamma_opt = 0.7414 where no controller exists below 1.0322 (SLICOT's own test and a controller
verified by AB13DD bracket the optimum in [1.032183, 1.032192]).
"""

from __future__ import annotations

from pathlib import Path

import control
import numpy as np
import pytest
import slycot

import helirobust.robust.hinf as H
from helirobust.robust.hinf import hinfsyn
from helirobust.robust.plant import GeneralizedPlant
from synthesis_reference import closed_loop_norm, reference_gamma

FIXTURE = Path(__file__).resolve().parent / "data" / "hinf_dscaled_hover.npz"

# The optimum of the saved plant from two independent sources, neither using helirobust's search or existence
# test: a controller verified by SLICOT AB13DD at REF_HI (the bisection of tests/synthesis_reference.py from
# [1.0, 1.05] to rtol 1e-6: SB10AD's or the central controller counts only when AB13DD verifies it), which proves
# the optimum is at most REF_HI; and SLICOT SB10AD's own existence test (its Riccati solver SB02RD and scalings)
# refusing every gamma below SB_LO (bisection of its verdict to 1e-7). The slow test below recomputes both.
REF_HI = 1.0321923328
SB_LO = 1.0321835


@pytest.fixture(scope="module")
def dscaled_hover():
    d = np.load(FIXTURE)
    nw, nu, nz, ny = (int(d[k]) for k in ("nw", "nu", "nz", "ny"))
    ins = [f"w{i}" for i in range(nw)] + [f"u{i}" for i in range(nu)]
    outs = [f"z{i}" for i in range(nz)] + [f"e{i}" for i in range(ny)]
    sys = control.ss(d["A"], d["B"], d["C"], d["D"], inputs=ins, outputs=outs, name="dscaled_hover")
    return GeneralizedPlant.from_system(sys, w=ins[:nw], u=ins[nw:], z=outs[:nz], y=outs[nz:])


def _matrices(P):
    return tuple(np.asarray(M, dtype=float) for M in (P.system.A, P.system.B, P.system.C, P.system.D))


def _sb10ad_finds_none(P, gamma) -> bool:
    """SLICOT SB10AD's own existence test (its Riccati solver SB02RD, its own scalings) refuses ``gamma``."""
    A, B, C, D = _matrices(P)
    try:
        slycot.sb10ad(A.shape[0], B.shape[1], C.shape[0], P.ncon, P.nmeas, gamma, A, B, C, D, job=4)
    except Exception:  # SlycotArithmeticError: no admissible controller at gamma
        return True
    return False


@pytest.mark.parametrize("gamma", [0.78, 1.0, 1.02])
def test_indefinite_x_within_a_pessimistic_rounding_estimate_is_not_passed(dscaled_hover, gamma):
    P = dscaled_hover
    A, B, C, D, _ = H._continuous_data(P, True)
    N = H._normalize(A, B, C, D, P.nw, P.ncon, P.nz, P.nmeas)
    R = N.DtD.copy()
    R[:N.m1, :N.m1] -= gamma * gamma * np.eye(N.m1)
    sol = H._care(N.A, N.Bn, N.Qx, R, N.Sx)
    e = np.linalg.eigvalsh(sol.X)
    # X exists (its Hamiltonian has no imaginary-axis eigenvalue) but is indefinite: lambda_min -8.1 at 0.78,
    # -264 at 1.0, -1.2e3 at 1.02 (regression check of the values), while above the optimum (1.0322) the computed
    # X is PSD to 1e-12 of its norm: the negative eigenvalue is no rounding. The cheap estimate covers it all the
    # same, which is why it cannot serve as a pass tolerance.
    assert e[0] < -1.0 and sol.acc > -e[0]
    _, _, why, _ = H._psd_verdict("X", sol)
    assert why is not None and "not positive semidefinite" in why
    with pytest.raises(H._Infeasible) as exc:
        H._riccati_pair(N, gamma)
    if exc.value.contested:  # within the bound: no verified controller settles it as feasible
        assert not H._settle(A, B, C, D, (P.nw, P.ncon, P.nz, P.nmeas), N, gamma, exc.value.ric)
    assert exc.value.signed is not None and exc.value.signed[0] == 0 and exc.value.signed[1] < 0
    assert _sb10ad_finds_none(P, gamma)  # SLICOT's own existence test agrees: infeasible


def test_gamma_search_gives_no_false_feasible(dscaled_hover):
    P = dscaled_hover
    r = hinfsyn(P)
    # gamma_opt between SLICOT's existence boundary and the search's rtol (1e-4) above the proven optimum, and the
    # infeasible end of the bracket not above a verified gamma (the search used to report gamma_opt = 0.7414)
    assert SB_LO * (1 - 1e-6) <= r.gamma_opt <= REF_HI * (1 + 1e-4)
    assert r.gamma_lower <= REF_HI
    A, B, C, D = _matrices(P)
    K = r.controller
    # The design's closed-loop norm by SLICOT AB13DD (independent of helirobust's hinf_norm): at most its gamma,
    # and, as for any stabilizing controller, not below the optimum (so not below gamma_opt within rtol)
    norm = closed_loop_norm(A, B, C, D, P.nmeas, P.ncon, (K.A, K.B, K.C, K.D))
    assert norm == pytest.approx(r.checks.achieved_norm, rel=1e-5)
    assert r.gamma_opt * (1 - 1e-4) <= norm <= r.gamma * (1 + 1e-8)
    # a fixed-gamma design just above gamma_opt exists and is verified independently: gamma_opt is achieved
    g = r.gamma_opt * (1 + 1e-3)
    K1 = hinfsyn(P, gamma=g).controller
    n1 = closed_loop_norm(A, B, C, D, P.nmeas, P.ncon, (K1.A, K1.B, K1.C, K1.D))
    assert SB_LO * (1 - 1e-6) <= n1 <= g * (1 + 1e-8)
    # and SB10AD refuses 0.2 % below the optimum, as at 0.7414, where the old search answered "feasible"
    assert _sb10ad_finds_none(P, SB_LO * 0.998) and _sb10ad_finds_none(P, 0.7414)


@pytest.mark.slow  # the reference bisection: about 20 verified syntheses of a 72-state plant
def test_reference_optimum_and_both_methods(dscaled_hover):
    P = dscaled_hover
    _, hi = reference_gamma(P, lo=1.0, hi=1.05, rtol=1e-6)
    # near the optimum the central controllers are badly conditioned and AB13DD's verdict on them is not
    # monotone in gamma, so the proven end is compared to 1e-5, not to the digits of REF_HI
    assert SB_LO * (1 - 1e-6) <= hi <= REF_HI * (1 + 1e-5)
    assert not _sb10ad_finds_none(P, SB_LO * (1 + 1e-6)) and _sb10ad_finds_none(P, SB_LO * (1 - 1e-6))
    for method in ("slycot", "dgkf"):
        r = hinfsyn(P, method=method)
        assert SB_LO * (1 - 1e-6) <= r.gamma_opt <= hi * (1 + 1e-4)
        assert r.checks.closed_loop_stable and r.checks.norm_within_gamma


@pytest.mark.slow  # about 15 verified syntheses of the 72-state plant
def test_acceptance_check_recovers_from_a_false_feasible(dscaled_hover, monkeypatch):
    """The second line of defence: gamma_opt stands only if a controller near it is verified. With the old PSD
    rule re-created here (a negative eigenvalue within the cheap rounding estimate passed), the existence test
    accepts 0.7414 again; no controller at 1.05 x 0.7414 verifies, so the search resumes above it with every
    feasible verdict proven by a verified controller, and ends within 0.5 % above the proven optimum."""
    old_verdict = H._psd_verdict

    def old_rule(name, sol):
        e = np.linalg.eigvalsh(sol.X)
        n2 = max(1.0, -float(e[0]), float(e[-1]))
        tol = max(1e-9 * n2, min(sol.acc, 0.5 * n2))
        return (e, tol, None, False) if e[0] >= -tol else old_verdict(name, sol)

    monkeypatch.setattr(H, "_psd_verdict", old_rule)
    P = dscaled_hover
    r = hinfsyn(P)
    assert any(g < 0.75 and ok for g, ok in r.history)  # the faulty test did pass a gamma far below the optimum
    assert SB_LO * (1 - 1e-6) <= r.gamma_opt <= REF_HI * 1.005
    A, B, C, D = _matrices(P)
    K = r.controller
    norm = closed_loop_norm(A, B, C, D, P.nmeas, P.ncon, (K.A, K.B, K.C, K.D))
    assert SB_LO * (1 - 1e-6) <= norm <= r.gamma * (1 + 1e-8)
