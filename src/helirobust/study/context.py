"""What one run of the study holds: its options, and each stage's results as typed attributes of the run
context (:class:`RunContext`).

A stage stores its outcome on the context (``ctx.model``, ``ctx.designs``, ...); a later stage, a report
section or the summary reads it from there. An attribute is None until its stage has run.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..plotting import FIG_WIDTH_IN, FIGURE_FORMATS, save_figure
from .paper import DESIGN_NAMES
from .runner import Progress, StageRun, stage_rng

if TYPE_CHECKING:
    from ..heli.airframe import Airframe
    from ..heli.design import DesignResult
    from ..heli.linearize import Linearization
    from ..heli.schedule import EnvelopeFlight, ScheduleResult
    from ..heli.scenarios import Scenario
    from ..heli.loop_model import LoopModel
    from ..heli.closed_loop_results import FamilyResult, StepResponses
    from ..heli.flight.design_flight import LinearNonlinearComparison
    from ..heli.subsystems import CouplingReport
    from ..heli.trim import TrimPoint
    from ..heli.parameter_uncertainty import SigmaFigures, UncertainModel
    from ..plotting import Figure
    from .background import AnalysisJob

__all__ = [
    "STAGE_NAMES",
    "OPTIONAL_STAGES",
    "PipelineOptions",
    "FigureFile",
    "ModelOutcome",
    "SigmaNumbers",
    "UncertaintyOutcome",
    "DesignOutcome",
    "SimOutcome",
    "ChannelDeparture",
    "FlightOutcome",
    "NonlinearOutcome",
    "AnalysisOutcome",
    "ScheduleOutcome",
    "RunContext",
]

#: The study's stages in the order they run (:data:`helirobust.study.run.STAGES` binds each to its function).
STAGE_NAMES: tuple[str, ...] = ("model", "uncertainty", "design", "simulate", "nonlinear", "schedule",
                                 "flight-designs", "musyn", "analysis", "report")
#: Stages that run only when asked for (by name in ``stages``, or by their option): ``musyn``
#: (:attr:`PipelineOptions.musyn`).
OPTIONAL_STAGES: tuple[str, ...] = ("musyn",)

#: Step metrics of one run: ``{channel: [one dict per reference step]}`` (:func:`helirobust.heli.closed_loop_metrics.
#: result_metrics` rows as dicts).
StepMetrics = dict[str, list[dict]]


@dataclass(frozen=True)
class PipelineOptions:
    """What :func:`run_pipeline` runs and where it writes.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created if missing; files of an earlier run are overwritten one by one).
    seed : int
        Seed of every random draw (sensor noise, random uncertainty samples), >= 0.
    quick : bool
        A fast run: PNG figures only, fewer family members, a coarser gamma tolerance and the analysis's quick
        grids; the same figures, tables and summary keys.
    stages : sequence of str, optional
        Run only these stages (names from :data:`STAGE_NAMES`; ``report`` is always run last). Default: all.
        A stage whose input comes from a stage left out is an error before anything runs.
    designs : mapping of str to str or Path, optional
        Design files to use instead of the presets, by design name (:data:`DESIGN_NAMES`).
    airframe : str or Path
        Airframe preset or file of the model stage (default ``xcell60``; the designs name their own).
    mass_range : float
        Relative mass uncertainty r of m = m0 (1 + r delta) (default 0.2): Figs 2-4, the families of Figs 14
        and 20, and the analysis.
    command : str
        The command line recorded in the report's provenance.
    figure_width_in : float
        Width of every figure, inches (default :data:`helirobust.plotting.FIG_WIDTH_IN`, 7; a journal column is
        3.5, a full page width 7.16): the figures are resized with fonts sized for it
        (:func:`helirobust.plotting.fit_width`).
    multi_parameter : bool
        The designs and their baselines on the multi-parameter uncertainty (mass, inertias, hub stiffness,
        stabilizer bar, unmodelled servo dynamics) with the worst cases flown, for every paper design (about
        50 s of CPU each); without it only for :data:`helirobust.study.stages.DEFAULT_MULTI_PARAMETER` (the
        hover design, without its baselines' robust performance), and for none in a quick run.
    vector : bool
        Also write every figure as SVG and PDF beside its PNG (for a paper; off by default: the vector formats
        roughly triple the time spent writing figures, the largest single cost of a full run).
    musyn : bool
        Add the ``musyn`` stage: the hover design redesigned by mu-synthesis and compared with its H-infinity
        start (:mod:`helirobust.study.mu_synthesis`; a few minutes; off by default).
    """

    out_dir: str | Path
    seed: int = 1
    quick: bool = False
    stages: Sequence[str] | None = None
    designs: Mapping[str, str | Path] = field(default_factory=dict)
    airframe: str | Path = "xcell60"
    mass_range: float = 0.2
    command: str = ""
    figure_width_in: float = FIG_WIDTH_IN
    multi_parameter: bool = False
    vector: bool = False
    musyn: bool = False

    def __post_init__(self):
        w = self.figure_width_in
        if isinstance(w, bool) or not isinstance(w, (int, float, np.integer, np.floating)) or not 1.0 <= w <= 20.0:
            raise InputError("figure_width_in", f"must be a width in inches between 1 and 20, got {w!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InputError("seed", f"must be a non-negative integer, got {self.seed!r}")
        if not (isinstance(self.mass_range, (int, float)) and 0.0 < float(self.mass_range) < 1.0):
            raise InputError("mass_range", f"must lie in (0, 1), got {self.mass_range!r}")
        names = list(STAGE_NAMES)
        if self.stages is not None:
            chosen = tuple(str(s) for s in self.stages)
            bad = [s for s in chosen if s not in names]
            if bad:
                raise InputError("stages", f"unknown stage {bad[0]!r}; stages are {', '.join(names)}")
            object.__setattr__(self, "stages", chosen)
        unknown = [k for k in self.designs if k not in DESIGN_NAMES]
        if unknown:
            raise InputError("designs", f"unknown design {unknown[0]!r}; designs are {', '.join(DESIGN_NAMES)}")
        object.__setattr__(self, "out_dir", Path(self.out_dir))
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "designs", {str(k): v for k, v in dict(self.designs).items()})

    def selected(self) -> tuple[str, ...]:
        """Names of the stages that will run, in order (``report`` always; an optional stage when named or
        asked for by its option)."""
        want = set(self.stages) if self.stages is not None else set(STAGE_NAMES) - set(OPTIONAL_STAGES)
        want.add("report")
        if self.musyn:
            want.add("musyn")
        return tuple(name for name in STAGE_NAMES if name in want)


@dataclass(frozen=True)
class FigureFile:
    """A saved figure: its main file and other formats, relative to the output folder (POSIX)."""

    path: str
    alternates: tuple[str, ...]


# ==========================================================================================================
# The stages' outcomes
# ==========================================================================================================

@dataclass(frozen=True)
class ModelOutcome:
    """Results of the model stage."""

    airframe: Airframe
    hover_trim: TrimPoint
    hover: Linearization
    coupling: CouplingReport


@dataclass(frozen=True)
class SigmaNumbers:
    """The numbers behind a singular-value figure's claim (dB and rad/s)."""

    ratio_db: float                 # max over frequency of sigma_max / sigma_min, dB
    ratio_at_rad_s: float
    peaks: tuple[tuple[float, float, float], ...]   # (rad/s, dB, prominence dB)
    spread_db: float                # max over frequency of the family's spread of sigma_max, dB
    spread_at_rad_s: float
    spread_above_1_db: float        # the same above 1 rad/s, dB


@dataclass(frozen=True)
class UncertaintyOutcome:
    """Results of the uncertainty stage."""

    sigma: SigmaFigures
    numbers: dict[str, SigmaNumbers]      # "nominal" | "family" | "lat_long"
    lat_long: UncertainModel              # of the lateral-longitudinal block (hover)
    figures: dict[str, FigureFile]        # "fig02" ... "fig04"


@dataclass(frozen=True)
class DesignOutcome:
    """One design of the design stage."""

    name: str
    result: DesignResult
    folder: str                           # relative to the output folder
    figures: dict[str, FigureFile]        # "fig07" | "fig08" | "fig09" (empty for an extra design)


@dataclass(frozen=True)
class SimOutcome:
    """One design's linear simulations (simulate stage)."""

    name: str
    loop: LoopModel                       # continuous controller; the uncertain plant for paper designs
    scenario: Scenario | None             # the paper's scenario (None for an extra design)
    family: FamilyResult | None           # on the paper's scenario (None for an extra design)
    steps: StepResponses
    step_metrics: dict[str, dict[str, float]]   # channel -> {metric: value} of its unit step
    scenario_metrics: StepMetrics | None  # the nominal member on the paper's scenario (None for an extra design)
    family_metrics: dict[str, StepMetrics]      # member label -> its metrics
    figures: dict[str, FigureFile]        # "family" | "step" (empty for an extra design)


@dataclass(frozen=True)
class ChannelDeparture:
    """Where a nonlinear flight leaves the linear prediction on one channel."""

    channel: str
    max_abs: float
    relative_max: float
    first_time_s: float | None     # first time |nl - lin| > DEPARTURE_FRACTION x peak_linear (None: never)


@dataclass(frozen=True)
class FlightOutcome:
    """One nonlinear flight beside its linear prediction, with the metrics of both."""

    scenario: Scenario
    comparison: LinearNonlinearComparison
    departures: dict[str, ChannelDeparture]
    metrics: StepMetrics           # of the nonlinear flight (tracked channels, per step)
    linear_metrics: StepMetrics    # the same on the linear prediction


@dataclass(frozen=True)
class NonlinearOutcome:
    """One design's nonlinear flights (nonlinear stage)."""

    name: str
    controller: str                # "discrete design at 100 Hz" or "continuous K, ZOH at 100 Hz"
    rate_hz: float
    paper: FlightOutcome | None    # the paper's scenario (None for an extra design)
    realistic: FlightOutcome
    airframe: Airframe | None      # the airframe flown
    figures: dict[str, FigureFile]


@dataclass(frozen=True)
class ScheduleOutcome:
    """The gain-scheduling stage: the schedule, its folder, and the envelope flights."""

    result: ScheduleResult
    folder: str                              # relative to the output folder
    scenario: str
    flights: tuple[EnvelopeFlight, ...]      # the scheduled controller at each mass, then single points alone
    figures: dict[str, FigureFile]           # "schedule_points" | "schedule_flights"


@dataclass(frozen=True)
class AnalysisOutcome:
    """One design's robustness analysis (analysis stage)."""

    name: str
    summary: dict                  # AnalysisResult.summary() (the analysis.json content), JSON-ready
    file: str                      # analysis/<name>/analysis.json, relative to the output folder
    figures: dict[str, FigureFile]     # "mu" | "reduction" | "comparison"
    seconds: float                 # wall time of analyze_design (in the worker process when run in the background)


# ==========================================================================================================
# The run context
# ==========================================================================================================

class RunContext(StageRun):
    """Everything one pipeline call shares between its stages: the options, the output folder and figure
    files, and each stage's results (None until the stage has run)."""

    def __init__(self, options: PipelineOptions, progress: Progress, selected: Sequence[str] | None = None):
        super().__init__(Path(options.out_dir), progress)
        self.options = options
        #: the stages that run (default: what the options select)
        self.selected: tuple[str, ...] = options.selected() if selected is None else tuple(selected)
        self.formats: tuple[str, ...] = ("png", "svg", "pdf") if options.vector and not options.quick else ("png",)
        self.dpi = 150 if options.quick else 200
        self.figures: dict[str, FigureFile] = {}
        self.model: ModelOutcome | None = None
        self.uncertainty: UncertaintyOutcome | None = None
        self.designs: dict[str, DesignOutcome] | None = None
        self.simulations: dict[str, SimOutcome] | None = None
        self.flights: dict[str, NonlinearOutcome] | None = None
        self.analyses: dict[str, AnalysisOutcome] | None = None
        self.schedule: ScheduleOutcome | None = None
        #: helirobust.study.flight_designs.FlightDesignsOutcome (that module ranks above this one)
        self.flight_designs = None
        #: helirobust.study.mu_synthesis.MuSynthesisOutcome (that module ranks above this one)
        self.musyn = None
        self.analysis_in_background = False
        self.analysis_job: AnalysisJob | None = None    # started by the design stage for the analysis stage
        self.claims: list[dict] = []                     # every claim of the report, for summary.json
        self.report: Path | None = None

    def has(self, stage: str) -> bool:
        """Whether the results of ``stage`` (a name of :data:`STAGE_NAMES` with results) are there."""
        return getattr(self, _RESULTS[stage]) is not None

    def rng(self, purpose: str) -> np.random.Generator:
        """:func:`helirobust.study.runner.stage_rng` of this run's seed."""
        return stage_rng(self.options.seed, purpose)

    def save_figure(self, key: str, fig: Figure) -> FigureFile:
        """Save a matplotlib figure as ``figures/<key>.<fmt>`` (atomically) and remember it."""
        paths = save_figure(fig, self.out / "figures" / key, formats=self.formats, dpi=self.dpi,
                            width_in=float(self.options.figure_width_in))
        self.wrote(*paths)
        rels = [self.rel(p) for p in paths]
        ff = FigureFile(rels[0], tuple(rels[1:]))
        self.figures[key] = ff
        return ff

    def figure_files(self) -> tuple[str, ...]:
        """Every figure file written, main files and alternates, in the order they were saved."""
        return tuple(f for ff in self.figures.values() for f in (ff.path, *ff.alternates))

    def remove_stale_files(self) -> list[str]:
        """After a successful run into a folder used before, delete what earlier runs left that this run
        replaced: temporary files and folders of killed writes (``.NAME.*.tmp``, the names
        :mod:`helirobust.fileio` gives them) anywhere under the folder, and in ``figures/`` the formats of
        this run's figures that it did not write (a ``--quick`` rerun after a full run would otherwise leave
        the full run's SVGs, of another seed perhaps, beside the new PNGs). Other files are kept.

        Returns the deleted paths, relative to the folder.
        """
        removed = []
        for p in sorted(self.out.rglob(".*.tmp"), reverse=True):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
            removed.append(self.rel(p))
        written = set(self.figure_files())
        for key in self.figures:
            for fmt in FIGURE_FORMATS:
                p = self.out / "figures" / f"{key}.{fmt}"
                if self.rel(p) not in written and p.is_file():
                    p.unlink()
                    removed.append(self.rel(p))
        return removed


#: The attribute of :class:`RunContext` that holds each stage's results.
_RESULTS: dict[str, str] = {"model": "model", "uncertainty": "uncertainty", "design": "designs",
                            "simulate": "simulations", "nonlinear": "flights", "analysis": "analyses",
                            "schedule": "schedule", "flight-designs": "flight_designs", "musyn": "musyn"}
