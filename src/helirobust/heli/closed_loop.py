"""Linear closed-loop simulation of a design on the paper's scenarios: nominal and uncertainty family.

The loop and its closing with a plant are :mod:`helirobust.heli.loop_model`; here it is run on scenarios.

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
from dataclasses import dataclass, replace
from typing import Iterator, Mapping, Sequence

import numpy as np

from ..errors import ConfigError, InputError
from ..robust.lsim import DEFAULT_DIVERGENCE_BOUND, StateSpaceBatch, simulate_batch
from ..robust.exit_status import ExitStatus
from ..robust.named_signals import NamedSignals, named, readonly
from .closed_loop_results import ClosedLoopResult, FamilyResult, StepResponses
from .scenarios import Reference, Scenario
from .loop_model import _CMD, _ERR, _YM, LoopModel, closed_loop_names, close_matrices, sample_time_of

__all__ = [
    "DEFAULT_DELTAS",
    "simulate_linear",
    "simulate_family",
    "family_chunks",
    "unit_step_responses",
    "unit_step_scenario",
]

#: Default deltas of the uncertainty family (normalized, applied to every uncertain element; paper Fig. 14).
DEFAULT_DELTAS: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.5, 1.0)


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
    kdt = sample_time_of(K)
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
    if loop.velocity_hold is not None:
        notes.append("the design's velocity hold (a mode switch) is not in the linear run: it flies the design's "
                     "controller alone; the nonlinear flights fly the hold")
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
    ins, outs, states = closed_loop_names(loop, H)
    mats = [close_matrices(loop, H, G) for G in plants]
    batch = StateSpaceBatch(np.stack([m[0] for m in mats]), np.stack([m[1] for m in mats]),
                            np.stack([m[2] for m in mats]), np.stack([m[3] for m in mats]), dt=sample_time_of(H),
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
    hdt = sample_time_of(H)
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
