"""The helicopter's multi-parameter uncertain plant: airframe parameters plus unmodelled actuator dynamics.

One function, :func:`multi_parameter_plant`, builds the uncertain linear model used by the robust analyses and
by mu-synthesis (:mod:`helirobust.heli.mu_design`):

* **Real parameters** (default: mass ``mass.m``, roll and pitch inertias ``inertia.I_xx``, ``inertia.I_yy``,
  hub stiffness ``main_rotor.K_beta``, stabilizer-bar Lock number ``flapping.gamma_fb``, which sets the
  flapping time constant ``tau_e = 16 / (gamma_fb Omega)`` [G15 Eq. 15.17], each +-20 %): the affine model from
  re-trimmed linearizations of the helicopter layer's parameter uncertainty (``build_uncertain_model``), each
  term factored to its numerical rank at the relative tolerance ``rank_rtol`` (a real block ``delta_i I_ri``
  per parameter).
* **Unmodelled dynamics at the plant input**: ``G (I + W_I Delta_I)`` with a full complex ``Delta_I``
  (``||Delta_I||_inf <= 1``) over the controls, input-multiplicative uncertainty (Skogestad & Postlethwaite 2005,
  Sec. 7.4 and 8.2.3), ``W_I(s) = (tau s + r0) / ((tau / r_inf) s + 1)`` with ``r0`` the low-frequency gain
  uncertainty (default 5 %), ``r_inf = 2`` (a lag past 90 degrees makes ``|S - 1|`` reach 2) and the smallest
  ``tau`` for which ``|W_I(j omega)| >= |S_k(j omega) / S_0(j omega) - 1|`` on a dense grid for the servo ``S_k``
  with its natural frequency scaled by ``1 - servo_range``, 1 and ``1 + servo_range``, each with and without a
  transport delay ``delay_s`` (default 0: none; the 100 Hz flight computer's sample and hold delays the
  commands by half a sample on average, a sample with its computation). The nonlinear simulator
  has servos (second order, ``servo_wn`` = 36 rad/s, ``servo_zeta`` = 0.5 [G15, 'Actuators']; the published
  swashplate lead-lag ``(s/servo_zero + 1)/(s/servo_pole + 1)`` only when asked for):

  - ``servos=False`` (default): the linear model has **no servos** (rigid body and flapping only), ``S_0 = 1``,
    and the weight covers the whole servo with its lead-lag and the bandwidth range (default +-30 %): about
    100 % uncertainty from 10 rad/s on.
  - ``servos=True``: the **nominal servos are in the model** (:func:`servo_bank` in series with the controls,
    the servos of ``plant.servos = true`` designs), ``S_0`` is the nominal second-order servo and the weight
    covers only the bandwidth spread (the published X-Cell builds' 36 and 38.2 rad/s support +-10 %) and the
    low-frequency gain error: 14 % at 20 rad/s for +-10 %.

The result keeps named signals: the plant's inputs and outputs as the subsystem's linearization, the Delta
channels ``<element>[i]`` and ``unmodelled[i]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import control
import numpy as np

from ..errors import InputError
from ..robust import uncertain as unc
from ..robust.structure import BlockStructure
from ..robust.uncertain import UDynamic, UncertainSystem
from .airframe import Airframe, load_airframe
from .parameter_uncertainty import UncertainModel, build_uncertain_model, fit_uncertain_model

__all__ = [
    "DEFAULT_PARAMETERS",
    "UNMODELLED",
    "UnmodelledWeight",
    "MultiUncertainPlant",
    "servo_model",
    "servo_bank",
    "unmodelled_dynamics_weight",
    "multi_parameter_plant",
]

#: Default uncertain parameters and their relative half ranges.
DEFAULT_PARAMETERS: Mapping[str, float] = {
    "mass.m": 0.2, "inertia.I_xx": 0.2, "inertia.I_yy": 0.2, "main_rotor.K_beta": 0.2, "flapping.gamma_fb": 0.2,
}
#: Name of the unmodelled-dynamics block.
UNMODELLED = "unmodelled"
#: Dense grid (rad/s) on which the weight is checked to cover the servo family.
_COVER_OMEGA = np.logspace(-2, 4, 601)


def servo_model(airframe: Airframe, wn_scale: float = 1.0, *, lag: bool = True) -> control.TransferFunction:
    """Swashplate servo of the simulator, ``wn^2 / (s^2 + 2 zeta wn s + wn^2)``, with the lead-lag
    ``(s/zero + 1)/(s/pole + 1)`` unless ``lag=False``, the natural frequency scaled by ``wn_scale``
    [G15, 'Actuators']."""
    act = airframe.actuators
    if act is None:
        raise InputError("airframe", f"'{airframe.name}' has no actuator block (servos)")
    wn = act.servo_wn * wn_scale
    second = control.tf([wn * wn], [1.0, 2.0 * act.servo_zeta * wn, wn * wn])
    if not lag:
        return second
    return second * control.tf([1.0 / act.servo_zero, 1.0], [1.0 / act.servo_pole, 1.0])


def servo_bank(airframe: Airframe, controls, *, field: str = "plant.servos") -> control.StateSpace:
    """The airframe's servos, one per control, as one named state-space system: ``wn^2/(s^2 + 2 zeta wn s +
    wn^2)``, the swashplate servo (``servo_wn``, ``servo_zeta``) on the collective and cyclics and the tail
    servo (``tail_servo_wn``, ``tail_servo_zeta``) on ``delta_p`` [G15, 'Actuators'], the servos of the
    nonlinear loop (:mod:`helirobust.heli.flight`) without the optional lead-lag.

    Inputs the commands and outputs the servo positions, both named as ``controls`` (rad); states
    ``servo_<control>`` (position, rad) and ``servo_rate_<control>`` (rad/s) per control. ``field`` names the
    setting in the error when the airframe has no actuator block.
    """
    a = airframe.actuators
    if a is None:
        raise InputError(field, f"airframe {airframe.name!r} has no actuator block")
    controls = [str(c) for c in controls]
    m = len(controls)
    # servo i: x1' = x2, x2' = wn^2 (c - x1) - 2 zeta wn x2; the output is x1
    A, B, C = np.zeros((2 * m, 2 * m)), np.zeros((2 * m, m)), np.zeros((m, 2 * m))
    for i, c in enumerate(controls):
        wn, z = (a.tail_servo_wn, a.tail_servo_zeta) if c == "delta_p" else (a.servo_wn, a.servo_zeta)
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i], A[2 * i + 1, 2 * i + 1] = -wn ** 2, -2 * z * wn
        B[2 * i + 1, i] = wn ** 2
        C[i, 2 * i] = 1.0
    return control.ss(A, B, C, np.zeros((m, m)), inputs=controls, outputs=controls,
                      states=[f"servo{k}_{c}" for c in controls for k in ("", "_rate")], name="servos")


@dataclass(frozen=True)
class UnmodelledWeight:
    """The input-multiplicative weight ``W_I(s) = (tau s + r0) / ((tau / r_inf) s + 1)``.

    Attributes
    ----------
    weight : control.StateSpace
        SISO ``W_I`` (applied to every control).
    r0, r_inf : float
        Relative uncertainty at low and at high frequency.
    tau : float
        s; ``|W_I|`` crosses 1 near ``1 / tau`` rad/s.
    servo_range : float
        Relative range of the servo natural frequency covered.
    delay_s : float
        Transport delay covered (s).
    coverage : float
        ``max_k max_omega |S_k(j omega) / S_0(j omega) - 1| / |W_I(j omega)|`` over the servo family (at most 1).
    nominal_servo : bool
        Whether the model has the nominal servo (``S_0``); else ``S_0 = 1``.
    """

    weight: control.StateSpace
    r0: float
    r_inf: float
    tau: float
    servo_range: float
    coverage: float
    nominal_servo: bool = False
    delay_s: float = 0.0

    def describe(self) -> dict:
        return {"form": "(tau s + r0) / ((tau / r_inf) s + 1)", "r0": self.r0, "r_inf": self.r_inf,
                "tau_s": self.tau, "crossover_rad_s": 1.0 / self.tau, "servo_range": self.servo_range,
                "delay_s": self.delay_s,
                "coverage": self.coverage,
                "covers": ("the servo bandwidth spread about the nominal servo of the model" if self.nominal_servo
                           else "the whole servo (the model has none) with its lead-lag and bandwidth range")
                + (f" and a {1000 * self.delay_s:g} ms delay" if self.delay_s > 0 else "")}


def unmodelled_dynamics_weight(airframe: Airframe, *, r0: float = 0.05, r_inf: float = 2.0,
                               servo_range: float = 0.3, nominal_servo: bool = False,
                               delay_s: float = 0.0) -> UnmodelledWeight:
    """The smallest first-order input-multiplicative weight covering the servos (see the module docstring).

    With ``nominal_servo`` the model has the nominal second-order servo (:func:`servo_bank`) and the weight
    covers ``|S_k / S_0 - 1|``, the bandwidth spread only; without, it covers ``|S_k - 1|`` with the lead-lag.
    ``delay_s`` adds each member delayed, ``|S_k e^{-j omega delay_s} / S_0 - 1|``.
    """
    if not (0.0 < r0 < 1.0):
        raise InputError("r0", f"must be in (0, 1), got {r0!r}")
    if not (r_inf > 1.0):
        raise InputError("r_inf", f"must exceed 1, got {r_inf!r}")
    if not (0.0 <= servo_range < 1.0):
        raise InputError("servo_range", f"must be in [0, 1), got {servo_range!r}")
    if not (0.0 <= delay_s <= 0.1):
        raise InputError("delay_s", f"must be in [0, 0.1] s, got {delay_s!r}")
    w = _COVER_OMEGA
    s = 1j * w
    need = np.zeros_like(w)
    S0 = np.ravel(servo_model(airframe, lag=False)(s)) if nominal_servo else 1.0
    for scale in (1.0 - servo_range, 1.0, 1.0 + servo_range):
        S = servo_model(airframe, scale, lag=not nominal_servo)
        for d in ((0.0, delay_s) if delay_s > 0 else (0.0,)):
            need = np.maximum(need, np.abs(np.ravel(S(s)) * np.exp(-s * d) / S0 - 1.0))

    def ratio(tau):
        return float(np.max(need / np.abs((tau * s + r0) / (tau / r_inf * s + 1.0))))

    lo, hi = 1e-6, 10.0
    if ratio(hi) > 1.0:
        raise InputError("r_inf", f"no first-order weight with r_inf = {r_inf:g} covers the servos; raise r_inf")
    for _ in range(80):
        mid = np.sqrt(lo * hi)
        lo, hi = (lo, mid) if ratio(mid) <= 1.0 else (mid, hi)
    tau = hi
    W = control.ss(control.tf([tau, r0], [tau / r_inf, 1.0]))
    return UnmodelledWeight(weight=W, r0=float(r0), r_inf=float(r_inf), tau=float(tau),
                            servo_range=float(servo_range), coverage=ratio(tau), nominal_servo=bool(nominal_servo),
                            delay_s=float(delay_s))


@dataclass(frozen=True)
class MultiUncertainPlant:
    """The uncertain plant of :func:`multi_parameter_plant`.

    Attributes
    ----------
    system : UncertainSystem
        ``G_p = Fu(M, diag(delta_1 I_r1, ..., Delta_I))``: inputs the controls, outputs the subsystem's outputs.
    structure : BlockStructure
        Its Delta: the parameters' real blocks, then the full ``unmodelled`` block (if any).
    model : UncertainModel
        The parameter model (re-trims, fits, validation), at ``rank_rtol``.
    unmodelled : UnmodelledWeight or None
    rank_rtol : float
    servos : bool
        Whether the nominal servos (:func:`servo_bank`) are in series with the controls.
    """

    system: UncertainSystem
    structure: BlockStructure
    model: UncertainModel
    unmodelled: UnmodelledWeight | None
    rank_rtol: float
    servos: bool = False

    def describe(self) -> dict:
        return {"parameters": [p.describe() for p in self.model.parameters],
                "structure": list(self.structure.describe()), "rank_rtol": self.rank_rtol,
                "ranks": {f.name: f.rank for f in self.model.fits},
                "unmodelled": None if self.unmodelled is None else self.unmodelled.describe(),
                "servos_in_linear_model": self.servos}


def multi_parameter_plant(airframe: Airframe | str, params: Mapping[str, float] | None = None, *,
                          speed: float = 0.0, direction: str | float = "forward", climb: float = 0.0,
                          subsystem: str = "lat-long", controls=None, rank_rtol: float = 1e-3,
                          unmodelled: bool = True, r0: float = 0.05, servo_range: float = 0.3,
                          r_inf: float = 2.0, delay_s: float = 0.0, servos: bool = False,
                          model: UncertainModel | None = None, grid=None) -> MultiUncertainPlant:
    """The helicopter's uncertain plant over several airframe parameters and unmodelled actuator dynamics.

    Parameters
    ----------
    airframe : Airframe or str
        A nonlinear airframe (preset name or object).
    params : mapping, optional
        Dotted airframe parameter (or element name) to relative half range; default :data:`DEFAULT_PARAMETERS`.
    speed, direction, climb
        Flight condition of the trim (m/s, deg or "forward", m/s).
    subsystem : {"full", "lat-long", "yaw-heave"}
    controls : sequence of str, optional
        The controls the unmodelled-dynamics block multiplies (default: every input of the subsystem).
    rank_rtol : float
        Relative rank tolerance of each parameter's affine term (smaller singular values are dropped).
    unmodelled : bool
        Add the input-multiplicative unmodelled-dynamics block.
    r0, servo_range, r_inf, delay_s : float
        Of :func:`unmodelled_dynamics_weight`.
    servos : bool
        Put the airframe's nominal servos (:func:`servo_bank`) in series with every input of the model, as
        ``plant.servos = true`` designs have them; the unmodelled-dynamics weight then covers only their spread.
    model : UncertainModel, optional
        A parameter model already built (its sweep is refitted at ``rank_rtol``; saves the re-trims).
    grid : sequence of float, optional
        Deltas of the re-trims (default that of ``build_uncertain_model``: 9 points in [-1, 1]).

    Returns
    -------
    MultiUncertainPlant
    """
    af = load_airframe(airframe) if isinstance(airframe, str) else airframe
    if model is None:
        kw = {} if grid is None else {"grid": tuple(grid)}
        model = build_uncertain_model(af, dict(DEFAULT_PARAMETERS if params is None else params), speed=speed,
                                      direction=direction, climb=climb, subsystem=subsystem, **kw)
    model = fit_uncertain_model(model.sweep, model.subsystem, fit_deltas=model.fits[0].fit_deltas, rtol=rank_rtol)
    U = model.system
    ins = list(U.input_labels)
    ctl = ins if controls is None else [str(c) for c in controls]
    missing = [c for c in ctl if c not in ins]
    if missing:
        raise InputError("controls", f"not inputs of the {model.subsystem} model: {missing} (inputs: {ins})")
    if servos:
        U = unc.series(servo_bank(af, ins, field="servos"), U)
    weight = None
    if unmodelled:
        weight = unmodelled_dynamics_weight(af, r0=r0, r_inf=r_inf, servo_range=servo_range,
                                            nominal_servo=servos, delay_s=delay_s)
        n = len(ctl)
        # inputs [ctl, others] -> (I + W_I Delta_I) on ctl, identity on the others
        others = [c for c in ins if c not in ctl]
        D = UDynamic(UNMODELLED, n, n, weight=weight.weight).as_uncertain()
        Iu = unc.as_uncertain(control.ss([], [], [], np.eye(n)))
        mult = (Iu + D).rename(inputs=ctl, outputs=[f"__in_{c}" for c in ctl])
        if others:
            mult = unc.append(mult, unc.as_uncertain(control.ss([], [], [], np.eye(len(others)))).rename(
                inputs=others, outputs=[f"__in_{c}" for c in others]))
        Gin = U.rename(inputs=[f"__in_{c}" for c in ins]).select(inputs=[f"__in_{c}" for c in (ctl + others)])
        U = unc.series(mult, Gin).rename(inputs=ctl + others)
        U = U.select(inputs=ins)
    return MultiUncertainPlant(system=U, structure=U.structure, model=model, unmodelled=weight,
                               rank_rtol=float(rank_rtol), servos=bool(servos))
