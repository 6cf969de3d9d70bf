"""The robustness analysis of the paper designs in a background worker process, so that it overlaps the
simulations (or inline where a worker cannot be forked)."""

from __future__ import annotations

import multiprocessing
import os
import time
from typing import Any, Mapping, Sequence

from ..errors import HelirobustError
from ..fileio import to_jsonable
from ..heli.multi_parameter_robustness import multi_parameter_analysis
from ..heli.robustness import AnalysisOptions, analyze_design
from ..heli.design import load_design
from ..heli.scenarios import load_scenario
from ..heli.flight.design_flight import check_flight_hook, default_check_scenario
from .runner import stage_rng

__all__ = ["AnalysisJob", "WorkerError", "analyze", "cores"]

#: What :func:`analyze` returns: ``{design name: (analysis.json content, wall time of the analysis in s)}``.
AnalysisResults = dict[str, tuple[dict[str, Any], float]]


def analyze(folders: Mapping[str, str], quick: bool, mass_range: float, seed: int,
            multi_parameter: Mapping[str, bool] | Sequence[str] = ()) -> AnalysisResults:
    """Run :func:`helirobust.heli.robustness.analyze_design` on design folders: ``{name: (summary, seconds)}``.

    The summary of each design named in ``multi_parameter`` also holds, under ``multi_parameter``, the design
    and its baselines on the multi-parameter uncertainty with the worst cases flown
    (:func:`helirobust.heli.multi_parameter_robustness.multi_parameter_analysis`; ``None`` for the others); a
    mapping says, per design, whether the baselines get the robust-performance check too (a sequence: yes).

    The designs are read back from their folders (:func:`helirobust.heli.design.load_design`; the JSON round
    trip is exact, so the result equals the analysis of the in-memory design) and each draws from
    :func:`stage_rng` ``(seed, "<name>/analysis")``: the same numbers inline or in a worker process.
    """
    options = AnalysisOptions.for_mode(quick, mass_range=float(mass_range))
    out = {}
    for name, folder in folders.items():
        t0 = time.perf_counter()
        loaded = load_design(folder)
        hook = None  # the nonlinear column of the reduction and baseline tables, as helirobust analyze flies it
        if loaded.airframe() is not None and loaded.trim is not None:
            hook = check_flight_hook(loaded, load_scenario(default_check_scenario(loaded.tracked)), quick=quick,
                                     seed=seed)
        res = analyze_design(loaded, rng=stage_rng(seed, f"{name}/analysis"), options=options, time_domain=hook)
        summary = res.summary()
        summary["multi_parameter"] = None
        if name in multi_parameter and hook is not None:
            full = multi_parameter[name] if isinstance(multi_parameter, Mapping) else True
            mp = multi_parameter_analysis(loaded, rng=stage_rng(seed, f"{name}/multi-parameter"), quick=quick,
                                          baselines=res.baselines, seed=seed, baseline_performance=bool(full))
            summary["multi_parameter"] = mp.summary()
        out[name] = (to_jsonable(summary), time.perf_counter() - t0)
    return out


class WorkerError(HelirobustError):
    """An exception raised in the analysis worker process, carried back by its message."""


def _analysis_worker(conn, folders, quick, mass_range, seed, multi_parameter) -> None:  # pragma: no cover
    """Entry point of the analysis worker process: sends ``("ok", result)`` or ``("error", message)``."""
    try:
        conn.send(("ok", analyze(folders, quick, mass_range, seed, multi_parameter)))
    except BaseException as exc:  # everything goes back to the parent, which names the stage
        kind = "" if isinstance(exc, HelirobustError) else f"{type(exc).__name__}: "
        conn.send(("error", f"{kind}{exc}".replace("\n", " ")))
    finally:
        conn.close()


class AnalysisJob:
    """The analysis of the paper designs, run while the simulations run.

    With two or more cores and ``fork`` available (POSIX) it runs in a worker process forked right after the
    design stage: the analysis (mu, margins, reduction, baselines; and the first-run compilation of its numba
    kernels) then overlaps the linear and nonlinear simulations, which use one core. Forking (rather than
    spawning) needs no re-import of the caller's main module and inherits the compiled kernels; at that point
    the pipeline runs no thread of its own (the progress bars of the design stage have stopped, and no numba
    parallel kernel has run). Otherwise it runs inline when the analysis stage asks for it.

    Parameters
    ----------
    folders : mapping of str to str
        Design folders by design name.
    quick : bool
        The analysis's quick grids.
    mass_range : float
        Relative mass uncertainty of the analysis.
    seed : int
        Seed of the analysis's random draws (:func:`helirobust.study.runner.stage_rng`).
    multi_parameter : mapping of str to bool, or sequence of str
        The designs that get the multi-parameter analysis too (:func:`analyze`).
    """

    def __init__(self, folders: Mapping[str, str], quick: bool, mass_range: float, seed: int,
                 multi_parameter: Mapping[str, bool] | Sequence[str] = ()):
        self.folders = dict(folders)
        self.args = (self.folders, bool(quick), float(mass_range), int(seed),
                     dict(multi_parameter) if isinstance(multi_parameter, Mapping) else tuple(multi_parameter))
        self.process = self.conn = None
        if cores() >= 2 and "fork" in multiprocessing.get_all_start_methods():
            mp = multiprocessing.get_context("fork")
            self.conn, child = mp.Pipe(duplex=False)
            self.process = mp.Process(target=_analysis_worker, args=(child,) + self.args, daemon=True,
                                      name="helirobust-analysis")
            self.process.start()
            child.close()

    @property
    def background(self) -> bool:
        return self.process is not None

    def result(self) -> AnalysisResults:
        """``{name: (summary, seconds)}``; raises what the analysis raised."""
        if self.process is None:
            return analyze(*self.args)
        try:
            while not self.conn.poll(0.2):
                if not self.process.is_alive():
                    raise WorkerError(f"the analysis worker process ended without a result (exit code "
                                       f"{self.process.exitcode})")
            status, payload = self.conn.recv()
        except EOFError:
            raise WorkerError(f"the analysis worker process ended without a result (exit code "
                               f"{self.process.exitcode})") from None
        finally:
            self.close()
        if status != "ok":
            raise WorkerError(payload)
        return payload

    def close(self) -> None:
        """Stop the worker (if it still runs) and release it."""
        if self.process is not None:
            if self.process.is_alive():
                self.process.terminate()
            self.process.join(5)
            self.conn.close()
            self.process = None


def cores() -> int:
    """CPU cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1
