"""The study's figure glue: validity shading and stop hatching of runs, the reduction and disk-margin figures."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from helirobust.robust.exit_status import ExitStatus  # noqa: E402
from helirobust.study import figures  # noqa: E402


def _run(kind, t_end, status="completed", theta_peak=0.1):
    t = np.linspace(0.0, t_end, int(round(t_end / 0.1)) + 1)
    return SimpleNamespace(kind=kind, t=t, status=ExitStatus(status), completed=status == "completed",
                           outputs={"theta": theta_peak * np.sin(t)}, references={"theta": 0.0 * t},
                           output_disturbances={}, trim_states={}, trim_inputs={})


def _scenario(duration):
    return SimpleNamespace(references_absolute=False, duration_s=duration, disturbances=(),
                           step_times=lambda: (0.0, 5.0))


def _spans(fig):
    ax = fig.axes[0]
    return {p.get_label(): p for p in ax.patches}


def test_a_nonlinear_flight_that_stops_is_hatched_from_its_exit_to_the_end():
    # the linear run covers the scenario's 10 s; the nonlinear flight stops at 8.3 s on leaving validity
    lin, nl = _run("linear", 10.0), _run("nonlinear", 8.3, "left_validity")
    fig = figures.runs_figure((("linear", lin), ("nonlinear", nl)), ("theta",), _scenario(10.0))
    spans = _spans(fig)
    label = "nonlinear: stopped at 8.30 s (left the model's validity)"
    assert label in spans
    r = spans[label]
    assert r.get_x() == pytest.approx(8.3) and r.get_x() + r.get_width() == pytest.approx(10.0)
    assert spans[label].get_hatch() == "///"
    assert fig.axes[0].get_xlim()[1] == pytest.approx(10.0)


def test_a_flight_that_stops_alone_still_shows_the_stretch_it_did_not_fly():
    # only the nonlinear run: the figure runs to the scenario's end so that the hatched stretch is visible
    fig = figures.runs_figure((("nonlinear", _run("nonlinear", 4.0, "diverged")),), ("theta",), _scenario(10.0))
    assert "nonlinear: stopped at 4.00 s (diverged)" in _spans(fig)
    assert fig.axes[0].get_xlim()[1] == pytest.approx(10.0)


def test_small_angle_shading_is_for_linear_runs_only():
    # SMALL_ANGLE_RAD is 0.5 rad: a 0.8 rad swing is outside the linearization, not outside the 6-DOF model
    lin, nl = _run("linear", 10.0, theta_peak=0.8), _run("nonlinear", 10.0, theta_peak=0.8)
    assert figures.validity_spans(lin, None, "x")
    assert figures.validity_spans(nl, None, "x") == ()
    assert figures.run_spans("nonlinear", nl, None, 10.0) == ()     # completed, inside: nothing drawn
