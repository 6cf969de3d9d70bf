"""Long computations the studio runs on demand, off the server's thread, with progress and cancellation.

A job is a function ``fn(report)`` that calls ``report(fraction, text)`` between its steps; ``report`` raises
:class:`Cancelled` once the job has been cancelled, so a job stops at its next step (a step itself, one
compiled flight or one chunk of the mu sweep, runs to its end). :class:`JobRunner` runs one job at a time on
its own thread and tells a listener about every change of state.

The jobs:

* :func:`nonlinear_flight`: the design's controller on the X-Cell's 6-DOF model, on a scenario
  (:func:`helirobust.heli.flight.design_flight.simulate_nonlinear_design`: 100 Hz, saturation, servos, noise);
* :func:`mass_family`: unit steps on the mass-uncertainty family (paper Figs 14 and 20:
  :func:`helirobust.heli.parameter_uncertainty.mass_uncertainty`, ``m0 (1 + r delta)``, ``r = 0.2``, one linear model
  per delta);
* :func:`mass_mu`: mu of the loop with the mass uncertainty over frequency (the D-G upper bound and the power
  lower bound of :func:`helirobust.robust.mu.mu_analysis`, on the rank-truncated mass term as
  :func:`helirobust.heli.robustness.analyze_design` does) and the robust stability margin in percent of mass.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..errors import HelirobustError, UnsupportedError
from ..heli.airframe import load_airframe
from ..heli.loop_model import LoopModel, closed_loop
from ..heli.design import AirframePlant
from ..heli.scenarios import load_scenario
from ..heli.flight.design_flight import simulate_nonlinear_design
from ..heli.parameter_uncertainty import fit_uncertain_model, mass_uncertainty
from ..heli.robustness import AnalysisOptions, uncertain_generalized_plant, uncertain_loop
from ..heli.uncertain_parameters import DEFAULT_MASS_RANGE
from ..robust.lsim import simulate
from ..robust.mu import mu_analysis
from ..robust.mu_margins import real_parameter_margin_scan
from ..robust.plant import reorder
from .compute import RESPONSE_DT_S, RESPONSE_DURATION_S, Evaluation

__all__ = [
    "Cancelled",
    "Job",
    "JobRunner",
    "FlightResult",
    "FamilyResult",
    "MuSweep",
    "nonlinear_flight",
    "mass_family",
    "mass_mu",
    "JOBS",
]


class Cancelled(Exception):
    """Raised inside a job at its next progress report after it was cancelled."""


Report = Callable[[float, str], None]


@dataclass
class Job:
    """One run of a job (mutable: the runner updates it; read it on the listener's thread).

    Attributes
    ----------
    name : str
    state : {"running", "done", "failed", "cancelled"}
    fraction : float
        Progress in [0, 1].
    text : str
        What it is doing, or the error.
    result : Any
        The job's return value once done.
    seconds : float
        Wall time so far (s).
    """

    name: str
    state: str = "running"
    fraction: float = 0.0
    text: str = "starting"
    result: Any = None
    seconds: float = 0.0
    _cancel: threading.Event = field(default_factory=threading.Event, repr=False)
    _t0: float = field(default_factory=time.perf_counter, repr=False)

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def finished(self) -> bool:
        return self.state != "running"


class JobRunner:
    """Runs one job at a time on a worker thread.

    Parameters
    ----------
    listener : callable
        ``listener(job)`` on every progress report and at the end (called on the worker thread; a GUI hands
        it over to its own thread).
    """

    def __init__(self, listener: Callable[[Job], None]):
        self._listener = listener
        self._lock = threading.Lock()
        self._job: Job | None = None

    @property
    def current(self) -> Job | None:
        return self._job

    def start(self, name: str, fn: Callable[[Report], Any]) -> Job:
        """Start ``fn`` as job ``name``; a job still running is cancelled first."""
        with self._lock:
            if self._job is not None and not self._job.finished:
                self._job.cancel()
            job = Job(name)
            self._job = job

        def report(fraction: float, text: str) -> None:
            if job._cancel.is_set():
                raise Cancelled()
            job.fraction, job.text = float(min(max(fraction, 0.0), 1.0)), text
            job.seconds = time.perf_counter() - job._t0
            self._listener(job)

        def run() -> None:
            try:
                job.result = fn(report)
                job.state, job.fraction, job.text = "done", 1.0, "done"
            except Cancelled:
                job.state, job.text = "cancelled", "cancelled"
            except HelirobustError as exc:
                job.state, job.text = "failed", str(exc)
            except Exception as exc:  # a job must never take the server down
                job.state, job.text = "failed", f"internal error ({type(exc).__name__}): {exc}"
            job.seconds = time.perf_counter() - job._t0
            self._listener(job)

        threading.Thread(target=run, name=f"studio-job-{name}", daemon=True).start()
        return job

    def cancel(self) -> bool:
        """Cancel the running job; False when none runs."""
        job = self._job
        if job is None or job.finished:
            return False
        job.cancel()
        return True


# ------------------------------------------------------------------------------------------------------------
# The jobs
# ------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FlightResult:
    """A nonlinear flight: tracked outputs and their references (deviations from trim) against time."""

    scenario: str
    t: np.ndarray
    outputs: dict
    references: dict
    status: str
    reason: str


@dataclass(frozen=True)
class FamilyResult:
    """Unit steps on the mass family: ``steps[delta][stepped] -> {tracked output -> history}``."""

    t: np.ndarray
    deltas: tuple[float, ...]
    masses_kg: tuple[float, ...]
    steps: dict


@dataclass(frozen=True)
class MuSweep:
    """Mu with the mass uncertainty: bounds over frequency and the robust stability margin.

    Attributes
    ----------
    omega, upper, lower : numpy.ndarray
        Frequencies (rad/s) and the mu bounds.
    peak_upper : float
    margin_percent : float
        Guaranteed mass variation, ``100 r / peak_upper`` (percent of the nominal mass).
    exact_margin_percent : float
        The smallest destabilizing mass variation found by the eigenvalue scan (percent; inf if none).
    mass_range : float
        ``r`` of ``m0 (1 + r delta)``.
    """

    omega: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    peak_upper: float
    margin_percent: float
    exact_margin_percent: float
    mass_range: float


def _airframe_plant(ev: Evaluation) -> AirframePlant:
    p = ev.config.plant
    if not isinstance(p, AirframePlant) or p.identified:
        raise UnsupportedError("plant", "needs a nonlinear airframe (a plant file or an identified linear model "
                                        "has no trim to fly from and no mass parameter)")
    return p


def _airframe(p: AirframePlant):
    af = load_airframe(p.airframe)
    return af.with_mass(p.mass) if p.mass is not None else af


def nonlinear_flight(ev: Evaluation, scenario: str, *, seed: int = 0) -> Callable[[Report], FlightResult]:
    """The job: fly ``ev``'s controller on the nonlinear model on scenario ``scenario`` (a preset or a file)."""

    def run(report: Report) -> FlightResult:
        p = _airframe_plant(ev)
        report(0.05, f"loading scenario {scenario}")
        sc = load_scenario(scenario)
        loop = LoopModel(plant=ev.model, controller=ev.controller, trim_point=ev.trim, airframe=_airframe(p),
                         name=ev.config.name)
        report(0.2, f"flying {sc.name} ({sc.duration_s:g} s at 100 Hz) on the 6-DOF model")
        run_ = simulate_nonlinear_design(loop, sc, np.random.default_rng(seed))
        r = run_.result
        tracked = ev.config.tracking.tracked
        refs = {c: np.asarray(r.references[c]) if c in r.references else np.zeros_like(r.t) for c in tracked}
        return FlightResult(sc.name, np.asarray(r.t), {c: np.asarray(r.outputs[c]) for c in tracked}, refs,
                            r.status.name.lower(), r.reason)

    return run


def _mass_model(ev: Evaluation, report: Report, mass_range: float):
    p = _airframe_plant(ev)
    report(0.02, f"re-trimming at {100 * (1 - mass_range):.0f} % and {100 * (1 + mass_range):.0f} % mass")
    return mass_uncertainty(_airframe(p), mass_range, speed=p.speed, direction=p.direction_deg, climb=p.climb,
                            subsystem=p.subsystem)


def mass_family(ev: Evaluation, *, deltas=(-1.0, -0.5, 0.0, 0.5, 1.0), mass_range: float = DEFAULT_MASS_RANGE
                ) -> Callable[[Report], FamilyResult]:
    """The job: unit steps of ``ev``'s loop with the mass at ``m0 (1 + mass_range delta)`` for each delta."""

    def run(report: Report) -> FamilyResult:
        um = _mass_model(ev, report, mass_range)
        tracked = ev.config.tracking.tracked
        t = np.arange(int(round(RESPONSE_DURATION_S / RESPONSE_DT_S)) + 1) * RESPONSE_DT_S
        loop = LoopModel(plant=ev.model, controller=ev.controller, uncertain=um.system, trim_point=ev.trim,
                         name=ev.config.name)
        refs = [f"ref_{c}" for c in tracked]
        steps = {}
        for i, d in enumerate(deltas):
            report(0.3 + 0.7 * i / len(deltas), f"unit steps at delta = {d:+g} ({i + 1} of {len(deltas)})")
            sub = reorder(closed_loop(loop, float(d)), refs, list(tracked), field_name="closed_loop")
            per = {}
            for j, c in enumerate(tracked):
                U = np.zeros((t.size, len(refs)))
                U[:, j] = 1.0
                res = simulate(sub, t, U)
                per[c] = {o: np.asarray(res.output(o)) for o in tracked}
            steps[float(d)] = per
        m0 = float(um.parameters[0].element.nominal)
        return FamilyResult(t, tuple(float(d) for d in deltas), tuple(m0 * (1 + mass_range * d) for d in deltas),
                            steps)

    return run


def mass_mu(ev: Evaluation, *, omega=None, chunk: int = 3, mass_range: float = DEFAULT_MASS_RANGE
            ) -> Callable[[Report], MuSweep]:
    """The job: mu of ``ev``'s loop with the mass uncertainty, swept in chunks of ``chunk`` frequencies.

    Real mu is discontinuous in frequency, so a grid misses its peak; the exact margin of the single real
    parameter (:func:`helirobust.robust.mu_margins.real_parameter_margin_scan`) is computed first and its crossing
    frequencies join the grid, where the bounds meet (as :func:`helirobust.heli.robustness.mass_mu_analysis`).
    """
    w = np.logspace(-2, 2, 60) if omega is None else np.asarray(omega, dtype=float)

    def run(report: Report) -> MuSweep:
        um = _mass_model(ev, report, mass_range)
        rtol = AnalysisOptions().rank_rtol
        if rtol is not None:
            report(0.15, "truncating the mass term to its significant rank")
            um = fit_uncertain_model(um.sweep, um.subsystem, fit_deltas=um.fits[0].fit_deltas, rtol=rtol,
                                     atol=um.rank_atol)
        spec = ev.generalized_plant.spec
        report(0.2, "closing the loop around the uncertain plant")
        loop = uncertain_loop(uncertain_generalized_plant(um.system, spec), ev.controller, spec)
        report(0.25, "exact margin of the mass parameter (eigenvalue scan)")
        scan = real_parameter_margin_scan(loop.M, loop.structure, delta_max=50.0, n_grid=500)
        extra = [f for f in (scan.frequency_positive_rad_s, scan.frequency_negative_rad_s)
                 if f is not None and np.isfinite(f) and f > 0]
        grid = np.union1d(w, extra)
        up, lo = [], []
        for i in range(0, grid.size, chunk):
            report(0.3 + 0.7 * i / grid.size, f"mu at {grid[i]:.3g}-{grid[min(i + chunk, grid.size) - 1]:.3g} "
                                              f"rad/s ({i} of {grid.size} frequencies)")
            r = mu_analysis(loop.M, loop.structure, grid[i:i + chunk], method="dg", refine=False,
                            rng=np.random.default_rng(i), n_random_starts=1)
            up.append(r.upper)
            lo.append(r.lower)
        upper, lower = np.concatenate(up), np.concatenate(lo)
        peak = float(np.max(upper))
        return MuSweep(grid, upper, lower, peak, float("inf") if peak == 0 else 100.0 * mass_range / peak,
                       100.0 * mass_range * float(scan.margin), mass_range)

    return run


#: The on-demand jobs by name: (button label, builder taking the evaluation and the chosen scenario).
JOBS: dict[str, tuple[str, Callable[..., Callable[[Report], Any]]]] = {
    "flight": ("Nonlinear flight", lambda ev, scenario: nonlinear_flight(ev, scenario)),
    "family": ("Mass family", lambda ev, scenario: mass_family(ev)),
    "mu": ("mu (mass)", lambda ev, scenario: mass_mu(ev)),
}
