"""The linear closed loop of a design: its plant, controller and trim (:class:`LoopModel`), built once and
closed with a plant, nominal or at an uncertainty delta (:func:`closed_loop`).

The loop (paper Section 4, Figs 10-21; signals are deviations from the trim point)::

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
with each plant of an uncertainty family costs a few small matrix products. A discrete controller (or a
continuous one run at a controller rate, converted to its ZOH equivalent) closes a sampled-data loop with the
plant discretized exactly at the controller's period.

The runs of the loop on scenarios are :mod:`helirobust.heli.closed_loop`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Mapping

import control
import numpy as np

from ..errors import InputError, UnsupportedError
from ..robust.discretize import discretize
from ..robust.lft import check_invertible, lft_lower_data
from ..robust.plant import named_ss
from ..robust.uncertain import UncertainSystem
from ..robust.uncertain import interconnect as _interconnect
from ..robust.uncertain import series
from .airframe import Airframe, load_airframe
from .design import AirframePlant, DesignResult, LoadedDesign, load_design
from .flight.velocity_hold import VelocityHold
from .trim import TrimPoint
from .parameter_uncertainty import UncertainModel, mass_uncertainty
from .uncertain_plant import servo_bank
from .uncertain_parameters import DEFAULT_MASS_RANGE

__all__ = ["LoopModel", "loop_from_design", "closed_loop", "close_matrices", "closed_loop_names", "sample_time_of"]

# Prefixes of the closed loop's signal names (a plant signal may not use them).
_REF, _DY, _NOISE, _DU, _YM, _CMD, _UIN, _YOUT, _ERR = "ref_", "dy_", "n_", "du_", "ym_", "cmd_", "uin_", "y_", "e_"


def sample_time_of(sys: control.StateSpace) -> float:
    """0 for a continuous system, its sample time (s) for a discrete one; ``True`` (unspecified) kept."""
    if sys.isctime(strict=True) or sys.dt is None:
        return 0.0
    return True if sys.dt is True else float(sys.dt)


def _finite_matrices(sys: control.StateSpace, field_name: str) -> None:
    for nm in "ABCD":
        M = np.asarray(getattr(sys, nm), dtype=float)
        if M.size and not np.all(np.isfinite(M)):
            raise InputError(f"{field_name}.{nm}", "contains NaN or infinite entries")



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
    velocity_hold : VelocityHold, optional
        The design's attitude command, velocity hold (:mod:`helirobust.heli.flight.velocity_hold`): flown by the
        nonlinear flights of the loop. The linear runs fly the design's controller alone (the hold is a mode
        switch, not a linear system); its linear margins are in the flight criteria.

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
    velocity_hold: VelocityHold | None = None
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
        kdt = sample_time_of(K)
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
        dt = sample_time_of(K)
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
        hold = VelocityHold.from_summary(design.summary.get("velocity_hold"))
    elif isinstance(design, DesignResult):
        cfg, G = design.config, design.model
        hold = design.velocity_hold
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
        if p.servos:  # the design model has the nominal servos in series with the controls, after its states
            Us = series(servo_bank(af, list(U.system.input_labels)), U.system)
            U = Us.with_state_order(list(U.system.state_labels) +
                                    [x for x in Us.state_labels if x not in U.system.state_labels])
    elif uncertainty is not None:
        U = uncertainty
    return LoopModel(plant=G, controller=K, uncertain=U, trim_point=tp, airframe=af, name=cfg.name,
                     sensor_delay_s=cfg.sensor_delay_s, velocity_hold=hold)


def close_matrices(loop: LoopModel, H: control.StateSpace, plant: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Matrices of ``Fl(H, G_s)``: the plant ``(A, B, C, D)``, discretized exactly with a zero-order hold at H's
    sample time when H is discrete (:func:`helirobust.robust.discretize.discretize`)."""
    dt = sample_time_of(H)
    A, B, C, D = plant
    if dt and A.size:
        d = discretize(control.ss(A, B, C, D), dt, "zoh")
        A, B = d.Phi, d.Gamma_now
    nu, ny = len(loop.plant_inputs), len(loop.plant_outputs)
    return lft_lower_data(H, (A, B, C, D), nmeas=nu, ncon=ny)


def closed_loop_names(loop: LoopModel, H: control.StateSpace):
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
    A, B, C, D = close_matrices(loop, H, loop.plant_matrices(delta))
    ins, outs, states = closed_loop_names(loop, H)
    return named_ss(A, B, C, D, sample_time_of(H), inputs=ins, outputs=outs, states=states or None, name="closed_loop")
