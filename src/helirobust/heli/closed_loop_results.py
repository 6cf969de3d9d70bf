"""Results of the linear closed-loop runs: one scenario (:class:`ClosedLoopResult`), an uncertainty family
(:class:`FamilyResult`) and the unit steps of every tracked channel (:class:`StepResponses`), with the history
columns of a CSV export (:func:`history_columns`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..robust.exit_status import ExitStatus, RunStatus
from ..robust.named_signals import NamedSignals

__all__ = ["ClosedLoopResult", "FamilyResult", "StepResponses", "history_columns"]


@dataclass(frozen=True)
class ClosedLoopResult(RunStatus):
    """One closed-loop run (linear or nonlinear), every signal named; deviations from the trim point.

    Histories end at the last valid sample (the whole grid when ``status`` is COMPLETED).

    Attributes
    ----------
    t : ndarray (nt,)
        Time (s).
    references : NamedSignals
        References on the tracked channels (deviations; channel unit).
    outputs : NamedSignals
        Plant outputs, true values without disturbance or noise (linear: every output of the linear model,
        all its states; nonlinear: the same channels as deviations of the 6-DOF state).
    states : NamedSignals
        Plant states (for the linearizations they are the outputs again).
    controls : NamedSignals
        Controller outputs: commanded deviation of each input it drives (rad).
    applied_inputs : NamedSignals
        What the plant receives (rad): ``controls + input disturbances`` (linear), the servo positions
        (nonlinear).
    measurements : NamedSignals
        Measured channels as the sensors give them: ``output + output disturbance + noise``.
    errors : NamedSignals
        Tracking errors the controller sees, ``reference - measurement``.
    output_disturbances, noise : NamedSignals
        On the measured channels.
    input_disturbances : NamedSignals
        On the plant inputs (rad).
    saturated : NamedSignals
        Boolean per plant input: the total command (trim + applied deviation) beyond the actuator limits
        (linear: where it *would* saturate, the linear model has no limit; nonlinear: where it was clipped).
    saturated_fraction : dict
        Fraction of samples with ``saturated`` per input.
    status : ExitStatus
    reason : str
    kind : {"linear", "nonlinear"}
    scenario : str
    label : str
        ``"nominal"``, ``"delta=-0.5"``, ``"sample 3"``, ``"step theta"``, ``"nonlinear"``.
    deltas : dict or None
        Normalized value of each uncertain element (None: the nominal plant).
    dt : float
        Grid step (s).
    sampled_data : bool
        True when the controller ran in discrete time (plant sampled with ZOH at its period).
    controller_rate_hz : float or None
        The controller rate of a sampled-data loop.
    trim_states, trim_inputs : dict
        Trim values (absolute) of the channels, where known.
    input_limits : dict
        ``{input: (lo, hi)}`` absolute limits used for ``saturated`` (rad).
    n_requested : int
        Samples of the full grid.
    notes : tuple of str
        What of the scenario did not enter the loop (a disturbance on a channel no sensor measures, ...).
    design : str
    """

    t: np.ndarray
    references: NamedSignals
    outputs: NamedSignals
    states: NamedSignals
    controls: NamedSignals
    applied_inputs: NamedSignals
    measurements: NamedSignals
    errors: NamedSignals
    output_disturbances: NamedSignals
    noise: NamedSignals
    input_disturbances: NamedSignals
    saturated: NamedSignals
    saturated_fraction: dict
    status: ExitStatus
    reason: str
    kind: str
    scenario: str
    label: str
    deltas: dict | None
    dt: float
    sampled_data: bool
    controller_rate_hz: float | None
    trim_states: dict
    trim_inputs: dict
    input_limits: dict
    n_requested: int
    notes: tuple[str, ...] = ()
    design: str = ""

    @property
    def tracked(self) -> tuple[str, ...]:
        return self.references.names

    def output(self, name: str) -> np.ndarray:
        """History of a plant output (deviation)."""
        return self.outputs[name]

    def absolute(self, name: str) -> np.ndarray:
        """A plant output or applied input plus its trim value (absolute; needs the trim)."""
        if name in self.outputs:
            base, sig = self.trim_states, self.outputs
        elif name in self.applied_inputs:
            base, sig = self.trim_inputs, self.applied_inputs
        else:
            raise InputError("name", f"{name!r} is neither a plant output ({', '.join(self.outputs.names)}) nor an "
                                     f"input ({', '.join(self.applied_inputs.names)})")
        if name not in base:
            raise InputError("name", f"no trim value of {name!r} is known (give the loop a trim point)")
        return sig[name] + base[name]

    def summary(self) -> dict:
        """JSON-ready summary: status, reason, final time, saturation, deltas."""
        return {"kind": self.kind, "label": self.label, "scenario": self.scenario, "design": self.design,
                "exit_status": self.status.value, "exit_reason": self.reason,
                "t_end_s": float(self.t[-1]) if self.t.size else 0.0, "n_samples": self.n_samples,
                "n_requested": self.n_requested, "dt_s": self.dt, "sampled_data": self.sampled_data,
                "controller_rate_hz": self.controller_rate_hz, "deltas": self.deltas,
                "saturated_fraction": dict(self.saturated_fraction), "notes": list(self.notes)}


def history_columns(result: ClosedLoopResult) -> dict[str, np.ndarray]:
    """The histories as ``{column: 1-D array}`` with unambiguous names, for CSV or Parquet.

    Columns: ``t``, ``ref.<t>``, ``y.<output>``, ``x.<state>`` (only states that are not outputs),
    ``u.<control>`` (controller outputs), ``u_applied.<input>``, ``ym.<m>``, ``e.<t>``, ``d_out.<m>``,
    ``n.<m>``, ``d_in.<input>``, ``sat.<input>`` (0/1).
    """
    out: dict[str, np.ndarray] = {"t": np.asarray(result.t)}
    groups = (("ref", result.references), ("y", result.outputs), ("u", result.controls),
              ("u_applied", result.applied_inputs), ("ym", result.measurements), ("e", result.errors),
              ("d_out", result.output_disturbances), ("n", result.noise), ("d_in", result.input_disturbances))
    for tag, sig in groups:
        for name, col in sig.as_dict().items():
            out[f"{tag}.{name}"] = np.asarray(col, dtype=float)
        if tag == "y":
            for name, col in result.states.as_dict().items():
                if name not in result.outputs:
                    out[f"x.{name}"] = np.asarray(col, dtype=float)
    for name, col in result.saturated.as_dict().items():
        out[f"sat.{name}"] = np.asarray(col, dtype=float)
    return out


@dataclass(frozen=True)
class FamilyResult:
    """The same scenario on an uncertainty family (paper Figs 14 and 20).

    Attributes
    ----------
    results : tuple of ClosedLoopResult
        First one per grid delta (``grid``), then one per random sample.
    grid : tuple of float
        The grid deltas (each applied to every element).
    n_samples : int
        Random samples (after the grid members).
    elements : tuple of str
        Uncertain elements.
    scenario : str
    """

    results: tuple[ClosedLoopResult, ...]
    grid: tuple[float, ...]
    n_samples: int
    elements: tuple[str, ...]
    scenario: str

    def __len__(self) -> int:
        return len(self.results)

    @property
    def sample_results(self) -> tuple[ClosedLoopResult, ...]:
        return self.results[len(self.grid):]

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(r.label for r in self.results)

    def at(self, delta: float) -> ClosedLoopResult:
        """The grid member at ``delta``."""
        for d, r in zip(self.grid, self.results):
            if math.isclose(d, float(delta), rel_tol=0.0, abs_tol=1e-12):
                return r
        raise InputError("delta", f"{delta!r} is not on the family's grid {list(self.grid)}")

    @property
    def statuses(self) -> tuple[ExitStatus, ...]:
        return tuple(r.status for r in self.results)


@dataclass(frozen=True)
class StepResponses:
    """Unit-step tracking (paper Figs 15 and 21): one run per tracked channel, a unit step on its reference.

    Attributes
    ----------
    channels : tuple of str
        The stepped channels, in the controller's order.
    results : dict
        channel -> :class:`ClosedLoopResult` of the step on that channel (the others at 0).
    step_time_s : float
    """

    channels: tuple[str, ...]
    results: dict
    step_time_s: float

    def response(self, stepped: str, output: str) -> np.ndarray:
        """Output ``output`` in the run where ``stepped`` steps."""
        if stepped not in self.results:
            raise InputError("stepped", f"{stepped!r} is not a stepped channel ({', '.join(self.channels)})")
        return self.results[stepped].outputs[output]
