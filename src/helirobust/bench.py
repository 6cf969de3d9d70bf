"""Benchmarks: our code against the tools a user would otherwise pick, on the same problem, in one process.

Run as ``python -m helirobust.bench [--quick] [--json] [--case NAME ...]`` (``make bench``). Each case builds
one problem from the hover design (``src/helirobust/heli/designs/hover.toml``), times our code and the peer on it
in the same process, checks that the two answers agree, and measures the peak memory of ours:

``synthesis``
    H-infinity synthesis of the hover design's generalized plant (12 states, 8 measurements):
    :func:`helirobust.robust.hinf.hinfsyn` (assumption checks, gamma bisection on SLICOT SB10AD suboptimal
    solves, final design at 1.05 gamma_opt, verification) against ``control.hinfsyn`` on the same plant
    (SB10AD's own gamma iteration from 1e100). Agreement: gamma_opt within 0.5 %.
``synthesis-mixsyn``
    The S/KS problem on the tracked outputs with the design's weights W1, W2, plant construction included:
    :func:`helirobust.robust.mixsyn.mixsyn_plant` + ``hinfsyn`` against ``control.mixsyn``.
``synthesis-octave``
    The same S/KS problem against GNU Octave's ``mixsyn`` (control package), when ``octave-cli`` with that
    package is installed; Octave's start-up is excluded (``tic``/``toc`` inside Octave). Skipped with a note
    otherwise.
``synthesis-set``
    The textbook set of :mod:`helirobust.robust.problems` (Skogestad & Postlethwaite Examples 2.11 and 3.8, the
    distillation column, SLICOT's SB10AD example, an unstable and a lightly damped plant; 3-6 states): the whole
    :func:`~helirobust.robust.hinf.hinfsyn` per problem against ``control.hinfsyn`` (rows
    ``synthesis-set:<name>``, one timed peer run each: SB10AD's scan from gamma = 1e100) and against GNU Octave's
    ``hinfsyn`` (rows ``synthesis-set-octave:<name>``, all problems in one Octave session, start-up excluded;
    skipped rows say why when Octave is absent). Targets: >= 5x python-control and faster than Octave on every
    problem.
``sigma``
    Singular values of the hover closed loop ``Fl(P, K)`` (24 states, 8 inputs, 4 outputs) at 10,000
    frequencies: :func:`helirobust.robust.freqresp.sigma` against ``control.singular_values_response``.
``montecarlo``
    10,000 closed-loop unit-step responses (``r_theta -> theta, phi``, 10 s at 100 Hz) of the hover loop with
    the mass delta drawn uniformly in [-1, 1] (paper Eq. 11's ``m0 (1 + 0.2 delta)``): the uncertain closed
    loop ``Fu(M_cl, delta I)`` evaluated for all samples at once, then
    :func:`helirobust.robust.lsim.simulate_batch` chunk by chunk on one thread (one core against the peer's
    one core; bounded memory), each chunk reduced to the peak and final value of each output; against a loop
    of ``control.ss`` + ``control.forced_response`` on the same closed-loop matrices (handed to the peer
    ready-made). At least 200 peer runs are timed and the time scaled to the number of samples; agreement is
    checked on the samples the peer ran.
``simulate-samples``
    Peak memory of the command ``helirobust simulate --design DIR --scenario hover-small --samples 10000`` (the
    hover design, written first by ``helirobust design --config hover``), run as its own process: the maximum
    resident set size the kernel reports for it (``os.wait4``), imports included. The family streams through
    :func:`helirobust.heli.closed_loop.family_chunks` into Parquet a chunk at a time, so the target is a flat
    < 500 MB whatever the sample count. There is no peer; the wall and CPU time of the process are reported.
``nonlinear``
    One 20 s closed-loop flight of the 6-DOF model (the ``hover-small`` scenario) with the hover H-infinity
    controller discretized at 100 Hz (:func:`time_nonlinear`); the peer is real
    time, so the ratio is the real-time factor.
``nonlinear-batch``
    Throughput of a batch of 1,000 such flights (masses drawn within +-10 %, independent noise) against a
    scipy ``solve_ivp`` (RK45) loop of the same closed loop on a few flights: the same compiled loop derivative
    (model, servos, saturation), the controller updated in Python at each sample. Agreement: the two
    noise-free flights' states.
``musyn``
    Mu-synthesis by D-K iteration (:func:`helirobust.robust.musyn.musyn`) of the hover design against the
    multi-parameter uncertainty (:func:`helirobust.heli.uncertain_plant.multi_parameter_plant`: mass, I_xx, I_yy,
    K_beta, gamma_fb at +-20 %, input-multiplicative unmodelled servo dynamics), from the H-infinity controller,
    with the settings of :class:`helirobust.heli.mu_design.MuSynthesisSettings` (the preset's: on the plant sampled
    at 100 Hz, in the w-plane, from the H-infinity controller sampled by ZOH); the re-trims that build the
    uncertain plant are outside the timing. Target: the whole iteration under 30 s. No Python tool does
    mu-synthesis (MATLAB's ``musyn`` is the reference): the peer is "none"; agreement: the iteration lowers the
    peak mu of the H-infinity design and its lower bounds stay below its upper bounds.
``mu``
    Upper and lower bounds of mu at 500 frequencies for the hover closed loop with the mass uncertainty
    (:func:`helirobust.robust.mu.mu_analysis` with ``method="dg"``: SLICOT AB13MD, which ``"auto"`` tries
    first, does not return on this closed loop's ``M11``; docs/performance.md). No Python tool computes mu: the
    peer is "none", and the bounds are checked against each other (lower <= upper).

``studio``
    The studio's recompute after one weight change on the hover plant (:func:`helirobust.studio.compute.evaluate`
    with the plant model cached, as the page does: synthesis, the loop, sigma(S), sigma(KS), sigma(T) against
    their bounds, poles, loop-at-a-time margins and the step and disturbance responses), each timed run with a
    new W1 crossover ``w0``; against ``run_design``, what ``helirobust design`` does for the same change (trim,
    linearization, continuous and discrete synthesis, verification). Target: under 300 ms; the page's render
    time is measured by the studio's browser test. Agreement: the same gamma as ``run_design`` (to 1e-9).

**Timing.** Every case reports the median wall time (``time.perf_counter``) and the median CPU time of the
process (``time.process_time``, all threads) of several runs, after one untimed warm-up run that loads the
compiled kernels. On a shared machine the CPU time is what a run costs, independent of what else runs; the
targets are judged on the CPU-time ratio (``meets_target``), which is also the conservative one for our
multi-threaded kernels (their CPU time adds up over threads), and the wall-time ratio is reported beside it
(``ratio``, ``meets_target_wall``). The load average is recorded before each case.

**Memory.** ``peak_mem_mb`` is the peak of :mod:`tracemalloc` (Python's allocator, NumPy arrays included)
during one extra, untimed run of ours. Scratch buffers that numba kernels allocate internally are not traced
(they are per-sample and small); the process's maximum resident set size (``resource.getrusage``) is in the
machine description. The ``simulate-samples`` case is the exception: it measures a command in its own process, so
its ``peak_mem_mb`` is that process's maximum resident set size (MB), everything included.

**Scaling.** Synthesis against the plant order (block-diagonal copies of the hover plant, which keep
gamma_opt), the sweep against the number of frequencies and the Monte Carlo against the number of samples,
each with the least-squares slope of log(CPU time) against log(size) and whether the cost is linear in the
size (slope within 0.8-1.2).

Sources of the peers: python-control 0.10 (``control.hinfsyn``, ``control.mixsyn``,
``control.singular_values_response``, ``control.forced_response``), SciPy (``scipy.integrate.solve_ivp``),
GNU Octave control package (``mixsyn``). The numbers of one run are in docs/performance.md.

The module holds one idea, the benchmark run, in sections: measurement, results, the hover problem the cases
share, the cases, scaling, and the machine and report.
"""

from __future__ import annotations

import os

if __name__ == "__main__":  # before NumPy loads: BLAS threads only add overhead on matrices this small
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import resource  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
import warnings  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, Callable, Sequence  # noqa: E402

import control  # noqa: E402
import numba  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
import scipy.integrate  # noqa: E402
import scipy.io  # noqa: E402
import scipy.linalg  # noqa: E402

from helirobust import __version__  # noqa: E402
from helirobust.errors import InputError  # noqa: E402
from helirobust.fileio import to_jsonable  # noqa: E402
from helirobust.heli.airframe import Airframe  # noqa: E402
from helirobust.heli.flight._kernel import _NX, _NZ, _loop_deriv  # noqa: E402
from helirobust.heli.flight.api import (_check_airframe, _trim_env, simulate_nonlinear,  # noqa: E402
                                       simulate_nonlinear_batch)
from helirobust.heli.flight.loop_setup import (DEFAULT_CONTROLLER_RATE_HZ, DEFAULT_STEP_S, _build_loop,  # noqa: E402
                                               _controller_list, _initial_state, _references)
from helirobust.heli.model import N_AUX  # noqa: E402
from helirobust.heli.signals import NONLINEAR_STATES  # noqa: E402
from helirobust.heli.design import DesignResult, build_weights, load_design_config, run_design  # noqa: E402
from helirobust.heli.mu_design import mu_generalized_plant  # noqa: E402
from helirobust.heli.scenarios import Scenario, load_scenario  # noqa: E402
from helirobust.heli.loop_model import LoopModel, loop_from_design  # noqa: E402
from helirobust.heli.trim import TrimPoint  # noqa: E402
from helirobust.robust.freqresp import sigma  # noqa: E402
from helirobust.robust.hinf import hinfsyn  # noqa: E402
from helirobust.robust.lsim import StateSpaceBatch, simulate_batch
from helirobust.robust.exit_status import ExitStatus
from helirobust.robust.mixsyn import mixsyn_plant  # noqa: E402
from helirobust.robust.problems import TEXTBOOK_SET  # noqa: E402
from helirobust.robust.mu import mu_analysis  # noqa: E402
from helirobust.robust.musyn import musyn  # noqa: E402
from helirobust.robust.plant import GeneralizedPlant, named_ss, reorder  # noqa: E402
from helirobust.robust.uncertain import UncertainSystem, as_uncertain  # noqa: E402
from helirobust.studio.compute import ModelCache, evaluate  # noqa: E402

__all__ = [
    "CASES",
    "Timing",
    "CaseResult",
    "ScalingResult",
    "BenchSettings",
    "BenchReport",
    "HoverProblem",
    "time_call",
    "peak_memory_mb",
    "fit_exponent",
    "plant_copies",
    "build_hover_problem",
    "bench_synthesis",
    "NonlinearTiming",
    "time_nonlinear",
    "bench_octave",
    "bench_synthesis_set",
    "bench_sigma",
    "bench_montecarlo",
    "bench_simulate_samples",
    "bench_nonlinear",
    "bench_mu",
    "bench_studio",
    "bench_musyn",
    "scale_synthesis",
    "scale_sigma",
    "scale_montecarlo",
    "machine_info",
    "run_benchmarks",
    "format_report",
    "main",
]

#: Case groups, in the order they run (``--case`` picks some). ``synthesis`` also gives ``synthesis-mixsyn``
#: and ``synthesis-octave``; ``nonlinear`` also gives ``nonlinear-batch``.
CASES = ("synthesis", "synthesis-set", "sigma", "montecarlo", "simulate-samples", "nonlinear", "mu", "studio",
         "musyn")
#: Peak resident memory allowed to ``helirobust simulate --samples 10000`` (issue 18), MB.
SAMPLES_MEMORY_MB = 500.0

#: Relative gamma agreement required between ours and a peer (issue 8: within 0.5 %).
GAMMA_RTOL = 5e-3
#: Agreement of singular values, relative to the largest one (both are backward-stable computations).
SIGMA_RTOL = 1e-8
#: Agreement of the linear step responses, relative to their largest value (both are exact ZOH recursions).
LSIM_RTOL = 1e-8
#: Agreement of the nonlinear flights (rad, m/s, rad/s): RK4 at 5 ms against RK45 at rtol 1e-6.
NONLINEAR_ATOL = 1e-4
#: A cost is called linear in its size when the fitted log-log slope lies in this range.
LINEAR_SLOPE = (0.8, 1.2)


# ==============================================================================================================
# Measurement
# ==============================================================================================================


@dataclass(frozen=True)
class Timing:
    """Wall and CPU times of repeated calls.

    Attributes
    ----------
    wall_s, cpu_s : float
        Medians (s) of the wall time (``time.perf_counter``) and of the process CPU time (``time.process_time``,
        all threads) of the timed calls.
    wall_all, cpu_all : tuple of float
        Every timed call (s).
    """

    wall_s: float
    cpu_s: float
    wall_all: tuple[float, ...]
    cpu_all: tuple[float, ...]

    @property
    def runs(self) -> int:
        return len(self.wall_all)


def time_call(fn: Callable[[], Any], repeats: int, *, warmup: int = 1) -> tuple[Timing, Any]:
    """Time ``fn()`` ``repeats`` times after ``warmup`` untimed calls; return the timing and the last result.

    Raises
    ------
    InputError
        ``repeats < 1`` or ``warmup < 0``.
    """
    if not (isinstance(repeats, int) and repeats >= 1):
        raise InputError("repeats", f"must be a positive integer, got {repeats!r}")
    if not (isinstance(warmup, int) and warmup >= 0):
        raise InputError("warmup", f"must be a non-negative integer, got {warmup!r}")
    out = None
    for _ in range(warmup):
        out = fn()
    walls, cpus = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return Timing(float(np.median(walls)), float(np.median(cpus)), tuple(walls), tuple(cpus)), out


def peak_memory_mb(fn: Callable[[], Any]) -> float:
    """Peak of :mod:`tracemalloc` during one call of ``fn`` (MiB): Python allocations, NumPy arrays included."""
    was_tracing = tracemalloc.is_tracing()
    if not was_tracing:
        tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        fn()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        if not was_tracing:
            tracemalloc.stop()
    return max(0.0, (peak - base) / 2**20)


def fit_exponent(sizes: Sequence[float], times: Sequence[float]) -> float:
    """Least-squares slope of ``log(time)`` against ``log(size)``: the ``p`` of ``time ~ size^p``.

    Raises
    ------
    InputError
        Fewer than two sizes, sizes and times of different lengths, or non-positive values.
    """
    x = np.asarray(sizes, dtype=float)
    y = np.asarray(times, dtype=float)
    if x.shape != y.shape or x.ndim != 1 or x.size < 2:
        raise InputError("sizes", f"need two or more sizes with one time each, got {x.shape} and {y.shape}")
    if np.any(x <= 0) or np.any(y <= 0) or not np.all(np.isfinite(x) & np.isfinite(y)):
        raise InputError("times", "sizes and times must be positive and finite for a log-log fit")
    if np.unique(x).size < 2:
        raise InputError("sizes", "need at least two different sizes")
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def _load() -> tuple[float, float, float]:
    try:
        return tuple(float(v) for v in os.getloadavg())  # type: ignore[return-value]
    except OSError:  # pragma: no cover - platforms without a load average
        return (math.nan, math.nan, math.nan)


# ==============================================================================================================
# Results
# ==============================================================================================================


@dataclass(frozen=True)
class CaseResult:
    """One row of the benchmark table.

    Attributes
    ----------
    case : str
    ours_s, ours_cpu_s : float
        Median wall and CPU time of our code (s).
    peer : str
        What ours is compared with ("none" where no peer exists).
    peer_s, peer_cpu_s : float or None
        Wall and CPU time of the peer on the same problem (s); None when skipped or when there is no peer.
    ratio, ratio_cpu : float or None
        ``peer_s / ours_s`` and ``peer_cpu_s / ours_cpu_s``.
    agree : bool or None
        Whether the two answers agree (the criterion is in ``note``); None when there is nothing to compare.
    peak_mem_mb : float
        Peak traced memory of one run of ours (MiB).
    target : str
        The target of issue 8 for this case ("" if none).
    meets_target, meets_target_wall : bool or None
        Whether the CPU-time (wall-time) figure meets the target; None without a target or a measurement.
    runs : int
        Timed runs of ours.
    peer_runs : int
        Timed runs of the peer (for ``montecarlo``: simulated samples, scaled to the whole batch).
    load_average : tuple of float
        1, 5 and 15 minute load averages when the case started.
    note : str
    extra : dict
        Case-specific numbers (JSON-ready).
    """

    case: str
    ours_s: float
    ours_cpu_s: float
    peer: str
    peer_s: float | None
    peer_cpu_s: float | None
    ratio: float | None
    ratio_cpu: float | None
    agree: bool | None
    peak_mem_mb: float
    target: str = ""
    meets_target: bool | None = None
    meets_target_wall: bool | None = None
    runs: int = 0
    peer_runs: int = 0
    load_average: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    note: str = ""
    extra: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """The JSON object of this row: the issue's keys first, then the extra ones."""
        d = {"case": self.case, "ours_s": self.ours_s, "peer": self.peer, "peer_s": self.peer_s,
             "ratio": self.ratio, "agree": self.agree, "peak_mem_mb": self.peak_mem_mb,
             "ours_cpu_s": self.ours_cpu_s, "peer_cpu_s": self.peer_cpu_s, "ratio_cpu": self.ratio_cpu,
             "target": self.target, "meets_target": self.meets_target, "meets_target_wall": self.meets_target_wall,
             "runs": self.runs, "peer_runs": self.peer_runs, "load_average": list(self.load_average),
             "note": self.note}
        d.update(self.extra)
        return to_jsonable(d)


@dataclass(frozen=True)
class ScalingResult:
    """How one cost grows with its size.

    Attributes
    ----------
    case : str
    size_name : str
        What the size counts (plant states, frequencies, samples).
    sizes : tuple of int
    wall_s, cpu_s : tuple of float
        Median wall and CPU time at each size (s).
    exponent : float
        Log-log slope of the CPU time against the size (:func:`fit_exponent`).
    linear : bool
        ``exponent`` within :data:`LINEAR_SLOPE`.
    peak_mem_mb : tuple of float
        Peak traced memory at each size (MiB), where measured (empty otherwise).
    note : str
    """

    case: str
    size_name: str
    sizes: tuple[int, ...]
    wall_s: tuple[float, ...]
    cpu_s: tuple[float, ...]
    exponent: float
    linear: bool
    peak_mem_mb: tuple[float, ...] = ()
    note: str = ""

    def summary(self) -> dict:
        return to_jsonable(dataclasses.asdict(self))


def _scaling(case: str, size_name: str, sizes, timings: Sequence[Timing], peaks=(), note: str = "") -> ScalingResult:
    cpu = [max(t.cpu_s, 1e-9) for t in timings]
    p = fit_exponent(sizes, cpu)
    return ScalingResult(case, size_name, tuple(int(s) for s in sizes), tuple(t.wall_s for t in timings),
                         tuple(t.cpu_s for t in timings), p, bool(LINEAR_SLOPE[0] <= p <= LINEAR_SLOPE[1]),
                         tuple(float(m) for m in peaks), note)


@dataclass(frozen=True)
class BenchSettings:
    """Sizes and repetitions of a run (:meth:`full` is the issue's; :meth:`quick` a smoke run).

    Attributes
    ----------
    quick : bool
    repeats, peer_repeats : int
        Timed runs of ours and of the peers (the slow ones: ``control.hinfsyn``, ``control.mixsyn``).
    n_freq : int
        Frequencies of the ``sigma`` case.
    mc_samples, mc_peer_runs, mc_chunk : int
        Monte Carlo samples, peer runs timed, samples per chunk.
    mc_duration_s, mc_dt_s : float
        Length (s) and step (s) of each step response.
    samples_members : int
        Random family members of the ``simulate-samples`` case.
    mc_threads : int
        Threads of :func:`~helirobust.robust.lsim.simulate_batch` (default 1: one core against the peer's one
        core, so the CPU and wall ratios measure the same thing; more threads divide the wall time).
    nl_flights, nl_reference_flights, nl_repeats : int
        Nonlinear batch size, solve_ivp reference flights, single flights timed.
    nl_duration_s : float
    mu_freq : int
        Frequencies of the mu sweep.
    scaling_copies : tuple of int
        Copies of the hover plant for the synthesis scaling (12 states each).
    scaling_freq : tuple of int
    scaling_samples : tuple of int
    seed : int
    """

    quick: bool = False
    repeats: int = 5
    peer_repeats: int = 3
    n_freq: int = 10_000
    mc_samples: int = 10_000
    mc_peer_runs: int = 200
    mc_chunk: int = 1000
    mc_duration_s: float = 10.0
    mc_dt_s: float = 0.01
    mc_threads: int = 1
    samples_members: int = 10_000
    nl_flights: int = 1000
    nl_reference_flights: int = 3
    nl_repeats: int = 5
    nl_duration_s: float = 20.0
    mu_freq: int = 500
    scaling_copies: tuple[int, ...] = (1, 2, 3, 4)
    scaling_freq: tuple[int, ...] = (1000, 3000, 10_000, 30_000, 100_000)
    scaling_samples: tuple[int, ...] = (1000, 2500, 5000, 10_000)
    seed: int = 0

    @classmethod
    def full(cls, seed: int = 0) -> "BenchSettings":
        return cls(seed=seed)

    @classmethod
    def quick_settings(cls, seed: int = 0) -> "BenchSettings":
        return cls(quick=True, repeats=3, peer_repeats=1, n_freq=10_000, mc_samples=1000, mc_peer_runs=50,
                   mc_chunk=250, samples_members=1000, nl_flights=50, nl_reference_flights=1, nl_repeats=3, mu_freq=50,
                   scaling_copies=(1, 2), scaling_freq=(1000, 10_000), scaling_samples=(250, 1000), seed=seed)


@dataclass(frozen=True)
class BenchReport:
    """Everything one benchmark run measured."""

    cases: tuple[CaseResult, ...]
    scaling: tuple[ScalingResult, ...]
    machine: dict
    settings: BenchSettings
    command: str
    total_s: float

    def rows(self) -> list[dict]:
        """The JSON list: one object per case, each with its scaling table (if any) and the machine."""
        by_case = {s.case: s.summary() for s in self.scaling}
        out = []
        for c in self.cases:
            d = c.summary()
            if c.case in by_case:
                d["scaling"] = by_case[c.case]
            d["machine"] = self.machine
            d["command"] = self.command
            d["quick"] = self.settings.quick
            out.append(d)
        return out


def _ratio(peer: float | None, ours: float | None) -> float | None:
    if peer is None or ours is None or not (ours > 0):
        return None
    return float(peer / ours)


def _meets(value: float | None, threshold: float, kind: str = "ratio") -> bool | None:
    if value is None:
        return None
    return bool(value >= threshold) if kind == "ratio" else bool(value <= threshold)


# ==============================================================================================================
# The problem: the hover design, its loop and its uncertain closed loop
# ==============================================================================================================


@dataclass(frozen=True)
class HoverProblem:
    """The hover design and what the cases derive from it (built once, outside every timing).

    Attributes
    ----------
    design : DesignResult
        ``run_design(load_design_config("hover"))``.
    loop : LoopModel
        The design's loop with the paper's mass uncertainty (:func:`helirobust.heli.loop_model.loop_from_design`).
    uncertain_closed_loop : UncertainSystem
        ``Fu(M_cl, delta I)``: the loop closed around the uncertain plant (every loop input and output).
    step_loop : UncertainSystem
        The same restricted to ``ref_theta -> y_theta, y_phi`` (the Monte Carlo step responses).
    build_s : float
        Wall time of the set-up (s).
    """

    design: DesignResult
    loop: LoopModel
    uncertain_closed_loop: UncertainSystem
    step_loop: UncertainSystem
    build_s: float


def build_hover_problem() -> HoverProblem:
    """Design the hover controller, build the mass-uncertain loop and its uncertain closed loop."""
    t0 = time.perf_counter()
    design = run_design(load_design_config("hover"))
    loop = loop_from_design(design, uncertainty="mass")
    H = loop.interconnection(None)
    clu = as_uncertain(H).lft_lower(loop.uncertain, name="CL_hover")
    tracked = design.config.tracking.tracked
    step = clu.select(outputs=[f"y_{t}" for t in tracked], inputs=[f"ref_{tracked[0]}"])
    return HoverProblem(design, loop, clu, step, time.perf_counter() - t0)


def plant_copies(P: GeneralizedPlant, k: int) -> GeneralizedPlant:
    """``k`` independent copies of a generalized plant, block-diagonally (``k`` times the states and channels).

    Its optimal gamma equals ``P``'s: ``Fl`` of a block-diagonal plant with a block-diagonal controller is
    block-diagonal, and the H-infinity norm of a block-diagonal system is the largest block's. The synthesis
    scaling uses it to grow the order without changing the problem.
    """
    if not (isinstance(k, int) and k >= 1):
        raise InputError("k", f"must be a positive integer, got {k!r}")
    sys = P.system
    A, B, C, D = (np.asarray(getattr(sys, m), dtype=float) for m in "ABCD")
    nw, nz = P.nw, P.nz
    parts = {"Bw": B[:, :nw], "Bu": B[:, nw:], "Cz": C[:nz], "Cy": C[nz:]}
    Dp = {"zw": D[:nz, :nw], "zu": D[:nz, nw:], "yw": D[nz:, :nw], "yu": D[nz:, nw:]}
    bd = scipy.linalg.block_diag
    Ak = bd(*[A] * k)
    Bk = np.hstack([bd(*[parts["Bw"]] * k), bd(*[parts["Bu"]] * k)])
    Ck = np.vstack([bd(*[parts["Cz"]] * k), bd(*[parts["Cy"]] * k)])
    Dk = np.block([[bd(*[Dp["zw"]] * k), bd(*[Dp["zu"]] * k)], [bd(*[Dp["yw"]] * k), bd(*[Dp["yu"]] * k)]])

    def names(group):
        return [f"{s}#{i}" for i in range(k) for s in group]

    w, u, z, y = names(P.w), names(P.u), names(P.z), names(P.y)
    states = [f"{s}#{i}" for i in range(k) for s in P.states] if P.nstates else None
    return GeneralizedPlant(named_ss(Ak, Bk, Ck, Dk, P.dt, inputs=w + u, outputs=z + y, states=states,
                                     name=f"{sys.name}x{k}"), w, u, z, y)


# ==============================================================================================================
# Cases
# ==============================================================================================================


def _synthesis_kwargs(design: DesignResult) -> dict:
    s = design.config.synthesis
    return dict(gamma_rel=s.gamma_rel, rtol=s.rtol, method=s.method, time_limit_s=s.time_limit_s)


def _sks_problem(design: DesignResult):
    """The S/KS problem on the tracked outputs: plant, tracked names and the per-channel weights."""
    cfg = design.config
    w = build_weights(cfg)
    tracked, controls = list(cfg.tracking.tracked), list(cfg.plant.controls)
    Gt = reorder(design.model, controls, tracked, field_name="plant")
    W1 = control.append(*[control.ss(w["W1"][t]) for t in tracked])
    W2 = control.append(*[control.ss(w["W2"][c]) for c in controls])
    return Gt, tracked, w, W1, W2


def bench_synthesis(problem: HoverProblem, settings: BenchSettings) -> list[CaseResult]:
    """The ``synthesis`` and ``synthesis-mixsyn`` rows (and ``synthesis-octave``, see :func:`bench_octave`)."""
    design = problem.design
    P = design.generalized_plant
    kw = _synthesis_kwargs(design)
    rows = []

    # -- the design's generalized plant: ours against control.hinfsyn ---------------------------------------
    load = _load()
    t_ours, res = time_call(lambda: hinfsyn(P, **kw), settings.repeats)
    mem = peak_memory_mb(lambda: hinfsyn(P, **kw))
    t_peer, peer = time_call(lambda: control.hinfsyn(P.system, P.nmeas, P.ncon), settings.peer_repeats, warmup=0)
    g_peer = float(peer[2])
    rel = abs(res.gamma_opt - g_peer) / g_peer
    r, rc = _ratio(t_peer.wall_s, t_ours.wall_s), _ratio(t_peer.cpu_s, t_ours.cpu_s)
    rows.append(CaseResult(
        "synthesis", t_ours.wall_s, t_ours.cpu_s, "control.hinfsyn (same generalized plant)", t_peer.wall_s,
        t_peer.cpu_s, r, rc, bool(rel <= GAMMA_RTOL), mem, ">= 20x faster than python-control", _meets(rc, 20.0),
        _meets(r, 20.0), t_ours.runs, t_peer.runs, load,
        f"hover P: {P.nstates} states, {P.nmeas} measurements, {P.ncon} controls; ours: assumption checks, "
        f"{res.iterations - 1} gamma tests (Riccati existence test, rtol {kw['rtol']:g}), final design at "
        f"{kw['gamma_rel']:g} gamma_opt by {kw['method']}, verification; agree: |gamma_opt - gamma_peer| / "
        f"gamma_peer = {rel:.2e} <= {GAMMA_RTOL:g}",
        {"gamma_ours": res.gamma_opt, "gamma_lower_ours": res.gamma_lower, "gamma_peer": g_peer,
         "gamma_rel_diff": rel, "solves": res.iterations, "plant_states": P.nstates,
         "phases_s": {"assumptions": res.timing.assumptions_s, "bisection": res.timing.bisection_s,
                      "final": res.timing.final_s, "verification": res.timing.verification_s}}))

    # -- S/KS on the tracked outputs, same weights: ours (plant + synthesis) against control.mixsyn --------
    Gt, tracked, w, W1, W2 = _sks_problem(design)

    def ours_mixsyn():
        Pt = mixsyn_plant(Gt, tracked, W1=w["W1"], W2=w["W2"], name="P_sks")
        return hinfsyn(Pt, **kw)

    def peer_mixsyn():
        with warnings.catch_warnings():  # augw uses python-control's deprecated connect()
            warnings.simplefilter("ignore")
            return control.mixsyn(Gt, W1, W2)

    load = _load()
    t_ours2, res2 = time_call(ours_mixsyn, settings.repeats)
    mem2 = peak_memory_mb(ours_mixsyn)
    t_peer2, peer2 = time_call(peer_mixsyn, settings.peer_repeats, warmup=0)
    g2 = float(peer2[2][0])
    rel2 = abs(res2.gamma_opt - g2) / g2
    r, rc = _ratio(t_peer2.wall_s, t_ours2.wall_s), _ratio(t_peer2.cpu_s, t_ours2.cpu_s)
    rows.append(CaseResult(
        "synthesis-mixsyn", t_ours2.wall_s, t_ours2.cpu_s, "control.mixsyn (same weights)", t_peer2.wall_s,
        t_peer2.cpu_s, r, rc, bool(rel2 <= GAMMA_RTOL), mem2, ">= 20x faster than control.mixsyn",
        _meets(rc, 20.0), _meets(r, 20.0), t_ours2.runs, t_peer2.runs, load,
        f"S/KS on {tracked} with the hover weights W1, W2 ({res2.plant.nstates} states); both build their "
        f"generalized plant inside the timing; agree: relative gamma difference {rel2:.2e} <= {GAMMA_RTOL:g}",
        {"gamma_ours": res2.gamma_opt, "gamma_peer": g2, "gamma_rel_diff": rel2, "solves": res2.iterations,
         "plant_states": res2.plant.nstates}))
    rows.append(bench_octave(Gt, W1, W2, res2.gamma_opt, t_ours2, mem2, settings))
    return rows


def bench_synthesis_set(problem: HoverProblem, settings: BenchSettings) -> list[CaseResult]:
    """``synthesis-set``: the textbook set (:data:`helirobust.robust.problems.TEXTBOOK_SET`), per problem against
    ``control.hinfsyn`` (rows ``synthesis-set:<name>``) and GNU Octave's ``hinfsyn`` (rows
    ``synthesis-set-octave:<name>``, or one skipped row saying why).

    Ours is the whole :func:`~helirobust.robust.hinf.hinfsyn` (checks, search to ``rtol = 1e-4``, design at 1.05
    gamma_opt, verification); the peers get the same generalized plant. ``problem`` (the hover design) is not
    used.
    """
    del problem
    ours = []
    for p in TEXTBOOK_SET:
        P = p.plant()
        load = _load()
        t, res = time_call(lambda P=P: hinfsyn(P), settings.repeats)
        ours.append((p, P, t, res, load))
    octave, why = _octave_hinfsyn([(p.name, P) for p, P, *_ in ours], settings.peer_repeats)
    rows = []
    for p, P, t, res, load in ours:
        mem = peak_memory_mb(lambda P=P: hinfsyn(P))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t_pc, out = time_call(lambda P=P: control.hinfsyn(P.system, P.nmeas, P.ncon), 1, warmup=0)
        g_pc = float(out[2])
        rel = abs(res.gamma_opt - g_pc) / g_pc
        r, rc = _ratio(t_pc.wall_s, t.wall_s), _ratio(t_pc.cpu_s, t.cpu_s)
        extra = {"problem": p.name, "source": p.source, "gamma_ours": res.gamma_opt, "gamma_peer": g_pc,
                 "gamma_rel_diff": rel, "solves": res.iterations, "plant_states": P.nstates,
                 "phases_s": {"assumptions": res.timing.assumptions_s, "search": res.timing.bisection_s,
                              "final": res.timing.final_s, "verification": res.timing.verification_s}}
        rows.append(CaseResult(
            f"synthesis-set:{p.name}", t.wall_s, t.cpu_s, "control.hinfsyn (same plant)", t_pc.wall_s, t_pc.cpu_s,
            r, rc, bool(rel <= GAMMA_RTOL), mem, ">= 5x faster than python-control", _meets(rc, 5.0), _meets(r, 5.0),
            t.runs, t_pc.runs, load,
            f"{p.source}; {P.nstates} states; ours {res.iterations - 1} gamma tests + 1 solve + verification; "
            f"relative gamma difference {rel:.2e}", extra))
        o = octave.get(p.name)
        base = dict(case=f"synthesis-set-octave:{p.name}", ours_s=t.wall_s, ours_cpu_s=t.cpu_s, peak_mem_mb=mem,
                    target="faster than Octave's hinfsyn", runs=t.runs, load_average=load)
        if o is None:
            rows.append(CaseResult(peer="octave hinfsyn", peer_s=None, peer_cpu_s=None, ratio=None, ratio_cpu=None,
                                   agree=None, note=why or "Octave gave no result for this problem", **base))
            continue
        ow, oc, og = o
        orel = abs(res.gamma_opt - og) / og
        rows.append(CaseResult(
            peer="octave hinfsyn", peer_s=ow, peer_cpu_s=oc, ratio=_ratio(ow, t.wall_s), ratio_cpu=_ratio(oc, t.cpu_s),
            agree=bool(orel <= GAMMA_RTOL), meets_target=_meets(_ratio(oc, t.cpu_s), 1.0),
            meets_target_wall=_meets(_ratio(ow, t.wall_s), 1.0), peer_runs=settings.peer_repeats,
            note=f"Octave timed with tic/toc and cputime inside Octave (start-up excluded); its gamma {og:.6g} "
                 f"(relative difference {orel:.2e}: Octave's own gamma tolerance)",
            extra={**extra, "gamma_peer": og, "gamma_rel_diff": orel}, **base))
    return rows


_OCTAVE_SET_SCRIPT = """\
pkg load control;
d = load('{mat}');
names = strsplit('{names}', ',');
for k = 1:numel(names)
  p = sprintf('p%d', k);
  P = ss(d.([p 'A']), d.([p 'B']), d.([p 'C']), d.([p 'D']));
  nm = d.([p 'nmeas']); nc = d.([p 'ncon']);
  try
    [K, N, gam] = hinfsyn(P, nm, nc);
    n = {runs}; tw = zeros(1, n); tc = zeros(1, n);
    for i = 1:n
      t0 = tic; c0 = cputime;
      [K, N, gam] = hinfsyn(P, nm, nc);
      tw(i) = toc(t0); tc(i) = cputime - c0;
    end
    printf('BENCH %s wall=%.9g cpu=%.9g gamma=%.12g\\n', names{{k}}, median(tw), median(tc), gam);
  catch err
    printf('FAILED %s %s\\n', names{{k}}, err.message);
  end
end
"""


def _octave_hinfsyn(problems, runs: int) -> tuple[dict[str, tuple[float, float, float]], str]:
    """GNU Octave's ``hinfsyn`` on each ``(name, GeneralizedPlant)`` in one Octave session: name -> (median wall s,
    median CPU s, gamma), and why nothing came back (empty when something did)."""
    exe, why = _octave()
    if exe is None:
        return {}, why
    with tempfile.TemporaryDirectory() as tmp:
        mat = Path(tmp) / "set.mat"
        data = {}
        for k, (_, P) in enumerate(problems, start=1):
            for m in "ABCD":
                data[f"p{k}{m}"] = np.atleast_2d(np.asarray(getattr(P.system, m), dtype=float))
            data[f"p{k}nmeas"], data[f"p{k}ncon"] = float(P.nmeas), float(P.ncon)
        scipy.io.savemat(mat, data)
        script = Path(tmp) / "bench_set.m"
        script.write_text(_OCTAVE_SET_SCRIPT.format(mat=str(mat), names=",".join(n for n, _ in problems), runs=runs))
        try:
            out = subprocess.run([exe, "--no-gui", "--quiet", str(script)], capture_output=True, text=True,
                                 timeout=600)
        except subprocess.TimeoutExpired:
            return {}, "Octave's hinfsyn did not finish the set within 600 s"
    res = {m.group(1): tuple(float(v) for v in m.groups()[1:])
           for m in re.finditer(r"BENCH (\S+) wall=(\S+) cpu=(\S+) gamma=(\S+)", out.stdout)}
    failed = dict(re.findall(r"FAILED (\S+) (.*)", out.stdout))
    why = "; ".join(f"{k}: Octave's hinfsyn failed ({v})" for k, v in failed.items())
    if not res and not why:
        tail = (out.stderr or out.stdout).strip().splitlines()[-1:] or ["no output"]
        why = f"Octave's hinfsyn failed: {tail[0]}"
    return res, why


def _octave() -> tuple[str | None, str]:
    """The ``octave-cli`` executable if it has the control package, else None and why not."""
    exe = shutil.which("octave-cli")
    if exe is None:
        return None, "octave-cli is not installed (skipped)"
    try:
        out = subprocess.run([exe, "--no-gui", "--quiet", "--eval", "pkg load control; disp(42)"],
                             capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"octave-cli did not run ({exc}) (skipped)"
    if out.returncode != 0 or "42" not in out.stdout:
        return None, "octave-cli has no control package (pkg load control failed; skipped)"
    return exe, ""


_OCTAVE_SCRIPT = """\
pkg load control;
d = load('{mat}');
G = ss(d.GA, d.GB, d.GC, d.GD); W1 = ss(d.W1A, d.W1B, d.W1C, d.W1D); W2 = ss(d.W2A, d.W2B, d.W2C, d.W2D);
[K, N, gam] = mixsyn(G, W1, W2);
n = {runs}; tw = zeros(1, n); tc = zeros(1, n);
for i = 1:n
  t0 = tic; c0 = cputime;
  [K, N, gam] = mixsyn(G, W1, W2);
  tw(i) = toc(t0); tc(i) = cputime - c0;
end
printf('BENCH wall=%.9g cpu=%.9g gamma=%.12g\\n', median(tw), median(tc), gam);
"""


def bench_octave(Gt, W1, W2, gamma_ours: float, t_ours: Timing, mem: float,
                 settings: BenchSettings) -> CaseResult:
    """``synthesis-octave``: GNU Octave's ``mixsyn`` on the S/KS problem, or a skipped row saying why."""
    load = _load()
    exe, why = _octave()
    base = dict(case="synthesis-octave", ours_s=t_ours.wall_s, ours_cpu_s=t_ours.cpu_s, peak_mem_mb=mem,
                target="faster than Octave's mixsyn", runs=t_ours.runs, load_average=load)
    if exe is None:
        return CaseResult(peer="octave mixsyn", peer_s=None, peer_cpu_s=None, ratio=None, ratio_cpu=None,
                          agree=None, note=why, **base)
    with tempfile.TemporaryDirectory() as tmp:
        mat = Path(tmp) / "sks.mat"
        data = {}
        for key, ss_ in (("G", Gt), ("W1", W1), ("W2", W2)):
            for m in "ABCD":
                data[f"{key}{m}"] = np.atleast_2d(np.asarray(getattr(ss_, m), dtype=float))
        scipy.io.savemat(mat, data)
        script = Path(tmp) / "bench_mixsyn.m"
        script.write_text(_OCTAVE_SCRIPT.format(mat=str(mat), runs=settings.peer_repeats))
        try:
            out = subprocess.run([exe, "--no-gui", "--quiet", str(script)], capture_output=True, text=True,
                                 timeout=600)
        except subprocess.TimeoutExpired:
            return CaseResult(peer="octave mixsyn", peer_s=None, peer_cpu_s=None, ratio=None, ratio_cpu=None,
                              agree=None, note="Octave's mixsyn did not finish within 600 s", **base)
    m = re.search(r"BENCH wall=(\S+) cpu=(\S+) gamma=(\S+)", out.stdout)
    if out.returncode != 0 or m is None:
        tail = (out.stderr or out.stdout).strip().splitlines()[-1:] or ["no output"]
        return CaseResult(peer="octave mixsyn", peer_s=None, peer_cpu_s=None, ratio=None, ratio_cpu=None,
                          agree=None, note=f"Octave's mixsyn failed: {tail[0]}", **base)
    pw, pc, g = (float(v) for v in m.groups())
    rel = abs(gamma_ours - g) / g
    r, rc = _ratio(pw, t_ours.wall_s), _ratio(pc, t_ours.cpu_s)
    return CaseResult(peer="octave mixsyn", peer_s=pw, peer_cpu_s=pc, ratio=r, ratio_cpu=rc,
                      agree=bool(rel <= GAMMA_RTOL), meets_target=_meets(rc, 1.0), meets_target_wall=_meets(r, 1.0),
                      peer_runs=settings.peer_repeats,
                      note=f"Octave timed with tic/toc and cputime inside Octave (start-up excluded); relative gamma "
                           f"difference {rel:.2e}", extra={"gamma_peer": g, "gamma_rel_diff": rel}, **base)


def bench_sigma(problem: HoverProblem, settings: BenchSettings) -> CaseResult:
    """``sigma``: singular values of ``Fl(P, K)`` at ``settings.n_freq`` frequencies."""
    CL = problem.design.synthesis.closed_loop
    omega = np.logspace(-3, 3, settings.n_freq)
    load = _load()
    t_ours, sv = time_call(lambda: sigma(CL, omega), settings.repeats)
    mem = peak_memory_mb(lambda: sigma(CL, omega))
    t_peer, resp = time_call(lambda: control.singular_values_response(CL, omega), settings.peer_repeats)
    sp = np.asarray(resp.magnitude).reshape(-1, omega.size).T  # (nf, k), largest first
    err = float(np.max(np.abs(sp - sv)) / np.max(sv))
    r, rc = _ratio(t_peer.wall_s, t_ours.wall_s), _ratio(t_peer.cpu_s, t_ours.cpu_s)
    return CaseResult(
        "sigma", t_ours.wall_s, t_ours.cpu_s, "control.singular_values_response", t_peer.wall_s, t_peer.cpu_s,
        r, rc, bool(err <= SIGMA_RTOL), mem, ">= 10x faster", _meets(rc, 10.0), _meets(r, 10.0), t_ours.runs,
        t_peer.runs, load,
        f"hover closed loop Fl(P, K): {CL.nstates} states, {CL.noutputs}x{CL.ninputs}, {omega.size} frequencies "
        f"1e-3..1e3 rad/s; agree: max |sigma_ours - sigma_peer| / max sigma = {err:.1e} <= {SIGMA_RTOL:g}",
        {"n_freq": int(omega.size), "max_rel_diff": err, "states": CL.nstates})


@dataclass(frozen=True)
class _MonteCarloRun:
    peak: np.ndarray       # (N, ny) largest value of each output
    final: np.ndarray      # (N, ny) value at the end
    completed: int
    kept: np.ndarray       # (n_keep, nt, ny) histories of the first samples
    deltas: np.ndarray     # (N,)


def _monte_carlo(problem: HoverProblem, n: int, n_keep: int, settings: BenchSettings) -> _MonteCarloRun:
    """Draw the deltas, evaluate the closed loops and simulate them chunk by chunk, reducing each chunk."""
    sysu = problem.step_loop
    rng = np.random.default_rng(settings.seed)
    deltas = rng.uniform(-1.0, 1.0, (n, len(sysu.structure.blocks)))
    t = np.arange(int(round(settings.mc_duration_s / settings.mc_dt_s)) + 1) * settings.mc_dt_s
    U = np.ones((t.size, 1))
    outs = tuple(s[2:] if s.startswith("y_") else s for s in sysu.output_labels)
    ny = len(outs)
    peak, final = np.empty((n, ny)), np.empty((n, ny))
    kept = np.empty((min(n_keep, n), t.size, ny))
    completed = 0
    for start in range(0, n, settings.mc_chunk):
        stop = min(n, start + settings.mc_chunk)
        A, B, C, D = sysu.evaluate_batch(deltas[start:stop])
        batch = StateSpaceBatch(A, B, C, D, input_names=("r_theta",), output_names=outs)
        res = simulate_batch(batch, t, U, chunk_size=settings.mc_chunk, threads=settings.mc_threads)
        for j in range(ny):  # one output at a time: a reduction over a stride-ny axis is several times slower
            peak[start:stop, j] = res.y[:, :, j].max(axis=1)
        final[start:stop] = res.y[:, -1]
        completed += int(res.completed.sum())
        if start < kept.shape[0]:
            k = min(stop, kept.shape[0])
            kept[start:k] = res.y[:k - start]
        del res, batch, A, B, C, D  # free this chunk before the next one is allocated
    return _MonteCarloRun(peak, final, completed, kept, deltas[:, 0])


def _peer_responses(problem: HoverProblem, deltas: np.ndarray, settings: BenchSettings) -> np.ndarray:
    """A loop of ``control.ss`` + ``control.forced_response`` on the same closed loops (matrices ready-made)."""
    A, B, C, D = problem.step_loop.evaluate_batch(deltas)
    t = np.arange(int(round(settings.mc_duration_s / settings.mc_dt_s)) + 1) * settings.mc_dt_s
    u = np.ones(t.size)
    out = np.empty((deltas.shape[0], t.size, C.shape[1]))
    for i in range(deltas.shape[0]):
        sys = control.ss(A[i], B[i], C[i], D[i])
        out[i] = np.atleast_2d(control.forced_response(sys, t, u).outputs).T
    return out


def bench_montecarlo(problem: HoverProblem, settings: BenchSettings) -> CaseResult:
    """``montecarlo``: ``settings.mc_samples`` uncertain step responses, batched, against a peer loop."""
    n, n_peer = settings.mc_samples, min(settings.mc_peer_runs, settings.mc_samples)
    load = _load()
    t_ours, run = time_call(lambda: _monte_carlo(problem, n, n_peer, settings), settings.repeats)
    mem = peak_memory_mb(lambda: _monte_carlo(problem, n, 0, settings))
    deltas = run.deltas[:n_peer, None]
    t_peer, yp = time_call(lambda: _peer_responses(problem, deltas, settings), 1, warmup=0)
    scale = n / n_peer
    err = float(np.max(np.abs(yp - run.kept)) / np.max(np.abs(run.kept)))
    pw, pc = t_peer.wall_s * scale, t_peer.cpu_s * scale
    r, rc = _ratio(pw, t_ours.wall_s), _ratio(pc, t_ours.cpu_s)
    nt = run.kept.shape[1]
    return CaseResult(
        "montecarlo", t_ours.wall_s, t_ours.cpu_s, "loop of control.forced_response", pw, pc, r, rc,
        bool(err <= LSIM_RTOL and run.completed == n), mem, ">= 100x faster; memory bounded by the chunk",
        _meets(rc, 100.0), _meets(r, 100.0), t_ours.runs, n_peer, load,
        f"{n} samples of r_theta -> theta, phi ({nt} points, {settings.mc_dt_s:g} s), mass delta ~ U[-1, 1]; "
        f"ours: closed loops evaluated in one vectorized upper LFT, simulated in chunks of {settings.mc_chunk} "
        f"on {settings.mc_threads} thread(s) and reduced to peak and final values; peer: {n_peer} runs timed "
        f"and scaled by {scale:g} to {n} (closed-loop matrices handed to it ready-made); agree on those "
        f"{n_peer}: max difference / max response = {err:.1e} <= {LSIM_RTOL:g}",
        {"samples": n, "peer_runs_timed": n_peer, "peer_scale": scale, "chunk": settings.mc_chunk,
         "points": nt, "threads": settings.mc_threads, "max_rel_diff": err, "completed": run.completed,
         "peer_per_run_s": t_peer.wall_s / n_peer, "peer_per_run_cpu_s": t_peer.cpu_s / n_peer,
         "theta_peak_range": [float(run.peak[:, 0].min()), float(run.peak[:, 0].max())],
         "theta_final_range": [float(run.final[:, 0].min()), float(run.final[:, 0].max())]})


def _run_cli(args: Sequence[str]) -> tuple[float, float, float]:
    """Run ``python -m helirobust ARGS`` as a child process; its wall time (s), CPU time (s) and peak resident set
    size (MB = 1e6 bytes, ``ru_maxrss`` of that process alone). A nonzero exit raises :class:`RuntimeError` with
    its stderr."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    src = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = src + os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else src
    w0 = time.perf_counter()
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen([sys.executable, "-m", "helirobust", *args], stdout=subprocess.DEVNULL, stderr=err,
                                env=env)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - w0
        if proc.returncode != 0:
            err.seek(0)
            raise RuntimeError(f"helirobust {' '.join(args)} exited {proc.returncode}: "
                               f"{err.read().decode(errors='replace').strip()[-500:]}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss * 1024 / 1e6  # ru_maxrss is in KiB on Linux


def bench_simulate_samples(problem: HoverProblem | None, settings: BenchSettings) -> CaseResult:
    """``simulate-samples``: peak memory of ``helirobust simulate --samples N`` on the hover design."""
    n = settings.samples_members
    load = _load()
    with tempfile.TemporaryDirectory(prefix="helirobust-bench-") as tmp:
        design, out = Path(tmp) / "design", Path(tmp) / "sim"
        _run_cli(["design", "--config", "hover", "--out", str(design)])
        wall, cpu, rss = _run_cli(["simulate", "--design", str(design), "--scenario", "hover-small", "--samples",
                                   str(n), "--seed", str(settings.seed), "--out", str(out)])
        fam = json.loads((out / "metrics.json").read_text())["family_summary"]
        file_mb = sum(f.stat().st_size for f in out.glob("family*.parquet")) / 2**20
    completed = int(fam["exit_status"].get("completed", 0))
    return CaseResult(
        "simulate-samples", wall, cpu, "none", None, None, None, None, None, rss,
        f"peak RSS < {SAMPLES_MEMORY_MB:g} MB", bool(rss < SAMPLES_MEMORY_MB), bool(rss < SAMPLES_MEMORY_MB), 1, 0,
        load,
        f"helirobust simulate --scenario hover-small --samples {n} on the hover design, as its own process: peak "
        f"resident memory {rss:.0f} MB (ru_maxrss, imports included) for {fam['members']} members streamed to "
        f"family.parquet and family_metrics.parquet ({file_mb:.0f} MiB on disk); {completed} completed",
        {"samples": n, "members": int(fam["members"]), "completed": completed, "peak_rss_mb": rss,
         "family_files_mib": file_mb})


@dataclass(frozen=True)
class NonlinearTiming:
    """Measured speed of the nonlinear simulation.

    Attributes
    ----------
    duration_s : float
        Simulated time per flight (s).
    flight_wall_s : float
        Median wall time of one :func:`simulate_nonlinear` call, set-up included (s).
    real_time_factor : float
        ``duration_s / flight_wall_s``.
    flight_cpu_s : float
        Median CPU time of the same calls (s): the kernel is single-threaded, so on an idle machine it equals the
        wall time, and on a shared one it is what the flight costs.
    cpu_real_time_factor : float
        ``duration_s / flight_cpu_s``.
    batch_flights : int
    batch_wall_s : float
        Wall time of one :func:`simulate_nonlinear_batch` call, set-up and noise generation included (s).
    flights_per_s : float
        ``batch_flights / batch_wall_s``.
    batch_cpu_s : float
        CPU time of the batch call over all threads (s).
    batch_real_time_factor : float
        Simulated seconds per wall second over the batch.
    threads : int
        numba threads.
    step_s, controller_rate_hz : float
    repeats : int
        Single-flight calls timed (after one warm-up call that compiles or loads the kernels).
    completed : int
        Flights of the batch that completed (the timing is only meaningful for flights that fly the whole grid).
    """

    duration_s: float
    flight_wall_s: float
    real_time_factor: float
    flight_cpu_s: float
    cpu_real_time_factor: float
    batch_flights: int
    batch_wall_s: float
    flights_per_s: float
    batch_cpu_s: float
    batch_real_time_factor: float
    threads: int
    step_s: float
    controller_rate_hz: float
    repeats: int
    completed: int

    def summary(self) -> dict:
        return dict(self.__dict__)


def time_nonlinear(airframe: Airframe, scenario: Scenario, controllers, *, trim_point: TrimPoint | None = None,
                   rng: np.random.Generator | None = None, n_flights: int = 1000, repeats: int = 3,
                   mass_spread: float = 0.1, duration_s: float | None = None, heading_heave="auto",
                   controller_rate_hz: float = DEFAULT_CONTROLLER_RATE_HZ,
                   step_s: float = DEFAULT_STEP_S) -> NonlinearTiming:
    """Real-time factor of one flight and throughput of a batch (the benchmark's ``nonlinear`` case).

    One warm-up call compiles (or loads from numba's cache) the kernels and is not timed; then ``repeats``
    single flights are timed (median) and one batch of ``n_flights`` flights with masses drawn uniformly in
    ``m (1 +- mass_spread)`` and independent noise (``keep_histories=False``: the per-flight summary only).
    The heading-heave stabilizer, when used, is designed once before the timing.

    Parameters
    ----------
    airframe, scenario, controllers, trim_point, heading_heave, controller_rate_hz, step_s, duration_s :
        As in :func:`simulate_nonlinear`.
    rng : numpy.random.Generator
        Masses and noise; default ``numpy.random.default_rng(0)``.
    n_flights, repeats : int
    mass_spread : float
        Relative half-width of the uniform mass distribution (0 <= spread < 1).

    Returns
    -------
    NonlinearTiming
    """
    airframe = _check_airframe(airframe)
    if not (0.0 <= mass_spread < 1.0):
        raise InputError("mass_spread", f"must be in [0, 1), got {mass_spread!r}")
    for name, v in (("n_flights", n_flights), ("repeats", repeats)):
        if not (isinstance(v, (int, np.integer)) and v >= 1):
            raise InputError(name, f"must be a positive integer, got {v!r}")
    rng = np.random.default_rng(0) if rng is None else rng
    tp, env_ = _trim_env(airframe, trim_point, None)
    ctrls = _controller_list(controllers, heading_heave, airframe, tp)
    kw = dict(trim_point=tp, heading_heave=False, controller_rate_hz=controller_rate_hz, step_s=step_s,
              duration_s=duration_s)
    simulate_nonlinear(airframe, scenario, ctrls, rng=np.random.default_rng(1), **kw)
    simulate_nonlinear_batch([airframe], scenario, ctrls, rng=np.random.default_rng(1), keep_histories=False, **kw)
    times, cpus = [], []
    for _ in range(int(repeats)):
        t0, c0 = time.perf_counter(), time.process_time()
        res = simulate_nonlinear(airframe, scenario, ctrls, rng=rng, **kw)
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    flight, cpu = float(np.median(times)), float(np.median(cpus))
    dur = float(res.t[-1]) if res.completed else (scenario.duration_s if duration_s is None else float(duration_s))
    m0 = airframe.mass.m
    masses = m0 * (1.0 + mass_spread * rng.uniform(-1.0, 1.0, int(n_flights)))
    frames = [airframe.with_mass(float(m)) for m in masses]
    t0, c0 = time.perf_counter(), time.process_time()
    batch = simulate_nonlinear_batch(frames, scenario, ctrls, rng=rng, keep_histories=False, **kw)
    bwall, bcpu = time.perf_counter() - t0, time.process_time() - c0
    simulated = float(np.sum((batch.n_samples - 1) / batch.controller_rate_hz))
    return NonlinearTiming(duration_s=dur, flight_wall_s=flight, real_time_factor=dur / flight, flight_cpu_s=cpu,
                           cpu_real_time_factor=dur / cpu if cpu > 0 else math.inf,
                           batch_flights=int(n_flights), batch_wall_s=bwall, flights_per_s=int(n_flights) / bwall,
                           batch_cpu_s=bcpu,
                           batch_real_time_factor=simulated / bwall, threads=int(numba.get_num_threads()),
                           step_s=float(step_s), controller_rate_hz=float(controller_rate_hz), repeats=int(repeats),
                           completed=batch.count(ExitStatus.COMPLETED))


def _solve_ivp_flight(airframe, scenario, controllers, trim_point, duration_s: float) -> np.ndarray:
    """The closed-loop flight with scipy's RK45 in place of the compiled RK4 (noise-free).

    The loop derivative is the compiled one the kernel integrates (6-DOF model, servos, actuator limits:
    ``helirobust.heli.flight._kernel._loop_deriv``, one definition of the physics); the measurement, the
    controller update and the saturation run in Python at every controller sample, and ``solve_ivp`` integrates
    each sample period with the command held. Returns the 14 rigid-body states at every sample.
    """
    ctrls = _controller_list(controllers, "auto", airframe, trim_point)
    loop = _build_loop(airframe, scenario, ctrls, trim_point, trim_point.env, heading_heave=False,
                           controller_rate_hz=DEFAULT_CONTROLLER_RATE_HZ, step_s=DEFAULT_STEP_S,
                           duration_s=duration_s, limits=None, saturate=True, servo=True, servo_lag=False,
                           noise=False)
    ref = _references(loop, trim_point)
    z = _initial_state(trim_point, None)
    nx, nt = _NX, loop.t.size
    p, e = airframe.to_vector(), loop.env
    ubuf, aux, dz = np.zeros(4), np.zeros(N_AUX), np.zeros(_NZ)
    u_trim = np.asarray(trim_point.u, dtype=float)
    x_off = np.asarray(trim_point.x, dtype=float)
    xc = np.zeros(loop.Ad.shape[0])
    X = np.empty((nt, nx))

    def f(_t, zz, cmd):
        _loop_deriv(zz, cmd, p, e, loop.lo, loop.hi, loop.wn2, loop.twozw, loop.lag_p, loop.lag_r,
                        loop.servo_on, ubuf, aux, dz)
        return dz.copy()

    err = loop.in_kind == 1
    for k in range(nt):
        X[k] = z[:nx]
        meas = z[loop.meas_chan] - x_off[loop.meas_chan] + loop.d_out[k]
        v = np.where(err, ref[k, loop.in_meas] - meas[loop.in_meas], meas[loop.in_meas])
        yc = loop.Cd @ xc + loop.Dd @ v
        xc = loop.Ad @ xc + loop.Bd @ v
        craw = u_trim + loop.d_in[k]
        np.add.at(craw, loop.out_inp, yc)
        cmd = np.clip(craw, loop.lo, loop.hi)
        if k == nt - 1:
            break
        sol = scipy.integrate.solve_ivp(f, (loop.t[k], loop.t[k + 1]), z, method="RK45", rtol=1e-6, atol=1e-9,
                                        args=(cmd,))
        z = sol.y[:, -1]
    return X


def bench_nonlinear(problem: HoverProblem, settings: BenchSettings) -> list[CaseResult]:
    """``nonlinear`` (real-time factor of one flight) and ``nonlinear-batch`` (throughput, solve_ivp peer)."""
    design = problem.design
    af = problem.loop.airframe
    tp = design.trim
    sc = dataclasses.replace(load_scenario("hover-small"), duration_s=settings.nl_duration_s)
    K = design.controller
    load = _load()
    tim = time_nonlinear(af, sc, K, trim_point=tp, rng=np.random.default_rng(settings.seed),
                             n_flights=settings.nl_flights, repeats=settings.nl_repeats)
    # memory: one flight, and one chunk of the batch (keep_histories=False keeps per-flight summaries only)
    ctrls = _controller_list(K, "auto", af, tp)
    kw = dict(trim_point=tp, heading_heave=False, duration_s=settings.nl_duration_s)
    mem1 = peak_memory_mb(lambda: simulate_nonlinear(af, sc, ctrls, rng=np.random.default_rng(1), **kw))
    n_mem = min(settings.nl_flights, 256)
    mem_b = peak_memory_mb(lambda: simulate_nonlinear_batch(af, sc, ctrls, n_flights=n_mem,
                                                                rng=np.random.default_rng(1), keep_histories=False,
                                                                **kw))
    # the scipy reference, and our noise-free flight to compare it with
    ref_t, X_ref = time_call(lambda: _solve_ivp_flight(af, sc, ctrls, tp, settings.nl_duration_s),
                             settings.nl_reference_flights, warmup=0)
    ours = simulate_nonlinear(af, sc, ctrls, noise=False, **kw)
    X_ours = np.column_stack([ours.states[s] for s in NONLINEAR_STATES])
    diff = float(np.max(np.abs(X_ours - X_ref))) if X_ours.shape == X_ref.shape else math.inf
    agree = bool(ours.completed and diff <= NONLINEAR_ATOL)
    dur = tim.duration_s
    rows = [CaseResult(
        "nonlinear", tim.flight_wall_s, tim.flight_cpu_s, "real time", dur, dur, tim.real_time_factor,
        tim.cpu_real_time_factor, agree, mem1, ">= 200x real time", _meets(tim.cpu_real_time_factor, 200.0),
        _meets(tim.real_time_factor, 200.0), tim.repeats, 0, load,
        f"one {dur:g} s flight (hover-small) with the hover H-inf controller discretized at "
        f"{tim.controller_rate_hz:g} Hz plus the heading-heave LQI, RK4 at {tim.step_s * 1e3:g} ms, servos and "
        f"saturation; ratio = real-time factor; agree: the noise-free flight against the solve_ivp loop, max state "
        f"difference {diff:.1e} <= {NONLINEAR_ATOL:g}",
        {"real_time_factor": tim.real_time_factor, "cpu_real_time_factor": tim.cpu_real_time_factor,
         "max_state_diff": diff, "status": ours.status.name})]
    per_w, per_c = tim.batch_wall_s / tim.batch_flights, tim.batch_cpu_s / tim.batch_flights
    r, rc = _ratio(ref_t.wall_s, per_w), _ratio(ref_t.cpu_s, per_c)
    rows.append(CaseResult(
        "nonlinear-batch", per_w, per_c, "scipy solve_ivp (RK45) loop, per flight", ref_t.wall_s, ref_t.cpu_s, r,
        rc, agree, mem_b, "", None, None, 1, ref_t.runs, load,
        f"{tim.batch_flights} flights in one call on {tim.threads} threads ({tim.completed} completed): "
        f"{tim.flights_per_s:.1f} flights/s, {tim.batch_real_time_factor:.0f}x real time over the batch; times per "
        f"flight; the reference integrates the same compiled loop derivative with solve_ivp (rtol 1e-6) between "
        f"controller samples, on {ref_t.runs} flight(s); peak memory of a {n_mem}-flight batch",
        {"flights": tim.batch_flights, "flights_per_s": tim.flights_per_s,
         "flights_per_cpu_s": tim.batch_flights / tim.batch_cpu_s if tim.batch_cpu_s > 0 else None,
         "batch_wall_s": tim.batch_wall_s, "batch_cpu_s": tim.batch_cpu_s, "threads": tim.threads,
         "completed": tim.completed, "batch_real_time_factor": tim.batch_real_time_factor,
         "memory_batch_flights": n_mem}))
    return rows


#: mu upper-bound method of the benchmark: "dg". SLICOT AB13MD, which method "auto" calls first, does not
#: return on this closed loop's M11 (docs/performance.md).
MU_METHOD = "dg"


def bench_mu(problem: HoverProblem, settings: BenchSettings) -> CaseResult:
    """``mu``: mu bounds at ``settings.mu_freq`` frequencies; no peer (bounds checked against each other)."""
    clu = problem.uncertain_closed_loop
    omega = np.logspace(-2, 3, settings.mu_freq)
    load = _load()

    def run():
        return mu_analysis(clu.M, clu.structure, omega, method=MU_METHOD, rng=np.random.default_rng(settings.seed))

    t_ours, res = time_call(run, 1, warmup=0)  # one run: the sweep itself is hundreds of point problems
    n_mem = max(2, min(20, omega.size // 10))  # the memory of a sweep is per-frequency results: a few suffice
    mem = peak_memory_mb(lambda: mu_analysis(clu.M, clu.structure, omega[:n_mem], method=MU_METHOD))
    consistent = bool(np.all(res.lower <= res.upper * (1.0 + 1e-6) + 1e-12))
    blocks = ", ".join(f"{b.name} ({b.kind}, x{b.repeat})" for b in clu.structure.blocks)
    return CaseResult(
        "mu", t_ours.wall_s, t_ours.cpu_s, "none", None, None, None, None, consistent, mem, "< 2 s",
        _meets(t_ours.cpu_s, 2.0, "time"), _meets(t_ours.wall_s, 2.0, "time"), t_ours.runs, 0, load,
        f"hover closed loop with the mass uncertainty, Delta = {blocks}; {omega.size} frequencies 1e-2..1e3 rad/s "
        f"plus the peak refinement; upper bound method {MU_METHOD!r}; no Python peer computes mu; agree: lower <= "
        f"upper at every frequency; peak memory at {n_mem} frequencies",
        {"n_freq": int(omega.size), "peak_upper": res.peak_upper, "peak_lower": res.peak_lower,
         "peak_frequency_rad_s": res.peak_frequency_rad_s, "per_frequency_cpu_s": t_ours.cpu_s / omega.size,
         "method": MU_METHOD})


#: Target of the studio's recompute per change (issue 20: slider change to updated plots under 300 ms).
STUDIO_TARGET_S = 0.3


def bench_studio(problem: HoverProblem, settings: BenchSettings) -> CaseResult:
    """``studio``: one recompute of the studio per weight change, against ``run_design`` of the same design."""
    config = problem.design.config
    models = ModelCache()
    models.get(config)  # the page has the plant already: trim and linearization are not part of a change
    w0 = float(config.S.default.param("w0")) if config.S.default.form == "paper" else None
    step = iter(range(10_000))

    def changed():
        if w0 is None:
            return config
        return config.with_values({"weights.S.w0": w0 * (1.0 + 0.01 * (next(step) % 7 - 3))})

    load = _load()
    t_ours, _ = time_call(lambda: evaluate(changed(), models), max(settings.repeats, 7))
    mem = peak_memory_mb(lambda: evaluate(config, models))
    t_peer, peer = time_call(lambda: run_design(config), settings.peer_repeats)
    ev = evaluate(config, models)
    diff = abs(ev.gamma - peer.gamma) / peer.gamma
    r, rc = _ratio(t_peer.wall_s, t_ours.wall_s), _ratio(t_peer.cpu_s, t_ours.cpu_s)
    parts = {k: float(v) for k, v in ev.timing.items()}
    return CaseResult(
        "studio", t_ours.wall_s, t_ours.cpu_s, "run_design (helirobust design: trim, synthesis, discrete, checks)",
        t_peer.wall_s, t_peer.cpu_s, r, rc, bool(diff <= 1e-9), mem, f"< {1000 * STUDIO_TARGET_S:.0f} ms",
        _meets(t_ours.cpu_s, STUDIO_TARGET_S, "time"), _meets(t_ours.wall_s, STUDIO_TARGET_S, "time"), t_ours.runs,
        t_peer.runs, load,
        "studio recompute after a change of W1's w0 on the hover plant (model cached): synthesis, loop, sigma "
        "plots, poles, margins, step and disturbance responses; agree: gamma equal to run_design's "
        f"(relative difference {diff:.1e} <= 1e-9); stage times of one run in extra",
        {"stages_s": parts, "gamma": ev.gamma})


def bench_musyn(problem: HoverProblem, settings: BenchSettings) -> CaseResult:
    """``musyn``: the whole D-K iteration of the ``hover-musyn`` preset (the hover design on the model with its
    servos) with the multi-parameter uncertainty."""
    from helirobust.heli.mu_design import design_plant

    config = load_design_config("hover-musyn")
    design = run_design(config)
    ms = config.synthesis.musyn
    plant = design_plant(config, ms)
    level = 1.0 if ms.performance_level == "weights" else design.gamma
    P = mu_generalized_plant(plant.system, design.generalized_plant.spec, level)
    K0 = design.controller
    if ms.sample_time_s is not None:  # as the design does it (heli.mu_design.mu_synthesis_design)
        P, K0 = P.sample(ms.sample_time_s, "zoh"), control.sample_system(K0, ms.sample_time_s, "zoh")
    load = _load()

    def run():
        return musyn(P, plant.structure, omega=ms.omega, order=ms.order, max_order=ms.max_order,
                     max_iter=ms.max_iter, tol=ms.tol, gamma_rel=ms.gamma_rel, initial=K0,
                     time_limit_s=ms.time_limit_s)

    t_ours, res = time_call(run, 1, warmup=0)  # one run: the iteration is itself dozens of syntheses and sweeps
    its = res.iterations
    agree = bool(res.peak_upper < its[0].peak_upper and all(i.peak_lower <= i.peak_upper * (1 + 1e-6) for i in its))
    blocks = ", ".join(f"{b.name} ({b.kind}, x{b.repeat})" for b in plant.structure.blocks)
    return CaseResult(
        "musyn", t_ours.wall_s, t_ours.cpu_s, "none", None, None, None, None, agree, float("nan"), "< 30 s",
        _meets(t_ours.cpu_s, 30.0, "time"), _meets(t_ours.wall_s, 30.0, "time"), t_ours.runs, 0, load,
        "D-K iteration of hover-musyn (hover on the model with its servos"
        + ("" if ms.sample_time_s is None else f", sampled at {1.0 / ms.sample_time_s:g} Hz")
        + f"), Delta = {blocks} + performance; "
        f"{ms.n_frequencies} frequencies, D-scales of order {ms.order} (max {ms.max_order}), at most {ms.max_iter} "
        f"iterations; {len(its)} iterations ({res.stop_reason}); "
        "no Python peer does mu-synthesis; agree: the peak mu falls below the H-infinity design's and lower <= upper "
        "in every iteration; memory not traced (one run)",
        {"iterations": [i.summary() for i in its], "peak_upper": res.peak_upper, "peak_lower": res.peak_lower,
         "hinf_peak_upper": its[0].peak_upper, "controller_order": res.controller.nstates})


# ==============================================================================================================
# Scaling
# ==============================================================================================================


def scale_synthesis(problem: HoverProblem, settings: BenchSettings) -> ScalingResult:
    """Synthesis time against the plant order (block-diagonal copies of the hover plant)."""
    P = problem.design.generalized_plant
    kw = _synthesis_kwargs(problem.design)
    kw["time_limit_s"] = 600.0
    sizes, timings, gammas = [], [], []
    for k in settings.scaling_copies:
        Pk = plant_copies(P, k)
        t, res = time_call(lambda Pk=Pk: hinfsyn(Pk, **kw), max(1, settings.repeats // 2))
        sizes.append(Pk.nstates)
        timings.append(t)
        gammas.append(res.gamma_opt)
    spread = (max(gammas) - min(gammas)) / min(gammas)
    return _scaling("synthesis", "plant states", sizes, timings,
                    note=f"k block-diagonal copies of the hover plant (same gamma_opt: spread {spread:.1e}); SB10AD "
                         "is dense O(n^3) per solve")


def scale_sigma(problem: HoverProblem, settings: BenchSettings) -> ScalingResult:
    """Sweep time against the number of frequencies."""
    CL = problem.design.synthesis.closed_loop
    timings = [time_call(lambda nf=nf: sigma(CL, np.logspace(-3, 3, nf)), settings.repeats)[0]
               for nf in settings.scaling_freq]
    return _scaling("sigma", "frequencies", settings.scaling_freq, timings,
                    note="one eigendecomposition, then O(n ny nu) per frequency")


def scale_montecarlo(problem: HoverProblem, settings: BenchSettings) -> ScalingResult:
    """Monte Carlo time and peak memory against the number of samples."""
    timings, peaks = [], []
    for n in settings.scaling_samples:
        timings.append(time_call(lambda n=n: _monte_carlo(problem, n, 0, settings), max(1, settings.repeats // 2))[0])
        peaks.append(peak_memory_mb(lambda n=n: _monte_carlo(problem, n, 0, settings)))
    return _scaling("montecarlo", "samples", settings.scaling_samples, timings, peaks,
                    note=f"chunks of {settings.mc_chunk} samples: memory grows with the chunk and the per-sample "
                         "statistics, not with the histories of all samples")


# ==============================================================================================================
# Machine, run, report
# ==============================================================================================================


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:  # pragma: no cover - not Linux
        pass
    return platform.processor() or "unknown"


def machine_info() -> dict:
    """The machine and software the numbers were measured on."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cpus = os.cpu_count() or 1
    try:
        import slycot
        slycot_version = slycot.__version__
    except Exception:  # noqa: BLE001 - report what is there
        slycot_version = "unavailable"
    return {
        "cpu": _cpu_model(), "cpus_available": cpus, "platform": platform.platform(),
        "python": platform.python_version(), "helirobust": __version__, "numpy": np.__version__,
        "scipy": scipy.__version__, "control": control.__version__, "slycot": slycot_version,
        "numba": numba.__version__, "numba_threads": int(numba.get_num_threads()),
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "(unset)"),
        "load_average_start": list(_load()),
        "octave": shutil.which("octave-cli") or "not installed",
    }


def run_benchmarks(cases: Sequence[str] = CASES, settings: BenchSettings | None = None, *,
                   scaling: bool = True, progress: Callable[[str], None] | None = None) -> BenchReport:
    """Run the chosen case groups (and their scaling measurements) and collect the results.

    Parameters
    ----------
    cases : sequence of str
        Any of :data:`CASES`.
    settings : BenchSettings, optional
        Default :meth:`BenchSettings.full`.
    scaling : bool
        Also measure the scaling of ``synthesis``, ``sigma`` and ``montecarlo`` (when they run).
    progress : callable, optional
        Called with a line of text before each step (the command prints it on stderr).

    Raises
    ------
    InputError
        An unknown case name.
    """
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        raise InputError("cases", f"unknown case(s) {unknown}; cases: {', '.join(CASES)}")
    settings = BenchSettings.full() if settings is None else settings
    say = progress or (lambda _msg: None)
    t0 = time.perf_counter()
    machine = machine_info()
    say("building the hover design, its mass-uncertain loop and closed loop")
    problem = build_hover_problem()
    machine["setup_s"] = problem.build_s
    rows: list[CaseResult] = []
    scal: list[ScalingResult] = []
    runners = {"synthesis": (bench_synthesis, scale_synthesis), "synthesis-set": (bench_synthesis_set, None),
               "sigma": (bench_sigma, scale_sigma),
               "montecarlo": (bench_montecarlo, scale_montecarlo), "nonlinear": (bench_nonlinear, None),
               "simulate-samples": (bench_simulate_samples, None),
               "mu": (bench_mu, None), "studio": (bench_studio, None), "musyn": (bench_musyn, None)}
    for case in CASES:
        if case not in cases:
            continue
        bench, scale = runners[case]
        say(f"case {case}")
        out = bench(problem, settings)
        rows.extend(out if isinstance(out, list) else [out])
        if scaling and scale is not None:
            say(f"scaling of {case}")
            scal.append(scale(problem, settings))
    machine["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    machine["load_average_end"] = list(_load())
    argv = ["python -m helirobust.bench"] + (["--quick"] if settings.quick else [])
    return BenchReport(tuple(rows), tuple(scal), machine, settings, " ".join(argv), time.perf_counter() - t0)


def _fmt_s(v: float | None) -> str:
    if v is None:
        return "-"
    if v >= 100:
        return f"{v:.0f} s"
    if v >= 1:
        return f"{v:.2f} s"
    if v >= 1e-3:
        return f"{v * 1e3:.1f} ms"
    return f"{v * 1e6:.0f} us"


def _fmt_x(v: float | None) -> str:
    return "-" if v is None else (f"{v:.0f}x" if v >= 10 else f"{v:.1f}x")


def _fmt_b(v: bool | None) -> str:
    return "-" if v is None else ("yes" if v else "NO")


def _table(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    widths = [max(len(str(r[i])) for r in [header, *body]) for i in range(len(header))]
    line = lambda r: "| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |"  # noqa: E731
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(header), sep] + [line(r) for r in body])


def format_report(report: BenchReport) -> str:
    """The tables of a run as Markdown text: cases, scaling, machine."""
    m = report.machine
    head = ["case", "ours (median)", "ours CPU", "peer", "peer time", "peer CPU", "ratio", "ratio CPU", "agree",
            "peak memory", "target", "met (CPU / wall)"]
    body = [[c.case, _fmt_s(c.ours_s), _fmt_s(c.ours_cpu_s), c.peer, _fmt_s(c.peer_s), _fmt_s(c.peer_cpu_s),
             _fmt_x(c.ratio), _fmt_x(c.ratio_cpu), _fmt_b(c.agree), f"{c.peak_mem_mb:.1f} MiB", c.target or "-",
             f"{_fmt_b(c.meets_target)} / {_fmt_b(c.meets_target_wall)}"] for c in report.cases]
    parts = [_table(head, body), ""]
    if report.scaling:
        sh = ["cost", "size", "sizes", "CPU time", "exponent", "linear", "peak memory"]
        sb = [[s.case, s.size_name, ", ".join(str(v) for v in s.sizes), ", ".join(_fmt_s(v) for v in s.cpu_s),
               f"{s.exponent:.2f}", "yes" if s.linear else "no",
               ", ".join(f"{v:.1f}" for v in s.peak_mem_mb) + " MiB" if s.peak_mem_mb else "-"]
              for s in report.scaling]
        parts += [_table(sh, sb), ""]
    parts.append("Notes:")
    parts += [f"- {c.case}: {c.note}" for c in report.cases]
    parts += [f"- scaling of {s.case}: {s.note}" for s in report.scaling]
    la0, la1 = m.get("load_average_start", []), m.get("load_average_end", [])
    parts += ["", f"Machine: {m['cpu']}, {m['cpus_available']} CPUs available, {m['platform']}; Python {m['python']}, "
              f"numpy {m['numpy']}, scipy {m['scipy']}, control {m['control']}, slycot {m['slycot']}, numba "
              f"{m['numba']} ({m['numba_threads']} threads), OPENBLAS_NUM_THREADS={m['OPENBLAS_NUM_THREADS']}; "
              f"load average {', '.join(f'{v:.2f}' for v in la0)} at the start, "
              f"{', '.join(f'{v:.2f}' for v in la1)} at the end; max RSS {m.get('max_rss_mb', math.nan):.0f} MiB; "
              f"total {report.total_s:.0f} s.",
              f"Command: {report.command}. Targets are judged on CPU time (time.process_time, all threads); "
              "wall time is shown beside it."]
    return "\n".join(parts)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m helirobust.bench [--quick] [--json] [--case NAME ...] [--no-scaling] [--seed N]``.

    Prints the tables (or, with ``--json``, the list of case objects) on stdout and progress on stderr.
    Returns 0; a bad argument exits with status 2 (argparse).
    """
    ap = argparse.ArgumentParser(prog="python -m helirobust.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes and fewer repetitions (a smoke run)")
    ap.add_argument("--json", action="store_true", help="print a JSON list of case objects instead of tables")
    ap.add_argument("--case", action="append", choices=CASES, dest="cases",
                    help="run only this case group (repeatable); default all")
    ap.add_argument("--no-scaling", action="store_true", help="skip the scaling measurements")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random samples (default 0)")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = ap.parse_args(argv)
    settings = BenchSettings.quick_settings(args.seed) if args.quick else BenchSettings.full(args.seed)

    def progress(msg: str) -> None:
        if not args.quiet:
            print(f"[bench] {msg}", file=sys.stderr, flush=True)

    report = run_benchmarks(tuple(args.cases or CASES), settings, scaling=not args.no_scaling, progress=progress)
    if args.json:
        print(json.dumps(report.rows(), indent=2))
    else:
        print(format_report(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
