"""``helirobust report``: the report of one design folder.

``report --design DIR [--out DIR] [--seed N] [--analysis FILE] [--quick]`` reads a folder written by
``helirobust design`` and writes ``report.html`` with its figures (:func:`helirobust.study.design_report.
write_design_report`): the design's conditions, closed-loop poles, unit steps and, for an airframe design, its
realistic flight on the nonlinear helicopter, each claim judged on the linear model and on the nonlinear
helicopter. ``--out`` defaults to ``DIR/report``; ``--analysis`` adds the headline numbers of an
``analysis.json`` written by ``helirobust analyze``; ``--quick`` writes PNG figures only. Errors (a folder that
is not a design, a bad flag) exit with status 2 and one line naming the cause.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ._common import (add_design_folder, add_figure_width, add_seed, design_folder, output_folder, parse_figure_width,
                      parse_seed)

__all__ = ["register"]


def register(subparsers) -> None:
    """Add the ``report`` sub-command."""
    p = subparsers.add_parser(
        "report", help="HTML report of a design folder (conditions, poles, steps, nonlinear flight)",
        description="The report of a design folder written by helirobust design: the conditions of its weights, "
                    "its closed-loop poles, unit steps and its realistic flight on the nonlinear helicopter, each "
                    "claim judged on the linear model and on the nonlinear helicopter. Writes OUT/report.html.")
    add_design_folder(p)
    p.add_argument("--out", default=None, metavar="DIR",
                   help="folder for report.html and figures/ (default DIR/report)")
    add_seed(p, "the sensor noise of the flight")
    p.add_argument("--analysis", default=None, metavar="FILE",
                   help="analysis.json of this design (helirobust analyze) whose headline numbers to show")
    p.add_argument("--quick", action="store_true", help="PNG figures only")
    add_figure_width(p)
    p.set_defaults(func=_cmd_report)


def _cmd_report(args) -> int:
    from ..errors import InputError
    from ..study.design_report import write_design_report

    out = output_folder(args.out if args.out is not None else str(design_folder(args.design) / "report"))
    if args.analysis is not None and not Path(args.analysis).is_file():
        raise InputError("--analysis", f"no such file: {args.analysis}")
    seed = parse_seed(args.seed)
    width = parse_figure_width(args.figure_width)
    path = write_design_report(args.design, out, seed=seed, analysis=args.analysis,
                               formats=("png",) if args.quick else ("png", "svg", "pdf"), figure_width_in=width,
                               command="helirobust " + " ".join(sys.argv[1:]))
    print(f"report: {path}")
    return 0
