"""The studio's page: Bokeh widgets and plots around one :class:`~helirobust.studio.session.Session`.

Every control edits the session's design; each edit asks for a new evaluation
(:func:`helirobust.studio.compute.evaluate`), which runs on the studio's worker thread, never on the server's
event loop. Edits that arrive while an evaluation runs are coalesced: only the newest design is evaluated
next. A design that fails (a field out of range, a failed H-infinity assumption, an infeasible weight) puts
the error, in the CLI's words, in the warning panel; the plots keep the last good design, and the status line
says so. Long jobs (:mod:`helirobust.studio.jobs`) run on their own thread with a progress bar and a Cancel
button.

The page holds no JavaScript of its own beyond one line that writes the current link into the address bar
(``history.replaceState``), so a copied URL reopens the same weights.
"""

from __future__ import annotations

import html
import json
import math
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, Callable

import numpy as np
from bokeh.layouts import column, row
from bokeh.models import (Button, ColumnDataSource, CustomJS, DataTable, Div, MultiChoice, NumberFormatter,
                          Range1d, Select, Slider, Spinner, TableColumn, TextInput)
from bokeh.plotting import figure

from ..errors import HelirobustError
from ..heli.airframe import PRESET_DIR
from ..heli.design import SUBSYSTEMS, load_design_config
from ..heli.scenarios import list_scenarios
from .compute import OMEGA, RESPONSE_DURATION_S, Evaluation, ModelCache, evaluate
from .export import export_figures, save_folder, save_toml
from .jobs import JOBS, FamilyResult, FlightResult, Job, JobRunner, MuSweep
from .patch import one_patch
from .plot_data import fit_range, line_data, set_data
from .session import (LOOP_SHAPING, ROLES, SHAPING_ROLES, SIGNAL_BASED, SIGNAL_ROLES, Session, apply_query,
                      parameter_kind, parameter_range, plant_file_design, schemes, weight_forms)

__all__ = ["Services", "StudioPage", "make_document"]

_DIRECTIONS = ("forward", "lateral", "backward", "left")
_ENGINE = {"S": "W1", "KS": "W2", "T": "W3", "disturbance": "Wd", "performance": "Wp", "output": "Wt",
           "pre": "W1", "post": "W2"}
#: Every weight the page edits: the mixed-sensitivity roles, the signal-based scheme's own, loop-shaping's.
_EDITED = {**ROLES, **SIGNAL_ROLES, **SHAPING_ROLES}
#: The page: the controls on the left, the results on the right, each root (see StudioPage._build) in its place.
_TEMPLATE = """{% from macros import embed %}
{% block contents %}
<div style="display: flex; gap: 10px; align-items: flex-start; padding: 4px">
  <div style="display: flex; flex-direction: column; gap: 4px">
    {{ embed(roots.controls) }} {{ embed(roots.saved) }} {{ embed(roots.link) }} {{ embed(roots.on_demand) }}
    {{ embed(roots.progress) }}
  </div>
  <div style="display: flex; flex-direction: column; gap: 4px">
    {{ embed(roots.status) }} {{ embed(roots.gamma) }} {{ embed(roots.warning) }} {{ embed(roots.numbers) }}
    <div style="display: grid; grid-template-columns: repeat(3, max-content); gap: 4px">
      {{ embed(roots.sigma_S) }} {{ embed(roots.sigma_KS) }} {{ embed(roots.sigma_T) }}
      {{ embed(roots.poles) }} {{ embed(roots.steps) }} {{ embed(roots.disturbance) }}
      {{ embed(roots.margins) }} {{ embed(roots.job) }} {{ embed(roots.mu) }}
    </div>
  </div>
</div>
{% endblock %}"""
_PLOT = dict(width=430, height=270, toolbar_location="above", tools="pan,wheel_zoom,box_zoom,reset,save")


@dataclass
class Services:
    """What every page of one server shares.

    Attributes
    ----------
    start : Session factory
        Builds the session a page opens with when its URL names no design.
    models : ModelCache
        Plant models already trimmed and linearized.
    executor : ThreadPoolExecutor
        The one worker thread that evaluates designs (pages queue on it).
    out_dir : Path
        Default folder for saved designs and figures.
    timings : list of float
        Recompute times (s) of the evaluations so far (the page's speed, kept for the API).
    push_timings : list of float
        Time (s) each page took to hand a new evaluation to Bokeh: the model updates and their serialization
        into one patch message (the browser test prints it as part of the round trip).
    trace : list of dict
        Clock marks (epoch s) of the pages' evaluations so far, for the round-trip measurement
        (:mod:`helirobust.studio.round_trip`): ``request`` (the edit's callback ran), ``submitted`` (the design
        read and validated), ``started`` and ``ended`` (the recompute on the worker thread), ``finished`` (back
        on the event loop), ``pushed`` (the patch message serialized).
    """

    start: Callable[[], Session]
    models: ModelCache = field(default_factory=ModelCache)
    executor: ThreadPoolExecutor = field(default_factory=lambda: ThreadPoolExecutor(1, "studio-eval"))
    out_dir: Path = field(default_factory=lambda: Path.cwd() / "studio-designs")
    timings: list = field(default_factory=list)
    push_timings: list = field(default_factory=list)
    trace: list = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def evaluate(self, config, marks: dict | None = None) -> Evaluation:
        started = time.time()
        with self.lock:
            ev = evaluate(config, self.models)
        if marks is not None:
            marks.update(started=started, ended=time.time())
        self.timings.append(ev.timing["total"])
        del self.timings[:-200]
        return ev

    def record(self, marks: dict) -> None:
        """Keep one evaluation's clock marks (the last 200)."""
        self.trace.append(marks)
        del self.trace[:-200]


def _fmt(x: float, spec: str = ".3g") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return format(x, spec)


def _session_from_request(doc, services: Services) -> tuple[Session, str | None]:
    """The session a page's URL asks for (``?config=NAME|FILE`` or ``?design=DIR``, then the link's weights)."""
    args = {}
    ctx = getattr(doc, "session_context", None)
    if ctx is not None and ctx.request is not None:
        args = {k: [v.decode() if isinstance(v, bytes) else v for v in vals]
                for k, vals in ctx.request.arguments.items()}
    try:
        if "design" in args:
            folder = args["design"][-1]
            session = Session.from_config(load_design_config(Path(folder) / "design.toml"), {"design": folder})
        elif "config" in args:
            session = Session.open(args["config"][-1])
        else:
            session = services.start()
        if any(k.startswith("w.") or k in ("gamma_rel", "scheme", "performance") for k in args):
            session = Session(apply_query(session.design, args), base_dir=session.base_dir, source=session.source,
                              origin=session.origin)
        return session, None
    except HelirobustError as exc:
        return services.start(), f"the link could not be opened: {exc}"


class StudioPage:
    """One browser page: its widgets, plots and session.

    Parameters
    ----------
    doc : bokeh.document.Document
    services : Services
    """

    def __init__(self, doc, services: Services):
        self.doc = doc
        self.services = services
        self.session, link_error = _session_from_request(doc, services)
        self.evaluation: Evaluation | None = None
        self._busy = False
        self._wanted = 0
        self._done = 0
        self._syncing = False
        self._requested_at = time.time()
        self.jobs = JobRunner(lambda job: doc.add_next_tick_callback(partial(self._show_job, _snapshot(job))))
        self._build()
        self._sync_controls()
        if link_error:
            self._warn(link_error)
        self.request()

    # -- layout ------------------------------------------------------------------------------------------------
    def _build(self) -> None:
        self.title = Div(text="<h2 style='margin:4px 0'>helirobust studio</h2>", name="title")
        # fixed sizes: a new text does not lay the page out again
        self.status = Div(text="evaluating ...", name="status", width=1300, height=20)
        self.gamma = Div(text="", name="gamma", width=1300, height=24)
        self.warning = Div(text="", name="warning", width=1300, height=64, styles={"overflow-y": "auto"})
        # gamma and gamma_opt (and epsilon_max, epsilon) as numbers in its tags: a model the page does not draw,
        # since BokehJS renders a text again on a change of any of its properties, its tags too
        self.numbers = ColumnDataSource(name="numbers")

        presets = sorted(p.stem for p in PRESET_DIR.glob("*.toml"))
        self.airframe = Select(title="airframe", options=presets, name="airframe", width=160)
        self.speed = Spinner(title="speed (m/s)", low=0.0, high=30.0, step=0.5, name="speed", width=100)
        self.direction = Select(title="direction", options=list(_DIRECTIONS), name="direction", width=110)
        self.mass = Spinner(title="mass (kg, blank: airframe's)", low=0.1, high=500.0, step=0.1, name="mass",
                            width=170)
        self.subsystem = Select(title="subsystem", options=list(SUBSYSTEMS), name="subsystem", width=110)
        for w, key in ((self.airframe, "airframe"), (self.speed, "speed"), (self.direction, "direction"),
                       (self.mass, "mass"), (self.subsystem, "subsystem")):
            w.on_change("value", partial(self._on_plant, key))
        self.load_path = TextInput(title="design folder or plant file (.json)", name="load_path", width=250)
        self.load_button = Button(label="Load", name="load", width=70)
        self.load_button.on_click(self._on_load)

        self.scheme = Select(title="scheme", options=[s.name for s in schemes()], name="scheme", width=120)
        self.scheme.on_change("value", self._on_scheme)
        self.tracked = MultiChoice(title="tracked outputs", options=[], name="tracked", width=330)
        self.tracked.on_change("value", partial(self._on_tracking, "tracked"))
        self.measured = MultiChoice(title="measurements", options=[], name="measurements", width=330)
        self.measured.on_change("value", partial(self._on_tracking, "measurements"))
        self.performance = MultiChoice(title="weighted outputs (W_p; signal-based)", options=[], name="performance",
                                       width=330)
        self.performance.on_change("value", self._on_performance)
        self.gamma_rel = Spinner(title="gamma_rel (design at gamma_rel x gamma_opt)", low=1.0, high=10.0, step=0.01,
                                 name="gamma_rel", width=250)
        self.gamma_rel.on_change("value", self._on_gamma_rel)
        self.weights = column(name="weights")

        self.undo = Button(label="Undo", name="undo", width=75)
        self.redo = Button(label="Redo", name="redo", width=75)
        self.undo.on_click(self._on_undo)
        self.redo.on_click(self._on_redo)
        self.save_path = TextInput(title="save to (folder; the TOML goes beside it)", name="save_path", width=330)
        self.save_toml = Button(label="Save TOML", name="save_toml", width=105)
        self.save_folder = Button(label="Save folder", name="save_folder", width=105)
        self.export = Button(label="Export figures", name="export", width=110)
        self.save_toml.on_click(self._on_save_toml)
        self.save_folder.on_click(self._on_save_folder)
        self.export.on_click(self._on_export)
        self.saved = Div(text="", name="saved", width=330, height=64, styles={"overflow-y": "auto"})
        self.link = Div(text="", name="link", width=330, height=20)
        self.link.js_on_change("tags", CustomJS(
            code="if (cb_obj.tags.length) { window.history.replaceState(null, '', '?' + cb_obj.tags[0]); }"))

        names = [n for n, _ in list_scenarios()]
        self.scenario = Select(title="scenario", options=names, value=names[0] if names else None, name="scenario",
                               width=160)
        self.job_buttons = []
        for key, (label, _) in JOBS.items():
            b = Button(label=label, name=f"job_{key}", width=120)
            b.on_click(partial(self._on_job, key))
            self.job_buttons.append(b)
        self.cancel = Button(label="Cancel", name="cancel", width=80, button_type="warning")
        self.cancel.on_click(self._on_cancel)
        self.progress = Div(text="no job running", name="progress", width=330, height=64)

        self._build_plots()
        for w in (self.status, self.gamma, self.warning, self.airframe, self.speed, self.direction, self.mass,
                  self.subsystem, self.load_path, self.load_button, self.scheme, self.tracked, self.measured,
                  self.performance, self.gamma_rel, self.undo, self.redo, self.save_path, self.save_toml,
                  self.save_folder, self.export, self.saved, self.link, self.scenario, self.cancel, self.progress,
                  *self.job_buttons):
            w.css_classes = list(w.css_classes) + [f"hr-{w.name}"]
        controls = column(
            self.title, Div(text="<b>Plant</b>"), row(self.airframe, self.subsystem), row(self.speed, self.direction),
            self.mass, row(self.load_path, self.load_button), Div(text="<b>Loop</b>"), self.scheme, self.tracked,
            self.measured, self.performance, self.gamma_rel, Div(text="<b>Weights</b>"), self.weights,
            Div(text="<b>Design</b>"),
            row(self.undo, self.redo), self.save_path, row(self.save_toml, self.save_folder, self.export), width=350,
            name="controls")
        on_demand = column(Div(text="<b>On demand</b>"), self.scenario, row(*self.job_buttons[:2]),
                           row(*self.job_buttons[2:], self.cancel), width=350, name="on_demand")
        # Every text and plot that changes on an update is a root of its own: BokehJS lays out the whole root of
        # a changed text again (every plot's axes measured), and a plot whose axis labels changed width lays out
        # its root again, so one shared root would be laid out several times per update. The template places the
        # roots (docs/studio.md, "Speed").
        for root in (controls, self.saved, self.link, on_demand, self.progress, self.status, self.gamma, self.warning,
                     self.numbers, *self.sigma_figs, self.pole_fig, self.step_fig, self.dist_fig, self.margin_table,
                     self.job_fig, self.mu_fig):
            self.doc.add_root(root)
        self.doc.template = _TEMPLATE
        self.doc.title = "helirobust studio"

    def _build_plots(self) -> None:
        self.sigma_src, self.sigma_figs = {}, []
        for role in ROLES:
            # the frequency grid is fixed, so is the x range: a change recomputes and re-lays out the y axis only
            f = figure(title=f"sigma_max({role})", x_axis_type="log", y_axis_type="log", name=f"sigma_{role}",
                       x_axis_label="rad/s", x_range=Range1d(float(OMEGA[0]), float(OMEGA[-1])),
                       y_range=Range1d(1e-3, 10.0), **_PLOT)
            src = {k: ColumnDataSource(data=dict(x=[], y=[]), name=f"src_{k}_{role}")
                   for k in ("sigma", "bound", "scaled", "tight")}
            # Each legend entry is drawn from a glyph of its own with data that never change: BokehJS builds a
            # legend's entries again (their elements and a canvas each) whenever the data of a renderer they
            # name change, on every update.
            for k, label, style in (("sigma", f"sigma_max({role})", dict(line_width=2)),
                                    ("bound", "1/|W|", dict(line_dash="dashed", color="firebrick")),
                                    ("scaled", "gamma/|W|", dict(line_dash="dotted", color="firebrick"))):
                f.line("x", "y", source=src[k], **style)
                f.line([math.nan], [math.nan], legend_label=label, **style)  # one point, not drawn
            f.scatter("x", "y", source=src["tight"], size=10, color="darkorange")
            f.scatter([math.nan], [math.nan], size=10, color="darkorange", legend_label="tightest")
            f.legend.location = "bottom_left"
            f.legend.label_text_font_size = "8pt"
            self.sigma_src[role] = src
            self.sigma_figs.append(f)
        self.pole_src = ColumnDataSource(data=dict(x=[], y=[], kind=[], color=[]))
        self.pole_fig = figure(title="closed-loop poles", name="poles", x_axis_label="Re (1/s)",
                               y_axis_label="Im (rad/s)", x_range=Range1d(-1.0, 0.1), y_range=Range1d(-1.0, 1.0),
                               **_PLOT)
        self.pole_fig.scatter("x", "y", source=self.pole_src, marker="x", size=9, color="color")
        # the legend's own glyphs, one row per kind of pole shown (changed only when that set changes)
        self.pole_legend = ColumnDataSource(data=dict(x=[], y=[], kind=[], color=[]))
        self.pole_fig.scatter("x", "y", source=self.pole_legend, marker="x", size=9, color="color",
                              legend_field="kind")
        self.pole_fig.legend.location = "top_left"
        self.pole_fig.legend.label_text_font_size = "8pt"
        self.step_src = ColumnDataSource(data=dict(xs=[], ys=[], label=[], color=[], dash=[]))
        self.step_fig = figure(title="unit steps (linear)", name="steps", x_axis_label="s",
                               x_range=Range1d(0.0, RESPONSE_DURATION_S), y_range=Range1d(-0.1, 1.1), **_PLOT)
        self.dist_src = ColumnDataSource(data=dict(xs=[], ys=[], label=[], color=[], dash=[]))
        self.dist_fig = figure(title="unit input disturbance (linear)", name="disturbance", x_axis_label="s",
                               x_range=Range1d(0.0, RESPONSE_DURATION_S), y_range=Range1d(-1.0, 1.0), **_PLOT)
        self.step_legend = ColumnDataSource(data=dict(xs=[], ys=[], label=[], color=[], dash=[]))
        self.dist_legend = ColumnDataSource(data=dict(xs=[], ys=[], label=[], color=[], dash=[]))
        for f, src, legend in ((self.step_fig, self.step_src, self.step_legend),
                               (self.dist_fig, self.dist_src, self.dist_legend)):
            f.multi_line("xs", "ys", source=src, color="color", line_dash="dash", line_width=2)
            f.multi_line("xs", "ys", source=legend, color="color", line_dash="dash", legend_field="label",
                         line_width=2)
            f.legend.label_text_font_size = "8pt"
        self.margin_src = ColumnDataSource(data=dict(channel=[], disk_alpha=[], disk_gm=[], disk_pm=[], gm=[], pm=[],
                                                     wc=[]))
        num = NumberFormatter(format="0.00")
        cols = [TableColumn(field="channel", title="input")] + [
            TableColumn(field=k, title=t, formatter=num) for k, t in
            (("disk_alpha", "disk alpha"), ("disk_gm", "disk GM dB"), ("disk_pm", "disk PM deg"),
             ("gm", "GM dB"), ("pm", "PM deg"), ("wc", "w_c rad/s"))]
        self.margin_table = DataTable(source=self.margin_src, columns=cols, width=430, height=120, index_position=None,
                                      name="margins")
        self.job_src = ColumnDataSource(data=dict(xs=[], ys=[], label=[], color=[], dash=[]), name="src_job")
        self.job_fig = figure(title="on demand: nonlinear flight / mass family", name="job", x_axis_label="s",
                              **_PLOT)
        self.job_fig.multi_line("xs", "ys", source=self.job_src, color="color", line_dash="dash",
                                legend_field="label")
        self.job_fig.legend.label_text_font_size = "7pt"
        self.mu_src = ColumnDataSource(data=dict(xs=[], ys=[], label=[], color=[], dash=[]))
        self.mu_fig = figure(title="on demand: mu with the mass uncertainty", name="mu", x_axis_type="log",
                             x_axis_label="rad/s", **_PLOT)
        self.mu_fig.multi_line("xs", "ys", source=self.mu_src, color="color", line_dash="dash", legend_field="label")

    # -- controls from the session -------------------------------------------------------------------------------
    def _sync_controls(self) -> None:
        """Set every control from the session's design (after a load, undo or redo), without triggering edits."""
        s = self.session
        self._syncing = True
        try:
            plant = s.get("plant", {})
            is_file = "file" in plant
            for w in (self.airframe, self.speed, self.direction, self.mass, self.subsystem):
                w.disabled = is_file
            if not is_file:
                af = plant.get("airframe", "xcell60")
                if af not in self.airframe.options:
                    self.airframe.options = self.airframe.options + [af]
                self.airframe.value = af
                self.speed.value = float(plant.get("speed", 0.0))
                d = plant.get("direction", "forward")
                self.direction.value = d if d in _DIRECTIONS else "forward"
                self.mass.value = plant.get("mass")
                self.subsystem.value = plant.get("subsystem", "lat-long")
            self.scheme.value = s.scheme
            self.gamma_rel.value = float(s.get("synthesis.gamma_rel", 1.05))
            self._sync_tracking_options()
            self.tracked.value = list(s.get("tracking.tracked", []))
            self.measured.value = list(s.get("tracking.measurements", []))
            self.performance.value = list(s.get("tracking.performance", []))
            self.performance.visible = s.scheme == SIGNAL_BASED
            self._build_weights()
            if not self.save_path.value:
                self.save_path.value = str(self.services.out_dir / str(s.get("name", "design")))
            self.undo.disabled = not s.can_undo
            self.redo.disabled = not s.can_redo
        finally:
            self._syncing = False

    def _sync_tracking_options(self) -> None:
        outputs: list[str] = []
        try:
            outputs = list(self.session.config().plant.outputs)
        except HelirobustError:
            if self.evaluation is not None:
                outputs = list(self.evaluation.model.output_labels)
        cur = list(self.session.get("tracking.tracked", [])) + list(self.session.get("tracking.measurements", []))
        opts = outputs + [c for c in cur if c not in outputs]
        self.tracked.options = opts
        self.measured.options = opts
        self.performance.options = opts + [c for c in self.session.get("tracking.performance", []) if c not in opts]

    def _channels(self, role: str) -> list[str]:
        keyed = _EDITED[role][1]
        if keyed in ("tracked", "performance"):
            return list(self.session.get(f"tracking.{keyed}", []))
        if keyed == "sensed":
            return list(self.session.get("tracking.tracked", [])) + list(self.session.get("tracking.measurements", []))
        try:
            return list(self.session.config().plant.controls)
        except HelirobustError:
            return [] if self.evaluation is None else list(self.evaluation.model.input_labels)

    def _build_weights(self) -> None:
        """One block per weight of the scheme: channel, form and a spinner and log slider per parameter."""
        blocks = []
        forms = weight_forms()
        for role in _EDITED:
            table = self.session.get(f"weights.{role}")
            if table is None:
                continue
            what = _EDITED[role][0]
            chan = Select(title=f"{_ENGINE[role]} on {what}: channel", name=f"channel_{role}", width=190,
                          css_classes=[f"hr-channel-{role}"],
                          options=["all channels"] + self._channels(role),
                          value=getattr(self, f"_chan_{role}", "all channels"))
            if chan.value not in chan.options:
                chan.value = "all channels"
            ch = None if chan.value == "all channels" else chan.value
            spec = self._spec(role, ch)
            form = Select(title="form", options=list(forms), value=spec["form"], name=f"form_{role}", width=120,
                          css_classes=[f"hr-form-{role}"])
            chan.on_change("value", partial(self._on_channel, role))
            form.on_change("value", partial(self._on_form, role, ch))
            params = []
            required, optional = forms.get(spec["form"], ((), {}))
            for p in (*required, *optional):
                params.append(self._param_control(role, ch, spec["form"], p, spec.get(p, optional.get(p))))
            blocks.append(column(row(chan, form), *params))
        self.weights.children = blocks

    def _param_control(self, role: str, channel: str | None, form: str, p: str, value):
        """A number box and log slider (a number), a whole-number box (an order) or a text box (a list)."""
        css = [f"hr-param-{role}-{p}"]
        kind = parameter_kind(form, p, value)
        if kind == "list":
            box = TextInput(title=f"{p} (list; [re, im] is a complex pair)", value=json.dumps(value or []),
                            width=320, name=f"param_{role}_{p}", css_classes=css)
            box.on_change("value", partial(self._on_list_param, role, channel, p))
            return box
        lo, hi = parameter_range(p)
        if kind == "int":
            sp = Spinner(title=p, value=int(value if value is not None else lo), low=lo, high=hi, step=1, mode="int",
                         width=110, name=f"param_{role}_{p}", css_classes=css)
            sp.on_change("value", partial(self._on_int_param, role, channel, p))
            return sp
        v = float(1.0 if value is None else value)
        sp = Spinner(title=p, value=v, low=lo, high=hi, step=_step(v), mode="float", width=110,
                     name=f"param_{role}_{p}", css_classes=css)
        sl = Slider(title=f"log10 {p}", start=math.log10(lo), end=math.log10(hi), step=0.01,
                    value=math.log10(min(max(v, lo), hi)), width=200, show_value=False, name=f"slider_{role}_{p}")
        sp.on_change("value", partial(self._on_param, role, channel, p, sp, sl, False))
        sl.on_change("value", partial(self._on_param, role, channel, p, sp, sl, True))
        return row(sp, sl)

    @staticmethod
    def _path(role: str, channel: str | None, name: str) -> str:
        return f"weights.{role}.{name}" if channel is None else f"weights.{role}.channels.{channel}.{name}"

    def _on_list_param(self, role, channel, name, attr, old, new) -> None:
        try:
            value = json.loads(new)
            if not isinstance(value, list):
                raise ValueError
        except ValueError:
            self._warn(f"{self._path(role, channel, name)}: type a list such as [1, 20, 100] (complex pairs as "
                       f"[re, im]), got {new!r}")
            return
        self._edit({self._path(role, channel, name): value})

    def _on_int_param(self, role, channel, name, attr, old, new) -> None:
        if new is not None:
            self._edit({self._path(role, channel, name): int(new)})

    def _spec(self, role: str, channel: str | None) -> dict:
        table = self.session.get(f"weights.{role}", {})
        base = {k: v for k, v in table.items() if k != "channels"}
        if channel is None:
            return base
        own = table.get("channels", {}).get(channel, {})
        if "form" in own and own["form"] != base.get("form"):
            return dict(own)
        return {**base, **own}

    # -- edits -----------------------------------------------------------------------------------------------------
    def _edit(self, values: dict, merge: bool = False) -> None:
        if self._syncing:
            return
        try:
            self.session.edit(values, merge=merge)
        except HelirobustError as exc:
            self._warn(str(exc))
            return
        self.undo.disabled = not self.session.can_undo
        self.redo.disabled = not self.session.can_redo
        self.request()

    def _on_plant(self, key, attr, old, new) -> None:
        if key == "mass" and new is None:
            self._edit({"plant.mass": None})
        else:
            self._edit({f"plant.{key}": float(new) if key in ("speed", "mass") else new})
        if key in ("subsystem", "airframe") and not self._syncing:
            self._sync_controls()

    def _on_scheme(self, attr, old, new) -> None:
        if self._syncing:
            return
        try:
            self.session.set_scheme(new)
        except HelirobustError as exc:
            self._warn(str(exc))
            return
        self._after_structural_edit()

    def _on_tracking(self, key, attr, old, new) -> None:
        if self._syncing:
            return
        edits: dict[str, Any] = {f"tracking.{key}": list(new)}
        if key == "measurements":
            noise = self.session.get("tracking.noise")
            if self.session.scheme != LOOP_SHAPING and (isinstance(noise, dict) or noise is None):
                noise = dict(noise or {})  # loop-shaping has no noise weights
                edits["tracking.noise"] = {m: noise.get(m, 1e-3) for m in new} if new else None
        else:
            for role in ROLES:
                if ROLES[role][1] != "tracked":
                    continue
                for ch in (self.session.get(f"weights.{role}.channels") or {}):
                    if ch not in new:
                        edits[f"weights.{role}.channels.{ch}"] = None
        self._edit(edits)
        self._after_structural_edit()

    def _on_performance(self, attr, old, new) -> None:
        if self._syncing:
            return
        try:
            self.session.set_performance(new)
        except HelirobustError as exc:
            self._warn(str(exc))
            return
        self._after_structural_edit()

    def _on_gamma_rel(self, attr, old, new) -> None:
        if new is not None:
            self._edit({"synthesis.gamma_rel": float(new)})

    def _on_channel(self, role, attr, old, new) -> None:
        setattr(self, f"_chan_{role}", new)
        self._build_weights()

    def _on_form(self, role, channel, attr, old, new) -> None:
        if self._syncing:
            return
        from .session import default_weight

        spec = default_weight(role, new)
        if channel is None:
            self._edit({f"weights.{role}": spec})
        else:
            self._edit({f"weights.{role}.channels.{channel}": spec})
        self._after_structural_edit()

    def _on_param(self, role, channel, name, spinner, slider, from_slider, attr, old, new) -> None:
        if self._syncing or new is None:
            return
        value = float(10.0 ** new) if from_slider else float(new)
        value = float(f"{value:.4g}") if from_slider else value
        self._syncing = True
        try:
            if from_slider:
                spinner.value = value
            else:
                lo, hi = parameter_range(name)
                slider.value = math.log10(min(max(value, lo), hi))
        finally:
            self._syncing = False
        self._edit({self._path(role, channel, name): value}, merge=from_slider)

    def _after_structural_edit(self) -> None:
        self._sync_controls()
        self.request()

    def _on_undo(self) -> None:
        self.session.undo()
        self._after_structural_edit()

    def _on_redo(self) -> None:
        self.session.redo()
        self._after_structural_edit()

    def _on_load(self) -> None:
        text = self.load_path.value.strip()
        if not text:
            self._warn("give the path of a design folder (with design.toml) or of a plant file (.json)")
            return
        path = Path(text).expanduser()
        try:
            if path.is_dir():
                s = Session.from_config(load_design_config(path / "design.toml"), {"design": str(path.resolve())})
                self.session = s
            elif path.suffix == ".json" and path.is_file():
                self._load_plant_file(path)
            else:
                self.session = Session.open(text)
        except HelirobustError as exc:
            self._warn(str(exc))
            return
        self.save_path.value = ""
        self._after_structural_edit()

    def _load_plant_file(self, path: Path) -> None:
        self.session.replace(plant_file_design(self.session.design, path))

    # -- evaluation ------------------------------------------------------------------------------------------------
    def request(self) -> None:
        """Ask for an evaluation of the current design (coalesced with any still waiting)."""
        self._wanted += 1
        self._requested_at = time.time()
        with one_patch(self.doc):
            self._update_link()
            if not self._busy:
                self._submit()

    def _submit(self) -> None:
        self._busy = True
        version = self._wanted
        design_session = self.session
        try:
            config = design_session.config()
        except HelirobustError as exc:
            self._busy = False
            self._done = version
            self._show_error(exc)
            return
        self.status.text = "evaluating ..."
        marks = {"request": self._requested_at, "submitted": time.time()}
        future = self.services.executor.submit(self.services.evaluate, config, marks)
        future.add_done_callback(
            lambda f: self.doc.add_next_tick_callback(partial(self._finished, version, f, marks)))

    def _finished(self, version: int, future, marks: dict | None = None) -> None:
        self._busy = False
        self._done = version
        exc = future.exception()
        if marks is not None:
            marks["finished"] = time.time()
        if exc is None:
            self._show(future.result())
            if marks is not None:
                marks["pushed"] = time.time()
                self.services.record(marks)
        elif isinstance(exc, HelirobustError):
            self._show_error(exc)
        else:
            self._show_error(exc, internal=True)
        if self._wanted > version:
            self._submit()

    def _warn(self, text: str) -> None:
        self.warning.text = (f"<div style='background:#fdecea;border:1px solid #d9534f;padding:6px;"
                             f"white-space:pre-wrap' class='hr-error'>{html.escape(text)}</div>")

    def _show_error(self, exc: BaseException, internal: bool = False) -> None:
        kind = type(exc).__name__
        msg = f"internal error ({kind}): {exc}" if internal else str(exc)
        self._warn(f"{kind}: {msg}")
        last = self.evaluation
        self.status.text = ("<b>this design failed</b>; the plots show the last good design"
                            + (f" (gamma {last.gamma:.6g})" if last is not None else " (none yet)"))
        self.status.tags = [self._wanted]

    def _show(self, ev: Evaluation) -> None:
        # one message for every change below, so the page applies it in one go and redraws once
        t0 = time.perf_counter()
        with one_patch(self.doc):
            self._show_evaluation(ev)
        self.services.push_timings.append(time.perf_counter() - t0)
        del self.services.push_timings[:-200]

    def _show_evaluation(self, ev: Evaluation) -> None:
        self.evaluation = ev
        t = ev.timing
        self.gamma.text = (f"<span style='font-size:15px'>gamma_opt = <b class='hr-gamma-opt'>{ev.gamma_opt:.6g}</b>"
                           f", gamma = <b class='hr-gamma-value'>{ev.gamma:.6g}</b>"
                           + ("" if ev.epsilon is None else
                              f", epsilon_max = <b class='hr-epsilon-max'>{ev.epsilon[0]:.4g}</b>, epsilon = "
                              f"<b class='hr-epsilon'>{ev.epsilon[1]:.4g}</b>") + "</span> "
                           f"({ev.config.scheme}, controller order {ev.controller.nstates})")
        self.status.text = (f"design <b>{html.escape(ev.config.name)}</b>: recomputed in {1000 * t['total']:.0f} ms "
                            f"(synthesis {1000 * t['synthesis']:.0f} ms"
                            + (f", plant model {1000 * t['model']:.0f} ms" if t["model"] else "") + ")")
        notes = []
        for p in ev.sigma:
            if p.bound is not None and p.tightest_margin_db < 0:
                notes.append(f"sigma_max({p.role}) exceeds 1/|W| by {-p.tightest_margin_db:.2f} dB at "
                             f"{p.tightest_frequency_rad_s:.3g} rad/s (it holds scaled by gamma: "
                             f"{p.tightest_margin_scaled_db:+.2f} dB)")
        if ev.trim is not None and getattr(ev.trim, "validity_note", ""):
            notes.append(ev.trim.validity_note)
        n_cancel = int(np.sum(ev.poles.cancelled))
        if n_cancel:
            notes.append(f"{n_cancel} closed-loop poles sit on plant poles: the controller cancels these modes "
                         "(they show in the input-disturbance response, not in the tracking)")
        self.warning.text = ("<div class='hr-ok' style='padding:6px;background:#eef7ee;border:1px solid #5cb85c'>"
                             "every H-infinity assumption holds; closed loop stable"
                             + "".join(f"<br>note: {html.escape(n)}" for n in notes) + "</div>")
        for p, fig in zip(ev.sigma, self.sigma_figs):
            src = self.sigma_src[p.role]
            set_data(src["sigma"], dict(x=p.omega, y=p.sigma))
            if p.bound is None:
                for k in ("bound", "scaled", "tight"):
                    set_data(src[k], dict(x=[], y=[]))
                fit_range(fig.y_range, [p.sigma], log=True)
            else:
                set_data(src["bound"], dict(x=p.omega, y=p.bound))
                set_data(src["scaled"], dict(x=p.omega, y=p.gamma * p.bound))
                k = p.tightest_index
                set_data(src["tight"], dict(x=[float(p.omega[k])], y=[float(p.sigma[k])]))
                fit_range(fig.y_range, [p.sigma, p.bound, p.gamma * p.bound], log=True)
        pm = ev.poles
        kinds = np.where(pm.cancelled, "cancelled plant mode", "closed-loop pole")
        cl = pm.closed_loop
        set_data(self.pole_src, dict(x=cl.real, y=cl.imag, kind=list(kinds),
                                     color=["firebrick" if c else "navy" for c in pm.cancelled]))
        shown = [(k, c) for k, c in (("closed-loop pole", "navy"), ("cancelled plant mode", "firebrick"))
                 if k in kinds]
        set_data(self.pole_legend, dict(x=[math.nan] * len(shown), y=[math.nan] * len(shown),
                                        kind=[k for k, _ in shown], color=[c for _, c in shown]))
        fit_range(self.pole_fig.x_range, [cl.real, [0.0]])
        fit_range(self.pole_fig.y_range, [cl.imag, -cl.imag])
        for src, legend, fig, runs, prefix in (
                (self.step_src, self.step_legend, self.step_fig, ev.responses.steps, "step"),
                (self.dist_src, self.dist_legend, self.dist_fig, ev.responses.disturbances, "du")):
            lines = line_data(ev.responses.t, runs, prefix)
            set_data(src, lines)
            fit_range(fig.y_range, lines["ys"])
            set_data(legend, {**lines, "xs": [[] for _ in lines["xs"]], "ys": [[] for _ in lines["ys"]]})
        m = ev.margins
        set_data(self.margin_src, dict(channel=[x.channel for x in m], disk_alpha=[x.disk_alpha for x in m],
                                        disk_gm=[x.disk_gain_margin_db for x in m],
                                        disk_pm=[x.disk_phase_margin_deg for x in m],
                                        gm=[x.gain_margin_db for x in m], pm=[x.phase_margin_deg for x in m],
                                        wc=[x.crossover_rad_s for x in m]))
        if not self.tracked.options:
            self._syncing = True
            try:
                self._sync_tracking_options()
            finally:
                self._syncing = False
        # last: the page has the whole update once this arrives; the numbers themselves, for scripts and tests
        self.numbers.tags = [float(ev.gamma), float(ev.gamma_opt)] + ([] if ev.epsilon is None else
                                                                     [float(e) for e in ev.epsilon])

    def _update_link(self) -> None:
        q = self.session.link_query()
        self.link.text = (f"<a href='?{html.escape(q)}' class='hr-link-a'>link to this design</a> "
                          "(opens in a studio on this port)")
        self.link.tags = [q]

    # -- output ----------------------------------------------------------------------------------------------------
    def _paths(self) -> tuple[Path, Path]:
        base = Path(self.save_path.value.strip() or self.services.out_dir / "design").expanduser()
        folder = base.with_suffix("") if base.suffix == ".toml" else base
        return folder, folder.with_name(folder.name + ".toml")

    def _on_save_toml(self) -> None:
        folder, toml = self._paths()
        try:
            config = self.session.config()
            save_toml(config, toml)
        except (HelirobustError, OSError) as exc:
            self._warn(f"not saved: {exc}")
            return
        self.saved.text = (f"<span class='hr-saved-toml'>saved {html.escape(str(toml))}</span>: "
                           f"<code>helirobust design --config {html.escape(str(toml))} --out DIR</code>")

    def _on_save_folder(self) -> None:
        folder, _ = self._paths()
        try:
            config = self.session.config()
        except HelirobustError as exc:
            self._warn(f"not saved: {exc}")
            return
        self.saved.text = f"writing {html.escape(str(folder))} (full design, with the discrete controller) ..."
        self.jobs.start("save", lambda report: (report(0.1, f"designing {config.name}"),
                                                save_folder(config, folder))[1])

    def _on_export(self) -> None:
        if self.evaluation is None:
            self._warn("nothing to export yet")
            return
        folder, _ = self._paths()
        try:
            files = export_figures(self.evaluation, folder / "figures")
        except (HelirobustError, OSError) as exc:
            self._warn(f"figures not written: {exc}")
            return
        self.saved.text = f"wrote {len(files)} files into {html.escape(str(folder / 'figures'))}"

    # -- jobs -----------------------------------------------------------------------------------------------------
    def _on_job(self, key: str) -> None:
        if self.evaluation is None:
            self._warn("no design to run it on yet")
            return
        self.jobs.start(key, JOBS[key][1](self.evaluation, self.scenario.value))
        self.progress.text = f"<span class='hr-job-state'>{key}: starting</span>"

    def _on_cancel(self) -> None:
        # a job that ended just before the click keeps its final state on screen (done, failed)
        if not self.jobs.cancel() and "hr-job-state" not in self.progress.text:
            self.progress.text = "no job running"

    def _show_job(self, job: "_JobView") -> None:
        # the result first, then the state: the page says "done" once the result is on it (each change is a
        # message of its own, applied in order)
        if job.state == "done":
            self._show_job_result(job)
        pct = int(round(100 * job.fraction))
        self.progress.text = (f"<span class='hr-job-state'>{job.name}: {job.state}</span> ({job.seconds:.1f} s)"
                              f"<br><progress max='100' value='{pct}' style='width:300px'></progress>"
                              f"<br>{html.escape(job.text)}")

    def _show_job_result(self, job: "_JobView") -> None:
        r = job.result
        if isinstance(r, FlightResult):
            data = line_data(r.t, {"flight": r.outputs}, "nonlinear")
            ref = line_data(r.t, {"reference": r.references}, "ref")
            self.job_src.data = {k: data[k] + ref[k] for k in data}
            self.job_fig.title.text = f"nonlinear flight: {r.scenario} ({r.status})"
        elif isinstance(r, FamilyResult):
            first = r.steps[r.deltas[0]]
            ch = next(iter(first))
            runs = {f"{m:.2f} kg": {ch: r.steps[d][ch][ch]} for d, m in zip(r.deltas, r.masses_kg)}
            self.job_src.data = line_data(r.t, runs, "")
            self.job_fig.title.text = f"mass family: {ch} after a unit step on its reference"
        elif isinstance(r, MuSweep):
            self.mu_src.data = dict(xs=[r.omega, r.omega], ys=[r.upper, r.lower], label=["upper", "lower"],
                                    color=["navy", "darkorange"], dash=["solid", "dashed"])
            self.mu_fig.title.text = (f"mu, mass +-{100 * r.mass_range:.0f} %: peak {r.peak_upper:.3g}; stable for "
                                      f"{r.margin_percent:.0f} % (scan {r.exact_margin_percent:.0f} %)")
        elif job.name == "save":
            folder, _ = self._paths()
            self.saved.text = (f"<span class='hr-saved-folder'>saved {html.escape(str(folder))}</span> (gamma "
                               f"{r.gamma:.6g}): <code>helirobust design --config "
                               f"{html.escape(str(folder / 'design.toml'))} --out DIR</code>")


@dataclass(frozen=True)
class _JobView:
    name: str
    state: str
    fraction: float
    text: str
    seconds: float
    result: Any


def _snapshot(job: Job) -> _JobView:
    return _JobView(job.name, job.state, job.fraction, job.text, job.seconds, job.result)


def _step(v: float) -> float:
    """A spinner step of about 5 % of the value, rounded to one significant digit."""
    if not (v > 0 and math.isfinite(v)):
        return 0.1
    return float(f"{0.05 * v:.0e}")


def make_document(services: Services) -> Callable:
    """The Bokeh application function: one :class:`StudioPage` per browser page."""

    def modify(doc) -> None:
        StudioPage(doc, services)

    return modify
