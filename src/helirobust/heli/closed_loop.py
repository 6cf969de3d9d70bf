"""Linear closed-loop simulation of a design on the paper's scenarios: nominal and uncertainty family.

The linear loop (paper Section 4, Figs 10-21; signals are deviations from the trim point)::

    r  (scenario references on the tracked channels, absolute ones minus the trim value)
    y  = G u_p                       plant outputs: all states of the linear model (true values)
    ym = y[measured] + d_y + n       what the sensors give: output disturbances (the paper's) and sensor noise
    e  = r - ym[tracked]             tracking errors (the controller's ``e_<channel>`` inputs)
    u  = K [e; ym[extra]]            controller outputs (deviations of the commanded inputs from trim)
    u_p = u + d_u                    plant inputs: the controller's command plus the input disturbances

The controller's inputs follow the convention of :func:`helirobust.robust.mixsyn.mixsyn_plant`: an input named
``e_<channel>`` is the tracking error ``r - ym`` of a plant output, an input named after a plant output is that
output as measured (positive sign). Its outputs are named after the plant inputs they drive.

**Interconnection by name.** The controller, the sensor sum, the error junction and the input sum are wired
by signal name (:func:`helirobust.robust.uncertain.interconnect`, solved exactly by linear algebra) into one
system ``H`` whose open plant channels are then closed with the plant, ``Fl(H, G)``
(:func:`helirobust.robust.lft.lft_lower_data`). ``H`` is built once per loop and controller rate; closing it
with each plant of an uncertainty family costs a few small matrix products.

**Continuous and sampled-data loops.** A continuous controller gives a continuous closed loop; it is sampled
exactly with a zero-order hold on the scenario's grid (:mod:`helirobust.robust.lsim`: references and step
disturbances are piecewise constant, so the hold is exact for them; the noise samples are held over each
step). A discrete controller (or a continuous one run at ``controller_rate_hz``, converted to its ZOH
equivalent) closes a sampled-data loop: the plant is discretized exactly with a zero-order hold at the
controller's period (the command is held between samples, which is what a flight computer's DAC does), so the
discrete closed loop gives the plant's exact state at every sampling instant (Franklin, Powell & Workman,
*Digital Control of Dynamic Systems*, 3rd ed., 1998, Sec. 4.3 and 6.3). The histories are then on the
controller's grid ``t_k = k T_s``.

**Uncertainty family** (paper Figs 14 and 20): the uncertain plant ``Fu(M, Delta)`` of
:mod:`helirobust.heli.parameter_uncertainty` is evaluated at each normalized delta (default -1, -0.5, 0, 0.5, 1 for
every element) and at ``n`` random samples, each closed loop is formed and all are simulated in one batch
(:func:`helirobust.robust.lsim.simulate_batch`). Every member sees the same noise realization (common random
numbers), so the members differ by their delta only.

**Exit status.** A closed loop that diverges or becomes non-finite ends with its
:class:`~helirobust.robust.exit_status.ExitStatus` and the histories up to that point; it never raises.

The results are :mod:`helirobust.heli.closed_loop_results`; the same controller flown on the nonlinear model is
:mod:`helirobust.heli.flight.design_flight`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, replace
from typing import Iterator, Mapping, Sequence

import control
import numpy as np

from ..errors import ConfigError, InputError, UnsupportedError
from ..robust.discretize import discretize
from ..robust.lsim import DEFAULT_DIVERGENCE_BOUND, StateSpaceBatch, simulate_batch
from ..robust.exit_status import ExitStatus
from ..robust.named_signals import NamedSignals, named, readonly
from ..robust.lft import check_invertible, lft_lower_data
from ..robust.plant import named_ss
from ..robust.uncertain import UncertainSystem
from ..robust.uncertain import interconnect as _interconnect
from .airframe import Airframe, load_airframe
from .closed_loop_results import ClosedLoopResult, FamilyResult, StepResponses
from .design import AirframePlant, DesignResult, LoadedDesign, load_design
from .scenarios import Reference, Scenario
from .trim import TrimPoint
from .parameter_uncertainty import UncertainModel, mass_uncertainty
from .uncertain_parameters import DEFAULT_MASS_RANGE

__all__ = [
    "DEFAULT_DELTAS",
    "LoopModel",
    "loop_from_design",
    "closed_loop",
    "simulate_linear",
    "simulate_family",
    "family_chunks",
    "unit_step_responses",
    "unit_step_scenario",
]

#: Default deltas of the uncertainty family (normalized, applied to every uncertain element; paper Fig. 14).
DEFAULT_DELTAS: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.5, 1.0)
# Prefixes of the closed loop's signal names (a plant signal may not use them).
_REF, _DY, _NOISE, _DU, _YM, _CMD, _UIN, _YOUT, _ERR = "ref_", "dy_", "n_", "du_", "ym_", "cmd_", "uin_", "y_", "e_"




def _dt_of(sys: control.StateSpace) -> float:
    """0 for a continuous system, its sample time (s) for a discrete one; ``True`` (unspecified) kept."""
    if sys.isctime(strict=True) or sys.dt is None:
        return 0.0
    return True if sys.dt is True else float(sys.dt)


def _finite_matrices(sys: control.StateSpace, field_name: str) -> None:
    for nm in "ABCD":
        M = np.asarray(getattr(sys, nm), dtype=float)
        if M.size and not np.all(np.isfinite(M)):
            raise InputError(f"{field_name}.{nm}", "contains NaN or infinite entries")


# ==============================================================================================================
# The loop
# ==============================================================================================================


@dataclass(frozen=True)
class LoopModel:
    """A linear plant, its controller and the trim it is linearized about: everything a simulation needs.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous linear model in deviations from trim (e.g. the lateral-longitudinal block of the hover
        linearization, paper Eq. 13). Its outputs must include every channel the controller measures; its
        inputs are named after the airframe inputs (``delta_a``, ``delta_c``, ...).
    controller : control.StateSpace
        Continuous or discrete. Inputs ``e_<channel>`` (tracking error of a plant output) or ``<channel>`` (a
        plant output as measured); outputs named after the plant inputs they drive (deviations from trim, rad).
        A plant input the controller does not drive receives only the scenario's input disturbances.
    uncertain : UncertainSystem or UncertainModel, optional
        The uncertain plant ``Fu(M, Delta)`` for families (paper Eqs 11 and 16); it must have the plant's inputs
        and outputs, real parameters only, and its nominal model must be ``plant``.
    trim_point : TrimPoint, optional
        The operating point of the linearization: the offsets of absolute references, the trim inputs (for the
        fraction of time a command would saturate) and the initial condition of the nonlinear bridge.
    airframe : Airframe, optional
        The airframe (actuator limits; required by the nonlinear bridge).
    trim_states, trim_inputs : mapping, optional
        Trim values by name, for a plant without a :class:`TrimPoint` (taken from ``trim_point`` otherwise).
    input_limits : mapping, optional
        ``{input: (lo, hi)}`` absolute limits (rad); default ``airframe.input_limits()``, or none.
    name : str
        Name of the design (used in results and files).
    sensor_delay_s : float, optional
        The design's sensor delay (s, its design file's ``[sensors] delay_s``): nonlinear flights of the loop
        (:func:`helirobust.heli.flight.design_flight.simulate_nonlinear_design`) delay every measurement by it
        where neither the caller nor the scenario names a delay. The linear runs have no delay.

    Raises
    ------
    InputError
        A controller input that follows neither convention, a controller output that is not a plant input, an
        uncertain model whose channels or nominal model do not match the plant, non-finite matrices.
    """

    plant: control.StateSpace
    controller: control.StateSpace
    uncertain: UncertainSystem | None = None
    trim_point: TrimPoint | None = None
    airframe: Airframe | None = None
    trim_states: Mapping[str, float] = field(default_factory=dict)
    trim_inputs: Mapping[str, float] = field(default_factory=dict)
    input_limits: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    name: str = "design"
    sensor_delay_s: float | None = None
    #: Memo of the interconnection H per controller rate (not part of the value).
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        G, K = self.plant, self.controller
        for label, sys in (("plant", G), ("controller", K)):
            if not isinstance(sys, control.StateSpace):
                if isinstance(sys, control.LTI):
                    sys = control.ss(sys)
                    object.__setattr__(self, label, sys)
                else:
                    raise InputError(label, f"must be a control.StateSpace, got {type(sys).__name__}")
            _finite_matrices(sys, label)
        G, K = self.plant, self.controller
        if not G.isctime(strict=True) and G.nstates:
            raise UnsupportedError("plant", "must be continuous (the simulator discretizes it exactly); got a "
                                            f"discrete model with dt = {G.dt}")
        outs, ins = list(G.output_labels), list(G.input_labels)
        names = outs + ins + list(G.state_labels)
        for n in names:
            if any(n.startswith(p) for p in (_REF, _DY, _NOISE, _DU, _YM, _CMD, _UIN, _YOUT)):
                raise InputError("plant", f"signal name {n!r} uses a prefix the closed loop reserves "
                                          f"({_REF}, {_DY}, {_NOISE}, {_DU}, {_YM}, {_CMD}, {_UIN}, {_YOUT}); "
                                          "rename it")
        tracked, direct = [], []
        for lab in K.input_labels:
            if lab.startswith(_ERR) and lab[len(_ERR):] in outs:
                tracked.append(lab[len(_ERR):])
            elif lab in outs:
                direct.append(lab)
            else:
                raise InputError("controller.inputs", f"controller input {lab!r} is neither 'e_<output>' (the "
                                                      f"tracking error of a plant output) nor a plant output; "
                                                      f"plant outputs: {', '.join(outs)}")
        if len(set(K.input_labels)) != K.ninputs:
            raise InputError("controller.inputs", f"names repeat: {list(K.input_labels)}")
        bad = [o for o in K.output_labels if o not in ins]
        if bad or len(set(K.output_labels)) != K.noutputs:
            raise InputError("controller.outputs", f"must be distinct plant inputs ({', '.join(ins)}), got "
                                                   f"{list(K.output_labels)}")
        object.__setattr__(self, "_tracked", tuple(tracked))
        object.__setattr__(self, "_direct", tuple(direct))
        object.__setattr__(self, "_measured", tuple(dict.fromkeys(tracked + direct)))
        # trim and limits
        tp = self.trim_point
        if tp is not None and not isinstance(tp, TrimPoint):
            raise InputError("trim_point", f"must be a TrimPoint, got {type(tp).__name__}")
        ts = dict(tp.states) if tp is not None else {}
        ts.update({str(k): float(v) for k, v in dict(self.trim_states).items()})
        ti = dict(tp.inputs) if tp is not None else {}
        ti.update({str(k): float(v) for k, v in dict(self.trim_inputs).items()})
        object.__setattr__(self, "trim_states", ts)
        object.__setattr__(self, "trim_inputs", ti)
        if self.airframe is not None and not isinstance(self.airframe, Airframe):
            raise InputError("airframe", f"must be an Airframe, got {type(self.airframe).__name__}")
        lims = dict(self.airframe.input_limits()) if self.airframe is not None else {}
        lims.update({str(k): (float(v[0]), float(v[1])) for k, v in dict(self.input_limits).items()})
        object.__setattr__(self, "input_limits", lims)
        object.__setattr__(self, "name", str(self.name))
        # uncertain plant
        U = self.uncertain
        if U is not None:
            if isinstance(U, UncertainModel):
                U = U.system
            if not isinstance(U, UncertainSystem):
                raise InputError("uncertain", f"must be an UncertainSystem or UncertainModel, got {type(U).__name__}")
            for b in U.structure.blocks:
                if b.kind != "real":
                    raise UnsupportedError(f"uncertain.{b.name}", f"is a {b.kind} block; the simulated family "
                                                                  "takes real parameters only")
            miss_o = [o for o in outs if o not in U.output_labels]
            miss_i = [i for i in ins if i not in U.input_labels]
            if miss_o or miss_i:
                raise InputError("uncertain", f"lacks the plant's outputs {miss_o} / inputs {miss_i}")
            U = U.select(outputs=outs, inputs=ins)
            N = U.nominal()
            if N.nstates != G.nstates:
                raise InputError("uncertain", f"its nominal model has {N.nstates} states, the plant {G.nstates}")
            scale = max(1.0, float(np.abs(np.asarray(G.A)).max()))
            for nm in "ABCD":
                a, b = np.asarray(getattr(N, nm), float), np.asarray(getattr(G, nm), float)
                if a.size and np.abs(a - b).max() > 1e-6 * scale:
                    raise InputError("uncertain", f"its nominal model differs from the plant (matrix {nm}, max "
                                                  f"difference {np.abs(a - b).max():.3g}); build it at the same "
                                                  "trim and with the same state order")
            object.__setattr__(self, "uncertain", U)

    # -- names --------------------------------------------------------------------------------------------

    @property
    def tracked(self) -> tuple[str, ...]:
        """Plant outputs the controller tracks (its ``e_<channel>`` inputs), in its input order."""
        return self._tracked  # type: ignore[attr-defined]

    @property
    def extra_measurements(self) -> tuple[str, ...]:
        """Plant outputs the controller measures directly."""
        return self._direct  # type: ignore[attr-defined]

    @property
    def measured(self) -> tuple[str, ...]:
        """Every channel a sensor measures (tracked, then extra), each once."""
        return self._measured  # type: ignore[attr-defined]

    @property
    def plant_inputs(self) -> tuple[str, ...]:
        return tuple(self.plant.input_labels)

    @property
    def plant_outputs(self) -> tuple[str, ...]:
        return tuple(self.plant.output_labels)

    @property
    def elements(self) -> tuple[str, ...]:
        """Names of the uncertain elements (empty without an uncertain plant)."""
        return tuple(self.uncertain.structure.names) if self.uncertain is not None else ()

    # -- plants -------------------------------------------------------------------------------------------

    def deltas(self, value: float | Mapping[str, float]) -> dict[str, float]:
        """Normalized deltas of every element: a number for all of them, or a mapping (missing ones 0)."""
        if self.uncertain is None:
            raise InputError("delta", f"design {self.name!r} has no uncertain plant; pass uncertain= to the loop "
                                      "(helirobust.heli.parameter_uncertainty.mass_uncertainty)")
        names = self.elements
        if isinstance(value, Mapping):
            unknown = [k for k in value if k not in names]
            if unknown:
                raise InputError("delta", f"no uncertain element named {unknown[0]!r}; elements: {', '.join(names)}")
            out = {n: float(value.get(n, 0.0)) for n in names}
        else:
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise InputError("delta", f"must be a number or a mapping element -> number, got {value!r}")
            out = {n: float(value) for n in names}
        for k, v in out.items():
            if not math.isfinite(v):
                raise InputError(f"delta.{k}", f"must be finite, got {v}")
        return out

    def plant_matrices(self, delta: float | Mapping[str, float] | None) -> tuple[np.ndarray, ...]:
        """``(A, B, C, D)`` of the plant at normalized ``delta`` (None: the nominal plant).

        With every block real, ``Delta`` is a constant matrix and the upper LFT ``Fu(M, Delta)`` has the
        closed form (Zhou, Doyle & Glover, *Robust and Optimal Control*, 1996, Sec. 10.1), with
        ``Q = (I - Delta D11)^-1 Delta``::

            A + B1 Q C1,   B2 + B1 Q D12,   C2 + D21 Q C1,   D22 + D21 Q D12

        (``M``'s first inputs/outputs are the Delta channels, the architecture's convention). It equals
        :meth:`UncertainSystem.evaluate` and costs a few small products, so large families stay cheap.

        Raises
        ------
        WellPosednessError
            ``I - Delta D11`` is singular at this delta.
        """
        if delta is None:
            return tuple(np.asarray(getattr(self.plant, k), dtype=float) for k in "ABCD")
        U = self.uncertain if self.uncertain is not None else None
        d = self.deltas(delta)
        S = U.structure
        r, c = S.rows, S.cols
        M = U.M
        A, B, C, D = (np.asarray(getattr(M, k), dtype=float) for k in "ABCD")
        Dl = np.asarray(U.delta_matrix(d), dtype=float)
        D11 = D[:c, :r]
        X = np.eye(r) - Dl @ D11
        check_invertible(X, "I - Delta D11 (the uncertain plant at this delta)",
                         scale=1.0 + float(np.linalg.norm(Dl, 2) * np.linalg.norm(D11, 2)) if D11.size else None)
        Q = np.linalg.solve(X, Dl)
        B1, B2, C1, C2 = B[:, :r], B[:, r:], C[:c, :], C[c:, :]
        D12, D21, D22 = D[:c, r:], D[c:, :r], D[c:, r:]
        return (A + B1 @ Q @ C1, B2 + B1 @ Q @ D12, C2 + D21 @ Q @ C1, D22 + D21 @ Q @ D12)

    def plant_at(self, delta: float | Mapping[str, float] | None) -> control.StateSpace:
        """The plant at normalized ``delta`` as a named ``StateSpace`` (None: the nominal plant)."""
        if delta is None:
            return self.plant
        G = self.plant
        return named_ss(*self.plant_matrices(delta), 0, inputs=G.input_labels, outputs=G.output_labels,
                        states=G.state_labels if G.nstates else None, name=G.name)

    # -- interconnection ----------------------------------------------------------------------------------

    def controller_at(self, controller_rate_hz: float | None) -> control.StateSpace:
        """The controller as it runs: as designed (None), or the ZOH equivalent of a continuous one at
        ``controller_rate_hz`` (:func:`helirobust.robust.discretize.discretize`, as the nonlinear simulator does).

        Raises
        ------
        InputError
            A discrete controller asked to run at another rate, or one whose sample time is unspecified and
            no rate is given.
        """
        key = ("controller", None if controller_rate_hz is None else float(controller_rate_hz))
        if key in self._cache:
            return self._cache[key]
        Kr = self._controller_at(controller_rate_hz)
        self._cache[key] = Kr
        return Kr

    def _controller_at(self, controller_rate_hz: float | None) -> control.StateSpace:
        K = self.controller
        kdt = _dt_of(K)
        if controller_rate_hz is None:
            if kdt is True:
                raise InputError("controller_rate_hz", "the controller is discrete with an unspecified sample "
                                                       "time: give its rate")
            return K
        rate = float(controller_rate_hz)
        if not (math.isfinite(rate) and rate > 0):
            raise InputError("controller_rate_hz", f"must be a positive rate in Hz, got {controller_rate_hz!r}")
        ts = 1.0 / rate
        if kdt is True:
            return named_ss(K.A, K.B, K.C, K.D, ts, inputs=K.input_labels, outputs=K.output_labels,
                            states=K.state_labels if K.nstates else None, name="K")
        if kdt:
            if not math.isclose(kdt, ts, rel_tol=1e-9):
                raise InputError("controller_rate_hz", f"the controller is discrete at {1 / kdt:g} Hz "
                                                       f"(dt = {kdt:g} s); it cannot run at {rate:g} Hz")
            return K
        if K.nstates == 0:
            return named_ss([], [], [], K.D, ts, inputs=K.input_labels, outputs=K.output_labels, name="K")
        return discretize(K, ts, "zoh").statespace()

    def interconnection(self, controller_rate_hz: float | None = None) -> control.StateSpace:
        """The system ``H`` of the controller, sensors and junctions with the plant's channels open.

        Inputs ``[ref_<t>..., dy_<m>..., n_<m>..., du_<c>..., <plant outputs>...]``, outputs
        ``[y_<plant outputs>..., cmd_<c>..., ym_<m>..., e_<t>..., uin_<plant inputs>...]``, at the
        controller's sample time (0 for continuous). Closing its last channels with the plant gives the loop.
        """
        key = None if controller_rate_hz is None else float(controller_rate_hz)
        if key in self._cache:
            return self._cache[key]
        K = self.controller_at(controller_rate_hz)
        dt = _dt_of(K)
        tr, me, ctl = list(self.tracked), list(self.measured), list(self.plant_inputs)
        ys, cmd = list(self.plant_outputs), list(K.output_labels)
        m, nt_, nc = len(me), len(tr), len(ctl)
        k_in = [lab if lab.startswith(_ERR) and lab[len(_ERR):] in self.tracked else _YM + lab
                for lab in K.input_labels]
        Kr = named_ss(K.A, K.B, K.C, K.D, dt, inputs=k_in, outputs=[_CMD + c for c in cmd],
                      states=K.state_labels if K.nstates else None, name="K")
        sens = named_ss([], [], [], np.hstack([np.eye(m)] * 3), dt,
                        inputs=me + [_DY + x for x in me] + [_NOISE + x for x in me],
                        outputs=[_YM + x for x in me], name="sens")
        err = named_ss([], [], [], np.hstack([np.eye(nt_), -np.eye(nt_)]), dt,
                       inputs=[_REF + x for x in tr] + [_YM + x for x in tr], outputs=[_ERR + x for x in tr],
                       name="err")
        # plant input = controller command (where it drives that input) + input disturbance
        Dact = np.zeros((nc, len(cmd) + nc))
        for i, c in enumerate(ctl):
            if c in cmd:
                Dact[i, cmd.index(c)] = 1.0
            Dact[i, len(cmd) + i] = 1.0
        act = named_ss([], [], [], Dact, dt, inputs=[_CMD + c for c in cmd] + [_DU + c for c in ctl],
                       outputs=[_UIN + c for c in ctl], name="act")
        pas = named_ss([], [], [], np.eye(len(ys)), dt, inputs=ys, outputs=[_YOUT + y for y in ys], name="pass")
        inputs = ([_REF + x for x in tr] + [_DY + x for x in me] + [_NOISE + x for x in me] + [_DU + c for c in ctl]
                  + ys)
        outputs = ([_YOUT + y for y in ys] + [_CMD + c for c in cmd] + [_YM + x for x in me]
                   + [_ERR + x for x in tr] + [_UIN + c for c in ctl])
        H = _interconnect([Kr, sens, err, act, pas], inplist=inputs, outlist=outputs, inputs=inputs,
                          outputs=outputs, name="H").nominal()
        self._cache[key] = H
        return H


def loop_from_design(design: LoadedDesign | DesignResult | str, *, controller: str = "continuous",
                     uncertainty: str | UncertainSystem | UncertainModel | None = None,
                     mass_range: float = DEFAULT_MASS_RANGE) -> LoopModel:
    """The :class:`LoopModel` of a design (a folder written by :func:`helirobust.heli.design.write_design`, its
    :class:`~helirobust.heli.design.LoadedDesign`, or a :class:`~helirobust.heli.design.DesignResult`).

    Parameters
    ----------
    design : LoadedDesign, DesignResult, str or Path
    controller : {"continuous", "discrete", "auto"}
        The continuous controller (the paper's), the discrete one designed for the flight computer, or the
        discrete one when the design has it.
    uncertainty : {"mass", None} or UncertainSystem or UncertainModel
        ``"mass"`` builds the paper's mass uncertainty ``m0 (1 + r delta)`` at the design's flight condition and
        subsystem (:func:`helirobust.heli.parameter_uncertainty.mass_uncertainty`, ``r = mass_range``); None: no family.
    mass_range : float
        ``r`` of the mass uncertainty (default 0.2).

    Returns
    -------
    LoopModel
        Plant ``design.model``, the chosen controller, the trim point and airframe (airframe plants).
    """
    if isinstance(design, (str, bytes)) or hasattr(design, "__fspath__"):
        design = load_design(design)
    if isinstance(design, LoadedDesign):
        cfg, G = design.config, design.model
        Kc, Kd = design.controller, design.controller_discrete
        tp, af = design.trim_point(), design.airframe()
    elif isinstance(design, DesignResult):
        cfg, G = design.config, design.model
        Kc = design.controller
        Kd = design.discrete.synthesis.controller if design.discrete is not None else None
        tp = design.trim
        p = cfg.plant
        af = None
        if isinstance(p, AirframePlant):
            af = load_airframe(p.airframe)
            af = af.with_mass(p.mass) if p.mass is not None else af
    else:
        raise InputError("design", f"expected a design folder, a LoadedDesign or a DesignResult, got "
                                   f"{type(design).__name__}")
    if controller == "continuous":
        K = Kc
    elif controller == "discrete":
        if Kd is None:
            raise InputError("controller", f"design {cfg.name!r} has no discrete controller (its synthesis has no "
                                           "sample_time_s); use the continuous one")
        K = Kd
    elif controller == "auto":
        K = Kd if Kd is not None else Kc
    else:
        raise InputError("controller", f"must be 'continuous', 'discrete' or 'auto', got {controller!r}")
    U = None
    if isinstance(uncertainty, str):
        if uncertainty != "mass":
            raise InputError("uncertainty", f"must be 'mass', None or an uncertain model, got {uncertainty!r}")
        p = cfg.plant
        if not isinstance(p, AirframePlant) or af is None:
            raise UnsupportedError("uncertainty", f"design {cfg.name!r} is on a plant file: the mass uncertainty "
                                                  "needs an airframe; pass an uncertain model")
        # the affine model comes from the re-trims at delta = -1 and +1 (the fit deltas); its validation on a
        # finer grid is the uncertainty module's business, so the grid here is just those and the nominal
        U = mass_uncertainty(af, mass_range, speed=p.speed, direction=p.direction_deg, climb=p.climb,
                             subsystem=p.subsystem, grid=(-1.0, 0.0, 1.0))
    elif uncertainty is not None:
        U = uncertainty
    return LoopModel(plant=G, controller=K, uncertain=U, trim_point=tp, airframe=af, name=cfg.name,
                     sensor_delay_s=cfg.sensor_delay_s)


def _close(loop: LoopModel, H: control.StateSpace, plant: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Matrices of ``Fl(H, G_s)``: the plant ``(A, B, C, D)``, discretized exactly with a zero-order hold at H's
    sample time when H is discrete (:func:`helirobust.robust.discretize.discretize`)."""
    dt = _dt_of(H)
    A, B, C, D = plant
    if dt and A.size:
        d = discretize(control.ss(A, B, C, D), dt, "zoh")
        A, B = d.Phi, d.Gamma_now
    nu, ny = len(loop.plant_inputs), len(loop.plant_outputs)
    return lft_lower_data(H, (A, B, C, D), nmeas=nu, ncon=ny)


def _cl_names(loop: LoopModel, H: control.StateSpace):
    nu, ny = len(loop.plant_inputs), len(loop.plant_outputs)
    ins = list(H.input_labels[:-ny])
    outs = [s[len(_YOUT):] if s.startswith(_YOUT) else s for s in H.output_labels[:-nu]]
    states = list(H.state_labels if H.nstates else []) + list(loop.plant.state_labels if loop.plant.nstates else [])
    if len(set(states)) != len(states):
        raise InputError("controller", f"controller state names collide with the plant's: {states}")
    if len(set(outs)) != len(outs):
        raise InputError("plant", f"closed-loop output names collide: {outs}")
    return ins, outs, states


def closed_loop(loop: LoopModel, delta: float | Mapping[str, float] | None = None, *,
                controller_rate_hz: float | None = None) -> control.StateSpace:
    """The closed loop as a named ``StateSpace`` (continuous, or discrete at the controller's period).

    Inputs ``ref_<t>`` (references), ``dy_<m>`` (output disturbances), ``n_<m>`` (sensor noise), ``du_<c>``
    (input disturbances); outputs the plant outputs under their own names, ``cmd_<c>`` (controller outputs),
    ``ym_<m>`` (measurements) and ``e_<t>`` (tracking errors); states the controller's (``K_...``) then the
    plant's.

    Parameters
    ----------
    loop : LoopModel
    delta : float or mapping, optional
        Normalized uncertainty (None: the nominal plant).
    controller_rate_hz : float, optional
        Run a continuous controller as its ZOH equivalent at this rate (see :meth:`LoopModel.controller_at`).
    """
    H = loop.interconnection(controller_rate_hz)
    A, B, C, D = _close(loop, H, loop.plant_matrices(delta))
    ins, outs, states = _cl_names(loop, H)
    return named_ss(A, B, C, D, _dt_of(H), inputs=ins, outputs=outs, states=states or None, name="closed_loop")


# ==============================================================================================================
# Linear simulation
# ==============================================================================================================


def _label_delta(d: float) -> str:
    return f"delta={d:g}"


#: Most time-grid points of one linear run: each point of each member holds every named signal (a few dozen
#: floats), so this caps one member at a few hundred MB (20 s at 25 kHz). A finer grid is refused up front.
MAX_GRID_POINTS = 500_000


def max_controller_rate_hz(duration_s: float) -> float:
    """The highest controller rate (Hz) whose grid over ``duration_s`` fits :data:`MAX_GRID_POINTS`."""
    return MAX_GRID_POINTS / float(duration_s)


def _grid(loop: LoopModel, scenario: Scenario, controller_rate_hz, duration_s) -> tuple[np.ndarray, bool, float]:
    """Time grid, whether the loop is sampled-data, and the controller period (0 if continuous)."""
    dur = float(scenario.duration_s if duration_s is None else duration_s)
    if not (math.isfinite(dur) and dur > 0):
        raise InputError("duration_s", f"must be a positive duration in s, got {duration_s!r}")
    if controller_rate_hz is not None and float(controller_rate_hz) * dur > MAX_GRID_POINTS:
        raise InputError("controller_rate_hz", f"{float(controller_rate_hz):g} Hz over {dur:g} s is "
                                               f"{float(controller_rate_hz) * dur:.3g} steps per run; at most "
                                               f"{MAX_GRID_POINTS} fit memory (at most "
                                               f"{max_controller_rate_hz(dur):g} Hz for this duration)")
    K = loop.controller_at(controller_rate_hz)
    kdt = _dt_of(K)
    step = kdt if kdt else float(scenario.dt_s)
    n = int(round(dur / step))
    if n < 1:
        raise InputError("duration_s", f"{dur:g} s is shorter than one step ({step:g} s)")
    return np.arange(n + 1) * step, bool(kdt), float(kdt or 0.0)


def _noise_override(noise_signals, t, channels) -> tuple[np.ndarray, tuple[str, ...]]:
    """A given noise realization on ``channels`` (zero where a channel is missing; zero after its end)."""
    sig = noise_signals.as_dict() if isinstance(noise_signals, NamedSignals) else dict(noise_signals)
    out = np.zeros((t.size, len(channels)))
    short = t.size
    for j, ch in enumerate(channels):
        if ch not in sig:
            continue
        col = np.asarray(sig[ch], dtype=float).ravel()[:t.size]
        if not np.all(np.isfinite(col)):
            raise InputError(f"noise_signals.{ch}", "contains NaN or infinite values")
        out[:col.size, j] = col
        short = min(short, col.size)
    notes = ()
    if short < t.size:
        notes = (f"the given noise realization ends at t = {t[max(short - 1, 0)]:g} s; the noise is zero after it",)
    return out, notes


@dataclass(frozen=True)
class _Exogenous:
    t: np.ndarray
    ref: np.ndarray
    dy: np.ndarray
    noise: np.ndarray
    du: np.ndarray
    notes: tuple[str, ...]

    def matrix(self) -> np.ndarray:
        return np.hstack([self.ref, self.dy, self.noise, self.du])


def _exogenous(loop: LoopModel, scenario: Scenario, t: np.ndarray, rng, *, noise: bool, disturbances: bool,
               noise_signals=None) -> _Exogenous:
    if not isinstance(scenario, Scenario):
        raise InputError("scenario", f"expected a Scenario (helirobust.heli.scenarios.load_scenario), got "
                                     f"{type(scenario).__name__}")
    untracked = [ch for ch in scenario.tracked if ch not in loop.tracked]
    if untracked:
        raise ConfigError("scenario.reference", f"scenario {scenario.name!r} has references on {untracked} but the "
                                                f"controller of {loop.name!r} tracks {list(loop.tracked)}; use a "
                                                "design that tracks them or a scenario for this design")
    try:
        ref = scenario.reference_matrix(t, loop.tracked, offsets=loop.trim_states)
    except ConfigError as exc:
        raise ConfigError(exc.field, f"{exc.reason} (the design {loop.name!r} has no trim value for it: give the "
                                     "loop its trim point)") from None
    me, ctl = loop.measured, loop.plant_inputs
    notes = []
    if disturbances:
        dy = scenario.disturbance_matrix(t, me, "output")
        du = scenario.disturbance_matrix(t, ctl, "input")
        for d in scenario.disturbances:
            where = me if d.entry == "output" else ctl
            if d.channel not in where:
                notes.append(f"the {d.entry} disturbance on {d.channel!r} at t = {d.time_s:g} s does not enter the "
                             f"loop (the loop's {'measured channels' if d.entry == 'output' else 'plant inputs'} "
                             f"are {', '.join(where)})")
    else:
        dy, du = np.zeros((t.size, len(me))), np.zeros((t.size, len(ctl)))
    if noise_signals is not None:
        nz, extra = _noise_override(noise_signals, t, me)
        notes.extend(extra)
    elif noise and any(scenario.noise.std.get(ch, 0.0) > 0 for ch in me):
        if not isinstance(rng, np.random.Generator):
            raise InputError("rng", f"scenario {scenario.name!r} has sensor noise: pass a numpy.random.Generator "
                                    "(numpy.random.default_rng(seed)), or noise=False")
        nz = scenario.noise_matrix(t, me, rng)
    else:
        nz = np.zeros((t.size, len(me)))
    return _Exogenous(t, ref, dy, nz, du, tuple(notes))


def _saturation(loop: LoopModel, applied: np.ndarray) -> tuple[np.ndarray, dict]:
    ctl = loop.plant_inputs
    sat = np.zeros(applied.shape, dtype=bool)
    for j, c in enumerate(ctl):
        if c in loop.input_limits and c in loop.trim_inputs:
            lo, hi = loop.input_limits[c]
            tot = applied[:, j] + loop.trim_inputs[c]
            sat[:, j] = (tot < lo) | (tot > hi)
    n = max(1, applied.shape[0])
    return sat, {c: float(sat[:, j].sum() / n) for j, c in enumerate(ctl)}


#: A closed-loop pole whose mode grows by more than this factor over the run makes the run "diverged" even when
#: the state stayed below the divergence bound: a linear loop with such a pole has no bounded response.
UNSTABLE_GROWTH = 10.0


def _unstable_growth(A: np.ndarray, dt: float, duration_s: float) -> str | None:
    """Reason text if the closed loop ``A`` (discrete when ``dt`` > 0) has a pole that grows more than
    :data:`UNSTABLE_GROWTH` over ``duration_s``, else None (linear-systems stability, e.g. Franklin, Powell &
    Workman, *Digital Control of Dynamic Systems*, 3rd ed., sec. 4.3: unstable iff a pole has |z| > 1 / Re s > 0)."""
    if A.size == 0:
        return None
    ev = np.linalg.eigvals(A)
    if dt:
        rate = np.log(np.maximum(np.abs(ev), 1e-300)) / dt  # growth rate (1/s) of each discrete mode
    else:
        rate = ev.real
    k = int(np.argmax(rate))
    if rate[k] * duration_s <= math.log(UNSTABLE_GROWTH):
        return None
    where = f"|z| = {abs(ev[k]):.4g}" if dt else f"s = {ev[k]:.4g}"
    return (f"the closed loop is unstable (pole {where}, growth x{math.exp(min(rate[k] * duration_s, 700)):.3g} "
            f"over {duration_s:g} s): the response grows without bound")


def _run(loop: LoopModel, scenario_name: str, plants: Sequence[tuple], exo: Sequence[_Exogenous],
         labels: Sequence[str], deltas: Sequence[dict | None], controller_rate_hz, divergence_bound,
         sampled: bool) -> list[ClosedLoopResult]:
    """Close the loop with each plant and simulate all in one batch (shared or per-member exogenous inputs)."""
    H = loop.interconnection(controller_rate_hz)
    ins, outs, states = _cl_names(loop, H)
    mats = [_close(loop, H, G) for G in plants]
    batch = StateSpaceBatch(np.stack([m[0] for m in mats]), np.stack([m[1] for m in mats]),
                            np.stack([m[2] for m in mats]), np.stack([m[3] for m in mats]), dt=_dt_of(H),
                            state_names=states, input_names=ins, output_names=outs)
    t = exo[0].t
    if len(exo) == 1:
        U = exo[0].matrix()
    else:
        U = np.stack([e.matrix() for e in exo])
        if len(plants) != len(exo):
            raise InputError("exo", "one exogenous input per plant")
    plant_states = list(loop.plant.state_labels if loop.plant.nstates else [])
    # A state that every plant outputs as it is (C row = unit vector, D row = 0, the linearizations' y = x) is
    # read from the outputs; only the others are kept as states (keeping states forces the direct recursion).
    from_output = {}
    for j, s_name in enumerate(plant_states):
        if s_name in loop.plant_outputs:
            i = loop.plant_outputs.index(s_name)
            unit = np.zeros(len(plant_states))
            unit[j] = 1.0
            if all(np.array_equal(P[2][i], unit) and not np.any(P[3][i]) for P in plants):
                from_output[s_name] = s_name
    kept = [s_name for s_name in plant_states if s_name not in from_output]
    res = simulate_batch(batch, t, U, method="zoh", keep_states=kept, divergence_bound=divergence_bound)
    hdt = _dt_of(H)
    growth = [_unstable_growth(m[0], float(hdt) if hdt else 0.0, float(t[-1] - t[0])) for m in mats]
    ys, cmd, me, tr, ctl = (loop.plant_outputs, loop.controller.output_labels, loop.measured, loop.tracked,
                            loop.plant_inputs)
    out = []
    for i in range(len(plants)):
        r = res.sample(i)
        e = exo[0] if len(exo) == 1 else exo[i]
        k = r.t.size
        Y = r.outputs
        X = r.states
        xs = (np.column_stack([Y[from_output[n]] if n in from_output else X[n] for n in plant_states])
              if plant_states else np.zeros((k, 0)))
        controls = np.column_stack([Y[_CMD + c] for c in cmd]) if cmd else np.zeros((k, 0))
        cmd_full = np.column_stack([Y[_CMD + c] if c in cmd else np.zeros(k) for c in ctl])
        applied = cmd_full + e.du[:k]
        sat, frac = _saturation(loop, applied)
        out.append(ClosedLoopResult(
            t=readonly(r.t, copy=True), references=named(tr, e.ref[:k], copy=True),
            outputs=named(ys, np.column_stack([Y[y] for y in ys]), copy=True),
            states=named(plant_states, xs, copy=True), controls=named(cmd, controls, copy=True),
            applied_inputs=named(ctl, applied, copy=True),
            measurements=named(me, np.column_stack([Y[_YM + x] for x in me]), copy=True),
            errors=named(tr, np.column_stack([Y[_ERR + x] for x in tr]) if tr else np.zeros((k, 0)), copy=True),
            output_disturbances=named(me, e.dy[:k], copy=True), noise=named(me, e.noise[:k], copy=True),
            input_disturbances=named(ctl, e.du[:k], copy=True), saturated=named(ctl, sat, copy=True),
            saturated_fraction=frac,
            status=ExitStatus.DIVERGED if (r.status is ExitStatus.COMPLETED and growth[i]) else r.status,
            reason=growth[i] if (r.status is ExitStatus.COMPLETED and growth[i]) else r.reason,
            kind="linear", scenario=scenario_name, label=labels[i],
            deltas=deltas[i], dt=float(res.dt), sampled_data=sampled,
            controller_rate_hz=(1.0 / res.dt) if sampled else None, trim_states=dict(loop.trim_states),
            trim_inputs=dict(loop.trim_inputs), input_limits=dict(loop.input_limits), n_requested=int(t.size),
            notes=e.notes, design=loop.name))
    return out


def simulate_linear(loop: LoopModel, scenario: Scenario, rng: np.random.Generator | None = None, *,
                    delta: float | Mapping[str, float] | None = None, controller_rate_hz: float | None = None,
                    noise: bool = True, disturbances: bool = True, duration_s: float | None = None,
                    noise_signals: NamedSignals | Mapping[str, np.ndarray] | None = None,
                    divergence_bound: float | None = DEFAULT_DIVERGENCE_BOUND,
                    label: str | None = None) -> ClosedLoopResult:
    """Simulate the linear closed loop on a scenario (see the module docstring for the loop).

    Parameters
    ----------
    loop : LoopModel
    scenario : Scenario
        References (absolute ones have the trim subtracted), disturbances, noise, duration and step.
    rng : numpy.random.Generator, optional
        Source of the sensor noise; required when the scenario has noise on a measured channel and ``noise``.
    delta : float or mapping, optional
        Normalized uncertainty of the plant (None: the nominal plant).
    controller_rate_hz : float, optional
        Run a continuous controller in discrete time at this rate (ZOH equivalent, sampled-data loop). A
        discrete controller always runs at its own rate.
    noise, disturbances : bool
        Switch the scenario's sensor noise and its disturbances off.
    duration_s : float, optional
        Defaults to the scenario's.
    noise_signals : NamedSignals or mapping, optional
        A given noise realization on the measured channels (e.g. a nonlinear run's), instead of drawing one.
    divergence_bound : float or None
        Bound on ``|x|_inf`` of the closed-loop state beyond which the run stops as DIVERGED.
    label : str, optional

    Returns
    -------
    ClosedLoopResult
        With the exit status; a diverging loop is a status, not an exception.
    """
    t, sampled, _ = _grid(loop, scenario, controller_rate_hz, duration_s)
    exo = _exogenous(loop, scenario, t, rng, noise=noise, disturbances=disturbances, noise_signals=noise_signals)
    plant = loop.plant_matrices(delta)
    d = None if delta is None else loop.deltas(delta)
    lab = label or ("nominal" if delta is None else
                    (_label_delta(float(delta)) if isinstance(delta, numbers.Real) else "delta"))
    return _run(loop, scenario.name, [plant], [exo], [lab], [d], controller_rate_hz, divergence_bound, sampled)[0]


def simulate_family(loop: LoopModel, scenario: Scenario, rng: np.random.Generator | None = None, *,
                    deltas: Sequence[float] = DEFAULT_DELTAS, samples: int = 0,
                    controller_rate_hz: float | None = None, noise: bool = True, disturbances: bool = True,
                    duration_s: float | None = None,
                    divergence_bound: float | None = DEFAULT_DIVERGENCE_BOUND) -> FamilyResult:
    """The scenario on the uncertainty family: a delta grid and ``samples`` random deltas, run in one batch.

    Parameters
    ----------
    loop : LoopModel
        With an uncertain plant.
    scenario : Scenario
    rng : numpy.random.Generator, optional
        Draws the one noise realization every member shares first (exactly the draw of :func:`simulate_linear`
        with the same generator), then the random deltas (``UncertainSystem.sample_deltas``: uniform in [-1, 1]
        per element). Required when ``samples > 0`` or the scenario has noise.
    deltas : sequence of float
        Grid values (normalized, each applied to every element); default -1, -0.5, 0, 0.5, 1.
    samples : int
        Number of random members.
    controller_rate_hz, noise, disturbances, duration_s, divergence_bound
        As :func:`simulate_linear`.

    Returns
    -------
    FamilyResult
        Member ``delta=0`` equals the nominal run of :func:`simulate_linear` with the same noise.
    """
    grid = _family_grid(deltas)
    results = [r for chunk in family_chunks(loop, scenario, rng, deltas=grid, samples=samples, chunk_size=None,
                                            controller_rate_hz=controller_rate_hz, noise=noise,
                                            disturbances=disturbances, duration_s=duration_s,
                                            divergence_bound=divergence_bound)
               for r in chunk]
    return FamilyResult(results=tuple(results), grid=tuple(grid), n_samples=int(samples), elements=loop.elements,
                        scenario=scenario.name)


def _family_grid(deltas: Sequence[float]) -> list[float]:
    grid = []
    for i, d in enumerate(deltas):
        if isinstance(d, bool) or not isinstance(d, numbers.Real) or not math.isfinite(float(d)):
            raise InputError(f"deltas[{i}]", f"must be a finite number, got {d!r}")
        grid.append(float(d))
    return grid


def family_chunks(loop: LoopModel, scenario: Scenario, rng: np.random.Generator | None = None, *,
                  deltas: Sequence[float] = DEFAULT_DELTAS, samples: int = 0, chunk_size: int | None = 64,
                  controller_rate_hz: float | None = None, noise: bool = True, disturbances: bool = True,
                  duration_s: float | None = None,
                  divergence_bound: float | None = DEFAULT_DIVERGENCE_BOUND) -> Iterator[tuple[ClosedLoopResult, ...]]:
    """The members of :func:`simulate_family`, ``chunk_size`` at a time, so that a large family streams through
    bounded memory (each chunk can be written out and dropped before the next is simulated).

    The noise realization and all the random deltas are drawn before the first chunk, in the order of
    :func:`simulate_family`, and each member is simulated on its own (the batch only shares the loop), so the
    members equal those of :func:`simulate_family` with the same generator whatever the chunk size.

    Parameters
    ----------
    chunk_size : int or None
        Members per chunk (None: all in one).
    loop, scenario, rng, deltas, samples, controller_rate_hz, noise, disturbances, duration_s, divergence_bound
        As :func:`simulate_family`.

    Yields
    ------
    tuple of ClosedLoopResult
        The next members: the grid deltas first, then the samples ``sample 0``, ``sample 1``, ...
    """
    if loop.uncertain is None:
        raise InputError("loop.uncertain", f"design {loop.name!r} has no uncertain plant; build one with "
                                           "helirobust.heli.parameter_uncertainty.mass_uncertainty and pass it to the "
                                           "loop")
    grid = _family_grid(deltas)
    if isinstance(samples, bool) or not isinstance(samples, numbers.Integral) or samples < 0:
        raise InputError("samples", f"must be a non-negative integer, got {samples!r}")
    samples = int(samples)
    if not grid and samples == 0:
        raise InputError("deltas", "the family is empty: give grid deltas or samples > 0")
    if samples and not isinstance(rng, np.random.Generator):
        raise InputError("rng", "random family members need a numpy.random.Generator")
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, numbers.Integral)
                                   or chunk_size < 1):
        raise InputError("chunk_size", f"must be a positive integer or None, got {chunk_size!r}")
    return _family_chunks(loop, scenario, rng, grid, samples, chunk_size, controller_rate_hz, noise, disturbances,
                          duration_s, divergence_bound)


def _family_chunks(loop, scenario, rng, grid, samples, chunk_size, controller_rate_hz, noise, disturbances,
                   duration_s, divergence_bound):
    t, sampled, _ = _grid(loop, scenario, controller_rate_hz, duration_s)
    exo = _exogenous(loop, scenario, t, rng, noise=noise, disturbances=disturbances)
    drawn = loop.uncertain.sample_deltas(samples, rng) if samples else []
    dvals = [loop.deltas(d) for d in grid] + [loop.deltas({k: float(v) for k, v in d.items()}) for d in drawn]
    labels = [_label_delta(d) for d in grid] + [f"sample {i}" for i in range(samples)]
    step = len(dvals) if chunk_size is None else int(chunk_size)
    for start in range(0, len(dvals), step):
        part = slice(start, start + step)
        plants = [loop.plant_matrices(d) for d in dvals[part]]
        yield tuple(_run(loop, scenario.name, plants, [exo], labels[part], dvals[part], controller_rate_hz,
                         divergence_bound, sampled))


def unit_step_scenario(channel: str, *, duration_s: float = 10.0, dt_s: float = 0.01,
                       step_time_s: float = 0.0, flight: str = "hover") -> Scenario:
    """A scenario with a unit step (deviation from trim) on one channel and nothing else."""
    return Scenario(name=f"unit-step-{channel}", description=f"unit step on the {channel} reference",
                    flight=flight, duration_s=float(duration_s), dt_s=float(dt_s),
                    references=(Reference(channel, (float(step_time_s),), (1.0,)),),
                    source="paper Figs 15 and 21 (unit-step tracking)")


def unit_step_responses(loop: LoopModel, *, duration_s: float = 10.0, dt_s: float = 0.01,
                        step_time_s: float = 0.0, delta: float | Mapping[str, float] | None = None,
                        controller_rate_hz: float | None = None,
                        divergence_bound: float | None = DEFAULT_DIVERGENCE_BOUND) -> StepResponses:
    """Unit-step tracking runs (paper Figs 15 and 21): a unit step on each tracked reference in turn, noise and
    disturbances off, all runs in one batch.

    Parameters
    ----------
    loop : LoopModel
    duration_s, dt_s : float
        Length (s) and step (s) of each run (a discrete controller imposes its own step).
    step_time_s : float
        When the step occurs (s).
    delta : float or mapping, optional
        Plant uncertainty (None: nominal).
    controller_rate_hz, divergence_bound
        As :func:`simulate_linear`.

    Returns
    -------
    StepResponses
    """
    if not loop.tracked:
        raise InputError("loop.controller", "the controller tracks no channel (no e_<channel> input)")
    if not (0.0 <= float(step_time_s) < float(duration_s)):
        raise InputError("step_time_s", f"must lie in [0, duration_s = {duration_s:g}), got {step_time_s!r}")
    scens = [unit_step_scenario(ch, duration_s=duration_s, dt_s=dt_s, step_time_s=step_time_s)
             for ch in loop.tracked]
    t, sampled, _ = _grid(loop, scens[0], controller_rate_hz, duration_s)
    exos = [_exogenous(loop, s, t, None, noise=False, disturbances=False) for s in scens]
    plant = loop.plant_matrices(delta)
    d = None if delta is None else loop.deltas(delta)
    n = len(scens)
    runs = _run(loop, "unit-step", [plant] * n, exos, [f"step {ch}" for ch in loop.tracked], [d] * n,
                controller_rate_hz, divergence_bound, sampled)
    runs = [_replace_scenario(r, s.name) for r, s in zip(runs, scens)]
    return StepResponses(channels=loop.tracked, results=dict(zip(loop.tracked, runs)),
                         step_time_s=float(step_time_s))


def _replace_scenario(r: ClosedLoopResult, name: str) -> ClosedLoopResult:
    return replace(r, scenario=name)
