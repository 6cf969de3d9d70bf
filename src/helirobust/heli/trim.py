"""Trim of the nonlinear model in hover and steady straight flight.

A trim point is an equilibrium of :func:`helirobust.heli.model.rhs` in which the helicopter flies a straight
line at constant velocity: body rates zero, attitude and flapping constant, heading psi = 0 (north; the
model without wind does not depend on heading, and with wind the direction of travel is taken relative to
the nose). The flight condition is the ground speed ``speed`` (m/s, horizontal), the direction of travel
relative to the nose ``direction`` (0 deg forward, 90 deg to the right, 180 deg backward), and the climb
rate ``climb`` (m/s, positive up).

Unknowns (8): roll and pitch angles, the two flapping angles and the four controls. Equations (8): the
translational and rotational accelerations and the two flapping rates. Both are scaled (unknowns by their
typical sizes, equations by g, g/R and 1/tau_e) and solved by Levenberg-Marquardt least squares
(:func:`scipy.optimize.least_squares`, MINPACK). The solution is continued from hover in steps of at most
2 m/s (and 1 m/s of climb, and 2 m/s of wind), so that trims at neighbouring speeds lie on the same branch
and the trim is continuous in speed.

Errors: a trim that does not converge, or one that needs a control beyond its actuator limit, raises
:class:`helirobust.errors.TrimError` saying which; a linear airframe raises
:class:`helirobust.errors.UnsupportedError`. A converged trim outside the model's validity (advance ratio
mu >= 0.15 [G15], or a low-speed descent near the vortex-ring state where momentum theory fails) is
returned with ``within_validity = False`` and a note saying why, or raises with ``strict=True``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..errors import InputError, TrimError, UnsupportedError
from .airframe import Airframe
from .model import N_STATES, Environment, _rhs_kernel, rotor_outputs
from .signals import INPUTS, NONLINEAR_STATES

__all__ = [
    "TrimPoint",
    "trim",
    "parse_direction",
    "equilibrium_residual",
    "body_velocity",
    "MU_VALIDITY",
    "DEFAULT_TOL",
]

#: Advance ratio up to which [G15]'s model is valid (about 19 m/s for the X-Cell at Omega R = 129.4 m/s).
MU_VALIDITY = 0.15
#: Advance ratio past which no trim is tried: conventional rotors stay below about 0.5 (retreating-blade stall;
#: Leishman, *Principles of Helicopter Aerodynamics*, 2nd ed., sec. 5.2).
MU_ENVELOPE = 0.5
#: Largest ratio of the main rotor's largest thrust to the weight for which a trim is tried. Rotorcraft lift a
#: few times their weight at most (the X-Cell 60: 2.6); a weight below 1/100 of the rotor's thrust is a
#: mistyped mass (grams for kilograms, say), and the search would run for many seconds before failing.
MAX_THRUST_TO_WEIGHT = 100.0
#: Largest accepted scaled residual of a trim (the issue's hover requirement is 1e-8).
DEFAULT_TOL = 1e-8

_DIRECTIONS = {"forward": 0.0, "lateral": 90.0, "right": 90.0, "backward": 180.0, "left": -90.0}

_I = {n: i for i, n in enumerate(NONLINEAR_STATES)}
#: States whose derivatives vanish at a trim point (position moves at the flight velocity).
_EQUILIBRIUM_STATES = tuple(n for n in NONLINEAR_STATES if n not in ("x", "y", "z"))
_EQ_IDX = np.array([_I[n] for n in _EQUILIBRIUM_STATES])
#: Equations solved by trim (the kinematic ones vanish identically with zero body rates).
_SOLVED_IDX = np.array([_I[n] for n in ("u", "v", "w", "p", "q", "r", "Bc", "Bs")])
#: Typical sizes of the unknowns [phi, theta, Bc, Bs, delta_e, delta_c, delta_a, delta_p] (rad).
_UNKNOWN_SCALE = np.array([0.1, 0.1, 0.01, 0.01, 0.1, 0.01, 0.01, 0.1])


@dataclass(frozen=True)
class TrimPoint:
    """A trimmed flight condition of a nonlinear airframe.

    Attributes
    ----------
    airframe : str
        Name of the airframe.
    x : numpy.ndarray (14,)
        Trim state, ordered as :data:`~helirobust.heli.signals.NONLINEAR_STATES` (position 0, psi 0).
    u : numpy.ndarray (4,)
        Trim inputs (rad), ordered as :data:`~helirobust.heli.signals.INPUTS`.
    states, inputs : dict
        The same, keyed by name.
    residual : float
        Euclidean norm of the scaled state derivative at the trim (every state but position): translational
        accelerations over g, angular accelerations over g/R_mr, Euler-angle rates in rad/s, flapping rates
        times tau_e.
    thrust_N : float
        Main-rotor thrust (N).
    speed : float
        Horizontal ground speed (m/s).
    direction_deg : float
        Direction of travel relative to the nose (deg; 0 forward, 90 right).
    climb : float
        Climb rate (m/s, positive up).
    mass : float
        Mass used (kg).
    inflow_ratio, induced_velocity, advance_ratio, airspeed : float
        Main-rotor lambda_0 (-), v_i (m/s), mu (-), and the air speed (m/s).
    tail_thrust_N, torque_Nm, power_W : float
        Tail-rotor thrust (N), main-rotor torque (N m) and power (W).
    within_validity : bool
        False when the condition is outside the model's validity; ``validity_note`` says why.
    validity_note : str
    env : Environment
        Environment of the trim.
    evaluations : int
        Model evaluations used.
    """

    airframe: str
    x: np.ndarray
    u: np.ndarray
    states: dict
    inputs: dict
    residual: float
    thrust_N: float
    speed: float
    direction_deg: float
    climb: float
    mass: float
    inflow_ratio: float
    induced_velocity: float
    advance_ratio: float
    airspeed: float
    tail_thrust_N: float
    torque_Nm: float
    power_W: float
    within_validity: bool
    validity_note: str
    env: Environment
    evaluations: int

    def summary(self) -> dict:
        """JSON-ready dict of the trim (arrays as lists, env as its fields)."""
        return {
            "airframe": self.airframe, "speed": self.speed, "direction_deg": self.direction_deg,
            "climb": self.climb, "mass": self.mass, "states": dict(self.states), "inputs": dict(self.inputs),
            "residual": self.residual, "thrust_N": self.thrust_N, "inflow_ratio": self.inflow_ratio,
            "induced_velocity": self.induced_velocity, "advance_ratio": self.advance_ratio,
            "airspeed": self.airspeed, "tail_thrust_N": self.tail_thrust_N, "torque_Nm": self.torque_Nm,
            "power_W": self.power_W, "within_validity": self.within_validity, "validity_note": self.validity_note,
            "env": {"rho": self.env.rho, "g": self.env.g, "wind_ned": list(self.env.wind_ned)},
        }


def parse_direction(direction: str | float) -> float:
    """Direction of travel in degrees from ``"forward"``, ``"lateral"`` (= ``"right"``), ``"backward"``,
    ``"left"`` or a number of degrees (0 forward, 90 right)."""
    if isinstance(direction, str):
        key = direction.strip().lower()
        if key in _DIRECTIONS:
            return _DIRECTIONS[key]
        try:
            value = float(key)
        except ValueError:
            raise InputError("direction", f"expected {', '.join(_DIRECTIONS)} or degrees, got {direction!r}") from None
    elif isinstance(direction, bool) or not isinstance(direction, (int, float, np.integer, np.floating)):
        raise InputError("direction", f"expected a name or degrees, got {direction!r}")
    else:
        value = float(direction)
    if not math.isfinite(value):
        raise InputError("direction", f"must be finite, got {direction!r}")
    return value


def _dcm(phi: float, theta: float, psi: float) -> np.ndarray:
    """ZYX direction-cosine matrix, body to NED."""
    cph, sph, cth, sth, cps, sps = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                    math.cos(psi), math.sin(psi))
    return np.array([
        [cth * cps, sph * sth * cps - cph * sps, cph * sth * cps + sph * sps],
        [cth * sps, sph * sth * sps + cph * cps, cph * sth * sps - sph * cps],
        [-sth, sph * cth, cph * cth],
    ])


def body_velocity(phi: float, theta: float, speed: float, direction_deg: float, climb: float) -> np.ndarray:
    """Body-axis velocity (u, v, w) (m/s) of a helicopter heading north with attitude (phi, theta) that
    moves horizontally at ``speed`` towards ``direction_deg`` (from the nose) and climbs at ``climb``."""
    chi = math.radians(direction_deg)
    v_ned = np.array([speed * math.cos(chi), speed * math.sin(chi), -climb])
    return _dcm(phi, theta, 0.0).T @ v_ned


def _scales(airframe: Airframe, env: Environment) -> np.ndarray:
    """Per-state divisors of the derivative for the scaled residual."""
    s = np.ones(N_STATES)
    s[[_I["u"], _I["v"], _I["w"]]] = env.g
    s[[_I["p"], _I["q"], _I["r"]]] = env.g / airframe.main_rotor.R
    tau_e = 16.0 / (airframe.flapping.gamma_fb * airframe.main_rotor.Omega)
    s[[_I["Bc"], _I["Bs"]]] = 1.0 / tau_e
    return s


def equilibrium_residual(x, u, airframe: Airframe, env: Environment | None = None) -> float:
    """Scaled residual of an equilibrium: the norm of ``rhs`` (position rates excluded) divided per state
    by g (translational), g/R_mr (rotational), 1 rad/s (Euler angles) and 1/tau_e (flapping)."""
    env = Environment() if env is None else env
    xdot = _rhs_kernel(np.asarray(x, dtype=float), np.asarray(u, dtype=float), airframe._vector, env.to_vector())
    scaled = xdot / _scales(airframe, env)
    return float(np.linalg.norm(scaled[_EQ_IDX]))


def _state(z: np.ndarray, speed: float, direction_deg: float, climb: float) -> np.ndarray:
    x = np.zeros(N_STATES)
    phi, theta = z[0], z[1]
    x[0:3] = body_velocity(phi, theta, speed, direction_deg, climb)
    x[_I["phi"]] = phi
    x[_I["theta"]] = theta
    x[_I["Bc"]] = z[2]
    x[_I["Bs"]] = z[3]
    return x


def _solve(airframe: Airframe, env: Environment, speed: float, direction_deg: float, climb: float,
           z0: np.ndarray, counter: list[int]) -> tuple[np.ndarray, float]:
    pvec, evec = airframe._vector, env.to_vector()
    scale = _scales(airframe, env)[_SOLVED_IDX]

    def residuals(xi: np.ndarray) -> np.ndarray:
        counter[0] += 1
        z = xi * _UNKNOWN_SCALE
        xdot = _rhs_kernel(_state(z, speed, direction_deg, climb), np.ascontiguousarray(z[4:]), pvec, evec)
        r = xdot[_SOLVED_IDX] / scale
        return np.where(np.isfinite(r), r, 1e6)

    sol = least_squares(residuals, z0 / _UNKNOWN_SCALE, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                        max_nfev=4000)
    return sol.x * _UNKNOWN_SCALE, float(np.linalg.norm(sol.fun))


def _check_weight(airframe: Airframe, env: Environment, speed: float, climb: float) -> None:
    """Refuse, before any search, a mass that no trim can carry (a quick necessary check).

    The main rotor's thrust is clipped at ``T_max = C_T_max rho pi R^2 (Omega R)^2`` (:mod:`helirobust.heli.model`);
    the other surfaces and the fuselage carry at most their stall or drag force ``0.5 rho V^2 S`` each, with
    ``V`` bounded by the ground speed, climb rate, wind and the rotor's largest induced velocity. A weight above
    their sum cannot be carried. A weight below ``T_max / MAX_THRUST_TO_WEIGHT`` is not a helicopter of this
    rotor.

    Raises
    ------
    TrimError
        Naming ``mass.m``, the weight and the bound it breaks.
    """
    mr, m = airframe.main_rotor, airframe.mass.m
    area = math.pi * mr.R ** 2
    t_max = mr.C_T_max * env.rho * area * (mr.Omega * mr.R) ** 2
    weight = m * env.g
    v_induced = math.sqrt(t_max / (2.0 * env.rho * area * mr.eta_w))
    v_air = math.hypot(speed, climb) + float(np.linalg.norm(env.wind_ned)) + v_induced
    f = airframe.fuselage
    surfaces = (airframe.horizontal_stabilizer.S + airframe.vertical_fin.S + f.S_x + f.S_y + f.S_z)
    carried = t_max + 0.5 * env.rho * v_air ** 2 * surfaces
    if weight > carried:
        raise TrimError(f"mass.m: {m:g} kg weighs {weight:.4g} N, more than '{airframe.name}' can carry: its main "
                        f"rotor's largest thrust is {t_max:.4g} N (C_T_max rho pi R^2 (Omega R)^2) and its other "
                        f"surfaces add at most {carried - t_max:.3g} N here; no trim exists")
    if weight * MAX_THRUST_TO_WEIGHT < t_max:
        raise TrimError(f"mass.m: {m:g} kg weighs {weight:.3g} N, less than 1/{MAX_THRUST_TO_WEIGHT:g} of the "
                        f"largest thrust of the main rotor of '{airframe.name}' ({t_max:.4g} N): not a mass this "
                        "rotor can trim (rotorcraft lift a few times their weight); check the unit (kg)")


def _initial_guess(airframe: Airframe, env: Environment) -> np.ndarray:
    """Hover estimate: collective from blade-element/momentum theory for T = m g, the rest zero."""
    mr = airframe.main_rotor
    vtip = mr.Omega * mr.R
    sigma = mr.n_blades * mr.c / (math.pi * mr.R)
    ct = airframe.mass.m * env.g / (env.rho * vtip ** 2 * math.pi * mr.R ** 2)
    lam = math.sqrt(abs(ct) / (2.0 * mr.eta_w))
    theta0 = 3.0 * (2.0 * ct / (mr.a * sigma) + 0.5 * lam)
    return np.array([0.0, 0.0, 0.0, 0.0, theta0, 0.0, 0.0, 0.0])


def trim(airframe: Airframe, speed: float = 0.0, direction: str | float = "forward", climb: float = 0.0,
         mass: float | None = None, env: Environment | None = None, *, tol: float = DEFAULT_TOL,
         strict: bool = False, start: "TrimPoint | None" = None) -> TrimPoint:
    """Trim a nonlinear airframe in hover or steady straight flight.

    Parameters
    ----------
    airframe : Airframe
        A nonlinear airframe (``kind == "nonlinear"``).
    speed : float
        Horizontal ground speed (m/s), >= 0. [G15]'s model is valid to advance ratio 0.15 (19 m/s for the X-Cell).
    direction : {"forward", "lateral", "right", "backward", "left"} or float
        Direction of travel relative to the nose, degrees clockwise seen from above (0 forward, 90 right).
    climb : float
        Climb rate (m/s, positive up).
    mass : float, optional
        Mass override (kg); inertias are kept.
    env : Environment, optional
        Defaults to ISA sea level, no wind. With wind, ``speed`` stays the ground speed.
    tol : float
        Largest accepted scaled residual (:attr:`TrimPoint.residual`).
    strict : bool
        Raise :class:`UnsupportedError` instead of flagging a trim outside the model's validity.
    start : TrimPoint, optional
        A trim of a nearby airframe at the same condition (e.g. the nominal one, when re-trimming at perturbed
        parameters): the solve starts from its attitude, flapping and controls at the full condition, instead
        of from the hover estimate continued in speed steps. The result is accepted by the same residual test.

    Returns
    -------
    TrimPoint

    Raises
    ------
    UnsupportedError
        For a linear (identified) airframe, or with ``strict`` outside the validity range.
    InputError
        On a negative or non-finite speed, a bad direction, climb or mass.
    TrimError
        When the solve does not converge, or the trim needs a control beyond its limit (naming which); at once,
        before any search, for a mass the main rotor cannot carry or a weight below 1/100 of its largest thrust
        (naming ``mass.m``).
    """
    if not isinstance(airframe, Airframe):
        raise InputError("airframe", f"expected an Airframe, got {type(airframe).__name__}")
    if airframe.kind != "nonlinear":
        raise UnsupportedError(
            "airframe", f"'{airframe.name}' is a hover-only identified linear model: it has no nonlinear "
                        "equations to trim and its hover trim controls are not published; its identified hover "
                        f"model comes from linearize (helirobust linearize --airframe {airframe.name}); trim needs "
                        "a nonlinear airframe such as xcell60")
    speed = _finite("speed", speed)
    if speed < 0.0:
        raise InputError("speed", f"must be >= 0 (use direction to fly backward or sideways), got {speed:g}")
    vtip = airframe.main_rotor.Omega * airframe.main_rotor.R
    if speed > MU_ENVELOPE * vtip:  # fail fast, before a search that cannot converge
        raise InputError("speed", f"{speed:g} m/s is advance ratio {speed / vtip:.3g} for the {vtip:.0f} m/s rotor tip "
                                  f"speed, outside any helicopter envelope (mu <= {MU_ENVELOPE}; the model is valid "
                                  f"to mu {MU_VALIDITY}, {MU_VALIDITY * vtip:.0f} m/s)")
    climb = _finite("climb", climb)
    direction_deg = parse_direction(direction)
    if mass is not None:
        airframe = airframe.with_mass(mass)
    env = Environment() if env is None else env
    if not isinstance(env, Environment):
        raise InputError("env", f"expected an Environment, got {type(env).__name__}")
    _check_weight(airframe, env, speed, climb)

    wind = np.asarray(env.wind_ned)
    n_steps = max(1, math.ceil(speed / 2.0), math.ceil(abs(climb) / 1.0), math.ceil(float(np.linalg.norm(wind)) / 2.0))
    counter = [0]
    z = _initial_guess(airframe, Environment(rho=env.rho, g=env.g))
    if start is not None:
        if not isinstance(start, TrimPoint):
            raise InputError("start", f"expected a TrimPoint, got {type(start).__name__}")
        z = np.array([start.states["phi"], start.states["theta"], start.states["Bc"], start.states["Bs"],
                      *start.u], dtype=float)
        n_steps = 0
        z, _ = _solve(airframe, env, speed, direction_deg, climb, z, counter)
    for k in range(1, n_steps + 1):
        s = k / n_steps
        env_k = Environment(rho=env.rho, g=env.g, wind_ned=tuple(s * wind))
        z, _ = _solve(airframe, env_k, s * speed, direction_deg, s * climb, z, counter)

    x = _state(z, speed, direction_deg, climb)
    u = np.ascontiguousarray(z[4:])
    residual = equilibrium_residual(x, u, airframe, env)
    condition = _describe(speed, direction_deg, climb)
    if not math.isfinite(residual) or residual > tol:
        xdot = _rhs_kernel(x, u, airframe._vector, env.to_vector()) / _scales(airframe, env)
        worst = _EQUILIBRIUM_STATES[int(np.nanargmax(np.abs(np.nan_to_num(xdot[_EQ_IDX], nan=np.inf))))]
        raise TrimError(
            f"trim of '{airframe.name}' did not converge for {condition}: scaled residual {residual:.3g} > {tol:.0e} "
            f"after {counter[0]} model evaluations, largest in the '{worst}' equation; the condition is probably "
            f"beyond what the airframe can fly (try a lower speed or climb rate)")

    limits = airframe.input_limits()
    beyond = []
    for name, value in zip(INPUTS, u):
        lo, hi = limits[name]
        if value < lo:
            beyond.append(f"{name} = {value:.4f} rad is below its lower limit {lo:g} rad")
        elif value > hi:
            beyond.append(f"{name} = {value:.4f} rad is above its upper limit {hi:g} rad")
    if beyond:
        raise TrimError(f"trim of '{airframe.name}' for {condition} needs a control beyond its limit: "
                        f"{'; '.join(beyond)} (actuators block of the airframe file)")

    ro = rotor_outputs(x, u, airframe, env)
    airspeed = float(np.linalg.norm(ro.airspeed_body))
    notes = []
    if ro.advance_ratio >= MU_VALIDITY:
        notes.append(f"advance ratio {ro.advance_ratio:.3f} >= {MU_VALIDITY} (air speed {airspeed:.1f} m/s at tip "
                     f"speed {ro.tip_speed:.1f} m/s): outside the validity of the model [G15]")
    v_h = math.sqrt(airframe.mass.m * env.g / (2.0 * env.rho * math.pi * airframe.main_rotor.R ** 2))
    horizontal_air = math.hypot(ro.airspeed_body[0], ro.airspeed_body[1])
    descent_air = ro.axial_ratio * ro.tip_speed
    if descent_air > 0.5 * v_h and horizontal_air < v_h:
        notes.append(f"descent rate {descent_air:.1f} m/s through the rotor exceeds half the hover induced "
                     f"velocity ({0.5 * v_h:.1f} m/s) at low speed: near the vortex-ring state, where momentum "
                     "theory does not hold")
    if ro.inflow_regularized:
        notes.append("momentum theory has no inflow solution here (axial flight at almost zero thrust); the "
                     "regularized inflow of the model was used")
    note = "; ".join(notes)
    if note and strict:
        raise UnsupportedError("speed", f"trim of '{airframe.name}' for {condition}: {note}")

    xr = x.copy()
    xr.flags.writeable = False
    ur = u.copy()
    ur.flags.writeable = False
    return TrimPoint(
        airframe=airframe.name, x=xr, u=ur,
        states={n: float(v) for n, v in zip(NONLINEAR_STATES, x)},
        inputs={n: float(v) for n, v in zip(INPUTS, u)},
        residual=residual, thrust_N=ro.thrust_N, speed=speed, direction_deg=direction_deg, climb=climb,
        mass=airframe.mass.m, inflow_ratio=ro.inflow_ratio, induced_velocity=ro.induced_velocity,
        advance_ratio=ro.advance_ratio, airspeed=airspeed, tail_thrust_N=ro.tail_thrust_N,
        torque_Nm=ro.torque_Nm, power_W=ro.power_W, within_validity=not note, validity_note=note, env=env,
        evaluations=counter[0],
    )


def _finite(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(name, f"expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(name, f"must be finite, got {value!r}")
    return v


def _describe(speed: float, direction_deg: float, climb: float) -> str:
    if speed == 0.0 and climb == 0.0:
        return "hover"
    parts = []
    if speed:
        parts.append(f"{speed:g} m/s at {direction_deg:g} deg from the nose")
    if climb:
        parts.append(f"climb {climb:g} m/s")
    return ", ".join(parts)
