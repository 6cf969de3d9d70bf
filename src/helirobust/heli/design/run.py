"""Running a design: the plant and weights of a :class:`~helirobust.heli.design.config.DesignConfig`,
mixed-sensitivity H-infinity synthesis, the verification of the conditions, and the optional discrete design.

Synthesis: :func:`helirobust.robust.mixsyn.mixsyn_plant` and :func:`helirobust.robust.hinf.hinfsyn`; checks:
:func:`helirobust.robust.conditions.conditions_from_result` (the reference paper's Section 3, Eqs 16-34).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping

import control
import numpy as np

from ...errors import ConfigError, InputError, SynthesisError, TimeLimitError, UnsupportedError
from ...robust.conditions import ConditionCheck, ConditionReport, LoopCrossover, conditions_from_result
from ...robust.hinf import HinfResult, hinfsyn
from ...robust.discretize import discretize
from ...robust.freqresp import ss_data
from ...robust.loopshaping_plant import loopshaping_design
from ...robust.mixsyn import channel_weight, mixsyn_plant
from ...robust.plant import GeneralizedPlant, named_ss, reorder
from ...robust.pole_table import PoleTable, pole_table
from ...robust.signal_based import signal_based_plant
from .. import subsystems
from ..airframe import Airframe, load_airframe
from ..linearize import Linearization, linearize
from ..trim import TrimPoint, trim
from ..flight.velocity_hold import VelocityHold, velocity_hold_law
from ..uncertain_plant import servo_bank
from .config import _ROLES, AirframePlant, DesignConfig, FilePlant
from .plant_file import _sysname

__all__ = ["DiscreteDesign", "DesignResult", "build_model", "build_weights", "synthesize", "run_design", "with_servos"]


def with_servos(G: control.StateSpace, airframe: Airframe) -> control.StateSpace:
    """``G`` with the airframe's servo in series with each control: ``wn^2/(s^2 + 2 zeta wn s + wn^2)``, the
    swashplate servo (``servo_wn``, ``servo_zeta``) on the collective and cyclics and the tail servo
    (``tail_servo_wn``, ``tail_servo_zeta``) on the tail rotor [G15, 'Actuators'], the servos of the
    nonlinear loop (:mod:`helirobust.heli.flight`). States ``servo_<control>`` (position, rad) and
    ``servo_rate_<control>`` are appended after ``G``'s.
    """
    S = servo_bank(airframe, G.input_labels)
    Ag, Bg, Cg, Dg, _ = ss_data(G)
    As, Bs, Cs = (np.asarray(M, dtype=float) for M in (S.A, S.B, S.C))
    controls = list(G.input_labels)
    n, m = Ag.shape[0], len(controls)
    A = np.block([[Ag, Bg @ Cs], [np.zeros((2 * m, n)), As]])
    B = np.vstack([np.zeros((n, m)), Bs])
    C = np.hstack([Cg, Dg @ Cs])
    states = list(G.state_labels) + list(S.state_labels)
    return named_ss(A, B, C, np.zeros_like(Dg), 0.0, inputs=controls, outputs=list(G.output_labels),
                    states=states, name=G.name)

# ---------------------------------------------------------------------------------------------------------
# Building and running
# ---------------------------------------------------------------------------------------------------------
def build_model(config: DesignConfig, parameters: Mapping[str, float] | None = None, *,
                start: TrimPoint | None = None) -> tuple[control.StateSpace, TrimPoint | None, Linearization | None]:
    """The plant model ``G`` the controller is designed on, with its trim point and linearization.

    For an airframe plant: trim (:func:`helirobust.heli.trim.trim`), linearize
    (:func:`helirobust.heli.linearize.linearize`), reduce to the subsystem (:mod:`helirobust.heli.subsystems`)
    and keep the controls. For a plant file: the file's model.

    ``parameters`` (dotted airframe parameter to value, e.g. ``{"mass.m": 9.0}``) perturbs the airframe after
    the design's mass override, before the trim: the model of the same design on another airframe, re-trimmed
    (from ``start``, a trim at the same condition, when given: :func:`helirobust.heli.trim.trim`).

    Returns
    -------
    G : control.StateSpace
        Named continuous model; inputs are the controls.
    trim : TrimPoint or None
    linearization : Linearization or None
    """
    p = config.plant
    if isinstance(p, FilePlant):
        if parameters:
            raise UnsupportedError("parameters", "a plant-file design has no airframe to perturb")
        return p.model, None, None
    af = load_airframe(p.airframe)
    if p.mass is not None and not p.identified:
        af = af.with_mass(p.mass)
    if parameters:
        af = af.with_parameters(dict(parameters))
    if p.identified:
        lin = linearize(af)
        tp = None
    else:
        tp = trim(af, speed=p.speed, direction=p.direction_deg, climb=p.climb, start=start)
        lin = linearize(af, tp)
    if p.subsystem == "full-nav":
        sub = subsystems.navigation(lin.sys_full)
    else:
        sub = {"lat-long": subsystems.lat_long, "yaw-heave": subsystems.yaw_heave,
               "full": lambda s: s}[p.subsystem](lin.sys)
    G = reorder(sub, list(p.controls), list(sub.output_labels), field_name="plant.controls")
    G = named_ss(G.A, G.B, G.C, G.D, 0.0, inputs=list(p.controls), outputs=list(sub.output_labels),
                 states=list(sub.state_labels), name=_sysname(f"G_{config.name}"))
    if p.servos:
        G = with_servos(G, af)
    return G, tp, lin


def build_weights(config: DesignConfig, *, dt: float | None = None) -> dict[str, dict | None]:
    """The weights by engine name (``W1``, ``W2``, ``W3``, ``Wd``, ``Wp``, ``Wt``), each a channel -> SISO weight
    mapping or ``None``.

    ``W1`` and ``W3`` are keyed by the tracked outputs, ``W2`` and ``Wd`` by the controls, ``Wp`` by the
    performance outputs, ``Wt`` by the sensed signals (tracked outputs and measurements). With ``dt`` they are
    the Tustin discretizations prewarped at their corners.
    """
    out: dict[str, dict | None] = {}
    keys = {"tracked": config.tracking.tracked, "controls": config.plant.controls,
            "performance": config.tracking.performance,
            "sensed": config.tracking.tracked + config.tracking.measurements}
    for role, (engine, _, keyed) in _ROLES.items():
        ws = getattr(config, role)
        out[engine] = None if ws is None else ws.build(keys[keyed], dt=dt)
    return out


def _discretize_model(G: control.StateSpace, dt: float) -> control.StateSpace:
    """The exact zero-order-hold equivalent of the plant (:func:`helirobust.robust.discretize.discretize`)."""
    Gd = discretize(G, dt, "zoh")
    return named_ss(Gd.Phi, Gd.Gamma_now, Gd.C, Gd.D, dt, inputs=list(G.input_labels), outputs=list(G.output_labels),
                    states=list(G.state_labels) if G.nstates else None, name=_sysname(f"{G.name}_zoh"))


def synthesize(config: DesignConfig, G: control.StateSpace, *, dt: float | None = None,
               time_limit_s: float | None = None) -> HinfResult:
    """The synthesis step of :func:`run_design` alone: weights, generalized plant, verified H-infinity controller.

    Parameters
    ----------
    config : DesignConfig
    G : control.StateSpace
        The plant from :func:`build_model` (discretized for a zero-order hold when ``dt`` is given).
    dt : float, optional
        Sample time (s) of a discrete design (the weights are discretized by Tustin's method).
    time_limit_s : float, optional
        Limit on this synthesis (default ``config.synthesis.time_limit_s``).

    Returns
    -------
    HinfResult
        ``result.plant`` is the generalized plant (with its :class:`~helirobust.robust.mixsyn.MixsynSpec`).
    """
    w = build_weights(config, dt=dt)
    tr = config.tracking
    s = config.synthesis
    if s.scheme == "loop-shaping":  # continuous only (the config refuses a sample time)
        sensed = list(tr.tracked) + list(tr.measurements)
        W1 = channel_weight(w["Wpre"], list(G.input_labels), "Wpre")
        W2 = channel_weight(w["Wpost"] if w["Wpost"] is not None else 1.0, sensed, "Wpost")
        return loopshaping_design(G, tr.tracked, tr.measurements, W1, W2, gamma_rel=s.gamma_rel,
                                  name=_sysname(f"P_{config.name}"))
    if config.synthesis.scheme == "signal-based":
        P = signal_based_plant(G, tracked=tr.tracked, measurements=tr.measurements, We=w["W1"], Wu=w["W2"],
                               Wd=w["Wd"], Wn=tr.noise_weight(), Wp=w["Wp"], performance=tr.performance,
                               Wt=w["Wt"], name=_sysname(f"P_{config.name}"))
    else:
        P = mixsyn_plant(G, tr.tracked, W1=w["W1"], W2=w["W2"], W3=w["W3"], extra_measurements=tr.measurements,
                         noise_weight=tr.noise_weight(), name=_sysname(f"P_{config.name}"))
    limit = s.time_limit_s if time_limit_s is None else time_limit_s
    # a mu design starts from the H-infinity design made with SLICOT's solver
    method = "slycot" if s.method == "musyn" else s.method
    return hinfsyn(P, gamma_rel=s.gamma_rel, rtol=s.rtol, method=method, time_limit_s=limit)


def _synthesize(config: DesignConfig, G: control.StateSpace, dt: float | None, time_left: float
                ) -> tuple[GeneralizedPlant, HinfResult, ConditionReport]:
    try:
        res = synthesize(config, G, dt=dt, time_limit_s=time_left)
    except SynthesisError as exc:
        tracked, controls = config.tracking.tracked, config.controls
        if len(tracked) < len(controls):  # name the field the user can change, not only the numerical symptom
            raise ConfigError("tracking.tracked", f"{len(tracked)} tracked output(s) {list(tracked)} with "
                                                  f"{len(controls)} controls {list(controls)}: the synthesis failed "
                                                  f"({exc}); track one output per control, or set plant.controls "
                                                  "to the controls that move the tracked outputs",
                              config.source) from exc
        raise
    return res.plant, res, conditions_from_result(res)


@dataclass(frozen=True)
class DiscreteDesign:
    """The design repeated in discrete time for a flight computer.

    Attributes
    ----------
    sample_time_s : float
    model : control.StateSpace
        ``G`` discretized for a zero-order hold.
    generalized_plant : GeneralizedPlant
        Discrete plant (ZOH model, Tustin weights).
    synthesis : HinfResult
        Verified in discrete time.
    conditions : ConditionReport
        Eqs 29 and 32 on the unit circle, crossover and bandwidth of the discrete loop.
    """

    sample_time_s: float
    model: control.StateSpace
    generalized_plant: GeneralizedPlant
    synthesis: HinfResult
    conditions: ConditionReport

    @property
    def controller(self) -> control.StateSpace:
        return self.synthesis.controller


def _checks_summary(checks: tuple[ConditionCheck, ...]) -> dict[str, Any]:
    out = {}
    for c in checks:
        # design.json names the reference paper's equation of the S and KS bounds (Eqs 29 and 32)
        eq = {"S": "Eq. 29", "KS": "Eq. 32"}.get(c.role, "")
        out[c.role] = {"equation": eq, "bound": c.bound, "satisfied": c.satisfied,
                    "margin_db": c.worst_margin_db, "frequency_rad_s": c.frequency_rad_s,
                    "satisfied_scaled": c.satisfied_scaled, "margin_scaled_db": c.worst_margin_scaled_db,
                    "gamma": c.gamma}
    return out


def _poles(p: np.ndarray) -> list[list[float]]:
    p = np.asarray(p, dtype=complex)
    p = p[np.lexsort((p.imag, p.real))]
    return [[float(z.real), float(z.imag)] for z in p]


def loop_pole_table(res: HinfResult, rep: ConditionReport, dt: float) -> PoleTable:
    """Closed-loop poles of the plant-controller loop with damping, and the plant poles it keeps
    (:func:`helirobust.robust.pole_table.pole_table`)."""
    A = ss_data(res.plant.spec.G)[0]
    return pole_table(rep.closed_loop_poles, np.linalg.eigvals(A) if A.size else np.zeros(0), dt=dt)


def _design_summary(res: HinfResult, rep: ConditionReport, dt: float) -> dict[str, Any]:
    K = res.controller
    return {
        "closed_loop_poles": loop_pole_table(res, rep, dt).summary(),
        "gamma_opt": res.gamma_opt, "gamma": res.gamma, "gamma_lower": res.gamma_lower,
        "achieved_norm": res.checks.achieved_norm, "norm_within_gamma": res.checks.norm_within_gamma,
        "conditions": _checks_summary(rep.checks),
        "controller": {"order": K.nstates, "poles": _poles(rep.controller.poles), "stable": rep.controller.stable,
                       "max_pole_magnitude": rep.controller.max_pole_magnitude, "sample_time_s": dt,
                       "inputs": list(K.input_labels), "outputs": list(K.output_labels)},
        "closed_loop_stable": bool(res.checks.closed_loop_stable and rep.closed_loop_stable),
        "closed_loop_spectral_abscissa": res.checks.closed_loop_spectral_abscissa,
        "crossover": {"loop_crossover_rad_s": rep.loop_crossover_rad_s,
                      "per_input": [{"channel": c.channel, "crossover_rad_s": c.crossover_rad_s,
                                     "phase_deg": c.phase_deg, "phase_margin_deg": c.phase_margin_deg}
                                    for c in rep.crossovers]},
        "bandwidth": {"S_rad_s": rep.bandwidth_S_rad_s, "T_rad_s": rep.bandwidth_T_rad_s},
        "peak_S": rep.peak_S, "peak_T": rep.peak_T,
        "assumptions": [{"assumption": a.assumption, "passed": a.passed, "detail": a.detail}
                        for a in res.checks.assumptions],
        "synthesis_time_s": res.timing.total_s,
        "timing": {"total_s": res.timing.total_s, "assumptions_s": res.timing.assumptions_s,
                   "bisection_s": res.timing.bisection_s, "final_s": res.timing.final_s,
                   "verification_s": res.timing.verification_s, "solves": res.timing.solves},
        "method": res.method,
    }


@dataclass(frozen=True)
class DesignResult:
    """A synthesized and verified design.

    Attributes
    ----------
    config : DesignConfig
    model : control.StateSpace
        The named plant ``G`` (inputs: the controls; outputs: its states for an airframe plant).
    trim : TrimPoint or None
        The operating point (airframe plants that are trimmed).
    linearization : Linearization or None
        The full linear model at the trim (airframe plants).
    generalized_plant : GeneralizedPlant
        The continuous mixed-sensitivity plant.
    synthesis : HinfResult
        Continuous synthesis: controller, closed loop, ``gamma_opt``, ``gamma``, checks, timing.
    conditions : ConditionReport
        Eqs 29 and 32 (and the T bound), controller singular values and poles, crossover, bandwidth.
    discrete : DiscreteDesign or None
        The discrete design when ``synthesis.sample_time_s`` is set.
    total_time_s : float
        Wall-clock time of :func:`run_design` (s): model, synthesis and verification.
    mu : object or None
        For ``synthesis.method = "musyn"``: the mu design (:class:`helirobust.heli.mu_design.MuDesign`, made by
        :func:`helirobust.heli.mu_design.run_mu_design` from this H-infinity design); then :attr:`controller`
        is the mu controller, and ``synthesis``, ``conditions`` and the top-level entries of :meth:`summary`
        describe the H-infinity design it started from.
    """

    config: DesignConfig
    model: control.StateSpace
    trim: TrimPoint | None
    linearization: Linearization | None
    generalized_plant: GeneralizedPlant
    synthesis: HinfResult
    conditions: ConditionReport
    discrete: DiscreteDesign | None
    total_time_s: float
    mu: Any = None

    @property
    def controller(self) -> control.StateSpace:
        """The continuous controller ``K``: inputs ``e_<tracked>`` then the measurements, outputs the controls
        (the mu controller of a mu design)."""
        return self.synthesis.controller if self.mu is None else self.mu.controller

    @property
    def hinf_controller(self) -> control.StateSpace:
        """The H-infinity controller (the starting point of a mu design)."""
        return self.synthesis.controller

    @property
    def gamma_opt(self) -> float:
        return self.synthesis.gamma_opt

    @property
    def gamma(self) -> float:
        return self.synthesis.gamma

    @property
    def checks(self) -> tuple[ConditionCheck, ...]:
        """The paper's conditions: Eq. 29 (S), Eq. 32 (KS) and the T bound, as stated and scaled by gamma."""
        return self.conditions.checks

    @property
    def controller_order(self) -> int:
        return self.conditions.controller.order

    @property
    def controller_poles(self) -> np.ndarray:
        return self.conditions.controller.poles

    @property
    def controller_stable(self) -> bool:
        return self.conditions.controller.stable

    @property
    def closed_loop_stable(self) -> bool:
        return bool(self.synthesis.checks.closed_loop_stable and self.conditions.closed_loop_stable)

    @property
    def crossover_rad_s(self) -> float:
        """First frequency where ``sigma_max`` of the input loop falls through 1 (rad/s)."""
        return self.conditions.loop_crossover_rad_s

    @property
    def crossovers(self) -> tuple[LoopCrossover, ...]:
        """Loop-at-a-time crossover, phase there and phase margin at each control."""
        return self.conditions.crossovers

    @property
    def bandwidth_rad_s(self) -> float:
        """Closed-loop bandwidth ``w_B`` (``sigma_max(S)`` crosses 1/sqrt(2) from below), rad/s."""
        return self.conditions.bandwidth_S_rad_s

    @property
    def synthesis_time_s(self) -> float:
        return self.synthesis.timing.total_s

    @property
    def velocity_hold(self) -> VelocityHold | None:
        """The design's velocity hold law (its ``[velocity_hold]`` resolved on the design model), or None."""
        if self.config.velocity_hold is None:
            return None
        return velocity_hold_law(self.config.velocity_hold, self.model, self.config.tracking.tracked)

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (the content of ``design.json``)."""
        c = self.config
        out: dict[str, Any] = {
            "name": c.name, "description": c.description, "role": c.role, "scheme": c.scheme,
            "plant": ({"kind": "airframe", "airframe": c.plant.airframe, "speed": c.plant.speed,
                       "direction_deg": c.plant.direction_deg, "climb": c.plant.climb, "mass": c.plant.mass,
                       "subsystem": c.plant.subsystem} if isinstance(c.plant, AirframePlant)
                      else {"kind": "file", "file": c.plant.path}),
            "model": {"states": list(self.model.state_labels) if self.model.nstates else [],
                      "inputs": list(self.model.input_labels), "outputs": list(self.model.output_labels),
                      "operating_point": None if self.linearization is None else self.linearization.operating_point},
            "tracked": list(c.tracking.tracked), "measurements": list(c.tracking.measurements),
            "controls": list(c.plant.controls),
            "sensor_delay_s": c.sensor_delay_s,
            "velocity_hold": None if self.velocity_hold is None else self.velocity_hold.summary(),
        }
        out.update(_design_summary(self.synthesis, self.conditions, 0.0))
        out["discrete"] = None if self.discrete is None else {
            "sample_time_s": self.discrete.sample_time_s,
            **_design_summary(self.discrete.synthesis, self.discrete.conditions, self.discrete.sample_time_s)}
        out["musyn"] = None if self.mu is None else self.mu.summary()
        out["total_time_s"] = self.total_time_s
        out["source"] = c.source
        return out


def run_design(config: DesignConfig) -> DesignResult:
    """Build the plant, synthesize, verify, and (with a sample time) repeat in discrete time.

    Parameters
    ----------
    config : DesignConfig

    Returns
    -------
    DesignResult

    Raises
    ------
    TrimError, LinearizationError
        The flight condition cannot be trimmed or linearized.
    AssumptionError
        An H-infinity assumption fails (named, with what to change).
    SynthesisError, TimeLimitError
        No controller found, the verification failed, or the time limit was reached.
    """
    if not isinstance(config, DesignConfig):
        raise InputError("config", f"expected a DesignConfig (load_design_config), got {type(config).__name__}")
    t0 = time.perf_counter()
    G, tp, lin = build_model(config)
    if config.velocity_hold is not None:  # refuse a hold the model cannot pair before the synthesis
        velocity_hold_law(config.velocity_hold, G, config.tracking.tracked)
    limit = config.synthesis.time_limit_s
    P, res, rep = _synthesize(config, G, None, limit)
    discrete = None
    dt = config.synthesis.sample_time_s
    if dt is not None:
        left = limit - res.timing.total_s
        if left <= 0:
            raise TimeLimitError(f"design {config.name!r}: the continuous synthesis used the whole time limit of "
                                 f"{limit:g} s; no time is left for the discrete design (raise "
                                 "synthesis.time_limit_s)")
        Gd = _discretize_model(G, dt)
        Pd, resd, repd = _synthesize(config, Gd, dt, left)
        discrete = DiscreteDesign(sample_time_s=dt, model=Gd, generalized_plant=Pd, synthesis=resd, conditions=repd)
    return DesignResult(config=config, model=G, trim=tp, linearization=lin, generalized_plant=P, synthesis=res,
                        conditions=rep, discrete=discrete, total_time_s=time.perf_counter() - t0)
