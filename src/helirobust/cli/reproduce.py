"""``helirobust reproduce``: the whole paper in one command (what ``make run`` runs).

``reproduce [--out DIR] [--seed N] [--quick] [--quiet] [--multi-parameter] [--musyn]`` runs
:func:`helirobust.study.run_pipeline`: model,
trim and linearization, uncertainty (paper Figs 2-4), the hover and translation H-infinity designs and their
verification (Figs 7-9), linear, uncertain and nonlinear simulations (Figs 10-21, Table 1), the robustness
analysis, and writes ``DIR/report.html``, ``DIR/summary.json`` (docs/summary-schema.md)
and ``DIR/figures/``.

Progress goes to stderr: one line per stage with its time, and a progress bar for the longer loops
(``--quiet`` silences both). On success the paths of the report and the summary are printed on stdout.
A stage that fails ends the command with one line ``helirobust: error: stage 'NAME' failed: CAUSE`` and exit
status 2; what the earlier stages wrote stays in DIR and ``summary.json`` records the failure.
"""

from __future__ import annotations

import contextlib
import sys
from typing import Callable, Iterator

from ..study.runner import Progress
from ._common import add_figure_width, add_seed, output_folder, parse_figure_width, parse_seed

__all__ = ["register", "RichProgress"]


def register(subparsers) -> None:
    """Add the ``reproduce`` sub-command."""
    p = subparsers.add_parser(
        "reproduce", help="run the whole study and write the report (what 'make run' runs)",
        description="Reproduce the paper: model, trim, linearization, uncertainty, the hover and translation "
                    "H-infinity designs and their verification, linear, uncertain and nonlinear simulations, "
                    "robustness analysis, and an offline HTML report with every figure and "
                    "claim checked.")
    p.add_argument("--out", default="out", metavar="DIR",
                   help="output folder for report.html, summary.json, figures/ and designs/ (default out)")
    add_seed(p, "the sensor noise and random uncertainty samples, a non-negative integer", default="1",
             note="; the same seed gives the same numbers")
    p.add_argument("--quick", action="store_true",
                   help="a fast run: fewer family members, a coarser gamma tolerance")
    p.add_argument("--vector", action="store_true",
                   help="also write every figure as SVG and PDF beside its PNG (for a paper; adds about a minute)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_figure_width(p)
    p.add_argument("--multi-parameter", action="store_true",
                   help="the multi-parameter robustness (mass, inertias, hub stiffness, stabilizer bar, servo "
                        "dynamics) of every paper design and its baselines, with the worst cases flown (about 50 s "
                        "of CPU per design); a full run has the hover design's, without the baselines' robust "
                        "performance")
    p.add_argument("--musyn", action="store_true",
                   help="add the designs by mu-synthesis (D-K iteration: hover-musyn and the flight designs "
                        "hover-velocity-musyn, forward-velocity-musyn) compared with their H-infinity starts: "
                        "verified robust-performance mu, margins, order reduction, worst-case flights (several "
                        "minutes of CPU per design)")
    p.set_defaults(func=_cmd_reproduce)



class RichProgress(Progress):
    """Stage lines and progress bars on stderr, drawn with rich. Lines are not wrapped; the bars are drawn only
    on a terminal (redirected to a file, stderr gets the stage lines alone)."""

    def __init__(self, file=None):
        from rich.console import Console

        self.console = Console(file=file or sys.stderr, stderr=file is None, highlight=False)

    def stage_started(self, name: str, title: str, index: int, count: int) -> None:
        self.console.print(f"[bold]\\[{index}/{count}] {name}[/bold]: {title}", soft_wrap=True)

    def stage_finished(self, name: str, seconds: float, status: str, detail: str = "") -> None:
        if status == "ok":
            self.console.print(f"      {name} done in {seconds:.1f} s", soft_wrap=True)
        else:
            self.console.print(f"      [red]{name} {status}[/red] after {seconds:.1f} s", soft_wrap=True)

    @contextlib.contextmanager
    def loop(self, description: str, total: int) -> Iterator[Callable[[int], None]]:
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
        from rich.progress import Progress as Bars

        with Bars(TextColumn("      {task.description}"), BarColumn(), MofNCompleteColumn(),
                      TimeElapsedColumn(), console=self.console, transient=True,
                      disable=not self.console.is_terminal) as bar:
            task = bar.add_task(description, total=total)
            yield lambda n=1: bar.advance(task, n)


def _cmd_reproduce(args) -> int:
    from ..study import PipelineOptions, run_pipeline

    output_folder(args.out)
    seed = parse_seed(args.seed)
    argv = ["helirobust", "reproduce", "--out", str(args.out)]
    if args.seed != "1":
        argv += ["--seed", str(seed)]
    width = parse_figure_width(args.figure_width)
    argv += ["--quick"] * bool(args.quick) + ["--quiet"] * bool(args.quiet)
    argv += ["--figure-width", str(args.figure_width)] if args.figure_width is not None else []
    argv += ["--multi-parameter"] * bool(args.multi_parameter) + ["--vector"] * bool(args.vector)
    argv += ["--musyn"] * bool(args.musyn)
    options = PipelineOptions(out_dir=args.out, seed=seed, quick=bool(args.quick), command=" ".join(argv),
                              figure_width_in=width, multi_parameter=bool(args.multi_parameter),
                              vector=bool(args.vector), musyn=bool(args.musyn))
    progress = Progress() if args.quiet else RichProgress()
    result = run_pipeline(options, progress)
    if not args.quiet:
        progress.console.print(f"      total {result.seconds:.1f} s", soft_wrap=True)
    if result.report is not None:
        print(f"report: {result.report}")
    print(f"summary: {result.summary_path}")
    return 0
