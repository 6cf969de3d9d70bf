"""The report of one design folder (``helirobust report --design DIR``): the study's report for a user's own
design, without the paper's comparison.

It reads a folder written by ``helirobust design`` (:func:`helirobust.heli.design.load_design`), recomputes the
condition checks from the stored model, controller and weights, and shows: the design and its weights, the
conditions of its weights (Eqs 29 and 32 as the study states them, and a T bound where there is one) with the
sigma figures of S, KS and K, the closed-loop poles with the open-loop poles they keep, the unit steps of each
tracked channel on the linear model, and, for an airframe design with its trim, the realistic flight of the
design's kind (``hover-small`` or ``translation-small``) on the nonlinear helicopter beside the linear
prediction, judged like the study's claims (:func:`helirobust.study.claims.realistic_tracking`). The robustness
analysis (mu, margins) is ``helirobust analyze --design DIR``; a folder that holds its ``analysis.json`` (with
``--analysis``) gets its headline numbers in the report too.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np

from ..heli.airframe import load_airframe
from ..heli.closed_loop import unit_step_responses
from ..heli.loop_model import loop_from_design
from ..heli.design import load_design
from ..heli.flight.design_flight import compare_linear_nonlinear, default_check_scenario
from ..heli.scenarios import load_scenario
from ..plotting import FIG_WIDTH_IN, save_figure
from ..robust.pole_table import PoleTable, pole_table
from ..report import CheckList, Figure, Prose, Provenance, ReportContent, Section, Table, render_report
from . import claims, figures
from ._format import fmt
from .context import FigureFile, FlightOutcome
from .runner import created_timestamp, package_versions, stage_rng
from .sections import (condition_checks, margin_rows, physical_interval_table, robustness_rows, tip_speed, to_claim,
                       weights_text)
from .stages import departures, scenario_metrics, step_metrics_by_channel

__all__ = ["write_design_report"]

#: Length of the unit-step responses (s), as in the study.
STEP_DURATION_S = 20.0


class _Figures:
    """Saves the report's figures under ``out/figures`` and names them relative to ``out``."""

    def __init__(self, out: Path, formats: tuple[str, ...], dpi: int, width_in: float):
        self.out, self.formats, self.dpi, self.width_in = out, formats, dpi, width_in

    def save(self, key: str, fig) -> FigureFile:
        paths = save_figure(fig, self.out / "figures" / key, formats=self.formats, dpi=self.dpi,
                            width_in=self.width_in)
        rels = [p.relative_to(self.out).as_posix() for p in paths]
        return FigureFile(rels[0], tuple(rels[1:]))


def _figure(ff: FigureFile, caption: str, verdict: claims.Verdict | None = None) -> Figure:
    return Figure(ff.path, caption, None if verdict is None else to_claim(verdict), alternates=ff.alternates)


def _pole_text(p) -> str:
    return f"{p.real:.4g} ± {abs(p.imag):.4g}j" if abs(p.imag) > 1e-12 else f"{p.real:.4g}"


def _pole_tables(name: str, table: PoleTable) -> tuple[Table, Table]:
    """The closed-loop poles (one row per real pole or conjugate pair) and the plant's open-loop poles with
    whether the loop keeps them (:func:`helirobust.robust.pole_table.pole_table`)."""
    closed = tuple((_pole_text(p), p.natural_frequency_rad_s, p.damping if abs(p.imag) > 1e-12 else None)
                   for p in table.poles if p.imag >= 0)
    open_ = [p for p in table.open_loop if p.imag >= 0]
    kept = [p for p in open_ if p.open_loop_kept]
    return (Table(f"Closed-loop poles of the {name} loop (plant and continuous controller).",
                  ("pole (1/s)", "ω_n (rad/s)", "ζ"), closed, float_format="{:.3g}"),
            Table(f"Open-loop poles of the {name} plant, and whether the closed loop keeps them.",
                  ("pole (1/s)", "ω_n (rad/s)", "ζ", "kept in the closed loop"),
                  tuple((_pole_text(p), p.natural_frequency_rad_s, p.damping if abs(p.imag) > 1e-12 else None,
                         "yes" if p.open_loop_kept else "no") for p in open_),
                  float_format="{:.3g}",
                  notes=(f"{len(kept)} of {len(open_)} open-loop poles (a conjugate pair counted once) reappear in "
                         f"the closed loop within {table.rel_tol:g} relative: the controller cancels them, so an "
                         "input disturbance excites them as in the open loop." if kept else
                         "No open-loop pole of the plant stays in the closed loop.")))


def _section_design(name: str, loaded, rep, figs: _Figures) -> Section:
    cfg, s = loaded.config, loaded.summary
    checks = condition_checks(rep)
    rows = [("γ_opt", s.get("gamma_opt")), ("γ (design)", s.get("gamma")),
            ("controller order", int(loaded.controller.nstates)),
            ("loop crossover (rad/s)", rep.loop_crossover_rad_s), ("bandwidth w_B of S (rad/s)", rep.bandwidth_S_rad_s),
            ("peak of σ_max(S)", rep.peak_S)]
    rows += [(f"phase margin at {x.channel}, loop at a time (deg)", x.phase_margin_deg) for x in rep.crossovers]
    blocks = [
        Prose(f"**{cfg.description or name}.** Design folder `{loaded.directory}`; tracked "
              f"{', '.join(f'`{t}`' for t in cfg.tracking.tracked)}, also measured "
              f"{', '.join(f'`{t}`' for t in cfg.tracking.measurements) or 'nothing else'}; controls "
              f"{', '.join(f'`{t}`' for t in cfg.plant.controls)}; {cfg.scheme} mixed sensitivity. Weights: "
              f"{weights_text(cfg)}. The checks are recomputed from the folder's model, controller and weights."),
        CheckList(f"Conditions of the {name} design's weights.", tuple(checks), value_label="margin / value"),
        Table(f"Numbers of the {name} design.", ("quantity", "value"), tuple(rows), float_format="{:.4g}"),
    ]
    if rep.sigma_W1inv is not None:
        blocks.append(_figure(figs.save("sensitivity", figures.sigma_condition_figure(rep, "S")),
                              "σ_max of the sensitivity S against 1/|W1| (dashed) and γ/|W1| (dotted).",
                              claims.condition(rep, "S", name)))
    if rep.sigma_W2inv is not None:
        blocks.append(_figure(figs.save("control_sensitivity", figures.sigma_condition_figure(rep, "KS")),
                              "σ_max of the control sensitivity KS against 1/|W2| and γ/|W2|.",
                              claims.condition(rep, "KS", name)))
    blocks.append(_figure(figs.save("controller", figures.controller_figure(rep)),
                          f"Singular values of the controller K ({loaded.controller.ninputs} inputs, "
                          f"{loaded.controller.noutputs} outputs), with the loop crossover."))
    blocks.extend(_pole_tables(name, pole_table(rep.closed_loop_poles, np.asarray(loaded.model.poles()))))
    return Section(f"The {name} design", tuple(blocks), id="design")


def _section_steps(name: str, loaded, figs: _Figures) -> Section:
    loop = loop_from_design(loaded, controller="continuous")
    steps = unit_step_responses(loop, duration_s=STEP_DURATION_S)
    m = step_metrics_by_channel(steps)
    rows = tuple((ch, v["rise_time_s"], v["overshoot_pct"], v["peak_time_s"], v["settling_time_s"])
                 for ch, v in m.items())
    return Section("Unit steps on the linear model", (
        Table(f"Unit step on each tracked reference of the {name} design (the others held at zero), nominal linear "
              "model, continuous controller.", ("channel", "rise time (s)", "overshoot (%)", "peak time (s)",
                                                 "2 % settling (s)"), rows, float_format="{:.3g}"),
        _figure(figs.save("unit_steps", figures.step_figure(steps, m, {})),
                f"Unit steps of the {name} design on each tracked reference, with their metrics."),
    ), id="steps")


def _section_flight(name: str, loaded, figs: _Figures, seed: int) -> Section:
    loop = loop_from_design(loaded, controller="auto")
    discrete = bool(loop.controller.isdtime(strict=True))
    rate = 1.0 / float(loop.controller.dt) if discrete else 100.0
    scen = load_scenario(default_check_scenario(loop.tracked))
    cmp = compare_linear_nonlinear(loop, scen, stage_rng(seed, f"{name}/{scen.name}/nonlinear-noise"),
                                   controller_rate_hz=rate)
    flight = FlightOutcome(scen, cmp, departures(cmp), scenario_metrics(cmp.nonlinear), scenario_metrics(cmp.linear))
    nl = cmp.nonlinear
    af = loop.airframe
    end = "it completes" if nl.completed else f"it stops at {nl.t[-1]:.2f} s: {nl.reason}"
    sat = max(nl.saturated_fraction.values(), default=0.0)
    return Section("On the nonlinear helicopter", (
        Prose(f"Scenario `{scen.name}`: {scen.description}. The {'discrete' if discrete else 'continuous'} "
              f"controller runs at {rate:g} Hz on the nonlinear 6-DOF model with actuator limits and servos; the "
              f"linear prediction beside it uses the same controller and noise. On the nonlinear helicopter {end}; "
              f"the cyclic saturates {fmt(100 * sat)} % of the time."),
        _figure(figs.save(f"flight_{scen.name}",
                          figures.history_figure(cmp, loop.tracked, scen, inputs=True, airframe=af)),
                f"The {name} design in the realistic scenario `{scen.name}`: tracked outputs and control inputs, "
                "linear prediction against the nonlinear helicopter.",
                claims.realistic_tracking(name, flight, tip_speed(af))),
    ), id="flight")


def _section_analysis(path: Path) -> Section:
    s = json.loads(path.read_text(encoding="utf-8"))
    rows = (("μ peak, upper / lower bound", f"{fmt(s['mu']['peak_upper'])} / {fmt(s['mu']['peak_lower'])}"),
            *robustness_rows(s), *margin_rows(s))
    phys = physical_interval_table(s, "design's")
    return Section("Robustness", (Table(f"Headline numbers of `{path.name}` (helirobust analyze).",
                                        ("quantity", "value"), rows),) + (() if phys is None else (phys,)),
                   id="robustness")


def write_design_report(design_dir: str | Path, out_dir: str | Path, *, seed: int = 0,
                        analysis: str | Path | None = None, formats: tuple[str, ...] = ("png", "svg", "pdf"),
                        command: str = "", figure_width_in: float = FIG_WIDTH_IN) -> Path:
    """Write ``out_dir/report.html`` (and its figures) for the design folder ``design_dir``.

    Parameters
    ----------
    design_dir : str or Path
        A folder written by ``helirobust design`` / :func:`helirobust.heli.design.write_design`.
    out_dir : str or Path
        Where report.html and figures/ go (created).
    seed : int
        Seed of the sensor noise of the nonlinear flight.
    analysis : str or Path, optional
        An ``analysis.json`` written by ``helirobust analyze`` for this design: its headline numbers are shown.
    formats : tuple of str
        Figure formats; the first is the one the page shows.
    figure_width_in : float
        Width of the figures, inches (:func:`helirobust.plotting.fit_width`).

    Returns
    -------
    Path
        report.html.

    Raises
    ------
    helirobust.errors.ConfigError
        ``design_dir`` is not a design folder.
    """
    loaded = load_design(design_dir)
    name = loaded.config.name or Path(design_dir).name
    out = Path(out_dir)
    figs = _Figures(out, tuple(formats), 200, float(figure_width_in))
    rep = loaded.conditions()
    sections = [_section_design(name, loaded, rep, figs), _section_steps(name, loaded, figs)]
    plant = loaded.config.plant
    if getattr(plant, "airframe", None) is not None and loaded.trim is not None and not getattr(plant, "identified",
                                                                                                  False):
        sections.append(_section_flight(name, loaded, figs, seed))
    if analysis is not None:
        sections.append(_section_analysis(Path(analysis)))
    airframe = getattr(plant, "airframe", None)
    content = ReportContent(
        title=f"Design report: {name}",
        subtitle=(f"{load_airframe(airframe).name}, " if airframe else "") + f"design folder {loaded.directory}",
        abstract="The conditions of the design's weights, its closed-loop poles, unit steps and, for an airframe "
                 "design, its realistic flight on the nonlinear helicopter, each claim judged on the linear model "
                 "and on the nonlinear helicopter.",
        sections=tuple(sections),
        provenance=Provenance(package_versions=package_versions(), seed=seed, command=command,
                              created=created_timestamp(),
                              platform=f"{platform.platform()}, Python {platform.python_version()}"))
    return render_report(content, out)
