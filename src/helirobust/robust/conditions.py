"""Frequency-domain verification of a mixed-sensitivity design: the closed-loop maps against their weights.

The loop is rebuilt from the plant ``G`` and the controller ``K`` by name with python-control's
``interconnect``::

    e = r - y_t          (y_t: the tracked outputs of G)
    u_K = K [e; y_x]     (y_x: the extra measurements, if any)
    u_G = u_K + d        (d: an input disturbance, used to break the loop at the plant input)

and evaluated on a frequency grid:

* ``S = (r -> e)``, ``KS = (r -> u_K)``, ``T = (r -> y_t)``. When K measures only the errors these are the
  usual ``(I + G K)^-1``, ``K S`` and ``G K S``; with extra measurements they are the closed-loop maps that
  the mixed-sensitivity plant weights;
* one check per weighted map, keyed by its role (:data:`ROLES`): ``"S"``, ``sigma_max(S) < sigma_max(W1^-1)``;
  ``"KS"``, ``sigma_max(KS) < sigma_max(W2^-1)``; ``"T"``, ``sigma_max(T) < sigma_max(W3^-1)``. Each is
  evaluated "as stated" (without gamma) and "scaled" (``< gamma sigma_max(W^-1)``, which
  ``||W S||_inf <= gamma`` guarantees): a bool, the worst margin
  ``min_w 20 log10(sigma_max(W^-1) / sigma_max(S))`` in dB and the frequency where it is tightest. With
  gamma > 1 a bound holds in general only scaled, so both are reported (Skogestad & Postlethwaite,
  Multivariable Feedback Control, 2nd ed., Sec. 9.3);
* the controller's singular values, poles, stability and order;
* loop crossover: the input loop ``L_i = S_i^-1 - I`` (``S_i = (d -> u_G)``) with the frequency where
  ``sigma_max(L_i)`` first falls through 1, and for each plant input the loop-at-a-time gain with the other
  loops closed, ``l_k = t_kk / (1 - t_kk)`` with ``T_i = (d -> -u_K)``: its gain crossover, phase there and
  phase margin (Skogestad & Postlethwaite, Multivariable Feedback Control, 2nd ed., Sec. 2.4 and 9.2);
* closed-loop bandwidth: ``w_B`` where ``sigma_max(S)`` first crosses ``1/sqrt(2)`` from below and ``w_BT``
  where ``sigma_max(T)`` last crosses ``1/sqrt(2)`` from above (Skogestad & Postlethwaite, Sec. 2.4.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Sequence

import control
import numpy as np

from helirobust.errors import InputError
from helirobust.robust.freqresp import default_grid, freqresp, sigma, singular_values, ss_data
from helirobust.robust.hinf import HinfResult
from helirobust.robust.mixsyn import MixsynSpec, channel_weight
from helirobust.robust.norms import is_stable
from helirobust.robust.plant import named_ss, reorder
from helirobust.robust.signal_based import SignalBasedSpec
from helirobust.robust.loopshaping_plant import LoopShapingSpec

__all__ = [
    "ROLES",
    "Role",
    "ConditionCheck",
    "LoopCrossover",
    "ControllerReport",
    "ConditionReport",
    "loop_conditions",
    "conditions_from_result",
    "crossing",
]


#: Which closed-loop map a check bounds: the sensitivity S = (r -> e), the control sensitivity KS = (r -> u)
#: or the complementary sensitivity T = (r -> y_t), each by the inverse of its weight (W1, W2, W3).
Role = Literal["S", "KS", "T"]
#: The roles in check order.
ROLES: tuple[Role, ...] = ("S", "KS", "T")
#: The bound each role checks, in words.
_BOUNDS: dict[str, str] = {"S": "sigma_max(S) < sigma_max(W1^-1)", "KS": "sigma_max(KS) < sigma_max(W2^-1)",
                           "T": "sigma_max(T) < sigma_max(W3^-1)"}


@dataclass(frozen=True)
class ConditionCheck:
    """One singular-value bound checked over the frequency grid.

    Attributes
    ----------
    role : {"S", "KS", "T"}
        The closed-loop map the check bounds (:data:`ROLES`).
    bound : str
        The bound in words, e.g. ``"sigma_max(S) < sigma_max(W1^-1)"``.
    satisfied : bool
        The bound as stated (without gamma) holds at every grid frequency.
    worst_margin_db : float
        ``min_w 20 log10(sigma_max(W^-1) / sigma_max(F))`` (dB); positive when satisfied.
    frequency_rad_s : float
        Where that minimum occurs (rad/s).
    gamma : float
        The design gamma used for the scaled bound (1.0 when none was given).
    satisfied_scaled : bool
        ``sigma_max(F) < gamma sigma_max(W^-1)`` at every grid frequency.
    worst_margin_scaled_db : float
        ``worst_margin_db + 20 log10(gamma)`` (same frequency).
    """

    role: Role
    bound: str
    satisfied: bool
    worst_margin_db: float
    frequency_rad_s: float
    gamma: float
    satisfied_scaled: bool
    worst_margin_scaled_db: float

    @property
    def name(self) -> str:
        """A label naming the role and the bound, e.g. ``"S bound: sigma_max(S) < sigma_max(W1^-1)"``."""
        return f"{self.role} bound: {self.bound}"


@dataclass(frozen=True)
class LoopCrossover:
    """Loop-at-a-time crossover at one plant input (the other loops closed).

    Attributes
    ----------
    channel : str
        Plant input name.
    crossover_rad_s : float
        First frequency where ``|l_k|`` falls through 1 (rad/s); ``nan`` when it does not cross on the grid.
    phase_deg : float
        Phase of ``l_k`` there (deg, in (-360, 0] for the usual lagging loop).
    phase_margin_deg : float
        ``180 + phase``, wrapped to (-180, 180] (deg).
    """

    channel: str
    crossover_rad_s: float
    phase_deg: float
    phase_margin_deg: float


@dataclass(frozen=True)
class ControllerReport:
    """The controller's order, poles and singular values.

    Attributes
    ----------
    order : int
    poles : numpy.ndarray of complex
    stable : bool
    max_pole_magnitude : float
        Largest ``|pole|`` (rad/s for continuous controllers; 0 for a static one).
    sigma : numpy.ndarray, shape (nf, min(ny, nu))
        Singular values over the grid.
    """

    order: int
    poles: np.ndarray
    stable: bool
    max_pole_magnitude: float
    sigma: np.ndarray


@dataclass(frozen=True)
class ConditionReport:
    """Frequency-domain verification of a tracking loop.

    Attributes
    ----------
    omega : numpy.ndarray
        Frequency grid (rad/s).
    tracked, measured, controls : tuple of str
        Tracked outputs, controller inputs (errors then extra measurements), plant inputs.
    sigma_S, sigma_KS, sigma_T : numpy.ndarray, shape (nf,)
        ``sigma_max`` of S, KS and T.
    sigma_W1inv, sigma_W2inv, sigma_W3inv : numpy.ndarray or None
        ``sigma_max(W^-1) = 1 / sigma_min(W)`` of each given weight.
    checks : tuple of ConditionCheck
        One per weight given, in the order of :data:`ROLES`.
    controller : ControllerReport
    closed_loop_stable : bool
    closed_loop_poles : numpy.ndarray of complex
    sigma_L : numpy.ndarray, shape (nf, ncon)
        Singular values of the input loop ``L_i``.
    loop_crossover_rad_s : float
        First frequency where ``sigma_max(L_i)`` falls through 1 (nan if none).
    crossovers : tuple of LoopCrossover
        Per plant input.
    bandwidth_S_rad_s, bandwidth_T_rad_s : float
        ``w_B`` and ``w_BT`` (nan when not crossed on the grid).
    peak_S, peak_T : float
        ``max_w sigma_max(S)`` and ``max_w sigma_max(T)`` on the grid.
    gamma : float or None
    """

    omega: np.ndarray
    tracked: tuple[str, ...]
    measured: tuple[str, ...]
    controls: tuple[str, ...]
    sigma_S: np.ndarray
    sigma_KS: np.ndarray
    sigma_T: np.ndarray
    sigma_W1inv: np.ndarray | None
    sigma_W2inv: np.ndarray | None
    sigma_W3inv: np.ndarray | None
    checks: tuple[ConditionCheck, ...]
    controller: ControllerReport
    closed_loop_stable: bool
    closed_loop_poles: np.ndarray
    sigma_L: np.ndarray
    loop_crossover_rad_s: float
    crossovers: tuple[LoopCrossover, ...]
    bandwidth_S_rad_s: float
    bandwidth_T_rad_s: float
    peak_S: float
    peak_T: float
    gamma: float | None

    def summary(self) -> dict:
        """JSON-ready summary: each check (bool and margins in dB), crossovers, bandwidths, controller, stability.

        The frequency-wise arrays are left out (they are attributes of the report).
        """
        return {
            "gamma": self.gamma,
            "checks": [{"role": c.role, "name": c.name, "satisfied": c.satisfied, "worst_margin_db": c.worst_margin_db,
                        "frequency_rad_s": c.frequency_rad_s, "satisfied_scaled": c.satisfied_scaled,
                        "worst_margin_scaled_db": c.worst_margin_scaled_db} for c in self.checks],
            "closed_loop_stable": self.closed_loop_stable,
            "loop_crossover_rad_s": self.loop_crossover_rad_s,
            "crossovers": [{"channel": c.channel, "crossover_rad_s": c.crossover_rad_s, "phase_deg": c.phase_deg,
                            "phase_margin_deg": c.phase_margin_deg} for c in self.crossovers],
            "bandwidth_S_rad_s": self.bandwidth_S_rad_s, "bandwidth_T_rad_s": self.bandwidth_T_rad_s,
            "peak_S": self.peak_S, "peak_T": self.peak_T,
            "controller": {"order": self.controller.order, "stable": self.controller.stable,
                           "poles": [complex(p) for p in self.controller.poles],
                           "max_pole_magnitude": self.controller.max_pole_magnitude},
            "tracked": list(self.tracked), "measured": list(self.measured), "controls": list(self.controls),
            "omega_range_rad_s": [float(self.omega[0]), float(self.omega[-1])],
        }

    def check(self, role: Role) -> ConditionCheck:
        """The check of one role (``"S"``, ``"KS"`` or ``"T"``).

        Raises
        ------
        KeyError
            When no check of that role was made (its weight was not given) or ``role`` is not one of
            :data:`ROLES`.
        """
        for c in self.checks:
            if c.role == role:
                return c
        made = ", ".join(c.role for c in self.checks) or "none"
        raise KeyError(f"no check of role {role!r} (roles are {', '.join(ROLES)}; checks made: {made})")


def crossing(omega: np.ndarray, y: np.ndarray, level: float, *, direction: str = "down",
             which: str = "first") -> float:
    """Frequency where ``y`` crosses ``level``, interpolated linearly in log-log coordinates.

    Parameters
    ----------
    omega : numpy.ndarray
        Increasing frequencies (rad/s).
    y : numpy.ndarray
        Positive magnitudes at ``omega``.
    level : float
        Crossing level.
    direction : {"down", "up"}
        ``"down"``: from ``>= level`` to ``< level``; ``"up"``: from ``< level`` to ``>= level``.
    which : {"first", "last"}

    Returns
    -------
    float
        The frequency (rad/s), or ``nan`` when there is no such crossing.
    """
    y = np.asarray(y, dtype=float)
    above = y >= level
    if direction == "down":
        idx = np.flatnonzero(above[:-1] & ~above[1:])
    else:
        idx = np.flatnonzero(~above[:-1] & above[1:])
    if idx.size == 0:
        return math.nan
    k = int(idx[0] if which == "first" else idx[-1])
    with np.errstate(divide="ignore", invalid="ignore"):
        l0, l1 = np.log(max(y[k], 1e-300)), np.log(max(y[k + 1], 1e-300))
        f = (math.log(level) - l0) / (l1 - l0) if l1 != l0 else 0.0
    f = min(max(f, 0.0), 1.0)
    return float(math.exp(math.log(omega[k]) + f * (math.log(omega[k + 1]) - math.log(omega[k]))))


def _inv_sigma(W, omega) -> np.ndarray | None:
    if W is None:
        return None
    H = freqresp(W, omega)
    sv = np.linalg.svd(H, compute_uv=False)
    with np.errstate(divide="ignore"):
        return 1.0 / sv[:, -1]


def _check(role: Role, sF: np.ndarray, sWinv: np.ndarray, omega: np.ndarray, gamma: float | None) -> ConditionCheck:
    with np.errstate(divide="ignore", invalid="ignore"):
        margin = 20.0 * np.log10(sWinv / sF)
    margin = np.where(np.isnan(margin), np.inf, margin)
    k = int(np.argmin(margin))
    g = 1.0 if gamma is None else float(gamma)
    worst = float(margin[k])
    scaled = worst + 20.0 * math.log10(g)
    return ConditionCheck(role=role, bound=_BOUNDS[role], satisfied=bool(worst > 0), worst_margin_db=worst,
                          frequency_rad_s=float(omega[k]), gamma=g, satisfied_scaled=bool(scaled > 0),
                          worst_margin_scaled_db=scaled)


def loop_conditions(G: control.StateSpace, K: control.StateSpace, *, tracked: Sequence[str],
                    extra_measurements: Sequence[str] = (), W1=None, W2=None, W3=None, gamma: float | None = None,
                    omega=None) -> ConditionReport:
    """Verify a tracking loop ``u = K [r - y_t; y_x]`` around ``G`` over a frequency grid.

    Parameters
    ----------
    G : control.StateSpace
        Named plant; all inputs are controls, outputs include ``tracked`` and ``extra_measurements``.
    K : control.StateSpace
        Controller with inputs ``["e_<t>" for t in tracked] + extra_measurements`` (the names
        :func:`helirobust.robust.mixsyn.mixsyn_plant` gives) and outputs named as ``G``'s inputs.
    tracked : sequence of str
        Tracked outputs of ``G`` (the subset that S, KS and T refer to).
    extra_measurements : sequence of str
        Further outputs of ``G`` measured by ``K``.
    W1, W2, W3 : weight, optional
        Weights as accepted by :func:`helirobust.robust.mixsyn.mixsyn_plant` (W1, W3 on the tracked channels,
        W2 on the controls); a check is made for each weight given.
    gamma : float, optional
        Design gamma for the scaled checks.
    omega : array_like, optional
        Frequency grid (rad/s); default: :func:`helirobust.robust.freqresp.default_grid` over G, K and the
        weights.

    Returns
    -------
    ConditionReport
    """
    if not isinstance(G, control.StateSpace):
        G = control.ss(G)
    if not isinstance(K, control.StateSpace):
        raise InputError("K", f"must be a named control.StateSpace, got {type(K).__name__}")
    tracked = tuple(tracked)
    extras = tuple(extra_measurements)
    controls = tuple(G.input_labels)
    measured = tuple(f"e_{t}" for t in tracked) + extras
    dt = ss_data(G)[4]
    kdt = ss_data(K)[4]
    if abs(dt - kdt) > 1e-12 * max(1.0, dt):
        raise InputError("K", f"sample time {kdt} differs from the plant's {dt}")
    Gs = reorder(G, list(controls), list(tracked) + list(extras), field_name="G")
    Ks = reorder(K, list(measured), list(controls), field_name="K")
    nt, nx, nu = len(tracked), len(extras), len(controls)
    W1s = channel_weight(W1, tracked, "W1", dt)
    W2s = channel_weight(W2, controls, "W2", dt)
    W3s = channel_weight(W3, tracked, "W3", dt)

    uG = [f"__uG{i}" for i in range(nu)]
    uK = [f"__uK{i}" for i in range(nu)]
    d = [f"__d{i}" for i in range(nu)]
    yt = [f"__yt{i}" for i in range(nt)]
    yx = [f"__yx{i}" for i in range(nx)]
    r = [f"__r{i}" for i in range(nt)]
    e = [f"__e{i}" for i in range(nt)]
    a, b, c, dd, _ = ss_data(Gs)
    gblk = named_ss(a, b, c, dd, dt, inputs=uG, outputs=yt + yx, name="G")
    a, b, c, dd, _ = ss_data(Ks)
    kblk = named_ss(a, b, c, dd, dt, inputs=e + yx, outputs=uK, name="K")
    err = named_ss([], [], [], np.hstack([np.eye(nt), -np.eye(nt)]), dt, inputs=r + yt, outputs=e, name="err")
    inj = named_ss([], [], [], np.hstack([np.eye(nu), np.eye(nu)]), dt, inputs=uK + d, outputs=uG, name="inj")
    ins = r + d
    outs = e + uK + yt + uG
    loop = control.interconnect([gblk, kblk, err, inj], inplist=ins, outlist=outs, inputs=ins, outputs=outs,
                                name="loop")
    La, Lb, Lc, Ld, _ = ss_data(loop)
    if omega is None:
        extra = [w for w in (W1s, W2s, W3s) if w is not None]
        omega = default_grid(Gs, Ks, *extra, (La, Lb, Lc, Ld, dt))
    omega = np.asarray(omega, dtype=float)
    H = freqresp((La, Lb, Lc, Ld, dt), omega)
    ie = slice(0, nt)
    iuK = slice(nt, nt + nu)
    iyt = slice(nt + nu, 2 * nt + nu)
    iuG = slice(2 * nt + nu, 2 * nt + 2 * nu)
    jr = slice(0, nt)
    jd = slice(nt, nt + nu)
    sS = singular_values(H[:, ie, jr])[:, 0]
    sKS = singular_values(H[:, iuK, jr])[:, 0]
    sT = singular_values(H[:, iyt, jr])[:, 0]
    Ti = -H[:, iuK, jd]
    Si = H[:, iuG, jd]
    eye = np.eye(nu)
    with np.errstate(all="ignore"):
        Lin = np.linalg.solve(Si, np.broadcast_to(eye, Si.shape)) - eye
    finite = np.all(np.isfinite(Lin), axis=(1, 2))
    sL = np.full((omega.size, nu), np.nan)
    if finite.any():
        sL[finite] = singular_values(Lin[finite])
    loop_wc = crossing(omega, np.nan_to_num(sL[:, 0], nan=np.inf), 1.0, direction="down")
    crossovers = []
    for k, ch in enumerate(controls):
        t = Ti[:, k, k]
        with np.errstate(all="ignore"):
            lk = t / (1.0 - t)
        mag = np.abs(lk)
        wc = crossing(omega, np.nan_to_num(mag, nan=np.inf), 1.0, direction="down")
        if math.isnan(wc):
            crossovers.append(LoopCrossover(ch, math.nan, math.nan, math.nan))
            continue
        ph = np.unwrap(np.angle(lk))
        # phase referenced to its low-frequency value in (-360, 0]
        ph = ph - 2 * np.pi * np.ceil(ph[0] / (2 * np.pi))
        phase = float(np.degrees(np.interp(math.log(wc), np.log(omega), ph)))
        pm = (180.0 + phase + 180.0) % 360.0 - 180.0
        crossovers.append(LoopCrossover(ch, wc, phase, pm))

    poles_cl = np.linalg.eigvals(La) if La.size else np.zeros(0, dtype=complex)
    cl_stable = is_stable((La, Lb, Lc, Ld, dt))
    kp = Ks.poles() if Ks.nstates else np.zeros(0, dtype=complex)
    kmag = (float(np.max(np.abs(np.log(kp.astype(complex))) / dt)) if dt > 0 else float(np.max(np.abs(kp)))) \
        if kp.size else 0.0
    ctrl = ControllerReport(order=Ks.nstates, poles=np.asarray(kp), stable=is_stable(Ks), max_pole_magnitude=kmag,
                            sigma=sigma(Ks, omega))
    s1, s2, s3 = _inv_sigma(W1s, omega), _inv_sigma(W2s, omega), _inv_sigma(W3s, omega)
    checks = []
    if s1 is not None:
        checks.append(_check("S", sS, s1, omega, gamma))
    if s2 is not None:
        checks.append(_check("KS", sKS, s2, omega, gamma))
    if s3 is not None:
        checks.append(_check("T", sT, s3, omega, gamma))
    lvl = 1.0 / math.sqrt(2.0)
    return ConditionReport(
        omega=omega, tracked=tracked, measured=measured, controls=controls, sigma_S=sS, sigma_KS=sKS, sigma_T=sT,
        sigma_W1inv=s1, sigma_W2inv=s2, sigma_W3inv=s3, checks=tuple(checks), controller=ctrl,
        closed_loop_stable=cl_stable, closed_loop_poles=poles_cl, sigma_L=sL, loop_crossover_rad_s=loop_wc,
        crossovers=tuple(crossovers), bandwidth_S_rad_s=crossing(omega, sS, lvl, direction="up"),
        bandwidth_T_rad_s=crossing(omega, sT, lvl, direction="down", which="last"),
        peak_S=float(np.max(sS)), peak_T=float(np.max(sT)), gamma=gamma,
    )


def conditions_from_result(result: HinfResult, omega=None) -> ConditionReport:
    """:func:`loop_conditions` for a design on a plant built by :func:`helirobust.robust.mixsyn.mixsyn_plant`.

    The plant, tracked outputs, extra measurements and weights come from ``result.plant.spec``; gamma is the
    design gamma.
    """
    spec = result.plant.spec
    if isinstance(spec, LoopShapingSpec):  # no bounds on S, KS, T: the loop as it is
        return loop_conditions(spec.G, result.controller, tracked=spec.tracked,
                               extra_measurements=spec.measurements, gamma=result.gamma, omega=omega)
    if isinstance(spec, SignalBasedSpec):  # S and KS bounds from the error and control weights
        return loop_conditions(spec.G, result.controller, tracked=spec.tracked,
                               extra_measurements=spec.measurements, W1=spec.We, W2=spec.Wu,
                               gamma=result.gamma, omega=omega)
    if not isinstance(spec, MixsynSpec):
        raise InputError("result.plant", "was not built by mixsyn_plant or signal_based_plant; call "
                         "loop_conditions with G, K, tracked and the weights")
    return loop_conditions(spec.G, result.controller, tracked=spec.tracked,
                           extra_measurements=spec.extra_measurements, W1=spec.W1, W2=spec.W2, W3=spec.W3,
                           gamma=result.gamma, omega=omega)
