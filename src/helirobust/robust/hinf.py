"""H-infinity synthesis: gamma search on the Riccati existence test, one controller solve, assumption checks
and verification.

Given a :class:`~helirobust.robust.plant.GeneralizedPlant` ``P``, :func:`hinfsyn` finds a controller
``u = K y`` that stabilizes ``P`` and makes ``||Fl(P, K)||_inf < gamma``:

1. **Assumptions, before any solve** (:func:`check_assumptions`; Zhou, Doyle & Glover, Robust and Optimal
   Control, 1996, Sec. 14.1 and 17.1): A2 ``D12`` full column rank and ``D21`` full row rank; A3/A4 the pencils
   ``[A - jwI, B2; C1, D12]`` and ``[A - jwI, B1; C2, D21]`` have no zeros on the imaginary axis; A1
   ``(A, B2)`` stabilizable and ``(C2, A)`` detectable. Each failure raises
   :class:`~helirobust.errors.AssumptionError` naming the assumption, where it fails and what to change.
2. **gamma search on the existence test**: every gamma is judged by the conditions of Zhou, Doyle & Glover
   1996, Theorem 17.1 (general ``D11``) alone: gamma above the feedthrough bound, both Hamiltonians in
   dom(Ric) with ``X >= 0``, ``Y >= 0``, and ``rho(X Y) < gamma^2``. No controller is built during the search
   (building one costs as much again), and the plant is normalized once (``D12 -> [0; I]``,
   ``D21 -> [0, I]`` by SVD, Safonov, Limebeer & Chiang, Int. J. Control 50, 1989). A bracket is found from
   the feedthrough lower bound ``max(sigma_max(D12perp^T D11), sigma_max(D11 D21perp^T))`` by factors of 4
   and closed to ``hi/lo - 1 <= rtol``. Each feasible test also returns how far each condition is from failing
   (``1/lambda_max`` of ``X`` and ``Y``, which blow up like ``c/(gamma - gamma_k)``; the coupling margin
   ``1 - sqrt(rho)/gamma``; the squared distance of each Hamiltonian's spectrum from the imaginary axis); the
   search extrapolates each to its zero from the smallest feasible gammas (a pole-plus-constant fit for the
   first two, inverse quadratic interpolation for the others, as in Brent's method), proposes the largest
   zero nudged to the feasible side, and closes the bracket with one test just below; any estimate outside the
   bracket falls back to geometric bisection (never SLICOT's gamma = 1e100 scan mode; docs/performance.md has
   the counts). A test that fails for certain returns the same indicator signed (negative) where it has one
   (``1/lambda_min`` past a blow-up, the coupling margin, ``-(d/2)^2`` for eigenvalues split along the axis),
   and the search then also takes the regula falsi (Illinois) zero of that indicator between the two ends of the
   bracket; the larger of the two estimates is used (the first condition to fail sets gamma_opt).

   **Decisions in finite precision.** A PSD or coupling decision within the rounding bound of its quantity
   (from the separation of the Hamiltonian's stable and anti-stable parts, LAPACK ``dtrsen``) is contested,
   not infeasible, and a bound is never a pass tolerance (on a badly conditioned plant it exceeds the true
   rounding by orders of magnitude, and passing within it accepted indefinite solutions far below the
   optimum): the search then builds a controller at that gamma and counts it feasible if the controller is
   verified (stable closed loop, certified norm below gamma). A verified controller proves feasibility, so
   the search never reports a gamma_opt above a gamma where one exists. A gamma_opt of zero (a perfect
   controller) is detected by one test at an absolute floor, ``_GAMMA_ATOL`` times the first feasible gamma.
3. **Controller** at the final gamma, by either

   * ``method="slycot"``: SLICOT ``SB10AD`` with ``job=4`` (suboptimal controller only; the formulas of
     Glover & Doyle, Systems & Control Letters 11, 1988, as modified in SLICOT) through slycot, or
   * ``method="dgkf"``: our implementation of the general Glover-Doyle formulas (Zhou, Doyle & Glover 1996,
     Theorem 17.1 and the central controller of Sec. 17.1, for ``D11 != 0``), after the normalizations
     ``D12 -> [0; I]``, ``D21 -> [0, I]`` by SVD and the loop shift that removes ``D22`` (Safonov,
     Limebeer & Chiang, Int. J. Control 50, 1989), with ``X`` and ``Y`` from Laub's Schur method on the
     Hamiltonian (LAPACK ``dgees`` with ordering), the same existence test as the search.

   The controller is accepted only if it stabilizes ``P``.

4. **Final design at ``gamma_rel * gamma_opt``** (default 1.05): the optimal central controller has poles
   running off to infinity; a slightly suboptimal one is well conditioned.
5. **Independent verification**: the closed loop ``Fl(P, K)`` is rebuilt from ``P`` and ``K``
   (:meth:`GeneralizedPlant.close`), its stability checked from its eigenvalues and its H-infinity norm
   computed with :func:`helirobust.robust.norms.hinf_norm`. **Acceptance**: gamma_opt stands only if a
   controller near it is verified; if none is, the existence test passed a gamma no closed loop achieves, and
   the search resumes above it with every feasible verdict proven by a verified controller. A violation that
   remains raises :class:`~helirobust.errors.SynthesisError`.

**Discrete time.** A discrete plant is mapped to continuous time by the bilinear (Tustin) map
``z = (1 + s dt/2)/(1 - s dt/2)``, which preserves stability and every H-infinity norm of a linear-fractional
interconnection exactly; the continuous controller is mapped back by the same transform, and the result is
verified in discrete time (eigenvalues inside the unit circle, discrete H-infinity norm).

**Conditioning.** The states of ``P`` are balanced (:func:`helirobust.robust.freqresp.ss_balance`) before
solving; the controller realization is then in the balanced coordinates, which leaves it the same
input-output map. **Time limit.** Every solve is a bounded dense-matrix computation (O(n^3)); the elapsed
time is checked after each one and :class:`~helirobust.errors.TimeLimitError` raised past ``time_limit_s``.

The module holds one idea, the synthesis of one controller, in the order of its steps: results, assumption
checks, the existence test and suboptimal solvers, and the driver that runs the search and verifies.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal

import control
import numpy as np
import scipy.linalg

from helirobust.errors import AssumptionError, InputError, NumericalError, SynthesisError, TimeLimitError
from helirobust.robust._ss import abcd
from helirobust.robust._ss import spectral_abscissa as _abscissa
from helirobust.robust.freqresp import ss_balance
from helirobust.robust.norms import (
    bilinear_to_continuous,
    bilinear_to_discrete,
    hinf_norm,
    spectral_abscissa,
)
from helirobust.robust.lft import lft_lower_data
from helirobust.robust.plant import GeneralizedPlant, named_ss

__all__ = [
    "AssumptionCheck",
    "HinfChecks",
    "HinfTiming",
    "HinfResult",
    "check_assumptions",
    "feedthrough_gamma_bound",
    "hinf_suboptimal",
    "hinfsyn",
    "slicot_rcond",
]

Method = Literal["slycot", "dgkf"]

#: Absolute resolution of the gamma search, relative to its first feasible gamma: a problem whose gamma_opt is
#: below ``_GAMMA_ATOL`` times that gamma (a perfect controller exists) is designed at that floor.
_GAMMA_ATOL = 1e-8


# ---------------------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AssumptionCheck:
    """Outcome of one standard assumption.

    Attributes
    ----------
    assumption : str
        E.g. ``"A2: D12 full column rank"``.
    passed : bool
    detail : str
        What was checked and the margin (smallest singular value, distance of modes from the boundary).
    """

    assumption: str
    passed: bool
    detail: str


@dataclass(frozen=True)
class HinfChecks:
    """Independent checks of a synthesized controller.

    Attributes
    ----------
    assumptions : tuple of AssumptionCheck
        A1-A4 as checked before solving.
    closed_loop_stable : bool
        All eigenvalues of ``Fl(P, K)`` strictly inside the stability region.
    closed_loop_spectral_abscissa : float
        ``max Re(lambda)`` (continuous) or ``max |lambda| - 1`` (discrete) of the closed loop.
    achieved_norm : float
        ``||Fl(P, K)||_inf`` from :func:`helirobust.robust.norms.hinf_norm` (in the plant's own time domain).
    achieved_norm_peak_rad_s : float
        Frequency of that peak (rad/s).
    norm_within_gamma : bool
        ``achieved_norm <= gamma`` (to the norm's relative tolerance).
    controller_stable : bool
        Whether the controller itself is stable (not required, reported).
    controller_order : int
        Number of controller states.
    time_domain : {"continuous", "discrete"}
        Where the checks were made.
    """

    assumptions: tuple[AssumptionCheck, ...]
    closed_loop_stable: bool
    closed_loop_spectral_abscissa: float
    achieved_norm: float
    achieved_norm_peak_rad_s: float
    norm_within_gamma: bool
    controller_stable: bool
    controller_order: int
    time_domain: Literal["continuous", "discrete"]


@dataclass(frozen=True)
class HinfTiming:
    """Wall-clock time (s) of each phase of :func:`hinfsyn`."""

    total_s: float
    assumptions_s: float
    bisection_s: float
    final_s: float
    verification_s: float
    solves: int


@dataclass(frozen=True)
class HinfResult:
    """Result of :func:`hinfsyn`.

    Attributes
    ----------
    controller : control.StateSpace
        ``K: y -> u`` with inputs named as ``P.y`` and outputs as ``P.u``, at the plant's sample time.
    closed_loop : control.StateSpace
        ``Fl(P, K): w -> z`` with ``P``'s signal names.
    gamma_opt : float
        Smallest gamma found feasible by the existence test (within ``rtol`` of the infimum, from above).
    gamma_lower : float
        Largest gamma found infeasible (or the feedthrough lower bound); ``gamma_lower <= gamma_inf <= gamma_opt``.
        After a failed acceptance check (module docstring, step 5) the largest gamma at which no controller was
        verified, which is not a proof that none exists there.
    gamma : float
        Gamma of the returned design (``gamma_rel * gamma_opt``, or the requested fixed gamma).
    checks : HinfChecks
    timing : HinfTiming
    method : {"slycot", "dgkf"}
    dt : float
        0 (continuous) or the sample time (s).
    iterations : int
        Existence tests of the search plus the final controller solve.
    history : tuple of (float, bool)
        Every gamma tried and whether it was feasible, in order, the final controller solve last.
    plant : GeneralizedPlant
        The plant the controller was designed for.
    """

    controller: control.StateSpace
    closed_loop: control.StateSpace
    gamma_opt: float
    gamma_lower: float
    gamma: float
    checks: HinfChecks
    timing: HinfTiming
    method: str
    dt: float
    iterations: int
    history: tuple[tuple[float, bool], ...]
    plant: GeneralizedPlant

    def summary(self) -> dict:
        """JSON-ready summary (gammas, checks, controller order and poles, timing), without the matrices."""
        K = self.controller
        poles = K.poles() if K.nstates else np.zeros(0, dtype=complex)
        c = self.checks
        return {
            "gamma_opt": self.gamma_opt, "gamma_lower": self.gamma_lower, "gamma": self.gamma,
            "method": self.method, "dt": self.dt, "iterations": self.iterations,
            "closed_loop_stable": c.closed_loop_stable,
            "closed_loop_spectral_abscissa": c.closed_loop_spectral_abscissa,
            "achieved_norm": c.achieved_norm, "achieved_norm_peak_rad_s": c.achieved_norm_peak_rad_s,
            "norm_within_gamma": c.norm_within_gamma, "controller_stable": c.controller_stable,
            "controller_order": c.controller_order, "controller_poles": [complex(p) for p in poles],
            "assumptions": [{"assumption": a.assumption, "passed": a.passed, "detail": a.detail}
                            for a in c.assumptions],
            "synthesis_time_s": self.timing.total_s,
            "timing": {"total_s": self.timing.total_s, "assumptions_s": self.timing.assumptions_s,
                       "bisection_s": self.timing.bisection_s, "final_s": self.timing.final_s,
                       "verification_s": self.timing.verification_s, "solves": self.timing.solves},
            "measurements": list(self.plant.y), "controls": list(self.plant.u),
        }


# ---------------------------------------------------------------------------------------------------------
# Assumption checks
# ---------------------------------------------------------------------------------------------------------
def _smax(M: np.ndarray) -> float:
    return float(np.linalg.svd(M, compute_uv=False)[0]) if M.size else 0.0


def _boundary(lam: np.ndarray, dt: float, tol: float) -> np.ndarray:
    """Mask of eigenvalues on the stability boundary (imaginary axis / unit circle)."""
    if dt > 0:
        return np.abs(np.abs(lam) - 1.0) <= tol
    return np.abs(lam.real) <= tol * np.maximum(1.0, np.abs(lam))


def _unstable_or_boundary(lam: np.ndarray, dt: float, tol: float) -> np.ndarray:
    if dt > 0:
        return np.abs(lam) >= 1.0 - tol
    return lam.real >= -tol * np.maximum(1.0, np.abs(lam))


def _where(lam: complex, dt: float) -> str:
    if dt > 0:
        w = abs(np.angle(lam)) / dt
        return f"z = {lam.real:.4g}{lam.imag:+.4g}j (|z| = {abs(lam):.6g}, {w:.4g} rad/s)"
    if abs(lam.imag) <= 1e-12 * max(1.0, abs(lam)):
        return f"s = {lam.real + 0.0:.6g}"
    return f"s = {lam.real + 0.0:.4g}{lam.imag:+.4g}j ({abs(lam.imag):.4g} rad/s)"


def _states_of(vec: np.ndarray, names: tuple[str, ...], k: int = 3) -> str:
    mag = np.abs(vec)
    if not mag.size or mag.max() == 0:
        return ""
    order = np.argsort(-mag)
    keep = [names[i] for i in order[:k] if mag[i] >= 0.1 * mag.max()]
    return ", ".join(keep)


def _state_groups(P: GeneralizedPlant) -> dict[str, list[int]]:
    """The plant's states grouped by the subsystem they come from.

    ``interconnect`` names each state ``<subsystem>_<state>``; a mixed-sensitivity plant's spec (any object with
    the attributes ``G``, ``W1``, ``W2``, ``W3``, ``Wn``, as :class:`helirobust.robust.mixsyn.MixsynSpec`) gives
    the subsystem names exactly, otherwise the text before the first ``_`` is taken. States without a prefix
    form the group ``""``.
    """
    known = []
    spec = P.spec
    for attr in ("G", "W1", "W2", "W3", "Wn"):
        sys = getattr(spec, attr, None)
        if sys is not None and getattr(sys, "name", None):
            known.append(str(sys.name))
    groups: dict[str, list[int]] = {}
    for i, s in enumerate(P.states):
        g = next((k for k in known if s.startswith(k + "_")), s.split("_", 1)[0] if "_" in s else "")
        groups.setdefault(g, []).append(i)
    return groups


def _role(P: GeneralizedPlant, group: str) -> str:
    """``"plant"``, ``"weight"`` (from a mixed-sensitivity spec) or ``"subsystem"`` for a group of states."""
    spec = P.spec
    G = getattr(spec, "G", None)
    if G is not None and group == getattr(G, "name", None):
        return "plant"
    for attr in ("W1", "W2", "W3", "Wn"):
        W = getattr(spec, attr, None)
        if W is not None and group == getattr(W, "name", None):
            return "weight"
    return "subsystem"


@dataclass(frozen=True)
class _Culprit:
    """Who owns a boundary mode or zero: ``kind`` is ``"plant"``, ``"weight"``, ``"subsystem"`` (a named
    subsystem, role unknown), ``"interconnection"`` (several subsystems together) or ``"states"`` (no names)."""

    kind: str
    groups: tuple[str, ...]
    states: str


def _reaching(A: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Mask of the states that reach the outputs of ``C`` structurally (through nonzero entries of ``A`` and ``C``)."""
    n = A.shape[0]
    reach = np.any(C != 0, axis=0) if C.size else np.zeros(n, dtype=bool)
    adj = A != 0  # adj[j, i]: state i drives state j
    while True:
        new = reach | np.any(adj[reach], axis=0)
        if np.array_equal(new, reach):
            return reach
        reach = new


def _culprit(P: GeneralizedPlant, A: np.ndarray, vec: np.ndarray, lam: complex, dt: float, mode: bool,
             relevant: np.ndarray | None = None) -> _Culprit:
    """Attribute the boundary mode (``mode=True``) or zero at ``lam`` with state direction ``vec`` to a subsystem.

    The states carrying at least a tenth of the direction's largest entry decide: all in one subsystem, and (for
    a mode) ``lam`` an eigenvalue of that subsystem's own block of ``A``, it is that subsystem's (the plant's or a
    weight's for a mixed-sensitivity plant); spread over several, or a mode that no subsystem's block has, it
    is created by the interconnection. ``relevant`` masks the states that can own it (for a zero from u to z,
    those that reach z: a block that only feeds y moves along with the zero direction but cannot block u).
    """
    mag = np.abs(vec) * (1.0 if relevant is None else relevant)
    who = _states_of(mag, P.states)
    if not mag.size or mag.max() == 0:
        return _Culprit("states", (), who)
    groups = _state_groups(P)
    owner = {i: g for g, idx in groups.items() for i in idx}
    hit = sorted({owner[i] for i in np.flatnonzero(mag >= 0.1 * mag.max())})
    if hit == [""]:
        return _Culprit("states", (), who)
    if len(hit) == 1:
        idx = groups[hit[0]]
        if mode:
            ev = np.linalg.eigvals(A[np.ix_(idx, idx)])
            if not np.any(np.abs(ev - lam) <= 1e-6 * max(1.0, abs(lam))):
                return _Culprit("interconnection", tuple(hit), who)
        return _Culprit(_role(P, hit[0]), tuple(hit), who)
    return _Culprit("interconnection", tuple(g for g in hit if g), who)


def _a3_message(c: _Culprit, where: str, axis: str) -> tuple[str, str]:
    """(what, remedy) of an A3 failure: a zero from u to z on the boundary."""
    g = c.groups[0] if c.groups else ""
    if c.kind == "plant":
        return (f"a zero of the plant '{g}'",
                f"The plant has a zero at {where}: u cannot act on z there. Weight u directly at that frequency "
                "(W2 on KS with a nonzero gain there, an S/KS design), or shift the plant's zero slightly into "
                "the left half-plane (e.g. s + 1e-4 instead of s)")
    if c.kind in ("weight", "subsystem"):
        return (f"a zero of the {'weight' if c.kind == 'weight' else 'subsystem'} '{g}'",
                f"Move the zero of '{g}' at {where} into the stable region (e.g. s + 1e-4 instead of s for a "
                "differentiating KS/T weight)")
    if c.kind == "interconnection":
        return (f"a zero created by the interconnection of {', '.join(repr(x) for x in c.groups)}",
                f"The paths from u to z cancel at {where} (parallel paths that subtract, a pole of one block on a "
                "zero of another): change the interconnection or the weights so that u reaches z there")
    return ("a zero from u to z",
            f"A weight or the plant has a zero on the {axis} between u and z, e.g. a KS/T weight with a zero at "
            "s = 0 or a differentiating plant: move that zero into the stable region (e.g. s + 1e-4 instead of s)")


def _a4_message(c: _Culprit, lam: complex, where: str, axis: str) -> tuple[str, str]:
    """(what, remedy) of an A4 failure: a boundary mode that w does not drive (or y does not see)."""
    g = c.groups[0] if c.groups else ""
    integrator = abs(lam) <= 1e-9 or (abs(lam - 1.0) <= 1e-9)
    if c.kind == "plant":
        return (f"a pole of the plant '{g}'",
                f"The plant's pole at {where} is not driven by the exogenous inputs w (in an S/KS or S/T plant r "
                "and n enter only through the measurements): shift it slightly into the left half-plane (an "
                "integrator 1/s -> 1/(s + 1e-4), an undamped mode -> a damping ratio of 1e-4, far below the "
                "bandwidth), or add a weighted disturbance input that drives it (e.g. at the plant input)")
    if c.kind in ("weight", "subsystem"):
        kind = "weight" if c.kind == "weight" else "subsystem"
        fix = (f"move the integrator of {g} off the imaginary axis, e.g. W1 = (s/M + w0)/(s + w0 A) with "
               "A = 1e-4 instead of a pure 1/s" if integrator else
               f"move the pole of '{g}' at {where} slightly into the stable region")
        return f"a pole of the {kind} '{g}'", f"A weight must be stable: {fix}"
    if c.kind == "interconnection":
        return (f"a mode created by the interconnection of {', '.join(repr(x) for x in c.groups)}",
                f"No single block has this pole: a loop inside P puts it at {where}. Change that loop (its gain or "
                "sign) so that the pole leaves the axis, or add an exogenous input that drives it")
    return ("a mode",
            "This is typically a weight with a pole on the imaginary axis, such as an integrator in W1: move the "
            "integrator of W1 off the imaginary axis, e.g. W1 = (s/M + w0)/(s + w0 A) with A = 1e-4 instead of "
            "a pure 1/s; for a plant pole on the axis, add a disturbance input that drives it")


def _pbh(Mfun, lam_all: np.ndarray, mask: np.ndarray, scale: float, rank_tol: float):
    """Return the first masked eigenvalue where ``Mfun(lam)`` loses rank, with the singular vector."""
    for lam in lam_all[mask]:
        M = Mfun(lam)
        U, s, Vh = np.linalg.svd(M)
        if s[-1] <= rank_tol * scale:
            return lam, U, s, Vh
    return None


def _orth_complement_rows(D: np.ndarray) -> np.ndarray:
    """Orthonormal basis (as rows) of the orthogonal complement of the column space of ``D``."""
    p, m = D.shape
    if p == 0:
        return np.zeros((0, 0))
    U, s, _ = np.linalg.svd(D, full_matrices=True)
    r = int(np.sum(s > 1e-12 * max(1.0, s[0] if s.size else 0.0)))
    return U[:, r:].T


def feedthrough_gamma_bound(P: GeneralizedPlant) -> float:
    """Lower bound on the achievable gamma from the feedthrough at infinite frequency.

    ``max(sigma_max(D12perp^T D11), sigma_max(D11 D21perp^T))``: the part of ``D11`` that ``u`` cannot reach
    and that ``y`` cannot see (Zhou, Doyle & Glover 1996, Theorem 17.1, ``max(sigma[D1111 D1112],
    sigma[D1111^T D1121^T])`` in normalized coordinates). For a discrete plant it is evaluated on the
    equivalent continuous plant (the bilinear map sends ``z = -1`` to infinity).
    """
    b = P.blocks()
    D11, D12, D21 = b.D11, b.D12, b.D21
    if b.dt > 0:
        A, B, C, D = bilinear_to_continuous(b.A, np.hstack([b.B1, b.B2]), np.vstack([b.C1, b.C2]),
                                            np.block([[b.D11, b.D12], [b.D21, b.D22]]), b.dt)
        nz, nw = P.nz, P.nw
        D11, D12, D21 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw]
    Uperp = _orth_complement_rows(D12)
    Vperp = _orth_complement_rows(D21.T)
    a = _smax(Uperp @ D11) if Uperp.size else 0.0
    c = _smax(D11 @ Vperp.T) if Vperp.size else 0.0
    return max(a, c)


def check_assumptions(P: GeneralizedPlant, *, raise_on_failure: bool = True, rank_tol: float = 1e-9,
                      boundary_tol: float = 1e-8) -> tuple[AssumptionCheck, ...]:
    """Check the standard H-infinity assumptions A1-A4 on a generalized plant.

    Order: A2 (feedthrough ranks), A3 and A4 (zeros on the stability boundary), A1 (stabilizability and
    detectability). A3/A4 come before A1 because a weight pole on the imaginary axis (an integrator in W1)
    violates both A4 and A1, and A4 names the cause.

    Parameters
    ----------
    P : GeneralizedPlant
        Continuous or discrete (then "imaginary axis" means the unit circle).
    raise_on_failure : bool
        Raise :class:`~helirobust.errors.AssumptionError` at the first failure (default), or return all
        checks with ``passed=False`` where they fail.
    rank_tol : float
        Relative tolerance of the rank decisions (singular value / norm of the matrix).
    boundary_tol : float
        Relative distance from the imaginary axis (unit circle) within which a mode or zero counts as on it.

    Returns
    -------
    tuple of AssumptionCheck
    """
    b = P.blocks()
    A, B1, B2, C1, C2 = b.A, b.B1, b.B2, b.C1, b.C2
    D12, D21 = b.D12, b.D21
    dt = b.dt
    n = A.shape[0]
    states = P.states
    checks: list[AssumptionCheck] = []

    def fail(name: str, detail: str, remedy: str):
        checks.append(AssumptionCheck(name, False, detail))
        if raise_on_failure:
            raise AssumptionError(name, detail, remedy)

    # ---- A2: D12 full column rank, D21 full row rank --------------------------------------------------
    name = "A2: D12 full column rank"
    s12 = np.linalg.svd(D12, compute_uv=False) if D12.size else np.zeros(0)
    r12 = int(np.sum(s12 > rank_tol * max(1.0, s12[0] if s12.size else 0.0)))
    if P.ncon > P.nz or r12 < P.ncon:
        if D12.size:
            _, _, Vh = np.linalg.svd(D12)
            null = Vh[r12:].T
            weak = [P.u[i] for i in range(P.ncon) if np.linalg.norm(null[i]) > 0.1] if null.size else list(P.u)
        else:
            weak = list(P.u)
        fail(name, f"D12 (feedthrough from u = {list(P.u)} to z) has rank {r12} < {P.ncon}; the controls {weak} "
             "reach no performance output at high frequency",
             "The control signal needs a weight with nonzero high-frequency gain: give W2 (the weight on u, KS) "
             "a nonzero feedthrough on every control, e.g. a constant or a biproper weight")
    else:
        checks.append(AssumptionCheck(name, True, f"sigma_min(D12) = {s12[-1]:.3g}"))
    name = "A2: D21 full row rank"
    s21 = np.linalg.svd(D21, compute_uv=False) if D21.size else np.zeros(0)
    r21 = int(np.sum(s21 > rank_tol * max(1.0, s21[0] if s21.size else 0.0)))
    if P.nmeas > P.nw or r21 < P.nmeas:
        if D21.size:
            U, _, _ = np.linalg.svd(D21)
            null = U[:, r21:]
            weak = [P.y[i] for i in range(P.nmeas) if np.linalg.norm(null[i]) > 0.1] if null.size else list(P.y)
        else:
            weak = list(P.y)
        fail(name, f"D21 (feedthrough from w to y = {list(P.y)}) has rank {r21} < {P.nmeas}; the measurements "
             f"{weak} are not corrupted by any exogenous input at high frequency",
             "Every measurement needs a noise (or reference) input with nonzero feedthrough: add a weighted noise "
             "input on each measured signal (mixsyn_plant: noise_weight for extra measurements)")
    else:
        checks.append(AssumptionCheck(name, True, f"sigma_min(D21) = {s21[-1]:.3g}"))
    if any(not c.passed for c in checks) or n == 0:
        if n == 0:
            checks += [AssumptionCheck(nm, True, "no states") for nm in (
                "A3: no boundary zeros of [A - jwI, B2; C1, D12]", "A4: no boundary zeros of [A - jwI, B1; C2, D21]",
                "A1: (A, B2) stabilizable", "A1: (C2, A) detectable")]
        return tuple(checks)
    axis = "unit circle" if dt > 0 else "imaginary axis"
    normA = max(1.0, float(np.linalg.norm(A, 1)))

    # ---- A3: zeros of [A - lam I, B2; C1, D12] = unobservable modes of (A - B2 D12^+ C1, (I - D12 D12^+) C1)
    name = "A3: no boundary zeros of [A - jwI, B2; C1, D12]"
    D12p = np.linalg.pinv(D12)
    At = A - B2 @ D12p @ C1
    Ct = C1 - D12 @ (D12p @ C1)
    lam = np.linalg.eigvals(At)
    scale = max(normA, float(np.linalg.norm(np.vstack([At, Ct]), 1)))
    hit = _pbh(lambda l: np.vstack([At - l * np.eye(n), Ct]), lam, _boundary(lam, dt, boundary_tol), scale, rank_tol)
    if hit is not None:
        l0, _, _, Vh = hit
        c = _culprit(P, A, Vh[-1].conj(), l0, dt, mode=False, relevant=_reaching(A, C1))
        what, remedy = _a3_message(c, _where(l0, dt), axis)
        fail(name, f"the pencil loses column rank at {_where(l0, dt)}: {what}, from u to z on the {axis}"
             + (f" (states: {c.states})" if c.states else ""), remedy)
    else:
        checks.append(AssumptionCheck(name, True, f"no zero within {boundary_tol:g} (relative) of the {axis}"))

    # ---- A4: zeros of [A - lam I, B1; C2, D21] = uncontrollable modes of (A - B1 D21^+ C2, B1 (I - D21^+ D21))
    name = "A4: no boundary zeros of [A - jwI, B1; C2, D21]"
    D21p = np.linalg.pinv(D21)
    At = A - B1 @ D21p @ C2
    Bt = B1 - (B1 @ D21p) @ D21
    lam = np.linalg.eigvals(At)
    scale = max(normA, float(np.linalg.norm(np.hstack([At, Bt]), 1)))
    hit = _pbh(lambda l: np.hstack([At - l * np.eye(n), Bt]), lam, _boundary(lam, dt, boundary_tol), scale,
               rank_tol)
    if hit is not None:
        l0, U, _, _ = hit
        c = _culprit(P, A, U[:n, -1].conj(), l0, dt, mode=True)
        what, remedy = _a4_message(c, l0, _where(l0, dt), axis)
        fail(name, f"the pencil loses row rank at {_where(l0, dt)}: {what} on the {axis} that the exogenous "
             "inputs w do not drive (or y does not see)" + (f" (states: {c.states})" if c.states else ""), remedy)
    else:
        checks.append(AssumptionCheck(name, True, f"no zero within {boundary_tol:g} (relative) of the {axis}"))

    # ---- A1: (A, B2) stabilizable, (C2, A) detectable (PBH tests at the unstable / boundary modes) -----------
    lam = np.linalg.eigvals(A)
    bad = _unstable_or_boundary(lam, dt, boundary_tol)
    name = "A1: (A, B2) stabilizable"
    scale = max(normA, float(np.linalg.norm(np.hstack([A, B2]), 1)))
    hit = _pbh(lambda l: np.hstack([A - l * np.eye(n), B2]), lam, bad, scale, rank_tol)
    if hit is not None:
        l0, U, _, _ = hit
        who = _states_of(U[:, -1], states)
        fail(name, f"the mode at {_where(l0, dt)} is not stable and the controls u = {list(P.u)} cannot move it"
             + (f" (states: {who})" if who else ""),
             "An unstable or marginal mode outside the controller's reach: if it belongs to a weight, make the "
             "weight stable; if it belongs to the plant, add an actuator that moves it")
    else:
        checks.append(AssumptionCheck(name, True, f"{int(bad.sum())} unstable/boundary modes, all controllable"))
    name = "A1: (C2, A) detectable"
    scale = max(normA, float(np.linalg.norm(np.vstack([A, C2]), 1)))
    hit = _pbh(lambda l: np.vstack([A - l * np.eye(n), C2]), lam, bad, scale, rank_tol)
    if hit is not None:
        l0, _, _, Vh = hit
        who = _states_of(Vh[-1].conj(), states)
        fail(name, f"the mode at {_where(l0, dt)} is not stable and the measurements y = {list(P.y)} do not see "
             "it" + (f" (states: {who})" if who else ""),
             "Measure a signal that sees this mode (e.g. add it to extra_measurements), or, if the mode belongs "
             "to a weight, make the weight stable")
    else:
        checks.append(AssumptionCheck(name, True, f"{int(bad.sum())} unstable/boundary modes, all observable"))
    return tuple(checks)


# ---------------------------------------------------------------------------------------------------------
# Suboptimal solvers
# ---------------------------------------------------------------------------------------------------------
class _Infeasible(Exception):
    """gamma is too small (or the solver failed at this gamma).

    ``contested`` marks a verdict that rests on a quantity within its rounding bound of its threshold (a PSD or
    coupling test, a symmetry or residual test of an ill-conditioned Riccati equation); ``ric`` then carries the
    Riccati solutions, where they exist, for the search to build a controller at this gamma and verify it.
    """

    def __init__(self, reason: str, *, contested: bool = False, ric: "_Riccati | None" = None,
                 signed: tuple[int, float] | None = None):
        super().__init__(reason)
        self.contested = contested
        self.ric = ric
        self.signed = signed  # (index in _INDICATORS, its value, negative here) where the failure has one


def _partition(A, B, C, D, nw, ncon, nz, nmeas):
    return (A, B[:, :nw], B[:, nw:], C[:nz], C[nz:], D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:])


_SB10AD_STRUCTURAL = {
    1: "[A - jwI, B2; C1, D12] lost column rank",
    2: "[A - jwI, B1; C2, D21] lost row rank",
    3: "D12 lost column rank",
    4: "D21 lost row rank",
    5: "an SVD did not converge",
}


def _sb10ad_workspace(n, m, p, ncon, nmeas) -> tuple[int, int]:
    """Workspace sizes of SB10AD (the formulas of slycot.sb10ad, SLICOT documentation of LIWORK/LDWORK)."""
    liwork = max(2 * max(n, m - ncon, p - nmeas, ncon, nmeas), n * n)
    m2, np2 = ncon, nmeas
    m1, np1 = m - m2, p - np2
    nd1, nd2 = np1 - m2, m1 - np2
    lw1 = n * m + p * n + p * m + m2 * m2 + np2 * np2
    lw2 = max((n + np1 + 1) * (n + m2) + max(3 * (n + m2) + n + np1, 5 * (n + m2)),
              (n + np2) * (n + m1 + 1) + max(3 * (n + np2) + n + m1, 5 * (n + np2)),
              m2 + np1 * np1 + max(np1 * max(n, m1), 3 * m2 + np1, 5 * m2),
              np2 + m1 * m1 + max(max(n, np1) * m1, 3 * np2 + m1, 5 * np2))
    lw3 = max(nd1 * m1 + max(4 * min(nd1, m1) + max(nd1, m1), 6 * min(nd1, m1)),
              np1 * nd2 + max(4 * min(np1, nd2) + max(np1, nd2), 6 * min(np1, nd2)))
    lw4 = 2 * m * m + p * p + 2 * m * n + m * p + 2 * n * p
    lw5 = 2 * n * n + m * n + n * p
    lw6 = max(m * m + max(2 * m1, 3 * n * n + max(n * m, 10 * n * n + 12 * n + 5)),
              p * p + max(2 * np1, 3 * n * n + max(n * p, 10 * n * n + 12 * n + 5)))
    lw7 = m2 * np2 + np2 * np2 + m2 * m2 + max(nd1 * nd1 + max(2 * nd1, (nd1 + nd2) * np2),
                                               nd2 * nd2 + max(2 * nd2, nd2 * m2), 3 * n,
                                               n * (2 * np2 + m2) + max(2 * n * m2, m2 * np2 + max(
                                                   m2 * m2 + 3 * m2, np2 * (2 * np2 + m2 + max(np2, n)))))
    ldwork = lw1 + max(1, lw2, lw3, lw4, lw5 + max(lw6, lw7))
    return liwork, ldwork


def _solve_slycot(A, B, C, D, nw, ncon, nz, nmeas, gamma, normal=None):
    """SB10AD with job = 4 (one suboptimal solve). The f2py routine is called directly where slycot exposes it:
    slycot's wrapper parses its docstring on every error return, which costs more than the solve itself."""
    if A.shape[0] == 0:  # SB10AD needs a state; the static problem is the dgkf formulas' with empty X and Y
        return _solve_dgkf(A, B, C, D, nw, ncon, nz, nmeas, gamma, normal)
    return _sb10ad(A, B, C, D, nw, ncon, nz, nmeas, gamma)[:4]


def _sb10ad(A, B, C, D, nw, ncon, nz, nmeas, gamma):
    """SB10AD with job = 4: ``(Ak, Bk, Ck, Dk, rcond)`` or :class:`_Infeasible`."""
    import slycot

    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    raw = getattr(getattr(slycot, "_wrapper", None), "sb10ad", None)
    if raw is not None:
        liwork, ldwork = _sb10ad_workspace(n, m, p, ncon, nmeas)
        out = raw(4, n, m, p, ncon, nmeas, gamma, A, B, C, D, 0.0, 0.0, liwork, ldwork)
        info = int(out[-1])
        if info < 0:
            raise NumericalError(f"SB10AD: argument {-info} is invalid")
    else:  # pragma: no cover - older slycot layouts
        from slycot.exceptions import SlycotArithmeticError

        try:
            out = slycot.sb10ad(n, m, p, ncon, nmeas, gamma, A, B, C, D, job=4)
            info = 0
        except SlycotArithmeticError as exc:
            info = int(getattr(exc, "info", 12))
    if info in _SB10AD_STRUCTURAL:
        # Structural failures: the assumption checks should have caught them first.
        raise NumericalError(f"SB10AD rejected the plant (info={info}: {_SB10AD_STRUCTURAL[info]})")
    if info != 0:
        raise _Infeasible(f"SB10AD info={info}")
    _, Ak, Bk, Ck, Dk = out[:5]
    rcond = np.asarray(out[9], dtype=float)
    return Ak, Bk, Ck, Dk, rcond


def slicot_rcond(P: GeneralizedPlant, gamma: float, *, balance: bool = True) -> np.ndarray:
    """SLICOT ``SB10AD``'s four reciprocal condition estimates at ``gamma`` (what python-control's ``hinfsyn``
    returns as ``rcond``): of the control transformation matrix, the measurement transformation matrix, the
    X-Riccati and the Y-Riccati equation. All NaN for a plant without states (SB10AD needs one).

    Raises
    ------
    SynthesisError
        SB10AD finds no controller at ``gamma``.
    """
    A, B, C, D, _ = _continuous_data(P, balance)
    if A.shape[0] == 0:
        return np.full(4, np.nan)
    try:
        return _sb10ad(A, B, C, D, P.nw, P.ncon, P.nz, P.nmeas, float(gamma))[4]
    except _Infeasible as exc:
        raise SynthesisError(f"SB10AD finds no controller at gamma = {gamma:.6g} ({exc})") from None


def _lhp_select(wr, wi):
    return wr < 0.0


_EPS = float(np.finfo(float).eps)


@dataclass
class _CareSolution:
    """The stabilizing solution of one Riccati equation of the existence test, with what bounds its rounding.

    ``X`` is the solution, ``gap`` the smallest ``|Re lambda|`` of the Hamiltonian, ``acc`` the cheap rounding
    estimate of :func:`_care`; ``T``, ``U`` (the ordered real Schur form of the scaled Hamiltonian and its Schur
    vectors), ``h1`` (its 1-norm), ``sigma`` (the scaling) and ``Xs`` (``X~``, ``X = sigma X~``) give the
    rounding bound of :meth:`error_bound` on demand.
    """

    X: np.ndarray
    gap: float
    acc: float
    T: np.ndarray
    U: np.ndarray
    h1: float
    sigma: float
    Xs: np.ndarray
    data: tuple = ()  # (A, B, Q, RiBt, RiSt, S, residual scale) for :meth:`psd_repair`
    _err: float | None = None

    def psd_repair(self) -> np.ndarray | None:
        """``X`` projected onto the positive semidefinite cone, if the projection still solves the Riccati
        equation (residual within ``1e-8`` of its terms' size) and stabilizes: the stabilizing solution is unique,
        so such a matrix is it, and it is positive semidefinite. None otherwise."""
        if not self.data or not self.X.size:
            return None
        A, B, Q, RiBt, RiSt, S, scale = self.data
        Xp = _psd_part(self.X)
        K = RiBt @ Xp + RiSt
        res = A.T @ Xp + Xp @ A - (Xp @ B + S) @ K + Q
        if _norm1(res) > 1e-8 * scale:
            return None
        if _abscissa(A - B @ K) >= 0:
            return None
        return Xp

    def error_bound(self) -> float:
        """Bound on the rounding error of ``X`` in the 2-norm from the conditioning of the stable subspace.

        The computed Schur form is exact for ``H + E`` with ``||E|| <= c n eps ||H||``; the stable invariant
        subspace then moves by an angle of at most ``||E|| / sep(T11, T22)`` (G. W. Stewart, SIAM Review 15,
        1973; ``sep`` estimated by LAPACK ``dtrsen``), and the graph ``X~ = U21 U11^-1`` of the subspace by at
        most ``(1 + ||X~||^2)`` times that angle (``sigma_min(U11)^-2 = 1 + ||X~||^2`` for orthonormal Schur
        vectors). With ``c = 10`` the bound is
        ``err = sigma (1 + ||X~||^2) 10 (2n) eps ||H~||_1 / sep + acc``. It is pessimistic by orders of magnitude
        on well-separated spectra and exact in order where it matters: near-defective eigenvalues close to the
        imaginary axis (a double weight pole at ``s = -1e-3``: ``sep`` ~ 1e-10).
        """
        if self._err is None:
            n = self.X.shape[0]
            sep = 0.0
            if n:
                out = scipy.linalg.lapack.dtrsen(np.r_[np.ones(n, dtype=np.int32), np.zeros(n, dtype=np.int32)],
                                                 self.T, self.U, job="V", wantq=0, lwork=2 * n * n + 1,
                                                 liwork=n * n + 1)
                sep = float(out[6]) if int(out[-1]) == 0 else 0.0
            xs2 = float(np.linalg.norm(self.Xs, 2)) if n else 0.0
            bound = self.sigma * (1.0 + xs2 * xs2) * 20.0 * n * _EPS * self.h1
            self._err = (bound / sep if sep > 0.0 else math.inf) + self.acc
        return self._err


def _axis_split(wr: np.ndarray, wi: np.ndarray, h1: float) -> float | None:
    """Signed distance indicator of a Hamiltonian whose eigenvalues sit on the imaginary axis: ``-(d/2)^2`` with
    ``d`` the smallest distance between two of them. Eigenvalues meet on the axis like ``jw0 +- sqrt(c (gamma -
    gamma_k))``: above ``gamma_k`` the indicator ``(min |Re lambda|)^2`` is ``c (gamma - gamma_k)``, below it the
    pair splits along the axis and ``-(d/2)^2 = c (gamma - gamma_k)`` continues it through zero."""
    on = np.abs(wr) <= 1e-6 * max(1.0, h1)
    if np.count_nonzero(on) < 2:
        return None
    w = np.sort(wi[on])
    d = float(np.min(np.diff(w)))
    return -0.25 * d * d if d > 0 else None


def _care(A, B, Q, R, S, axis_index: int | None = None) -> _CareSolution:
    """Stabilizing solution of ``A'X + XA - (XB + S) R^-1 (B'X + S') + Q = 0`` with ``R`` indefinite.

    Laub's Schur method (IEEE TAC 24(6), 1979) on the Hamiltonian
    ``[[A - B R^-1 S', -G], [-Qr, -(A - B R^-1 S')']]`` (``G = B R^-1 B'``, ``Qr = Q - S R^-1 S'``), scaled to
    ``[[Ar, -sigma G], [-Qr / sigma, -Ar']]`` with ``sigma = sqrt((||Q||_1 + ||S R^-1 S'||_1) / ||G||_1)`` (the
    scaling of SLICOT ``SB02RD``, with the size of ``Qr``'s terms before their cancellation; ``X = sigma X~``),
    the same rule for the X and the Y equation. The ordered real Schur form (LAPACK
    ``dgees``) gives the stable invariant subspace ``[U11; U21]`` and ``X~ = U21 U11^-1``. The solution is
    accepted only if exactly half of the eigenvalues are stable, ``U11`` is well conditioned, ``X`` is stabilizing
    and symmetric, and the residual is small; otherwise gamma is declared infeasible (:class:`_Infeasible`;
    contested when the symmetry or residual test fails: the rounding of an ill-conditioned equation, for the
    gamma search to settle by building a controller).

    ``acc`` is the cheap estimate of the rounding error of ``X``, ``20 n eps ||H||_1 max(1, ||X||_1) /
    rcond(U11)`` (the Schur vectors are exact for a Hamiltonian perturbed by ``O(eps ||H||)``; ``X = U21 U11^-1``
    amplifies that by the conditioning of ``U11``); :meth:`_CareSolution.error_bound` adds the conditioning of
    the invariant subspace when a decision needs it.
    """
    n = A.shape[0]
    lapack = scipy.linalg.lapack
    lu, piv, info = lapack.dgetrf(R)
    if info != 0:
        raise _Infeasible("R is singular (gamma at the feedthrough bound)")
    RiSB, info = lapack.dgetrs(lu, piv, np.hstack([S.T, B.T]))
    RiSt, RiBt = RiSB[:, :n], RiSB[:, n:]
    if n == 0:
        z = np.zeros((0, 0))
        return _CareSolution(X=z, gap=math.inf, acc=0.0, T=z, U=z, h1=0.0, sigma=1.0, Xs=z)
    Ar = A - B @ RiSt
    G = B @ RiBt
    # q1 bounds the terms of Qr before their cancellation: the rounding of Qr is eps q1, not eps ||Qr||
    SRS = S @ RiSt
    Qn = SRS - Q
    nQ = _norm1(Q)
    g1, q1 = _norm1(G), nQ + _norm1(SRS)
    sigma = math.sqrt(q1 / g1) if (g1 > 0.0 and q1 > 0.0) else 1.0
    H = np.empty((2 * n, 2 * n), order="F")
    H[:n, :n] = Ar
    H[:n, n:] = -sigma * G
    H[n:, :n] = Qn / sigma
    H[n:, n:] = -Ar.T
    if not math.isfinite(float(H.sum())):
        raise _Infeasible("Hamiltonian is not finite")
    h1 = _norm1(Ar) + sigma * g1 + q1 / sigma  # bounds ||H||_1 and counts Qr's terms before cancellation
    T, sdim, wr, wi, U, _, info = lapack.dgees(_lhp_select, H, sort_t=1, overwrite_a=1)
    if info != 0 and info != 2 * n + 2:  # 2n + 2: reordering lost precision; the checks below still decide
        raise _Infeasible(f"the real Schur form of the Hamiltonian failed (dgees info={info})")
    if sdim != n:
        split = _axis_split(wr, wi, h1) if axis_index is not None else None
        raise _Infeasible("the Hamiltonian has eigenvalues on or near the imaginary axis",
                          signed=None if split is None else (axis_index, split))
    # X~ = U21 U11^-1 from one LU of U11' (its reciprocal condition number from the same factors, LAPACK dgecon)
    U11t, U21t = U[:n, :n].T, U[n:, :n].T
    lu, piv, info = lapack.dgetrf(U11t)
    rcond = lapack.dgecon(lu, _norm1(U11t))[0] if info == 0 else 0.0
    if not rcond > 1e-12:
        raise _Infeasible("Riccati solution is unbounded (U11 singular)")
    Xs = lapack.dgetrs(lu, piv, U21t)[0].T
    if not math.isfinite(float(Xs.sum())):
        raise _Infeasible("Riccati solution is not finite")
    nxs = _norm1(Xs)
    X = sigma * Xs
    nx = max(1.0, sigma * nxs)
    if _norm1(X - X.T) > 1e-6 * nx:
        raise _Infeasible("Riccati solution is not symmetric", contested=True)
    X = 0.5 * (X + X.T)
    K = RiBt @ X + RiSt
    Acl = A - B @ K
    if np.max(lapack.dgeev(Acl, compute_vl=0, compute_vr=0)[0]) >= 0:
        raise _Infeasible("Riccati solution is not stabilizing")
    res = A.T @ X + X @ A - (X @ B + S) @ K + Q
    scale = max(1.0, nx * _norm1(A), nQ, nx * nx * g1)
    if _norm1(res) > 1e-8 * scale:
        raise _Infeasible("Riccati residual too large", contested=True)
    acc = 20.0 * n * _EPS * h1 * max(1.0, nxs) / rcond * sigma
    return _CareSolution(X=X, gap=float(np.min(np.abs(wr))), acc=acc, T=T, U=U, h1=h1, sigma=sigma, Xs=Xs,
                         data=(A, B, Q, RiBt, RiSt, S, scale))


def _norm1(M: np.ndarray) -> float:
    """The 1-norm (largest column sum of absolute values) of a real matrix: LAPACK ``dlange``, one call without
    numpy.linalg's (or a temporary array's) overhead."""
    return float(_dlange("1", M)) if M.size else 0.0


_dlange = scipy.linalg.lapack.dlange


@dataclass(frozen=True)
class _Normalized:
    """The plant in the coordinates of ZDG 1996 Sec. 17.1, ``D12 = [0; I]`` and ``D21 = [0, I]``; independent of
    gamma, so computed once per synthesis. ``u = Su u~``, ``y~ = Sy y``; ``a = p1 - m2``, ``c = m1 - p2``."""

    A: np.ndarray
    Bn: np.ndarray  # [B1n, B2n]
    Cn: np.ndarray  # [C1n; C2n]
    C1n: np.ndarray
    C2n: np.ndarray
    B1n: np.ndarray
    B2n: np.ndarray
    D11n: np.ndarray
    D22n: np.ndarray
    D1dot: np.ndarray  # [D11n, D12n]
    Ddot1: np.ndarray  # [D11n; D21n]
    DtD: np.ndarray  # D1dot' D1dot
    DDt: np.ndarray  # Ddot1 Ddot1'
    Qx: np.ndarray  # C1n' C1n
    Sx: np.ndarray  # C1n' D1dot
    Qy: np.ndarray  # B1n B1n'
    Sy_: np.ndarray  # B1n Ddot1'
    Su: np.ndarray
    Sy: np.ndarray
    m1: int
    m2: int
    p1: int
    p2: int
    bound: float  # feedthrough lower bound on gamma (ZDG Theorem 17.1, condition on D1111, D1112, D1121)


def _normalize(A, B, C, D, nw, ncon, nz, nmeas) -> _Normalized:
    """Normalize ``D12 -> [0; I]`` and ``D21 -> [0, I]`` by SVD (orthogonal output/input changes and input
    and measurement scalings), as in ZDG 1996 Sec. 17.1 and Safonov, Limebeer & Chiang 1989."""
    A, B1, B2, C1, C2, D11, D12, D21, D22 = _partition(A, B, C, D, nw, ncon, nz, nmeas)
    m1, m2, p1, p2 = nw, ncon, nz, nmeas
    U1, s1, V1h = np.linalg.svd(D12, full_matrices=True)
    Su = V1h.T @ np.diag(1.0 / s1)
    Tz = np.vstack([U1[:, m2:].T, U1[:, :m2].T])
    U2, s2, V2h = np.linalg.svd(D21, full_matrices=True)
    Sy = np.diag(1.0 / s2) @ U2.T
    V2 = V2h.T
    Tw = np.hstack([V2[:, p2:], V2[:, :p2]])
    B1n, B2n = B1 @ Tw, B2 @ Su
    C1n, C2n = Tz @ C1, Sy @ C2
    D11n = Tz @ D11 @ Tw
    D22n = Sy @ D22 @ Su
    D12n = np.vstack([np.zeros((p1 - m2, m2)), np.eye(m2)])
    D21n = np.hstack([np.zeros((p2, m1 - p2)), np.eye(p2)])
    a, c = p1 - m2, m1 - p2
    bound = max(_smax(D11n[:a, :]), _smax(D11n[:, :c]))
    D1dot = np.hstack([D11n, D12n])
    Ddot1 = np.vstack([D11n, D21n])
    return _Normalized(A=A, Bn=np.hstack([B1n, B2n]), Cn=np.vstack([C1n, C2n]), C1n=C1n, C2n=C2n, B1n=B1n,
                       B2n=B2n, D11n=D11n, D22n=D22n, D1dot=D1dot, Ddot1=Ddot1, DtD=D1dot.T @ D1dot,
                       DDt=Ddot1 @ Ddot1.T, Qx=C1n.T @ C1n, Sx=C1n.T @ D1dot, Qy=B1n @ B1n.T,
                       Sy_=B1n @ Ddot1.T, Su=Su, Sy=Sy, m1=m1, m2=m2, p1=p1, p2=p2, bound=bound)


#: The indicators of :class:`_Riccati`, each positive while its existence condition holds and going to 0 at
#: the gamma where it fails. "pole": ``1/lambda_max`` of X or Y (they blow up as ``c/(gamma - gamma_k)``);
#: "smooth": the coupling margin ``1 - sqrt(rho(XY))/gamma`` and the squared distance of each Hamiltonian's
#: spectrum from the imaginary axis (eigenvalues meet on the axis like ``sqrt(gamma - gamma_k)``).
_INDICATORS = (("X unbounded", "pole"), ("Y unbounded", "pole"), ("rho(XY) = gamma^2", "smooth"),
               ("X Hamiltonian on the axis", "smooth"), ("Y Hamiltonian on the axis", "smooth"))


@dataclass(frozen=True)
class _Riccati:
    """``X``, ``Y`` and the indefinite weights ``R``, ``R~`` at one gamma, all existence conditions passed,
    with the indicators of :data:`_INDICATORS` (distances to where each condition fails)."""

    X: np.ndarray
    Y: np.ndarray
    R: np.ndarray
    Rt: np.ndarray
    rho: float
    indicators: tuple[float, ...]


def _psd_verdict(name: str, sol: _CareSolution) -> tuple[np.ndarray, float, str | None, bool]:
    """Decide ``X >= 0`` for one Riccati solution: ``(eigenvalues, tolerance, failure or None, contested)``.

    Passed when ``lambda_min >= -tol`` with ``tol = 1e-9 max(1, ||X||_2)``. A negative eigenvalue beyond the
    rounding bounds of ``X`` (the cheap estimate ``acc``, then :meth:`_CareSolution.error_bound`), or beyond half
    of ``||X||_2``, fails for certain; one within them is contested: passed if :meth:`_CareSolution.psd_repair`
    certifies the projection onto the PSD cone, otherwise left for the search to settle by building a
    controller and verifying it.

    A rounding *bound* is never a pass tolerance: on a badly conditioned Hamiltonian the bounds are pessimistic
    by many orders of magnitude (on a D-scaled hover plant, 72 states, ``||H~||_1 ~ 1e6``: ``acc = 9e4`` against
    ``||X||_2 = 1.5e5``, while the computed ``X`` is PSD to ``1e-12`` above the optimum), and passing every
    ``lambda_min >= -acc`` accepted ``X`` with ``lambda_min = -1.2e3`` well below the optimum (false feasible
    answers at 0.74 where no controller exists below 1.03).
    """
    e = np.linalg.eigvalsh(sol.X) if sol.X.size else np.zeros(1)
    n2 = max(1.0, -float(e[0]), float(e[-1]))
    tol = 1e-9 * n2
    if e[0] >= -tol:
        return e, tol, None, False
    why = f"{name} is not positive semidefinite (lambda_min = {e[0]:.3g})"
    contested = -e[0] < 0.5 * n2 and (-e[0] <= sol.acc or -e[0] <= sol.error_bound())
    if contested:
        Xp = sol.psd_repair()
        if Xp is not None:  # the projection is the stabilizing solution: X >= 0 holds
            sol.X = Xp
            e = np.linalg.eigvalsh(Xp)
            return e, tol, None, False
    return e, tol, why, contested


def _riccati_pair(N: _Normalized, gamma: float) -> _Riccati:
    """The existence test of ZDG 1996 Theorem 17.1 at ``gamma`` (raises :class:`_Infeasible` when it fails).

    ``gamma`` exceeds the feedthrough bound; the Hamiltonians of ``X`` and ``Y`` are in dom(Ric) with
    ``X >= 0``, ``Y >= 0``; and ``rho(X Y) < gamma^2``. This is the whole feasibility decision: a controller
    exists iff it passes, and no controller is built. A decision that rests on a quantity within its rounding
    bound of the threshold (:func:`_psd_verdict`; the coupling within ``||X|| err_Y + ||Y|| err_X + err_X err_Y``
    of ``gamma^2``) is raised as contested, with the solutions, unless another condition fails for certain.
    """
    g2 = gamma * gamma
    if gamma <= N.bound * (1.0 + 1e-12):
        raise _Infeasible(f"gamma {gamma:.6g} <= feedthrough bound {N.bound:.6g}")
    R = N.DtD.copy()
    R[:N.m1, :N.m1] -= g2 * np.eye(N.m1)
    Rt = N.DDt.copy()
    Rt[:N.p1, :N.p1] -= g2 * np.eye(N.p1)
    contested: list[str] = []
    psd_signed: list[tuple[int, float]] = []  # the signed pole indicator of a contested PSD failure

    def solve(A, B, Q, RR, S, axis_index):
        try:
            return _care(A, B, Q, RR, S, axis_index)
        except _Infeasible as exc:
            if not exc.contested:
                raise
            contested.append(str(exc))
            return None

    # A certain PSD failure past a blow-up carries the signed pole indicator 1/lambda_min (< 0): the branch that
    # went to +inf comes back from -inf, so 1/lambda changes sign smoothly at the threshold (the search's
    # two-sided secant uses it).
    sx = solve(N.A, N.Bn, N.Qx, R, N.Sx, 3)
    ex = tolx = None
    if sx is not None:
        ex, tolx, why, soft = _psd_verdict("X", sx)
        if why is not None and not soft:
            raise _Infeasible(why, signed=(0, 1.0 / float(ex[0])))
        if why is not None:
            contested.append(why)
            psd_signed.append((0, 1.0 / float(ex[0])))
    sy = solve(N.A.T, N.Cn.T, N.Qy, Rt, N.Sy_, 4)
    ey = toly = None
    if sy is not None:
        ey, toly, why, soft = _psd_verdict("Y", sy)
        if why is not None and not soft:
            raise _Infeasible(why, signed=(1, 1.0 / float(ey[0])))
        if why is not None:
            contested.append(why)
            psd_signed.append((1, 1.0 / float(ey[0])))
    if sx is None or sy is None:
        raise _Infeasible("; ".join(contested), contested=True)
    X, Y = sx.X, sy.X
    rho = float(np.max(np.abs(np.linalg.eigvals(X @ Y)))) if X.size else 0.0
    if rho >= g2 * (1.0 - 1e-10):
        ex_, ey_ = sx.error_bound(), sy.error_bound()
        drho = float(ex[-1]) * ey_ + float(ey[-1]) * ex_ + ex_ * ey_
        why = f"rho(XY) = {rho:.6g} >= gamma^2 = {g2:.6g}"
        if rho - drho >= g2 * (1.0 - 1e-10):
            raise _Infeasible(why, signed=(2, 1.0 - math.sqrt(rho) / gamma))
        contested.append(why)
    # Indicators for the gamma search only (feasibility is decided above), in the order of _INDICATORS.
    inv_x = 1.0 / float(ex[-1]) if ex[-1] > tolx else math.inf
    inv_y = 1.0 / float(ey[-1]) if ey[-1] > toly else math.inf
    ind = (inv_x, inv_y, 1.0 - math.sqrt(rho) / gamma, sx.gap * sx.gap, sy.gap * sy.gap)
    ric = _Riccati(X=X, Y=Y, R=R, Rt=Rt, rho=rho, indicators=ind)
    if contested:
        # the signed indicator serves the search if no controller settles this gamma as feasible
        raise _Infeasible("; ".join(contested), contested=True, ric=ric,
                          signed=psd_signed[0] if psd_signed else None)
    return ric


def _solve3(M: list[list[float]], b: list[float]) -> list[float] | None:
    """The solution of a 3 x 3 system by the adjugate (Cramer's rule), in plain floats: the search's model fits
    are this size, where a LAPACK call costs more in overhead than the arithmetic. None when ``M`` is singular,
    not finite, or its 1-norm condition number exceeds 1e12 (the fit's three points are then too close to
    determine it)."""
    (a, b1, c), (d, e, f), (g, h, i) = M
    co = [[e * i - f * h, c * h - b1 * i, b1 * f - c * e],
          [f * g - d * i, a * i - c * g, c * d - a * f],
          [d * h - e * g, b1 * g - a * h, a * e - b1 * d]]  # adjugate: M^-1 = co / det
    det = a * co[0][0] + b1 * co[1][0] + c * co[2][0]
    if not (math.isfinite(det) and det != 0.0):
        return None
    n1 = max(sum(abs(M[r][k]) for r in range(3)) for k in range(3))
    ni = max(sum(abs(co[r][k]) for r in range(3)) for k in range(3)) / abs(det)
    if not (math.isfinite(n1 * ni) and n1 * ni < 1e12):
        return None
    return [sum(co[r][k] * b[k] for k in range(3)) / det for r in range(3)]


def _threshold_estimate(points: list[tuple[float, tuple[float, ...]]]) -> float | None:
    """Estimate of gamma_opt from the indicators at the smallest feasible gammas (``points`` ascending in gamma).

    Each indicator is extrapolated to its zero from the (up to) three smallest feasible gammas at which it
    is finite and increasing in gamma (an indicator that is not is not binding there and is skipped):

    * "pole" indicators ``f = 1/lambda_max`` by the model ``lambda_max = c/(gamma - g*) + d``, which is linear
      in ``(c - d g*, d, g*)`` after multiplying out (three points; the secant ``d = 0`` with two), exact for a
      simple pole plus a constant;
    * "smooth" ones by inverse quadratic interpolation of gamma(f) at ``f = 0`` (secant with two points).

    The condition that fails first as gamma decreases sets gamma_opt, so the estimate is the largest of the
    extrapolated zeros that lies below the smallest feasible gamma; None when there is none.
    """
    if len(points) < 2:
        return None
    hi = points[0][0]
    best = None
    for k, (_, kind) in enumerate(_INDICATORS):
        pts = [(g, ind[k]) for g, ind in points if math.isfinite(ind[k]) and ind[k] > 0.0][:3]
        if len(pts) < 2 or pts[0][0] != hi:
            continue
        gs = [p[0] for p in pts]
        fs = [p[1] for p in pts]
        if any(fs[i] >= fs[i + 1] for i in range(len(fs) - 1)):
            continue
        root = None
        if kind == "pole" and len(pts) == 3:
            lam = [1.0 / f for f in fs]
            sol = _solve3([[1.0, gs[i], lam[i]] for i in range(3)], [lam[i] * gs[i] for i in range(3)])
            if sol is not None:
                root = sol[2]
        if root is None:
            root = 0.0
            for i in range(len(gs)):  # Lagrange interpolation of gamma(f) at f = 0
                term = gs[i]
                for j in range(len(gs)):
                    if j != i:
                        term *= (0.0 - fs[j]) / (fs[i] - fs[j])
                root += term
        if math.isfinite(root) and 0.0 < root < hi and (best is None or root > best):
            best = root
    return best


def _coupling_root(points: list[tuple[float, float]], lo: float, hi: float) -> float | None:
    """gamma_opt of a coupling-limited search from three gammas (``lo`` infeasible by the coupling, two feasible)
    and their coupling indicators ``f = 1 - sqrt(rho(XY))/gamma``.

    ``s(gamma) = sqrt(rho(X Y)) = gamma (1 - f)`` is finite on both sides of gamma_opt (X, Y exist; only the
    coupling fails below it) and grows like a pole as gamma decreases towards where X or Y blows up. The model
    ``s = c/(gamma - p) + d`` is linear in ``(c - d p, d, p)`` after multiplying out (three points, exact for a
    simple pole plus a constant; the same model as the "pole" indicators of :func:`_threshold_estimate`), and
    gamma_opt solves ``s(gamma) = gamma``: the larger root of ``gamma^2 - (p + d) gamma + p d - c = 0``. None
    unless there are three points and that root lies strictly inside ``(lo, hi)`` (kept 1e-3 of the bracket
    from its ends, as the secant is).
    """
    if len(points) != 3:
        return None
    gs = [g for g, _ in points]
    ss = [g * (1.0 - f) for g, f in points]
    sol = _solve3([[1.0, gs[i], ss[i]] for i in range(3)], [ss[i] * gs[i] for i in range(3)])
    if sol is None:
        return None
    a, d, p = sol
    c = a + d * p
    disc = (p + d) ** 2 - 4.0 * (p * d - c)
    if not (math.isfinite(disc) and disc >= 0.0):
        return None
    root = 0.5 * ((p + d) + math.sqrt(disc))
    lo_s, hi_s = lo + 1e-3 * (hi - lo), hi - 1e-3 * (hi - lo)
    return float(root) if lo_s < root < hi_s else None


def _dgkf_controller(N: _Normalized, gamma: float, ric: _Riccati):
    """Central controller of ZDG 1996 Sec. 17.1 (general ``D11``) from the Riccati solutions at ``gamma``."""
    m1, m2, p1, p2 = N.m1, N.m2, N.p1, N.p2
    a, c = p1 - m2, m1 - p2
    n = N.A.shape[0]
    g2 = gamma * gamma
    X, Y, R, Rt = ric.X, ric.Y, ric.R, ric.Rt
    D11n = N.D11n
    D1111, D1112 = D11n[:a, :c], D11n[:a, c:]
    D1121, D1122 = D11n[a:, :c], D11n[a:, c:]
    F = -np.linalg.solve(R, N.D1dot.T @ N.C1n + N.Bn.T @ X)
    L = -np.linalg.solve(Rt.T, (N.B1n @ N.Ddot1.T + Y @ N.Cn.T).T).T
    F1, F2 = F[:m1], F[m1:]
    F12 = F1[c:]
    L1, L2 = L[:, :p1], L[:, p1:]
    L12 = L1[:, a:]
    Ga = g2 * np.eye(a) - D1111 @ D1111.T
    Gc = g2 * np.eye(c) - D1111.T @ D1111
    D11h = -D1121 @ D1111.T @ np.linalg.solve(Ga, D1112) - D1122
    M12 = np.eye(m2) - D1121 @ np.linalg.solve(Gc, D1121.T)
    M21 = np.eye(p2) - D1112.T @ np.linalg.solve(Ga, D1112)
    try:
        D12h = np.linalg.cholesky(0.5 * (M12 + M12.T))
        D21h = np.linalg.cholesky(0.5 * (M21 + M21.T)).T
    except np.linalg.LinAlgError:
        raise _Infeasible("feedthrough factorization failed (gamma too close to the feedthrough bound)") from None
    Zi = np.eye(n) - (Y @ X) / g2
    Z = np.linalg.inv(Zi)
    B2h = Z @ (N.B2n + L12) @ D12h
    C2h = -D21h @ (N.C2n + F12)
    B1h = -Z @ L2 + B2h @ np.linalg.solve(D12h, D11h)
    C1h = F2 + D11h @ np.linalg.solve(D21h, C2h)
    Ah = N.A + N.Bn @ F + B1h @ np.linalg.solve(D21h, C2h)
    Ak, Bk, Ck, Dk = Ah, B1h, C1h, D11h
    # Undo the loop shift: K~ = K^ (I + D22n K^)^-1
    D22n = N.D22n
    if np.any(D22n):
        Mm = np.linalg.inv(np.eye(m2) + Dk @ D22n)
        Ak, Bk, Ck, Dk = (Ak - Bk @ D22n @ Mm @ Ck, Bk @ (np.eye(p2) - D22n @ Mm @ Dk), Mm @ Ck, Mm @ Dk)
    # Undo the scalings: u = Su K~ Sy y
    return Ak, Bk @ N.Sy, N.Su @ Ck, N.Su @ Dk @ N.Sy


def _solve_dgkf(A, B, C, D, nw, ncon, nz, nmeas, gamma, normal: _Normalized | None = None):
    """Central suboptimal controller by the general Glover-Doyle formulas (ZDG 1996, Theorem 17.1)."""
    N = _normalize(A, B, C, D, nw, ncon, nz, nmeas) if normal is None else normal
    try:
        ric = _riccati_pair(N, gamma)
    except _Infeasible as exc:
        if exc.ric is None:
            raise
        ric = _psd_projected(exc.ric)  # contested: the caller verifies the controller
    return _dgkf_controller(N, gamma, ric)


_SOLVERS = {"slycot": _solve_slycot, "dgkf": _solve_dgkf}


def _closed_loop_ok(A, B, C, D, nw, ncon, nz, nmeas, K) -> bool:
    """Cheap admissibility test used during bisection: the closed loop is stable."""
    Ak, Bk, Ck, Dk = K
    n, nk = A.shape[0], Ak.shape[0]
    B2, C2, D22 = B[:, nw:], C[nz:], D[nz:, nw:]
    Mw = np.eye(ncon) - Dk @ D22
    try:
        Z = np.linalg.inv(Mw)
    except np.linalg.LinAlgError:
        return False
    ZDk = Z @ Dk
    Acl = np.empty((n + nk, n + nk))
    Acl[:n, :n] = A + B2 @ ZDk @ C2
    Acl[:n, n:] = B2 @ Z @ Ck
    Acl[n:, :n] = Bk @ (C2 + D22 @ ZDk @ C2)
    Acl[n:, n:] = Ak + Bk @ D22 @ Z @ Ck
    if not np.all(np.isfinite(Acl)):
        return False
    return bool(_abscissa(Acl) < 0)


def _psd_part(M: np.ndarray) -> np.ndarray:
    """The nearest positive semidefinite matrix to a symmetric ``M`` (negative eigenvalues set to zero)."""
    if not M.size:
        return M
    e, V = np.linalg.eigh(M)
    return (V * np.maximum(e, 0.0)) @ V.T


def _psd_projected(ric: _Riccati) -> _Riccati:
    """``ric`` with ``X`` and ``Y`` projected onto the positive semidefinite cone, which moves a solution that is
    zero in exact arithmetic and slightly indefinite by rounding back to zero."""
    return _Riccati(X=_psd_part(ric.X), Y=_psd_part(ric.Y), R=ric.R, Rt=ric.Rt, rho=ric.rho,
                    indicators=ric.indicators)


def _verified(A, B, C, D, dims, K, gamma: float) -> bool:
    """Whether ``K`` stabilizes ``P`` and ``||Fl(P, K)||_inf < gamma`` is certified: the upper end of the bracket
    of :func:`helirobust.robust.norms.hinf_norm` lies below gamma (a proof that gamma is achievable)."""
    nw, ncon, nz, nmeas = dims
    try:
        cl = lft_lower_data((A, B, C, D), K, nmeas=nmeas, ncon=ncon)
    except NumericalError:
        return False
    if not all(np.all(np.isfinite(M)) for M in cl):
        return False
    if _abscissa(cl[0]) >= 0:
        return False
    try:
        return bool(hinf_norm(cl, tol=1e-6).upper < gamma)
    except NumericalError:
        return False


def _settle(A, B, C, D, dims, normal: _Normalized, gamma: float, ric: _Riccati | None) -> bool:
    """Settle a contested existence test at ``gamma`` by building a controller and verifying it.

    The central controller from the Riccati solutions (each projected onto the positive semidefinite cone, which
    moves a solution that is zero in exact arithmetic back to zero), then SLICOT ``SB10AD``'s; gamma is feasible
    if either is verified by :func:`_verified`. A verified controller proves feasibility, so the search never
    reports a gamma_opt above a gamma where one exists; a contested gamma where neither verifies is infeasible.
    """
    candidates = []
    if ric is not None:
        candidates.append(lambda: _dgkf_controller(normal, gamma, _psd_projected(ric)))
    candidates.append(lambda: _solve_slycot(A, B, C, D, *dims, gamma))
    for build in candidates:
        try:
            K = build()
        except (_Infeasible, NumericalError, np.linalg.LinAlgError):
            continue
        if _verified(A, B, C, D, dims, K, gamma):
            return True
    return False


# ---------------------------------------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------------------------------------
def _continuous_data(P: GeneralizedPlant, balance: bool):
    A, B, C, D, dt = abcd(P.system, field="P.system")
    if dt > 0:
        A, B, C, D = bilinear_to_continuous(A, B, C, D, dt)
    if balance and A.shape[0]:
        A, B, C, _ = ss_balance(A, B, C)
    return A, B, C, D, dt


def _controller_ss(Ak, Bk, Ck, Dk, dt, P: GeneralizedPlant) -> control.StateSpace:
    if dt > 0:
        Ak, Bk, Ck, Dk = bilinear_to_discrete(Ak, Bk, Ck, Dk, dt)
    nk = Ak.shape[0]
    return named_ss(Ak, Bk, Ck, Dk, dt, inputs=P.y, outputs=P.u,
                    states=[f"xK{i}" for i in range(nk)] if nk else None, name="K")


def _verify(P: GeneralizedPlant, Kss: control.StateSpace, gamma: float, dt: float, norm_tol: float):
    """Closed loop ``Fl(P, K)``, its spectral abscissa and H-infinity norm, and why it fails (None if it passes:
    stable, and the norm within ``gamma`` to the norm's tolerance plus an absolute one for designs at the floor
    of a gamma_opt of (near) zero)."""
    CL = P.close(Kss)
    sa = spectral_abscissa(CL)
    if not sa < -(1e-12 if dt == 0 else 1e-13):
        return CL, sa, None, (f"verification failed: the closed loop Fl(P, K) at gamma = {gamma:.6g} is not stable "
                              f"({'max |pole| - 1' if dt else 'max Re(pole)'} = {sa:.3g}); try a larger gamma_rel")
    try:
        nr = hinf_norm(CL, tol=norm_tol)
    except NumericalError as exc:  # e.g. stable by the threshold above, not by the norm's own stability test
        return CL, sa, None, f"verification failed at gamma = {gamma:.6g}: {exc}; try a larger gamma_rel"
    if not nr.value <= gamma * (1.0 + 10 * norm_tol) + _GAMMA_ATOL * 1e-4 * max(1.0, gamma):
        return CL, sa, nr, (f"verification failed: ||Fl(P, K)||_inf = {nr.value:.6g} exceeds gamma = {gamma:.6g} "
                            "(both solvers, and up to 0.5 % above); try a larger gamma_rel")
    return CL, sa, nr, None


def hinf_suboptimal(P: GeneralizedPlant, gamma: float, *, method: Method = "slycot",
                    balance: bool = True) -> control.StateSpace:
    """One suboptimal solve: a controller with ``||Fl(P, K)||_inf < gamma``, or :class:`SynthesisError`.

    No assumption checks and no verification (see :func:`hinfsyn` for those).
    """
    if method not in _SOLVERS:
        raise InputError("method", f"must be 'slycot' or 'dgkf', got {method!r}")
    A, B, C, D, dt = _continuous_data(P, balance)
    try:
        K = _SOLVERS[method](A, B, C, D, P.nw, P.ncon, P.nz, P.nmeas, float(gamma))
    except _Infeasible as exc:
        raise SynthesisError(f"no stabilizing controller achieves gamma = {gamma:.6g} ({exc})") from None
    return _controller_ss(*K, dt, P)


def _check_param(name: str, value, lo: float | None = None, lo_strict=True, hi: float | None = None):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(name, f"must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(name, f"must be finite, got {v}")
    if lo is not None and (v <= lo if lo_strict else v < lo):
        raise InputError(name, f"must be {'>' if lo_strict else '>='} {lo}, got {v}")
    if hi is not None and v >= hi:
        raise InputError(name, f"must be < {hi}, got {v}")
    return v


def hinfsyn(P: GeneralizedPlant, *, gamma: float | None = None, gamma_rel: float = 1.05, rtol: float = 1e-4,
            gamma_min: float | None = None, gamma_max: float | None = None, time_limit_s: float = 60.0,
            method: Method = "slycot", balance: bool = True, norm_tol: float = 1e-6) -> HinfResult:
    """H-infinity synthesis: optimal gamma by the existence-test search, final design at ``gamma_rel *
    gamma_opt``, verified.

    Parameters
    ----------
    P : GeneralizedPlant
        Continuous or discrete generalized plant.
    gamma : float, optional
        Design at this fixed gamma (one solve, no search); ``gamma_opt`` is then reported as ``gamma``.
    gamma_rel : float
        Back-off factor of the final design, ``>= 1`` (default 1.05).
    rtol : float
        Relative tolerance of the gamma search: stops when ``hi/lo - 1 <= rtol`` (at least 1e-12).
    gamma_min, gamma_max : float, optional
        Search range (like MATLAB's GAMRANGE). Default: from the feedthrough lower bound up to ``1e8``
        times ``max(1, bound)``; exceeding ``gamma_max`` raises :class:`SynthesisError`.
    time_limit_s : float
        Hard limit on the whole synthesis (s), checked after every solve.
    method : {"slycot", "dgkf"}
        Solver of the controller at the final gamma (see the module docstring); the gamma search uses the
        existence test of Theorem 17.1 with either.
    balance : bool
        Balance the plant's states before solving.
    norm_tol : float
        Relative tolerance of the verification norm.

    Returns
    -------
    HinfResult

    Raises
    ------
    AssumptionError
        A1-A4 fails (before any solve).
    SynthesisError
        No stabilizing controller in the search range, or the verification fails.
    TimeLimitError
        The time limit was exceeded.
    """
    t0 = time.perf_counter()
    if not isinstance(P, GeneralizedPlant):
        raise InputError("P", f"must be a GeneralizedPlant, got {type(P).__name__}")
    if method not in _SOLVERS:
        raise InputError("method", f"must be 'slycot' or 'dgkf', got {method!r}")
    gamma_rel = _check_param("gamma_rel", gamma_rel, 1.0, lo_strict=False)
    rtol = _check_param("rtol", rtol, 0.0, hi=1.0)
    if rtol < 1e-12:
        raise InputError("rtol", f"must be at least 1e-12 (gamma cannot be resolved below rounding), got {rtol:g}")
    time_limit_s = _check_param("time_limit_s", time_limit_s, 0.0)
    if gamma is not None:
        gamma = _check_param("gamma", gamma, 0.0)

    checks = check_assumptions(P)
    t_assump = time.perf_counter() - t0

    A, B, C, D, dt = _continuous_data(P, balance)
    solve = _SOLVERS[method]
    dims = (P.nw, P.ncon, P.nz, P.nmeas)
    normal = _normalize(A, B, C, D, *dims)
    history: list[tuple[float, bool]] = []
    solves = 0

    indicators: dict[float, tuple[float, ...]] = {}
    settled: list[float] = []  # contested gammas that a verified controller showed feasible
    signed: dict[float, tuple[int, float]] = {}  # infeasible gamma -> (indicator, its negative value)
    n_secant = [0]  # two-sided secant steps taken (at most 8, then the other rules)
    strict = [False]  # after a failed acceptance: a gamma is feasible only with a verified controller
    last_kept: list = ["", 0]  # which end of the bracket the last steps kept, and how many times in a row

    def check_time():
        if time.perf_counter() - t0 > time_limit_s:
            lo_s = max((h for h, ok in history if not ok), default=float("nan"))
            hi_s = min((h for h, ok in history if ok), default=float("nan"))
            raise TimeLimitError(f"H-infinity synthesis exceeded its time limit of {time_limit_s:g} s after "
                                 f"{solves} gamma tests (gamma bracket [{lo_s:.6g}, {hi_s:.6g}]); raise "
                                 "time_limit_s, relax rtol, or reduce the plant order")

    def feasible(g: float) -> bool:
        """The existence test of Theorem 17.1 at ``g``; a contested verdict is settled by a verified controller."""
        nonlocal solves
        check_time()
        solves += 1
        try:
            ric = _riccati_pair(normal, g)
        except _Infeasible as exc:
            ok = bool(exc.contested) and _settle(A, B, C, D, dims, normal, g, exc.ric)
            if ok:
                settled.append(g)
            elif exc.signed is not None:
                signed[g] = exc.signed
            history.append((g, ok))
            return ok
        if strict[0] and not _settle(A, B, C, D, dims, normal, g, ric):
            history.append((g, False))
            return False
        history.append((g, True))
        indicators[g] = ric.indicators
        return True

    def design(g: float):
        """A controller at ``g`` by the chosen method, accepted only if it stabilizes ``P``."""
        nonlocal solves
        check_time()
        solves += 1
        try:
            K = solve(A, B, C, D, *dims, g, normal=normal)
            ok = _closed_loop_ok(A, B, C, D, *dims, K)
        except _Infeasible:
            K, ok = None, False
        history.append((g, ok))
        return K if ok else None

    def next_gamma(lo: float, hi: float, stalled: bool) -> tuple[float, str]:
        """Geometric bisection, or a safeguarded step to the extrapolated optimum.

        Every feasible test returns indicators of how far each existence condition is from failing
        (:data:`_INDICATORS`); :func:`_threshold_estimate` extrapolates them to gamma_opt from the smallest
        feasible gammas. The next gamma is that estimate nudged to the feasible side, or, once the estimate is
        within rtol of the upper end, a point rtol below it to close the bracket. An estimate outside the
        bracket, or a stalled search, falls back to bisection, so the search never takes more steps than
        bisection plus a few.
        """
        g_bis = (math.sqrt(lo * hi) if lo > 0 else hi / 4.0), "bisect"
        if lo <= 0:
            return g_bis
        # gamma_opt is where the first condition fails: the largest of the estimates, each of one condition
        sec, coupled = _secant_estimate(lo, hi)
        ext = None if stalled or coupled else _threshold_estimate(sorted(indicators.items())[:3])
        if ext is not None and not lo < ext < hi:
            ext = None
        if sec is None and ext is None:
            return g_bis
        # After a coupling failure at lo, X and Y exist and are PSD at lo, hence on all of (lo, hi) (each holds
        # on an interval [gamma_X, inf), ZDG 1996 Sec. 17.1): only the coupling can fail there, and its pole
        # model through both ends is the estimate, not the one-sided extrapolations of every indicator.
        root, kind = (sec, "secant") if ext is None or (sec is not None and sec >= ext) else (ext, "interp")
        if hi / root - 1.0 <= rtol:
            g, kind = hi / (1.0 + 0.9 * rtol), "close"
        else:
            g = root * (1.0 + 0.5 * rtol)
        if not (lo < g < hi):
            return g_bis
        return g, kind

    def _secant_estimate(lo: float, hi: float) -> tuple[float | None, bool]:
        """The zero of the indicator that failed at ``lo`` (signed, negative there) by the secant through
        ``(lo, f_lo)`` and ``(hi, f_hi)``, with Illinois' halving of an end kept twice (regula falsi with the
        Illinois modification: superlinear, never stalling at one end); None without such a pair. For a
        coupling failure, the pole model of :func:`_coupling_root` when it has its three points (then the
        second value is True)."""
        if lo not in signed or hi not in indicators or n_secant[0] >= 8:
            return None, False
        k, f_lo = signed[lo]
        f_hi = indicators[hi][k]
        if not (math.isfinite(f_lo) and math.isfinite(f_hi) and f_lo < 0.0 < f_hi):
            return None, False
        if k == 2:  # the coupling failed at lo: its pole model through lo and the two smallest feasible gammas
            feas = sorted(g for g in indicators if g > lo)[:2]
            root = _coupling_root([(lo, f_lo)] + [(g, indicators[g][2]) for g in feas], lo, hi)
            if root is not None:
                n_secant[0] += 1
                return root, True
        side = "lo" if last_kept[0] == "lo" else "hi"
        if last_kept[1] >= 2:  # the same end kept twice: halve its value (Illinois)
            if side == "lo":
                f_lo *= 0.5 ** (last_kept[1] - 1)
            else:
                f_hi *= 0.5 ** (last_kept[1] - 1)
        n_secant[0] += 1
        root = lo - f_lo * (hi - lo) / (f_hi - f_lo)
        lo_s, hi_s = lo + 1e-3 * (hi - lo), hi - 1e-3 * (hi - lo)
        return min(max(root, lo_s), hi_s), False

    def close_bracket(lo: float, hi: float) -> tuple[float, float]:
        """Close ``[lo, hi]`` (``lo`` infeasible, ``hi`` feasible) to ``hi/lo - 1 <= rtol``.

        Interpolation is switched off for good, leaving plain bisection, after 6 interpolation steps, after two
        in a row that land infeasible (the estimate overshoots), or after a closing step that lands feasible
        (the estimate was off by more than rtol): at most a few solves more than bisection."""
        stalled = False
        n_interp = 0
        misses = 0
        n_secant[0] = 0
        last_kept[:] = ["", 0]
        while hi / max(lo, 1e-300) - 1.0 > rtol:
            stalled = stalled or n_interp >= 6 or misses >= 2
            g, kind = next_gamma(lo, hi, stalled)
            ok = feasible(g)
            kept = "lo" if ok else "hi"  # the end that did not move
            last_kept[:] = [kept, last_kept[1] + 1 if last_kept[0] == kept else 1]
            if ok:
                hi = g
            else:
                lo = g
            if kind == "interp":
                n_interp += 1
                misses = 0 if ok else misses + 1
            elif kind == "close" and ok:
                stalled = True
        return lo, hi

    t1 = time.perf_counter()
    bound = normal.bound  # feedthrough_gamma_bound(P), from the normalized continuous plant
    if gamma is not None:
        gamma_opt = gamma
        gamma_lower = bound
        design_gamma = gamma
    else:
        lo = max(bound, 0.0 if gamma_min is None else _check_param("gamma_min", gamma_min, 0.0, lo_strict=False))
        gmax = (1e8 * max(1.0, bound)) if gamma_max is None else _check_param("gamma_max", gamma_max, 0.0)
        if gmax <= lo:
            raise InputError("gamma_max", f"must exceed the lower end of the search ({lo:.6g}), got {gmax:.6g}")
        g = min(gmax, max(1.0, 2.0 * lo))
        floor_hit = False
        if feasible(g):
            hi = g
            # gamma_opt (near) zero: after five feasible steps down, one test at the floor max(lo (1 + rtol),
            # _GAMMA_ATOL g) settles it (on python-control's testHinfsyn plant a perfect controller exists, and
            # dividing by 4 would never end)
            floor = max(lo * (1.0 + rtol), _GAMMA_ATOL * g)
            steps = 0
            while True:  # search down for an infeasible point
                g = hi / 4.0
                if steps == 5 and floor < g:
                    if feasible(floor):
                        hi, floor_hit = floor, True
                    else:
                        lo = floor
                    break
                if g <= lo:
                    break
                steps += 1
                if feasible(g):
                    hi = g
                else:
                    lo = g
                    break
        else:
            lo = max(lo, g)
            hi = None
            while hi is None:
                if g >= gmax:
                    raise SynthesisError(
                        f"no stabilizing controller with gamma <= {gmax:.6g}: the problem is infeasible or badly "
                        "scaled; check the weights (units and magnitudes) or raise gamma_max")
                g = min(gmax, 4.0 * g)
                if feasible(g):
                    hi = g
                else:
                    lo = g
        if not floor_hit:
            lo, hi = close_bracket(lo, hi)
        gamma_opt, gamma_lower = hi, lo
        design_gamma = gamma_rel * gamma_opt
    t_bis = time.perf_counter() - t1
    t_final = t_ver = 0.0

    def final(design_gamma: float):
        """The controller at ``design_gamma`` and its independent verification in the plant's own time domain:
        ``(Kss, CL, sa, nr, err, method, gamma)``, ``err`` None when verified. If neither verifies, the other
        solver at the same gamma, then both a little higher: SB10AD and the central controller of the existence
        test round differently on badly conditioned plants (e.g. D-scaled ones, where the achieved norm jumps by
        1e-3 between gammas 1e-6 apart); the design gamma moves up by at most 0.5 %."""
        nonlocal solves, t_final, t_ver
        t_final0 = time.perf_counter()
        K = design(design_gamma)
        if K is not None:
            Kss = _controller_ss(*K, dt, P)
        t_final += time.perf_counter() - t_final0
        if K is None:
            if gamma is not None:
                raise SynthesisError(f"no stabilizing controller achieves gamma = {gamma:.6g} (the feedthrough "
                                     f"bound is {bound:.6g}); try a larger gamma or let hinfsyn search (gamma=None)")
            return None, None, None, None, (
                f"the final solve at gamma = {design_gamma:.6g} failed although gamma_opt = {gamma_opt:.6g} was "
                "feasible: numerical trouble; try the other method or a larger gamma_rel"), method, design_gamma
        t2 = time.perf_counter()
        CL, sa, nr, err = _verify(P, Kss, design_gamma, dt, norm_tol)
        method_used = method
        if err is not None:
            other = "dgkf" if method == "slycot" else "slycot"
            attempts = [(design_gamma, other)] + [(design_gamma * f, m) for f in (1.0005, 1.002, 1.005)
                                                  for m in (method, other)]
            for g_try, m_try in attempts:
                solves += 1
                try:
                    K2 = _SOLVERS[m_try](A, B, C, D, *dims, g_try, normal=normal)
                    ok2 = _closed_loop_ok(A, B, C, D, *dims, K2)
                except (_Infeasible, NumericalError, np.linalg.LinAlgError):
                    ok2 = False
                history.append((g_try, ok2))
                if not ok2:
                    continue
                Kss2 = _controller_ss(*K2, dt, P)
                CL2, sa2, nr2, err2 = _verify(P, Kss2, g_try, dt, norm_tol)
                if err2 is None:
                    Kss, CL, sa, nr, err, method_used, design_gamma = Kss2, CL2, sa2, nr2, None, m_try, g_try
                    break
        t_ver += time.perf_counter() - t2
        return Kss, CL, sa, nr, err, method_used, design_gamma

    Kss, CL, sa, nr, err, method_used, design_gamma = final(design_gamma)
    if err is not None and gamma is None and not floor_hit:
        # Acceptance: gamma_opt stands only if a controller near it is verified. None was: the existence test
        # passed a gamma that no closed loop achieves (or the solvers failed there). The search resumes above
        # the failed design gamma with every feasible verdict proven by a verified controller (_settle).
        t1 = time.perf_counter()
        strict[0] = True
        indicators.clear()
        signed.clear()
        lo, hi = design_gamma * 1.005, None
        g = lo
        while hi is None and g < gmax:
            g = min(gmax, 2.0 * g)
            if feasible(g):
                hi = g
            else:
                lo = g
        if hi is not None:
            lo, hi = close_bracket(lo, hi)
            gamma_opt, gamma_lower = hi, lo
            t_bis += time.perf_counter() - t1
            Kss, CL, sa, nr, err, method_used, design_gamma = final(gamma_rel * gamma_opt)
    if err is not None:
        raise SynthesisError(err)
    stable, within = True, True
    if gamma is None and nr.value < gamma_lower * (1.0 - 10 * norm_tol):
        raise SynthesisError(f"inconsistent search: the controller achieves ||Fl(P, K)||_inf = {nr.value:.6g}, below "
                             f"gamma = {gamma_lower:.6g} that the existence test declared infeasible (rounding in "
                             "badly scaled Riccati equations, e.g. very small noise weights, or a gamma_min above the "
                             "optimum); rescale the weights or the plant's units, or lower gamma_min")
    ks = spectral_abscissa(Kss)
    hchecks = HinfChecks(
        assumptions=checks, closed_loop_stable=stable, closed_loop_spectral_abscissa=sa, achieved_norm=nr.value,
        achieved_norm_peak_rad_s=nr.peak_frequency_rad_s, norm_within_gamma=within,
        controller_stable=bool(ks < 0), controller_order=Kss.nstates,
        time_domain="discrete" if dt > 0 else "continuous",
    )
    timing = HinfTiming(total_s=time.perf_counter() - t0, assumptions_s=t_assump, bisection_s=t_bis,
                        final_s=t_final, verification_s=t_ver, solves=solves)
    return HinfResult(controller=Kss, closed_loop=CL, gamma_opt=gamma_opt, gamma_lower=gamma_lower,
                      gamma=design_gamma, checks=hchecks, timing=timing, method=method_used, dt=dt,
                      iterations=solves, history=tuple(history), plant=P)
