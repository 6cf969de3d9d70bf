"""Mu-synthesis of a helicopter design against the multi-parameter uncertainty, verified independently.

The H-infinity design (:mod:`helirobust.heli.design`) meets its weights nominally; with the airframe
parameters and the unmodelled servo dynamics uncertain (:func:`helirobust.heli.uncertain_plant.multi_parameter_plant`)
its robust performance fails. This module redesigns the controller by D-K iteration
(:func:`helirobust.robust.musyn.musyn`) on the design's own interconnection (mixed-sensitivity, or signal-based:
references, input disturbances, sensor noise, weighted outputs) rebuilt around the uncertain plant, and checks
the result by means independent of the iteration:

1. **The uncertain generalized plant** (:func:`mu_generalized_plant`): the design's weights and wiring
   (``uncertain_generalized_plant`` of the analysis for S/KS designs,
   :func:`helirobust.robust.signal_based.uncertain_signal_based_plant` for signal-based ones) around
   ``G_p = Fu(M, Delta)``, the Delta channels first in ``w`` and ``z``, the weighted errors ``z`` scaled by
   ``1 / level``. With ``level`` the H-infinity design's gamma, robust performance mu below 1 means
   ``||z / w||_inf < gamma`` for every plant of the set: the H-infinity design's nominal level, held robustly.
2. **D-K iteration** from the H-infinity controller (iteration 1): complex mu with the real parameters relaxed
   to complex scalars (the iteration's numbers are conservative upper bounds; docs/robustness.md).
   The performance level is ``1`` (``performance_level = "weights"``: the weights' bounds, paper Eqs 29 and 32,
   for every plant) or the H-infinity gamma (``"gamma"``: the H-infinity design's nominal level, which it meets
   at 1.05 times the nominal optimum, so no controller can hold it robustly; the robustness analysis reports
   this level).
3. **Independent verification** (:func:`robust_performance_check`): the uncertain closed loop is rebuilt from the
   uncertain plant and the controller by the uncertain-system LFT (``uncertain_loop``), not from the iteration's
   closed loop, and its robust-performance mu is computed with the **exact mixed structure** (real repeated
   parameters, complex full blocks) by :func:`helirobust.robust.mu.mu_analysis` (D-G upper bound,
   power-iteration lower bound, ``omega = 0`` added), for the H-infinity and the mu controller alike.
With ``sample_time_s`` in the settings the D-K iteration runs on the plant sampled for the flight computer
(zero-order hold at that period; :func:`helirobust.robust.musyn.musyn` designs a discrete plant in the w-plane),
from the H-infinity controller sampled the way the flights sample it, and the mu controller is discrete; step 3
then checks the sampled loops of both controllers (the uncertain interconnection sampled by the same hold,
mu on the unit circle), and the H-infinity design's continuous loop as well.

4. **Order reduction** (:func:`reduce_mu_controller`): balanced truncation (unstable part kept) to the lowest
   order whose closed loop is stable and whose exact robust-performance mu peak stays within ``reduction_tol``
   (default 5 %) of the full-order one, and below 1 when the full-order one is, each order verified on the full
   uncertainty.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from ..errors import InputError, NumericalError
from ..robust.discretize import discretize
from ..robust.mixsyn import MixsynSpec
from ..robust.mu import MuResult, mu_analysis
from ..robust.musyn import MusynResult, musyn
from ..robust.norms import hinf_norm, spectral_abscissa
from ..robust.plant import GeneralizedPlant, named_ss, reorder
from ..robust.reduction import reduce
from ..robust.signal_based import SignalBasedSpec, uncertain_signal_based_plant
from ..robust.structure import Block, BlockStructure
from ..robust.uncertain import UncertainSystem
from ..robust.w_plane import from_w_plane, to_w_plane
from .baselines import feedback_form
from .design import AirframePlant, DesignConfig, DesignResult, run_design
from .design.musyn_settings import MuSynthesisSettings
from .robustness import loop_margins, margins_brief, uncertain_generalized_plant, uncertain_loop
from .uncertain_plant import MultiUncertainPlant, multi_parameter_plant

__all__ = [
    "RobustPerformanceCheck",
    "ReducedController",
    "MuDesign",
    "mu_generalized_plant",
    "robust_performance_check",
    "reduce_mu_controller",
    "mu_synthesis_design",
    "design_plant",
    "run_mu_design",
    "FLIGHT_RATE_HZ",
    "sampled_loop_radius",
]

#: Rate (Hz) of the flight computer that the nonlinear flights run a continuous controller at (ZOH).
FLIGHT_RATE_HZ = 100.0


def _scale_outputs(sys: control.StateSpace, start: int, count: int, factor: float) -> tuple[np.ndarray, ...]:
    A, B = np.asarray(sys.A, dtype=float), np.asarray(sys.B, dtype=float)
    C, D = np.asarray(sys.C, dtype=float).copy(), np.asarray(sys.D, dtype=float).copy()
    C[start:start + count] *= factor
    D[start:start + count] *= factor
    return A, B, C, D


def _interconnection(U: UncertainSystem, spec) -> tuple[UncertainSystem, list[str], list[str]]:
    """The design's interconnection around the uncertain plant: the uncertain system (Delta channels kept) and
    the names of its exogenous inputs ``w`` and weighted outputs ``z``, for a mixed-sensitivity
    (:class:`~helirobust.robust.mixsyn.MixsynSpec`) or a signal-based design
    (:class:`~helirobust.robust.signal_based.SignalBasedSpec`)."""
    if isinstance(spec, SignalBasedSpec):
        Pu = uncertain_signal_based_plant(U, spec)
        w = list(spec.references) + list(spec.disturbances) + list(spec.noises) + list(spec.outputs)
        z = [o for o in Pu.output_labels if o not in spec.measured]
        return Pu, w, z
    if not isinstance(spec, MixsynSpec):
        raise InputError("spec", f"mu-synthesis takes a mixed-sensitivity or a signal-based design, got "
                                 f"{type(spec).__name__}")
    Pu = uncertain_generalized_plant(U, spec)
    z = [o for o in Pu.output_labels if o.startswith(("W1_", "W2_", "W3_"))]
    return Pu, list(spec.references) + list(spec.noises), z


def mu_generalized_plant(U: UncertainSystem, spec: MixsynSpec | SignalBasedSpec, level: float) -> GeneralizedPlant:
    """The design's interconnection around the uncertain plant as a generalized plant for :func:`musyn`.

    ``w = [Delta outputs..., w_design...]``, ``z = [Delta inputs..., z_design... / level]``, ``u`` the controls,
    ``y`` the design's measurements. For a mixed-sensitivity design ``w_design = [references..., noises...]``
    and ``z_design = [W1_..., W2_..., W3_...]``; for a signal-based one ``w_design = [r_..., d_..., n_...,
    o_...]`` and ``z_design = [We_..., Wu_..., Wp_..., t_...]``
    (:func:`helirobust.robust.signal_based.uncertain_signal_based_plant`).
    """
    if not (math.isfinite(level) and level > 0):
        raise InputError("level", f"must be a positive performance level, got {level!r}")
    Pu, w, z = _interconnection(U, spec)
    st = Pu.structure
    rn, cn = list(st.row_names()), list(st.col_names())
    ins, outs = rn + w + list(spec.controls), cn + z + list(spec.measured)
    sysr = reorder(Pu.M, ins, outs, field_name="P_unc")
    A, B, C, D = _scale_outputs(sysr, len(cn), len(z), 1.0 / level)
    sysn = named_ss(A, B, C, D, 0.0, inputs=ins, outputs=outs,
                    states=list(sysr.state_labels) if sysr.nstates else None, name="P_mu")
    return GeneralizedPlant(sysn, rn + w, list(spec.controls), cn + z, list(spec.measured))


def _sampled_like(Pu: UncertainSystem, K: control.StateSpace) -> UncertainSystem:
    """``Pu`` as it is for a continuous ``K``; sampled by a zero-order hold at a discrete ``K``'s sample time
    (every input held, the Delta channels too)."""
    return dataclasses.replace(Pu, M=control.sample_system(Pu.M, K.dt, "zoh")) if K.dt else Pu


def _weighted_loop(U: UncertainSystem, spec, K: control.StateSpace) -> tuple[UncertainSystem, bool]:
    """The uncertain closed loop ``w -> z`` of ``K`` (Delta channels kept) and whether it is nominally stable."""
    if isinstance(spec, MixsynSpec):
        loop = uncertain_loop(_sampled_like(uncertain_generalized_plant(U, spec), K), K, spec)
        return loop.weighted(), loop.nominally_stable
    Pu, w, z = _interconnection(U, spec)
    Pu = _sampled_like(Pu, K)
    if list(K.input_labels) != list(spec.measured) or list(K.output_labels) != list(spec.controls):
        raise InputError("controller", f"must map the design's measurements {list(spec.measured)} to its controls "
                                       f"{list(spec.controls)}, got {list(K.input_labels)} -> "
                                       f"{list(K.output_labels)}")
    cl = Pu.lft_lower(K, measurements=list(spec.measured), controls=list(spec.controls), name="CL_unc")
    return cl.select(outputs=z, inputs=w), bool(spectral_abscissa(cl.M) < 0)


@dataclass(frozen=True)
class RobustPerformanceCheck:
    """Exact mixed-structure robust-performance mu of an uncertain closed loop.

    Attributes
    ----------
    rp : MuResult
        Mu of ``[Delta outputs, w] -> [Delta inputs, z / level]`` for the uncertainty structure plus a full
        performance block.
    peak_upper, peak_lower : float
    peak_frequency_rad_s : float
    nominal_performance : float
        ``||z / w||_inf / level`` at ``Delta = 0``.
    structure : BlockStructure
    time_s : float
    """

    rp: MuResult
    peak_upper: float
    peak_lower: float
    peak_frequency_rad_s: float
    nominal_performance: float
    structure: BlockStructure
    time_s: float

    def summary(self) -> dict:
        return {"peak_upper": self.peak_upper, "peak_lower": self.peak_lower,
                "peak_frequency_rad_s": self.peak_frequency_rad_s, "nominal_performance": self.nominal_performance,
                "holds": bool(self.peak_upper < 1.0), "structure": list(self.structure.describe()),
                "method": self.rp.method, "time_s": self.time_s}


def robust_performance_check(U: UncertainSystem, spec: MixsynSpec | SignalBasedSpec, K: control.StateSpace,
                             level: float, omega, *, rng: np.random.Generator) -> RobustPerformanceCheck:
    """Robust-performance mu of ``K`` on the uncertain plant, independently of any synthesis.

    The closed loop is built by the uncertain-system LFT (``uncertain_loop`` for a mixed-sensitivity design, the
    lower LFT of :func:`helirobust.robust.signal_based.uncertain_signal_based_plant` for a signal-based one), not
    from the D-K iteration's matrices, and analysed with the exact
    structure: real repeated parameter blocks, the full unmodelled-dynamics block and a full performance block
    (:func:`helirobust.robust.mu.mu_analysis`, ``method="dg"``). A discrete ``K`` is checked on the sampled
    loop: the uncertain interconnection sampled by a zero-order hold at ``K``'s sample time (every input held,
    the Delta channels too), mu on the unit circle at ``omega`` (below the Nyquist frequency).
    """
    t0 = time.perf_counter()
    weighted, stable = _weighted_loop(U, spec, K)
    if not stable:
        raise NumericalError("the nominal closed loop is unstable: robust performance is not defined")
    Mw = weighted.M
    st = weighted.structure
    nz, nw = weighted.noutputs, weighted.ninputs
    A, B, C, D = _scale_outputs(Mw, st.cols, nz, 1.0 / level)
    Ms = control.ss(A, B, C, D, Mw.dt)
    rp_st = st.concat(BlockStructure((Block.full("performance", nw, nz),)))
    rp = mu_analysis(Ms, rp_st, np.asarray(omega, dtype=float), method="dg", refine=False, rng=rng,
                     n_random_starts=1)
    npf = float(hinf_norm(weighted.nominal(), unstable="inf").value) / level
    k = int(np.argmax(rp.upper))
    return RobustPerformanceCheck(rp=rp, peak_upper=float(rp.peak_upper), peak_lower=float(rp.peak_lower),
                                  peak_frequency_rad_s=float(rp.omega[k]), nominal_performance=npf,
                                  structure=rp_st, time_s=time.perf_counter() - t0)


def sampled_loop_radius(G: control.StateSpace, K: control.StateSpace, rate_hz: float = FLIGHT_RATE_HZ) -> float:
    """Spectral radius of the nominal loop of ``G`` and ``K`` (design form) run as the flights run it: the plant
    behind a zero-order hold and the controller discretized by ZOH at ``rate_hz`` (Franklin, Powell & Workman,
    *Digital Control of Dynamic Systems*, 3rd ed., Sec. 6.2); below 1 the sampled loop is stable. A continuous
    design that relies on dynamics beyond the Nyquist rate (controller poles far above it become one-sample
    delays) has a stable continuous loop and a radius above 1. A discrete ``K`` (sample time ``1/rate_hz``) is
    run as it is."""
    Ky = feedback_form(K)
    Gy = reorder(G, list(K.output_labels), list(Ky.input_labels), field_name="plant")
    dt = 1.0 / float(rate_hz)

    def zoh(sys):
        d = discretize(sys, dt, "zoh")
        return d.Phi, d.Gamma_now, d.C, d.D

    Ag, Bg, Cg, Dg = zoh(Gy)
    if np.any(Dg):
        raise InputError("G", "the sampled loop needs a strictly proper plant")
    if Ky.dt:
        if not math.isclose(float(Ky.dt), dt, rel_tol=1e-9):
            raise InputError("K", f"the discrete controller's sample time {Ky.dt:g} s is not 1/rate_hz = {dt:g} s")
        Ak, Bk, Ck, Dk = (np.asarray(m, dtype=float) for m in (Ky.A, Ky.B, Ky.C, Ky.D))
    else:
        Ak, Bk, Ck, Dk = zoh(Ky)
    A = np.block([[Ag + Bg @ Dk @ Cg, Bg @ Ck], [Bk @ Cg, Ak]])
    return float(np.max(np.abs(np.linalg.eigvals(A))))


@dataclass(frozen=True)
class ReducedController:
    """Order reduction of the mu controller, each order verified on the full uncertainty.

    Attributes
    ----------
    controller : control.StateSpace
        The lowest-order controller meeting the tolerance (the full one if none does).
    order : int
    full_order : int
    rows : tuple of dict
        Per order tried: ``order``, ``stable``, ``rp_peak_upper`` (exact structure) and ``meets``.
    """

    controller: control.StateSpace
    order: int
    full_order: int
    rows: tuple[dict, ...]

    def summary(self) -> dict:
        return {"order": self.order, "full_order": self.full_order, "rows": [dict(r) for r in self.rows]}


def reduce_mu_controller(U: UncertainSystem, spec: MixsynSpec | SignalBasedSpec, K: control.StateSpace, level: float,
                         full: RobustPerformanceCheck, omega, *, tol: float, rng: np.random.Generator,
                         orders=None) -> ReducedController:
    """Balanced truncation of ``K`` to decreasing orders; the lowest order with a stable loop and an exact
    robust-performance mu peak within ``1 + tol`` of ``full`` (and below 1 when ``full`` is) is kept
    (docs/robustness.md)."""
    n = K.nstates
    if orders is None:
        orders = sorted({max(1, int(round(n * f))) for f in (0.75, 0.5, 0.35, 0.25)}, reverse=True)
    rows = []
    best = (K, n)
    for r in orders:
        if r >= n:
            continue
        try:
            # a discrete K: balanced truncation of its w-plane equivalent (the bilinear map keeps the Hankel
            # singular values), mapped back
            Kr = (from_w_plane(reduce(to_w_plane(K), r, "balanced").system, K.dt) if K.dt
                  else reduce(K, r, "balanced").system)
            chk = robust_performance_check(U, spec, Kr, level, omega, rng=rng)
        except (NumericalError, InputError) as exc:
            rows.append({"order": r, "stable": False, "rp_peak_upper": None, "meets": False, "note": str(exc)})
            break
        # within the tolerance, and robust performance kept where the full-order controller has it
        meets = chk.peak_upper <= full.peak_upper * (1.0 + tol) and (full.peak_upper >= 1.0 or chk.peak_upper < 1.0)
        rows.append({"order": r, "stable": True, "rp_peak_upper": chk.peak_upper,
                     "nominal_performance": chk.nominal_performance, "meets": bool(meets)})
        if not meets:
            break
        best = (Kr, r)
    return ReducedController(controller=best[0], order=best[1], full_order=n, rows=tuple(rows))


@dataclass(frozen=True)
class MuDesign:
    """A mu-synthesis design and its independent checks.

    Attributes
    ----------
    musyn : MusynResult
        The D-K iteration (history in ``musyn.iterations``).
    controller : control.StateSpace
        The mu controller of the design: the reduced one when the reduction kept an order below the full one,
        else the full one; in the design form (inputs the design's measurements).
    full_controller : control.StateSpace
        The controller of the best iteration (full order).
    level : float
        Performance level (the H-infinity design's gamma).
    hinf_check, mu_check : RobustPerformanceCheck
        Exact robust-performance mu of the H-infinity and of the full-order mu controller; for a sampled design
        (``settings.sample_time_s``) of their sampled loops, the H-infinity controller sampled by a zero-order
        hold as the flights run it.
    reduced : ReducedController or None
    margins : dict or None
        ``{"hinf": ..., "mu": ...}``: the smallest disk and classical margins of each controller on the nominal
        plant (:func:`helirobust.heli.robustness.loop_margins`), when the plant was given; for a sampled design
        those of the sampled loops (computed on their w-plane equivalents, so the frequencies are warped).
    sampled : dict or None
        ``{"rate_hz": ..., "hinf": ..., "mu": ...}``: :func:`sampled_loop_radius` of each controller, when the
        plant was given.
    hinf_continuous_check : RobustPerformanceCheck or None
        For a sampled design: the H-infinity controller's continuous loop (the check of a continuous design).
    worst_case_flights : tuple
        Nonlinear flights at the worst cases (:func:`helirobust.heli.worst_case_flight.design_worst_case_flights`),
        empty until flown.
    plant : Any
        The :class:`helirobust.heli.uncertain_plant.MultiUncertainPlant`.
    settings : MuSynthesisSettings
    time_s : float
    """

    musyn: MusynResult
    controller: control.StateSpace
    full_controller: control.StateSpace
    level: float
    hinf_check: RobustPerformanceCheck
    mu_check: RobustPerformanceCheck
    reduced: ReducedController | None
    plant: Any
    settings: MuSynthesisSettings
    time_s: float
    margins: dict | None = None
    worst_case_flights: tuple = ()
    sampled: dict | None = None
    hinf_continuous_check: RobustPerformanceCheck | None = None

    def summary(self) -> dict:
        """JSON-ready record (``design.json["musyn"]``)."""
        return {
            "level": self.level, "performance_level": self.settings.performance_level,
            "settings": self.settings.to_dict(), "uncertainty": self.plant.describe(),
            "dk_iteration": self.musyn.summary(),
            "verification": {"hinf": self.hinf_check.summary(), "mu": self.mu_check.summary(),
                             "improved": bool(self.mu_check.peak_upper < self.hinf_check.peak_upper),
                             "loop": ("continuous" if self.settings.sample_time_s is None else
                                      f"sampled at {1.0 / self.settings.sample_time_s:g} Hz"),
                             "hinf_continuous": (None if self.hinf_continuous_check is None
                                                 else self.hinf_continuous_check.summary())},
            "reduction": None if self.reduced is None else self.reduced.summary(),
            "margins": self.margins,
            "sampled_loop": self.sampled,
            "worst_case_flights": [f.summary() for f in self.worst_case_flights],
            "controller_order": self.controller.nstates, "full_controller_order": self.full_controller.nstates,
            "time_s": self.time_s,
        }


def mu_synthesis_design(plant, spec: MixsynSpec | SignalBasedSpec, K_hinf: control.StateSpace, level: float,
                        settings: MuSynthesisSettings, *, rng: np.random.Generator, reduce_order: bool = True,
                        G: control.StateSpace | None = None) -> MuDesign:
    """D-K iteration from the H-infinity controller, the exact verification of both, and the order reduction.

    Parameters
    ----------
    plant : MultiUncertainPlant
        The uncertain plant (:func:`helirobust.heli.uncertain_plant.multi_parameter_plant`).
    spec : MixsynSpec or SignalBasedSpec
        The design's interconnection (``GeneralizedPlant.spec`` of its generalized plant).
    K_hinf : control.StateSpace
        The H-infinity controller (iteration 1).
    level : float
        Performance level: the H-infinity design's gamma.
    settings : MuSynthesisSettings
    rng : numpy.random.Generator
        For the lower bound's random starts of the verification.
    reduce_order : bool
        Run :func:`reduce_mu_controller`.
    G : control.StateSpace, optional
        The nominal design plant: the margins of both controllers are computed on it.
    """
    t0 = time.perf_counter()
    U = plant.system
    P = mu_generalized_plant(U, spec, level)
    dt = settings.sample_time_s
    K_start = K_hinf
    if dt is not None:  # the sampled design: plant and H-infinity start sampled as the flights run them
        P = P.sample(dt, "zoh")
        K_start = control.sample_system(K_hinf, dt, "zoh")
    res = musyn(P, U.structure, omega=settings.omega, order=settings.order, max_order=settings.max_order,
                max_iter=settings.max_iter, tol=settings.tol, gamma_rel=settings.gamma_rel, initial=K_start,
                time_limit_s=settings.time_limit_s)
    K = res.controller
    w = settings.check_omega
    hinf_check = robust_performance_check(U, spec, K_start, level, w, rng=rng)
    hinf_cont = None if dt is None else robust_performance_check(U, spec, K_hinf, level,
                                                                 settings.continuous_check_omega, rng=rng)
    mu_check = robust_performance_check(U, spec, K, level, w, rng=rng)
    red = reduce_mu_controller(U, spec, K, level, mu_check, w, tol=settings.reduction_tol,
                               rng=rng) if reduce_order else None
    K_final = red.controller if red is not None else K
    margins = None if G is None else {"hinf": _margins(G, K_start, rng), "mu": _margins(G, K_final, rng)}
    rate = FLIGHT_RATE_HZ if dt is None else 1.0 / dt
    sampled = None if G is None else {"rate_hz": rate, "hinf": sampled_loop_radius(G, K_hinf, rate),
                                      "mu": sampled_loop_radius(G, K_final, rate)}
    return MuDesign(musyn=res, controller=K_final, full_controller=K, level=float(level), hinf_check=hinf_check,
                    mu_check=mu_check,
                    reduced=red, plant=plant, settings=settings, time_s=time.perf_counter() - t0, margins=margins,
                    sampled=sampled, hinf_continuous_check=hinf_cont)


def _margins(G: control.StateSpace, K: control.StateSpace, rng) -> dict:
    """:func:`margins_brief` of the nominal loop; of a discrete ``K`` on the plant sampled by a zero-order hold,
    computed on the w-plane equivalents (the margins of the sampled loop at warped frequencies)."""
    if not K.dt:
        return margins_brief(loop_margins(G, K, rng=rng))
    return margins_brief(loop_margins(to_w_plane(control.sample_system(G, K.dt, "zoh")), to_w_plane(K), rng=rng))


def design_plant(config: DesignConfig, settings: MuSynthesisSettings) -> MultiUncertainPlant:
    """The multi-parameter uncertain plant at the design's flight condition and subsystem, with the nominal
    servos in series when the design model has them (``plant.servos = true``)."""
    p = config.plant
    if not isinstance(p, AirframePlant):
        raise InputError("plant", f"design {config.name!r} is on a plant file: mu-synthesis needs an airframe to "
                                  "re-trim for the parameter uncertainty")
    from .airframe import load_airframe

    af = load_airframe(p.airframe)
    af = af.with_mass(p.mass) if p.mass is not None else af
    return multi_parameter_plant(af, settings.parameters, speed=p.speed, direction=p.direction_deg, climb=p.climb,
                                 subsystem=p.subsystem, controls=p.controls, rank_rtol=settings.rank_rtol,
                                 unmodelled=settings.unmodelled, r0=settings.r0, servo_range=settings.servo_range,
                                 r_inf=settings.r_inf, delay_s=settings.delay_s, servos=p.servos)


def run_mu_design(config: DesignConfig, *, rng: np.random.Generator | None = None,
                  plant: MultiUncertainPlant | None = None) -> DesignResult:
    """A design file with ``[synthesis] method = "musyn"``: the H-infinity design (:func:`run_design`), then the
    mu design from it; the result's ``controller`` is the mu controller and ``mu`` holds the iteration and the
    checks (``design.json["musyn"]``).

    Parameters
    ----------
    config : DesignConfig
        With ``synthesis.method == "musyn"`` (its ``synthesis.musyn`` settings are used).
    rng : numpy.random.Generator, optional
        Random starts of the verification's lower bound (default ``numpy.random.default_rng(0)``).
    plant : MultiUncertainPlant, optional
        The uncertain plant, when already built (saves the re-trims).
    """
    if config.synthesis.method != "musyn":
        raise InputError("synthesis.method", f"run_mu_design needs method = 'musyn', got {config.synthesis.method!r}")
    settings = config.synthesis.musyn or MuSynthesisSettings()
    t0 = time.perf_counter()
    res = run_design(config)
    plant = design_plant(config, settings) if plant is None else plant
    level = 1.0 if settings.performance_level == "weights" else float(res.gamma)
    md = mu_synthesis_design(plant, res.generalized_plant.spec, res.controller, level, settings,
                             rng=np.random.default_rng(0) if rng is None else rng, G=res.model)
    return dataclasses.replace(res, mu=md, total_time_s=time.perf_counter() - t0)
