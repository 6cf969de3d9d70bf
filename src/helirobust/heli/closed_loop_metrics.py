"""Per-scenario step metrics of closed-loop runs: one table keyed by scenario, channel and reference step.

For every tracked channel of a :class:`~helirobust.heli.closed_loop_results.ClosedLoopResult` (linear or
nonlinear) the piecewise-constant reference is split into its steps
(:func:`helirobust.robust.step_metrics.piecewise_steps`; the loop starts at trim, so a reference that is nonzero at
``t = 0`` is a step from 0 there) and the output is measured on each step's window
(:func:`helirobust.robust.step_metrics.step_metrics`). The output measured is, by default, the paper's output
``y + d`` (the plant output plus the scenario's output disturbance, without sensor noise: the signal the loop
regulates to the reference, Skogestad & Postlethwaite's ``y = G u + G_d d``);
``measure="true"`` takes the plant's own output instead (which settles at ``r - d`` under a persistent output
disturbance). Without output disturbances the two are the same. The metrics are:

* the paper's Table 1: rise time (10-90 %), percent overshoot, peak time;
* settling time (2 % band about the reference), steady-state error (``r - mean(y)`` over the window's last
  10 %), IAE;
* peak control: the largest ``|command|`` of the plant inputs in the window (deviation from trim, rad): the
  controller's output plus the input disturbance, what the actuator is asked for;
* saturated fraction: the fraction of the window's samples where some command is at or beyond its actuator
  limit (the airframe's limits minus the trim input; the linear model itself has no limit, so for a linear run
  it says how often the real actuator *would* saturate).

Definitions, and why a metric can be undefined (NaN, ``null`` in JSON): :mod:`helirobust.robust.step_metrics`. A run
that stopped early (a diverged loop, a nonlinear flight that left the model's validity) is measured on the
part that exists; the metrics that need the whole window are then undefined, with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..robust.recovery import recovery_metrics
from ..robust.step_metrics import METRIC_KEYS, StepMetrics, step_metrics, stepped_parts
from .closed_loop_results import ClosedLoopResult, FamilyResult, StepResponses
from .flight.design_flight import LinearNonlinearComparison

__all__ = [
    "METRIC_KEYS",
    "StepRow",
    "MetricsTable",
    "result_metrics",
    "metrics_table",
    "family_metrics",
    "unit_step_metrics",
    "metrics_json",
    "disturbance_recovery_json",
    "family_metrics_json",
    "comparison_json",
]


@dataclass(frozen=True)
class StepRow:
    """The metrics of one reference step of one channel in one run.

    Attributes
    ----------
    scenario : str
        Scenario name.
    run : str
        The run's label (``"nominal"``, ``"delta=-1"``, ``"nonlinear"``, ...).
    kind : {"linear", "nonlinear"}
    channel : str
        Tracked channel.
    step : int
        Index of the step in the channel's reference (0 first).
    t0_s, t_end_s : float
        The step's window (s): from the step to the next one (or the intended end of the run).
    reference_from, reference_to : float
        Reference levels before and after the step (deviations from trim, channel unit).
    metrics : StepMetrics
        The eight metrics and why any is undefined.
    """

    scenario: str
    run: str
    kind: str
    channel: str
    step: int
    t0_s: float
    t_end_s: float
    reference_from: float
    reference_to: float
    metrics: StepMetrics

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.scenario, self.channel, self.step)

    @property
    def step_size(self) -> float:
        """Signed size of the step (channel unit)."""
        return self.reference_to - self.reference_from

    def metric_values(self) -> dict[str, float]:
        """The eight metrics (``METRIC_KEYS``), NaN where undefined."""
        return self.metrics.summary()

    def summary(self) -> dict:
        """One flat JSON-ready record: keys, window, levels, the eight metrics, ``complete`` and ``undefined``
        reasons."""
        return {"scenario": self.scenario, "run": self.run, "kind": self.kind, "channel": self.channel,
                "step": self.step, "t0_s": self.t0_s, "t_end_s": self.t_end_s,
                "reference_from": self.reference_from, "reference_to": self.reference_to,
                "step_size": self.step_size, **self.metric_values(), "complete": self.metrics.complete,
                "undefined": dict(self.metrics.undefined)}


@dataclass(frozen=True)
class MetricsTable:
    """Step metrics keyed by ``(scenario, channel, step)``.

    Attributes
    ----------
    rows : tuple of StepRow
        In the order of the runs, then of the channels, then of the steps.
    """

    rows: tuple[StepRow, ...]

    def __post_init__(self):
        rows = tuple(self.rows)
        seen: dict = {}
        for r in rows:
            if not isinstance(r, StepRow):
                raise InputError("rows", f"expected StepRow entries, got {type(r).__name__}")
            if r.key in seen:
                raise InputError("rows", f"two rows have the key {r.key} (runs {seen[r.key]!r} and {r.run!r}); "
                                         "tabulate the members of a family separately (family_metrics)")
            seen[r.key] = r.run
        object.__setattr__(self, "rows", rows)

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    def keys(self) -> tuple[tuple[str, str, int], ...]:
        return tuple(r.key for r in self.rows)

    def __getitem__(self, key: tuple[str, str, int]) -> StepRow:
        for r in self.rows:
            if r.key == tuple(key):
                return r
        raise KeyError(f"no step {key!r}; keys: {list(self.keys())}")

    @property
    def scenarios(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(r.scenario for r in self.rows))

    def channels(self, scenario: str | None = None) -> tuple[str, ...]:
        return tuple(dict.fromkeys(r.channel for r in self.rows if scenario is None or r.scenario == scenario))

    def nested(self, scenario: str | None = None) -> dict[str, dict[int, dict[str, float]]]:
        """``{channel: {step: {metric: value}}}`` of one scenario (the only one when omitted)."""
        if scenario is None:
            if len(self.scenarios) > 1:
                raise InputError("scenario", f"the table has several scenarios ({', '.join(self.scenarios)}); "
                                             "name one")
            scenario = self.scenarios[0] if self.scenarios else ""
        out: dict[str, dict[int, dict[str, float]]] = {}
        for r in self.rows:
            if r.scenario == scenario:
                out.setdefault(r.channel, {})[r.step] = r.metric_values()
        return out

    def summary(self) -> list[dict]:
        """Flat JSON-ready records (:meth:`StepRow.summary`), e.g. for ``pandas.DataFrame``."""
        return [r.summary() for r in self.rows]

    def __add__(self, other: "MetricsTable") -> "MetricsTable":
        if not isinstance(other, MetricsTable):
            return NotImplemented
        return MetricsTable(self.rows + other.rows)


def _command_limits(result: ClosedLoopResult) -> np.ndarray | None:
    """``[lower, upper]`` of each plant input's command as a deviation from trim (±inf where unknown)."""
    rows, known = [], False
    for c in result.applied_inputs.names:
        if c in result.input_limits and c in result.trim_inputs:
            lo, hi = result.input_limits[c]
            rows.append((lo - result.trim_inputs[c], hi - result.trim_inputs[c]))
            known = known or math.isfinite(lo) or math.isfinite(hi)
        else:
            rows.append((-math.inf, math.inf))
    return np.array(rows, dtype=float) if known else None


def _commands(result: ClosedLoopResult) -> np.ndarray:
    """The command of each plant input (deviation): controller output where it drives it, plus input
    disturbance (before any saturation)."""
    n = result.n_samples
    cols = []
    for c in result.applied_inputs.names:
        u = result.controls[c] if c in result.controls else np.zeros(n)
        cols.append(u + result.input_disturbances[c])
    return np.column_stack(cols) if cols else np.zeros((n, 0))


def _measured_output(result: ClosedLoopResult, channel: str, measure: str) -> np.ndarray:
    y = result.outputs[channel]
    if measure == "true":
        return y
    if channel in result.output_disturbances:
        return y + result.output_disturbances[channel]
    return y


def result_metrics(result: ClosedLoopResult, channels: Sequence[str] | None = None, *, measure: str = "disturbed",
                   rise_band: tuple[float, float] = (0.1, 0.9), settling_band: float = 0.02,
                   steady_fraction: float = 0.1) -> tuple[StepRow, ...]:
    """Step metrics of every reference step of every tracked channel of one run.

    Parameters
    ----------
    result : ClosedLoopResult
    channels : sequence of str, optional
        Tracked channels to measure (default all; a channel whose reference never changes has no step).
    measure : {"disturbed", "true"}
        The paper's output ``y + d`` (default) or the plant's own output ``y`` (see the module notes).
    rise_band, settling_band, steady_fraction
        See :func:`helirobust.robust.step_metrics.step_metrics` (defaults: 10-90 %, 2 %, last 10 %).

    Returns
    -------
    tuple of StepRow
    """
    if not isinstance(result, ClosedLoopResult):
        raise InputError("result", f"expected a ClosedLoopResult, got {type(result).__name__}")
    if measure not in ("disturbed", "true"):
        raise InputError("measure", f"must be 'disturbed' or 'true', got {measure!r}")
    chans = result.tracked if channels is None else tuple(channels)
    unknown = [c for c in chans if c not in result.references]
    if unknown:
        raise InputError("channels", f"{unknown} are not tracked in this run (tracked: {', '.join(result.tracked)})")
    t = np.asarray(result.t, dtype=float)
    if t.size < 2:
        return ()
    t_final = float(t[0] + (result.n_requested - 1) * result.dt)
    U = _commands(result)
    limits = _command_limits(result)
    rows = []
    for ch in chans:
        r = result.references[ch]
        steps = stepped_parts(t, r, initial=0.0)  # a ramped reference (accelerate's u) has no step rows
        for s in steps:
            last = s.index == len(steps) - 1
            t_end = t_final if last else s.t_end
            if t_end <= s.t0:  # a step on the last sample has no window
                continue
            m = step_metrics(t, _measured_output(result, ch, measure), t0=s.t0, y0=s.y0, y_final_ref=s.y_final,
                             t_end=t_end,
                             u=U if U.shape[1] else None, u_limits=limits if U.shape[1] else None,
                             rise_band=rise_band, settling_band=settling_band, steady_fraction=steady_fraction)
            rows.append(StepRow(scenario=result.scenario, run=result.label, kind=result.kind, channel=ch,
                                step=s.index, t0_s=s.t0, t_end_s=float(t_end), reference_from=s.y0,
                                reference_to=s.y_final, metrics=m))
    return tuple(rows)


def metrics_table(results: ClosedLoopResult | Iterable[ClosedLoopResult], **options) -> MetricsTable:
    """The table of one or several runs (one run per scenario), keyed by scenario, channel and step.

    ``options`` are those of :func:`result_metrics`.
    """
    if isinstance(results, ClosedLoopResult):
        results = [results]
    rows: list[StepRow] = []
    for r in results:
        rows.extend(result_metrics(r, **options))
    return MetricsTable(tuple(rows))


def family_metrics(family: FamilyResult, **options) -> dict[str, MetricsTable]:
    """One table per family member, keyed by its label (``"delta=-1"``, ``"sample 0"``, ...)."""
    if not isinstance(family, FamilyResult):
        raise InputError("family", f"expected a FamilyResult, got {type(family).__name__}")
    return {r.label: metrics_table(r, **options) for r in family.results}


def unit_step_metrics(steps: StepResponses, **options) -> MetricsTable:
    """The paper's Table 1 from unit-step runs (Figs 15 and 21): one row per stepped channel, the response of
    that channel to its own unit step (scenario ``unit-step-<channel>``, step 0)."""
    if not isinstance(steps, StepResponses):
        raise InputError("steps", f"expected StepResponses, got {type(steps).__name__}")
    rows: list[StepRow] = []
    for ch in steps.channels:
        rows.extend(result_metrics(steps.results[ch], [ch], **options))
    return MetricsTable(tuple(rows))


#: The note on a step back to the centre of an axis whose velocity hold took over (``metrics_json(held=...)``).
HOLD_HANDOVER_NOTE = ("stick centred: the velocity hold flies a braking attitude from the measured velocity on "
                      "this axis, not the reference; not a reference step, its step metrics are undefined")


def _json_steps(table: MetricsTable, scenario: str, channels: Sequence[str],
                held: Mapping[str, float] | None = None) -> dict:
    out: dict = {ch: {} for ch in channels}
    held = held or {}
    for r in sorted(table.rows, key=lambda r: (r.channel, r.step)):
        if r.scenario == scenario and r.channel in out:
            values = r.metric_values()
            entry = {"step_time_s": r.t0_s, "step_size": r.step_size}
            if r.channel in held and abs(r.reference_to) <= held[r.channel]:
                values = {k: math.nan for k in values}
                entry["velocity_hold"] = HOLD_HANDOVER_NOTE
            out[r.channel][str(r.step)] = {**values, **entry}
    return out


def metrics_json(result: ClosedLoopResult, *, held: Mapping[str, float] | None = None, **options) -> dict:
    """The ``metrics.json`` entry of one run: ``channel -> step index (str) -> {rise_time_s, overshoot_pct,
    peak_time_s, settling_time_s, steady_state_error, iae, peak_control, saturated_fraction, step_time_s,
    step_size}`` for every reference step of every tracked channel (an empty mapping for a channel whose reference
    never steps; disturbance steps are under ``disturbances``), plus ``exit_status`` and ``exit_reason``.
    Undefined metrics are NaN (``null`` once written with :mod:`helirobust.fileio`).

    ``held`` maps each attitude channel of a flown velocity hold (:mod:`helirobust.heli.flight.velocity_hold`) to
    its threshold (rad): a step whose reference ends within it of the centre hands the axis to the hold, which
    flies a braking attitude there, so that step's metrics are NaN and the step says so (``velocity_hold``, the
    text of :data:`HOLD_HANDOVER_NOTE`) instead of measuring the braking attitude against the centre.
    ``options`` are those of :func:`result_metrics`."""
    table = metrics_table(result, **options)
    out: dict = _json_steps(table, result.scenario, result.tracked, held)
    out["disturbances"] = disturbance_recovery_json(result)
    out["exit_status"] = result.status.value
    out["exit_reason"] = result.reason
    return out


def _switch_times(t: np.ndarray, values: np.ndarray) -> list[tuple[int, int]]:
    """(sample, column) of every change of a piecewise-constant history (shape (nt, k))."""
    if values.size == 0 or t.size < 2:
        return []
    jumps = np.nonzero(np.any(np.diff(values, axis=0) != 0, axis=1))[0] + 1
    return [(int(i), int(j)) for i in jumps for j in np.nonzero(values[i] != values[i - 1])[0]]


def disturbance_recovery_json(result: ClosedLoopResult) -> list[dict]:
    """Recovery metrics of every disturbance step of a run (:func:`helirobust.robust.recovery.recovery_metrics`).

    One entry per step of an output or input disturbance: ``entry`` (``output``/``input``), ``channel``,
    ``time_s``, ``size`` (the jump), and ``response``: for each plant output, its peak deviation (true output,
    without noise or disturbance), the time of the peak and the time to return within 10 % of the peak, over the
    window up to the next reference or disturbance step (or the end of the run). Reference steps are measured by
    the step metrics instead; disturbance steps are not reference steps and get no rise time or overshoot.
    """
    t = np.asarray(result.t, dtype=float)
    events = []
    for entry, sig in (("output", result.output_disturbances), ("input", result.input_disturbances)):
        vals = np.asarray(sig.values, dtype=float)
        for i, j in _switch_times(t, vals):
            events.append((float(t[i]), entry, sig.names[j], float(vals[i, j] - vals[i - 1, j])))
    refs = np.asarray(result.references.values, dtype=float)
    ref_times = sorted({float(t[i]) for i, _ in _switch_times(t, refs)})
    all_times = sorted({e[0] for e in events} | set(ref_times))
    out = []
    outputs = result.outputs
    for t0, entry, channel, size in sorted(events):
        later = [x for x in all_times if x > t0]
        t_end = later[0] if later else float(t[-1])
        if t0 >= t[-1]:
            continue
        resp = {name: recovery_metrics(t, outputs.values[:, k], t0, t_end=t_end).summary()
                for k, name in enumerate(outputs.names)}
        out.append({"entry": entry, "channel": channel, "time_s": t0, "size": size, "window_end_s": t_end,
                    "response": resp})
    return out


def family_metrics_json(family: FamilyResult, **options) -> dict:
    """``{label: metrics_json(member) + {"deltas": ...}}`` for every member of a family."""
    out = {}
    for r in family.results:
        entry = metrics_json(r, **options)
        entry["deltas"] = dict(r.deltas) if r.deltas is not None else None
        out[r.label] = entry
    return out


def comparison_json(comparison: LinearNonlinearComparison) -> list[dict]:
    """Per channel (plant outputs and inputs): ``max_abs``, ``rms``, ``relative_max``, ``peak_linear`` and
    ``peak_nonlinear`` of nonlinear minus linear (deviations, channel units)."""
    if not isinstance(comparison, LinearNonlinearComparison):
        raise InputError("comparison", f"expected a LinearNonlinearComparison, got {type(comparison).__name__}")
    return [dict(row) for row in comparison.summary()]
