"""One call runs the whole study: :func:`run_pipeline` runs the stages of :data:`STAGES` in order into an output
folder, then writes the report and summary.json (also after a failure, for what ran)."""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from ..errors import InputError
from .context import PipelineOptions, RunContext
from .runner import Progress, StageRecord, StageSpec, run_stages
from .flight_designs import stage_flight_designs
from .mu_synthesis import stage_musyn
from .sections import write_report
from .stages import (stage_analysis, stage_design, stage_model, stage_nonlinear, stage_schedule, stage_simulate,
                     stage_uncertainty)
from .summary import write_summary

__all__ = ["STAGES", "PipelineResult", "run_pipeline"]


@dataclass(frozen=True)
class PipelineResult:
    """A finished run.

    Attributes
    ----------
    out_dir : Path
    report : Path or None
        ``out_dir/report.html`` (None when it could not be written).
    summary_path : Path
        ``out_dir/summary.json``.
    summary : dict
        What summary.json contains.
    stages : tuple of StageRecord
    figures : tuple of str
        Figure files written, relative to ``out_dir``.
    seconds : float
        Total wall time, s.
    """

    out_dir: Path
    report: Path | None
    summary_path: Path
    summary: dict
    stages: tuple[StageRecord, ...]
    figures: tuple[str, ...]
    seconds: float


def _stage_report(ctx: RunContext) -> None:
    """Write report.html (summary.json follows when every stage has run)."""
    ctx.report = write_report(ctx, None)


#: The pipeline's stages, in the order they run (their names are :data:`helirobust.study.context.STAGE_NAMES`).
STAGES: tuple[StageSpec[RunContext], ...] = (
    StageSpec("model", "airframe, hover trim and linearization", stage_model),
    StageSpec("uncertainty", "mass-uncertain model and singular values (Figs 2-4)", stage_uncertainty, ("model",)),
    StageSpec("design", "H-infinity designs: hover, translation and translation-full, verified (Figs 7-9)",
              stage_design),
    StageSpec("simulate", "linear runs, uncertainty families and unit steps (Figs 14, 15, 20, 21, Table 1)",
              stage_simulate, ("design",)),
    StageSpec("nonlinear", "the controllers on the nonlinear helicopter (Figs 10-13, 16-19)", stage_nonlinear,
              ("design",)),
    StageSpec("schedule", "gain scheduling from hover to 18 m/s on the nonlinear helicopter (beyond the paper)",
              stage_schedule),
    StageSpec("flight-designs", "the flight designs against the paper's on the nonlinear helicopter (beyond the paper)",
              stage_flight_designs, ("design",)),
    StageSpec("musyn", "the hover and flight designs by mu-synthesis against their H-infinity starts (beyond the "
                       "paper; --musyn)", stage_musyn),
    # last before the report: the worker process the design stage started has had every stage since to work in
    StageSpec("analysis", "robustness beyond the paper: mu, margins, order reduction, LQI and PID baselines, "
                          "several parameters at once", stage_analysis, ("design",)),
    StageSpec("report", "report.html and summary.json", _stage_report),
)


def run_pipeline(options: PipelineOptions, progress: Progress | None = None, *,
                 stages: Sequence[StageSpec[RunContext]] | None = None) -> PipelineResult:
    """Run the study into ``options.out_dir`` (see :mod:`helirobust.study`).

    Parameters
    ----------
    options : PipelineOptions
    progress : Progress, optional
        Receives stage starts and ends and loop progress (default: silent).
    stages : sequence of StageSpec, optional
        The stages to choose from, in order (default :data:`STAGES`); a test substitutes cheap ones. Those
        that ``options`` selects run.

    Returns
    -------
    PipelineResult

    Raises
    ------
    StageError
        When a stage fails: it names the stage and the cause. The earlier stages' files stay, and
        ``summary.json`` (with ``"status": "failed"``) and a report of what ran are written before it is raised.
    InputError
        When the stage selection is inconsistent (a stage whose input comes from a stage left out).
    """
    if not isinstance(options, PipelineOptions):
        raise InputError("options", f"expected PipelineOptions, got {type(options).__name__}")
    progress = progress or Progress()
    specs = {s.name: s for s in (STAGES if stages is None else stages)}
    selected = tuple(name for name in options.selected() if name in specs)
    for name in selected:
        missing = [n for n in specs[name].needs if n not in selected]
        if missing:
            raise InputError("stages", f"stage {name!r} needs the results of {', '.join(map(repr, missing))}; "
                                       "select those stages too")
    ctx = RunContext(options, progress, selected)
    ctx.out.mkdir(parents=True, exist_ok=True)
    try:
        return _run(ctx, [specs[name] for name in selected])
    finally:
        if ctx.analysis_job is not None:   # a run that failed before collecting the background job stops it
            ctx.analysis_job.close()


def _run(ctx: RunContext, stages: list[StageSpec[RunContext]]) -> PipelineResult:
    """Run the selected stages, then write summary.json (and after a failure a report of what ran)."""
    t_start = time.perf_counter()
    failure = run_stages(ctx, stages)
    if failure is not None:
        if failure.stage != "report":
            with contextlib.suppress(Exception):  # a report of what ran; the stage failure is what is raised
                write_report(ctx, failure)
        write_summary(ctx, failure, time.perf_counter() - t_start)
        raise failure
    ctx.remove_stale_files()
    summary = write_summary(ctx, None, time.perf_counter() - t_start)
    return PipelineResult(out_dir=ctx.out, report=ctx.report, summary_path=ctx.out / "summary.json",
                          summary=summary, stages=tuple(ctx.records), figures=ctx.figure_files(),
                          seconds=time.perf_counter() - t_start)
