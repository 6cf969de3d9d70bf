"""Results of nonlinear flights: one flight's histories (:class:`NonlinearResult`) and a batch's summary
(:class:`NonlinearBatchResult`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...errors import InputError
from ...robust.exit_status import ExitStatus, RunStatus
from ...robust.named_signals import NamedSignals
from ..signals import INPUTS, NONLINEAR_STATES
from ..trim import TrimPoint

__all__ = ["NonlinearResult", "NonlinearBatchResult"]


@dataclass(frozen=True)
class NonlinearResult(RunStatus):
    """One nonlinear closed-loop flight.

    All histories are sampled on the controller grid ``t`` (s) and end at the exit sample (inclusive).

    Attributes
    ----------
    t : ndarray (n,)
        Time (s), controller rate.
    states : NamedSignals
        The 14 states (:data:`~helirobust.heli.signals.NONLINEAR_STATES`), absolute (m/s, rad/s, rad, m).
    applied_inputs : NamedSignals
        The 4 model inputs (rad) at ``t``: servo positions within the stops (absolute).
    commanded_inputs : NamedSignals
        The 4 commands before saturation (rad): trim + controller outputs + input disturbances (absolute).
    saturated : NamedSignals
        Boolean: the command was clipped at that sample.
    saturated_fraction : dict
        Fraction of samples where each input's command was clipped.
    controller_outputs : NamedSignals
        Each controller output (deviation, rad), named ``"<controller>.<output>"``.
    measurements : NamedSignals
        What the controllers saw on each measured channel: deviation + output disturbance + noise.
    references : NamedSignals
        Scenario references on the tracked channels, as deviations from the trim.
    noise : NamedSignals
        Sensor noise on the measured channels.
    output_disturbances : NamedSignals
        Output disturbances on the measured channels.
    input_disturbances : NamedSignals
        Input disturbances on the 4 inputs (rad).
    advance_ratio : ndarray (n,)
        Main-rotor advance ratio mu at ``t`` (NaN where a check stopped the run before it was computed).
    status : ExitStatus
    reason : str
    exit_time_s : float
        Time of the stop (the last sample's time, or the integration step that became non-finite).
    trim : TrimPoint
        The operating point: deviations are taken from it, and the trim input is the command's base.
    airframe, scenario : str
    controllers : tuple of str
        Names of the controllers in the loop (a heading-heave stabilizer added by default is among them).
    controller_rate_hz, step_s : float
    settings : dict
        Saturation, servo, noise and limit settings of the run.
    """

    t: np.ndarray
    states: NamedSignals
    applied_inputs: NamedSignals
    commanded_inputs: NamedSignals
    saturated: NamedSignals
    saturated_fraction: dict
    controller_outputs: NamedSignals
    measurements: NamedSignals
    references: NamedSignals
    noise: NamedSignals
    output_disturbances: NamedSignals
    input_disturbances: NamedSignals
    advance_ratio: np.ndarray
    status: ExitStatus
    reason: str
    exit_time_s: float
    trim: TrimPoint
    airframe: str
    scenario: str
    controllers: tuple[str, ...]
    controller_rate_hz: float
    step_s: float
    settings: dict = field(default_factory=dict)

    def signal(self, name: str) -> np.ndarray:
        """A history by name: a state or an input (applied, absolute), ``"advance_ratio"``, ``"ref_<channel>"``
        (reference, deviation), or a controller output ``"<controller>.<output>"``.

        Raises
        ------
        helirobust.robust.named_signals.SignalNameError
            For an unknown name.
        """
        if name in self.states:
            return self.states[name]
        if name in self.applied_inputs:
            return self.applied_inputs[name]
        if name == "advance_ratio":
            return self.advance_ratio
        if name.startswith("ref_") and name[4:] in self.references:
            return self.references[name[4:]]
        return self.controller_outputs[name]

    def deviation(self, name: str) -> np.ndarray:
        """A state or applied input minus its trim value (what a linear model about the trim predicts)."""
        if name in NONLINEAR_STATES:
            return self.states[name] - self.trim.states[name]
        if name in INPUTS:
            return self.applied_inputs[name] - self.trim.inputs[name]
        raise InputError("name", f"deviations exist for states and inputs only "
                                 f"({', '.join(NONLINEAR_STATES + INPUTS)}), got {name!r}")

    def tracking_error(self, channel: str) -> np.ndarray:
        """Reference minus the true state deviation (no noise, no output disturbance) on a tracked channel."""
        return self.references[channel] - self.deviation(channel)

    def summary(self) -> dict:
        """JSON-ready summary (status, reason, exit time, saturation, final deviations)."""
        return {
            "status": self.status.value, "reason": self.reason, "exit_time_s": self.exit_time_s,
            "n_samples": self.n_samples, "airframe": self.airframe, "scenario": self.scenario,
            "controllers": list(self.controllers), "controller_rate_hz": self.controller_rate_hz,
            "step_s": self.step_s, "saturated_fraction": dict(self.saturated_fraction),
            "max_advance_ratio": float(np.nanmax(self.advance_ratio)) if np.any(np.isfinite(self.advance_ratio))
            else None,
            "settings": dict(self.settings),
        }


@dataclass(frozen=True)
class NonlinearBatchResult:
    """Many flights of the same loop (different airframes and noise).

    Attributes
    ----------
    t : ndarray (n_rec,)
        Recording times (s): the controller grid every ``record_every`` samples.
    states, applied_inputs : NamedSignals or None
        Histories, shape (N, n_rec, 14) and (N, n_rec, 4), absolute; NaN after a flight's exit. None with
        ``keep_histories=False``.
    status : tuple of ExitStatus
    status_codes : ndarray (N,) int
    reasons : tuple of str
    exit_time_s : ndarray (N,)
    n_samples : ndarray (N,) int
        Controller samples simulated per flight (up to and including the exit sample).
    saturated_fraction : NamedSignals
        (N, 4).
    peak_deviation : NamedSignals
        (N, 14): the largest |x - x_trim| of each state over the flight.
    rms_tracking_error : NamedSignals
        (N, n_tracked): RMS of reference minus true deviation per tracked channel, over the flight.
    trims : tuple of TrimPoint
        Operating point of each flight.
    airframes : tuple of str
    masses : ndarray (N,)
        Mass of each flight's airframe (kg).
    scenario : str
    controllers : tuple of str
    controller_rate_hz, step_s : float
    record_every : int
    wall_s : float
        Wall-clock time of the compiled batch kernel (s).
    threads : int
        numba threads used.
    """

    t: np.ndarray
    states: NamedSignals | None
    applied_inputs: NamedSignals | None
    status: tuple[ExitStatus, ...]
    status_codes: np.ndarray
    reasons: tuple[str, ...]
    exit_time_s: np.ndarray
    n_samples: np.ndarray
    saturated_fraction: NamedSignals
    peak_deviation: NamedSignals
    rms_tracking_error: NamedSignals
    trims: tuple[TrimPoint, ...]
    airframes: tuple[str, ...]
    masses: np.ndarray
    scenario: str
    controllers: tuple[str, ...]
    controller_rate_hz: float
    step_s: float
    record_every: int
    wall_s: float
    threads: int

    @property
    def n_flights(self) -> int:
        return int(self.status_codes.size)

    def count(self, status: ExitStatus) -> int:
        """Number of flights that ended with ``status``."""
        return int(np.sum(self.status_codes == status.code))
