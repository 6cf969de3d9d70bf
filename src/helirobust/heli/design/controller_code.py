"""A design's discrete controller as code for a flight computer: everything the C99 and Python code
(:mod:`.code_render`) hold, as one :class:`ControllerCode` (:func:`controller_code` for one design, with
the heading-heave stabilizer beside it where the design leaves the collective and tail rotor free;
:func:`scheduled_code` for a scheduled controller).

The code runs on absolute signals: it takes the measured channels and the references as a flight computer
has them (SI units), forms the controller input ``v`` with the convention of the export (docs/exports.md:
``e_<ch> = r_<ch> - y_<ch>``, ``<ch> = y_<ch> - y_trim``), computes ``u = C x + D v``, adds the trim command,
clips it at the actuator limits and updates the state ``x+ = x + ((A - I) x + B v)``.
``A - I`` is stored rather than ``A`` (the delta form: poles near ``z = 1`` keep their distance to 1 in single
precision; Middleton & Goodwin, Digital Control and Estimation: A Unified Approach, 1990, ch. 2). The optional
anti-windup is conditional integration: while a command is clipped, the states of the slow modes (poles slower
than :data:`SLOW_MODE_RAD_S`, :func:`helirobust.robust.realization.slow_modes`) are held. It is off by
default, and then the update is the one of the nonlinear flight
(:mod:`helirobust.heli.flight`), which clips the command and leaves the controller state alone. The
realization is the scaled real modal form (or the Schur form) for accuracy in single precision, each
controller of the code (a block) in its own.

A scheduled controller's code runs the law of :class:`helirobust.heli.flight.scheduled.ScheduledController`
and of the nonlinear flight's kernel (:mod:`helirobust.heli.flight._kernel`): every point's controllers at every
sample, the low-pass filtered scheduling variable, piecewise-linear weights of the two neighbouring points,
the trim interpolated with them, and the point outputs blended, or their increments summed into a held
command (the velocity form, Kaminer, Pascoal, Khargonekar & Coleman, Automatica 31(8), 1995).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ...errors import InputError
from ...robust.discretize import discretize
from ...robust.realization import Realization, modal_realization, slow_modes
from ..flight.controllers import LoopController
from ..flight.scheduled import ScheduledController, blend_weights
from ..flight.velocity_hold import VelocityHold
from ..signals import NONLINEAR_STATES
from .exchange import DesignExport

__all__ = ["ControllerCode", "CodeSchedule", "CodeBlock", "CodeHold", "CodeState", "controller_code",
           "scheduled_code", "SLOW_MODE_RAD_S"]

#: Modes of the controller slower than this (rad/s; ``|z| > exp(-SLOW_MODE_RAD_S dt)``) are held by the
#: anti-windup while a command is clipped: the integrators and near-integrators of the weights.
SLOW_MODE_RAD_S = 1.0


@dataclass(frozen=True)
class CodeSchedule:
    """The scheduling of a scheduled controller's code (:func:`scheduled_code`), the law of
    :class:`~helirobust.heli.flight.scheduled.ScheduledController`.

    Attributes
    ----------
    variable : str
        The scheduling variable (a measured channel, absolute; the step function takes it as ``sched``).
    values : numpy.ndarray (n_points)
        Its values at the design points, increasing.
    filter_tau_s, alpha : float
        Time constant (s) of the first-order low-pass on the variable and its coefficient
        ``s += alpha (sched - s)`` at the sample time (1: no filter); the first sample sets ``s = sched``.
    blending : {"increments", "outputs"}
        What the weights act on (:data:`~helirobust.heli.flight.scheduled.BLENDINGS`).
    measured_trims : numpy.ndarray (n_points, n_meas)
        Each point's trim of the measured channels (absolute).
    command_trims : numpy.ndarray (n_points, n_u)
        Each point's trim command (absolute, rad).
    """

    variable: str
    values: np.ndarray
    filter_tau_s: float
    alpha: float
    blending: str
    measured_trims: np.ndarray
    command_trims: np.ndarray

    @property
    def npts(self) -> int:
        return int(self.values.size)

    def weights(self, s: float) -> np.ndarray:
        """Weights of the points at the filtered value ``s``
        (:func:`~helirobust.heli.flight.scheduled.blend_weights`)."""
        return blend_weights(self.values, s)


@dataclass(frozen=True)
class CodeHold:
    """The velocity hold of a design's code (:mod:`helirobust.heli.flight.velocity_hold`), the law the nonlinear
    flight's kernel runs, on absolute signals.

    Each sample, per axis ``i``: ``b = gain (meas[vel] - trim_vel)``, ``l += beta (b - l)``; while the stick
    is deflected (``|ref[att] - trim_att| > threshold``) ``f = ref[att] - trim_att``, else
    ``f += alpha ((b - l) - f)`` and the controller sees ``trim_att + f`` as the attitude reference.

    Attributes
    ----------
    attitudes, velocities : tuple of str
    ref_index, vel_index : tuple of int
        Per axis, the index of the attitude in ``ref`` and of the velocity in ``meas``.
    gains : numpy.ndarray
        rad per m/s.
    attitude_trim, velocity_trim : numpy.ndarray
        The trims the deviations are taken from (absolute; rad, m/s).
    threshold_rad, alpha, beta : float
    """

    attitudes: tuple[str, ...]
    velocities: tuple[str, ...]
    ref_index: tuple[int, ...]
    vel_index: tuple[int, ...]
    gains: np.ndarray
    attitude_trim: np.ndarray
    velocity_trim: np.ndarray
    threshold_rad: float
    alpha: float
    beta: float

    @property
    def naxes(self) -> int:
        return len(self.attitudes)

    def apply(self, f: np.ndarray, lp: np.ndarray, meas: np.ndarray, ref: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(f, l, ref seen by the controller)`` after one sample (the arrays are not changed)."""
        f, lp, rr = f.copy(), lp.copy(), np.array(ref, dtype=float)
        for i in range(self.naxes):
            b = self.gains[i] * (meas[self.vel_index[i]] - self.velocity_trim[i])
            lp[i] += self.beta * (b - lp[i])
            dev = rr[self.ref_index[i]] - self.attitude_trim[i]
            if abs(dev) > self.threshold_rad:
                f[i] = dev
            else:
                f[i] += self.alpha * ((b - lp[i]) - f[i])
                rr[self.ref_index[i]] = self.attitude_trim[i] + f[i]
        return f, lp, rr


@dataclass(frozen=True)
class CodeBlock:
    """One controller of the code (a point's design controller, a heading-heave stabilizer): its name, its
    point (0 for one design), where its states, inputs and outputs sit in the stacked realization, and its
    realization's form and conditioning."""

    name: str
    point: int
    states: tuple[int, int]
    inputs: tuple[int, int]
    outputs: tuple[int, int]
    form: str
    condition: float


@dataclass(frozen=True)
class ControllerCode:
    """Everything the generated code holds, in its realization.

    The controllers of the code (one design's controller, the heading-heave stabilizer beside it, or every
    point's controllers of a schedule) are stacked block-diagonally, each block in its own realization.

    Attributes
    ----------
    design : str
    dt : float
        Sample time (s).
    realization : Realization
        ``A``, ``B``, ``C``, ``D`` of the code (block diagonal over :attr:`blocks`) and the transformation
        from the design's realization; ``condition`` is the largest of the blocks'.
    slow : numpy.ndarray of bool (nx)
        The states the anti-windup holds while a command is clipped.
    measured : tuple of str
        The measured channels, in the order of the step function's ``meas`` array (absolute values).
    measured_trim : numpy.ndarray
        Their trim values (of the first point for a schedule).
    references : tuple of str
        The channels with a reference, in the order of the ``ref`` array (absolute references).
    inputs : tuple of (str, int, int)
        Per controller input: its name, the index into ``meas`` and the index into ``ref`` (-1: a measurement).
    commands : tuple of str
        The actuator commands, in the order of ``cmd``.
    command_trim, command_min, command_max : numpy.ndarray
        Trim command (of the first point for a schedule) and limits (absolute, rad; infinite where none).
    content_sha256, version : str
        Of the export it was generated from.
    outputs : tuple of (str, int, int)
        Per controller output: its name (``<block>.<command>``), the index into ``cmd`` it is added to and
        its point.
    blocks : tuple of CodeBlock
    schedule : CodeSchedule or None
        None for one design.
    hold : CodeHold or None
        The design's velocity hold (None: none).
    """

    design: str
    dt: float
    realization: Realization
    slow: np.ndarray
    measured: tuple[str, ...]
    measured_trim: np.ndarray
    references: tuple[str, ...]
    inputs: tuple[tuple[str, int, int], ...]
    commands: tuple[str, ...]
    command_trim: np.ndarray
    command_min: np.ndarray
    command_max: np.ndarray
    content_sha256: str
    version: str
    outputs: tuple[tuple[str, int, int], ...] = ()
    blocks: tuple[CodeBlock, ...] = ()
    schedule: CodeSchedule | None = None
    hold: CodeHold | None = None

    @property
    def nx(self) -> int:
        return self.realization.A.shape[0]

    def initial_state(self) -> CodeState:
        """The state at the trim: zero controller state, no blended sum yet, the filter not started, the
        velocity hold's filters at zero."""
        nh = 0 if self.hold is None else self.hold.naxes
        return CodeState(np.zeros(self.nx), np.zeros(len(self.commands)), np.zeros(len(self.outputs)), 0.0, False,
                         np.zeros(nh), np.zeros(nh))

    def step(self, state: CodeState, meas, ref, sched: float | None = None, *,
             anti_windup: bool = False) -> tuple[CodeState, np.ndarray]:
        """One sample in numpy, the same arithmetic as the generated code: ``(next state, cmd)``; ``sched`` is
        the measured scheduling variable (absolute) of a scheduled controller."""
        meas, ref = np.asarray(meas, dtype=float), np.asarray(ref, dtype=float)
        R, sc = self.realization, self.schedule
        s, started, usum, yprev = state.sched, state.started, state.usum.copy(), state.yprev.copy()
        hf, hl = state.hold_f, state.hold_l
        if self.hold is not None:
            hf, hl, ref = self.hold.apply(hf, hl, meas, ref)
        if sc is not None:
            if sched is None:
                raise InputError("sched", f"the scheduled controller needs the measured {sc.variable}")
            s = float(sched) if not started else s + sc.alpha * (float(sched) - s)
            started = True
            w = sc.weights(s)
            ytrim, utrim = w @ sc.measured_trims, w @ sc.command_trims
        else:
            w, ytrim, utrim = np.ones(1), self.measured_trim, self.command_trim
        x = state.x
        v = np.array([ref[r] - meas[m] if r >= 0 else meas[m] - ytrim[m] for _, m, r in self.inputs])
        y = R.C @ x + R.D @ v
        u = utrim.copy()
        for o, (_, c, p) in enumerate(self.outputs):
            if sc is not None and sc.blending == "increments":
                usum[c] += w[p] * (y[o] - yprev[o])
            elif sc is not None:
                u[c] += w[p] * y[o]
            else:
                u[c] += y[o]
        yprev = y
        if sc is not None and sc.blending == "increments":
            u = u + usum
        cmd = np.clip(u, self.command_min, self.command_max)
        xn = x + ((R.A - np.eye(self.nx)) @ x + R.B @ v)
        if anti_windup and np.any(cmd != u):
            xn[self.slow] = x[self.slow]
        return CodeState(xn, usum, yprev, s, started, hf, hl), cmd

    def run(self, meas_seq, ref_seq, sched_seq=None, *, anti_windup: bool = False) -> np.ndarray:
        """The commands (n, nu) for sequences of measurements (n, n_meas), references (n, n_ref) and, for a
        scheduled controller, scheduling values (n)."""
        st = self.initial_state()
        meas_seq, ref_seq = np.atleast_2d(meas_seq), np.atleast_2d(ref_seq)
        sched_seq = [None] * len(meas_seq) if sched_seq is None else np.asarray(sched_seq, dtype=float)
        out = []
        for m, r, s in zip(meas_seq, ref_seq, sched_seq):
            st, c = self.step(st, m, r, s, anti_windup=anti_windup)
            out.append(c)
        return np.array(out)


@dataclass(frozen=True)
class CodeState:
    """The state of :meth:`ControllerCode.step`: controller state ``x``, the held sum of blended increments
    ``usum`` (per command), the last outputs ``yprev``, the filtered scheduling variable and whether the filter
    has started, the velocity hold's filter and washout states (what the C ``hr_state`` holds)."""

    x: np.ndarray
    usum: np.ndarray
    yprev: np.ndarray
    sched: float
    started: bool
    hold_f: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    hold_l: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class _Block:
    """A controller before realization: discrete matrices, input labels, driven commands, its point."""

    name: str
    point: int
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]


def _channel(label: str) -> tuple[str, bool]:
    """``(channel, is_error)`` of a controller input named by the convention (``e_<ch>`` or ``<ch>``)."""
    if label.startswith("e_") and label[2:] in NONLINEAR_STATES:
        return label[2:], True
    return label, False


def _check_stable(b: _Block) -> None:
    """Refuse a block with a pole on or outside the unit circle, other than an exact integrator (z = 1, the
    LQI stabilizer's integrators, held by the anti-windup)."""
    if not b.A.size:
        return
    z = np.linalg.eigvals(b.A)
    bad = z[(np.abs(z) >= 1.0) & (np.abs(z - 1.0) > 1e-9)]
    if bad.size:
        rho = float(np.max(np.abs(bad)))
        raise InputError("controller", f"the discrete controller {b.name!r} is not stable (pole |z| = {rho:.6g} "
                                       ">= 1): code for a flight computer needs a stable controller")


def _assemble(blocks: list[_Block], *, design: str, dt: float, trims: list[tuple[Mapping, Mapping]],
              limits: Mapping[str, tuple[float, float]], references: tuple[str, ...], slow_mode_rad_s: float,
              content_sha256: str, version: str, schedule: dict | None = None) -> ControllerCode:
    """Realize each block (:func:`modal_realization`), stack them, and wire the inputs, outputs and trims.

    ``trims``: per point, ``(states, inputs)`` mappings of absolute trim values; ``limits``: command ->
    ``(min, max)``; ``references``: the reference channels first in ``ref`` (further error channels follow);
    ``schedule``: ``variable``, ``values``, ``filter_tau_s``, ``alpha``, ``blending`` of a scheduled controller.
    """
    for b in blocks:
        _check_stable(b)
    reals = [modal_realization(b.A, b.B, b.C, b.D) for b in blocks]
    labels = [lab for b in blocks for lab in b.inputs]
    measured = tuple(dict.fromkeys(_channel(lab)[0] for lab in labels))
    refs = tuple(dict.fromkeys(list(references) + [c for c, e in map(_channel, labels) if e]))
    ins = tuple((lab, measured.index(_channel(lab)[0]), refs.index(_channel(lab)[0]) if _channel(lab)[1] else -1)
                for lab in labels)
    cmds = tuple(dict.fromkeys(o for b in blocks for o in b.outputs))
    outs = tuple((f"{b.name}.{o}", cmds.index(o), b.point) for b in blocks for o in b.outputs)
    nx = sum(r.A.shape[0] for r in reals)
    nv, ny = len(labels), len(outs)
    A, B, C, D, T = np.zeros((nx, nx)), np.zeros((nx, nv)), np.zeros((ny, nx)), np.zeros((ny, nv)), np.zeros((nx, nx))
    slow = np.zeros(nx, dtype=bool)
    info, ix, iv, iy = [], 0, 0, 0
    for b, r in zip(blocks, reals):
        n, m, p = r.A.shape[0], r.B.shape[1], r.D.shape[0]
        A[ix:ix + n, ix:ix + n], B[ix:ix + n, iv:iv + m], T[ix:ix + n, ix:ix + n] = r.A, r.B, r.T
        C[iy:iy + p, ix:ix + n], D[iy:iy + p, iv:iv + m] = r.C, r.D
        slow[ix:ix + n] = slow_modes(r.A, radius=math.exp(-float(slow_mode_rad_s) * dt)) if n else slow[ix:ix]
        info.append(CodeBlock(b.name, b.point, (ix, ix + n), (iv, iv + m), (iy, iy + p), r.form, r.condition))
        ix, iv, iy = ix + n, iv + m, iy + p
    forms = dict.fromkeys(r.form for r in reals if r.form != "static")
    R = Realization(A, B, C, D, T, "/".join(forms) or "static", max(r.condition for r in reals))
    ytrims = np.array([[st.get(c, 0.0) for c in measured] for st, _ in trims], dtype=float)
    utrims = np.array([[ut.get(c, 0.0) for c in cmds] for _, ut in trims], dtype=float)
    lo = np.array([limits[c][0] if c in limits else -math.inf for c in cmds], dtype=float)
    hi = np.array([limits[c][1] if c in limits else math.inf for c in cmds], dtype=float)
    sched = None
    if schedule is not None:
        sched = CodeSchedule(variable=str(schedule["variable"]), values=np.asarray(schedule["values"], dtype=float),
                             filter_tau_s=float(schedule["filter_tau_s"]), alpha=float(schedule["alpha"]),
                             blending=str(schedule["blending"]), measured_trims=ytrims, command_trims=utrims)
        if sched.variable not in measured:
            raise InputError("schedule.variable", f"the scheduling variable {sched.variable!r} is not measured by "
                                                  f"the point controllers (they measure {', '.join(measured)})")
    return ControllerCode(design=design, dt=dt, realization=R, slow=slow, measured=measured,
                          measured_trim=ytrims[0], references=refs, inputs=ins, commands=cmds,
                          command_trim=utrims[0], command_min=lo, command_max=hi, content_sha256=content_sha256,
                          version=version, outputs=outs, blocks=tuple(info), schedule=sched)


def _loop_block(c: LoopController, name: str, point: int, dt: float) -> _Block:
    """A :class:`LoopController` at sample time ``dt`` (zero-order hold of a continuous one, exactly as the
    nonlinear flight discretizes it)."""
    A, B, C, D = (np.array(m, dtype=float) for m in c.discretized(dt))
    return _Block(name, point, A, B, C, D, tuple(ci.label for ci in c.mapping.inputs), tuple(c.mapping.outputs))


def controller_code(export: DesignExport, *, rate_hz: float | None = None,
                    slow_mode_rad_s: float = SLOW_MODE_RAD_S, stabilizer: LoopController | None = None,
                    input_limits: Mapping[str, tuple[float, float]] | None = None,
                    velocity_hold: VelocityHold | None = None) -> ControllerCode:
    """The :class:`ControllerCode` of an export's discrete controller, and of the heading-heave stabilizer
    beside it when one is given.

    Parameters
    ----------
    export : DesignExport
    rate_hz : float, optional
        For a design without a discrete controller: discretize the continuous one at this rate with a
        zero-order hold (exactly as the nonlinear flight does). A design with a discrete controller must not
        get another rate.
    slow_mode_rad_s : float
        The anti-windup holds the modes slower than this (rad/s).
    stabilizer : LoopController, optional
        A second controller in the same step function (the heading-heave LQI of a design that drives only the
        cyclics, :func:`helirobust.heli.baselines.heading_heave_stabilizer`), discretized at the sample time
        with a zero-order hold as the nonlinear flight does.
    input_limits : mapping, optional
        Command -> ``(min, max)`` (absolute, rad) for the commands the export has no limits of (the
        stabilizer's).
    velocity_hold : VelocityHold, optional
        The design's velocity hold (``design.json``'s ``velocity_hold``), run by the step function before the
        controller (:class:`CodeHold`) as the nonlinear flight runs it.

    Raises
    ------
    InputError
        (``--rate``) a continuous-only design without a rate, or a rate that differs from the design's; an
        unstable discrete controller (field ``controller``).
    """
    K = export.controller_discrete
    if K is None:
        if rate_hz is None:
            raise InputError("--rate", f"design {export.data['provenance']['design']!r} has only a continuous "
                                       "controller: give --rate HZ to discretize it with a zero-order hold, or "
                                       "design it with synthesis.sample_time_s")
        d = discretize(export.controller, 1.0 / float(rate_hz), "zoh")
        A, B, C, D, dt = d.Phi, d.Gamma_now, d.C, d.D, 1.0 / float(rate_hz)
    else:
        dt = float(K.dt)
        if rate_hz is not None and not math.isclose(1.0 / float(rate_hz), dt, rel_tol=1e-9):
            raise InputError("--rate", f"the design's discrete controller runs at {1 / dt:g} Hz; drop --rate or "
                                       f"give --rate {1 / dt:g}")
        A, B, C, D = (np.asarray(m, dtype=float) for m in (K.A, K.B, K.C, K.D))
    Kc = export.controller
    blocks = [_Block("K", 0, A, B, C, D, tuple(Kc.input_labels), tuple(Kc.output_labels))]
    if stabilizer is not None:
        blocks.append(_loop_block(stabilizer, stabilizer.name or "stabilizer", 0, dt))
    trim = export.trim
    limits = {c: (v["min"], v["max"]) for c, v in (export.actuator_limits or {}).items()}
    limits = {**dict(input_limits or {}), **limits}
    code = _assemble(blocks, design=str(export.data["provenance"]["design"]), dt=dt,
                     trims=[(trim["states"], trim["inputs"]) if trim else ({}, {})], limits=limits,
                     references=tuple(export.tracked), slow_mode_rad_s=slow_mode_rad_s,
                     content_sha256=export.content_sha256, version=export.version)
    if velocity_hold is None:
        return code
    return dataclasses.replace(code, hold=_code_hold(code, velocity_hold))


def _code_hold(code: ControllerCode, hold: VelocityHold) -> CodeHold:
    """The :class:`CodeHold` of ``hold`` in the signal orders of ``code``.

    Raises
    ------
    InputError
        (``velocity_hold``) an axis whose attitude has no reference or whose velocity is not measured.
    """
    hold.check_signals(code.references, code.measured)
    mt = dict(zip(code.measured, code.measured_trim))
    p = hold.kernel_parameters(code.dt)
    return CodeHold(attitudes=tuple(a.attitude for a in hold.axes), velocities=tuple(a.velocity for a in hold.axes),
                    ref_index=tuple(code.references.index(a.attitude) for a in hold.axes),
                    vel_index=tuple(code.measured.index(a.velocity) for a in hold.axes),
                    gains=np.array([a.gain for a in hold.axes], dtype=float),
                    attitude_trim=np.array([mt.get(a.attitude, 0.0) for a in hold.axes], dtype=float),
                    velocity_trim=np.array([mt[a.velocity] for a in hold.axes], dtype=float),
                    threshold_rad=float(p[0]), alpha=float(p[1]), beta=float(p[2]))


def scheduled_code(schedule: ScheduledController, *, dt: float, input_limits: Mapping[str, tuple[float, float]],
                   design: str, content_sha256: str, version: str, references: tuple[str, ...] = (),
                   slow_mode_rad_s: float = SLOW_MODE_RAD_S) -> ControllerCode:
    """The :class:`ControllerCode` of a scheduled controller: every point's controllers at sample time ``dt``
    (s), each point's trim, and the scheduling law of :class:`ScheduledController` (low-pass on the measured
    variable, piecewise-linear weights of the two neighbouring points, the trim interpolated with them, the
    point outputs or their increments blended).

    ``input_limits``: command -> ``(min, max)`` (absolute, rad); ``references``: the tracked channels, first in
    ``ref``; ``content_sha256``: of the schedule's export.

    Raises
    ------
    InputError
        A point controller that is not stable (field ``controller``), a scheduling variable that no controller
        measures.
    """
    if not isinstance(schedule, ScheduledController):
        raise InputError("schedule", f"expected a ScheduledController, got {type(schedule).__name__}")
    dt = float(dt)
    blocks = [_loop_block(c, f"p{i}.{c.name or f'controller{j}'}", i, dt)
              for i, pt in enumerate(schedule.points) for j, c in enumerate(pt.controllers)]
    trims = [(pt.trim.states, pt.trim.inputs) for pt in schedule.points]
    return _assemble(blocks, design=design, dt=dt, trims=trims, limits=input_limits, references=tuple(references),
                     slow_mode_rad_s=slow_mode_rad_s, content_sha256=content_sha256, version=version,
                     schedule={"variable": schedule.variable, "values": schedule.values,
                               "filter_tau_s": schedule.filter_tau_s, "alpha": schedule.filter_alpha(dt),
                               "blending": schedule.blending})
