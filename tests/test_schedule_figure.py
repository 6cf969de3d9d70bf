"""The schedule's envelope-flight figure (study.figures.schedule_flights_figure): its figure legend lies inside
the figure at every width a report uses, with the long labels of flights that stopped."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from helirobust import plotting as pl
from helirobust.heli.scenarios import load_scenario
from helirobust.robust.exit_status import ExitStatus
from helirobust.robust.named_signals import named
from helirobust.study.figures import schedule_flights_figure


def _flight(label: str, mass_delta: float, status: ExitStatus, t_end: float):
    """A stand-in for heli.schedule.EnvelopeFlight with the fields the figure reads (a flight of t_end s)."""
    t = np.linspace(0.0, t_end, 200)
    x = np.sin(t / 5.0)
    result = SimpleNamespace(status=status, t=t, deviation=lambda name: x, states={"theta": 0.1 * x},
                             references=named(("u", "v"), np.column_stack([x, 0 * x])),
                             advance_ratio=0.1 + 0.06 * x)     # beyond the model's 0.15 where sin > 5/6
    prediction = {"t": t, "u": x, "v": 0 * x, "theta_abs": 0.1 * x}   # drawn for completed nominal flights
    return SimpleNamespace(label=label, mass_delta=mass_delta, mass_kg=8.2 * (1 + 0.2 * mass_delta),
                           result=result, prediction=prediction)


@pytest.mark.parametrize("width_in", [3.5, 5.3, 7.0, 12.0])
def test_flights_legend_fits_the_figure(width_in, tmp_path):
    # the legend entries of the reproduction's run, where the cruise point alone stops, at the width where the
    # legend was clipped (5.3 in: from 5.25 to 7 in it keeps the columns it was laid out with at 7 in)
    done = ExitStatus.COMPLETED
    flights = [_flight("scheduled", -1.0, done, 62.0), _flight("scheduled", 0.0, done, 62.0),
               _flight("scheduled", 1.0, done, 62.0), _flight("0 m/s point alone", 0.0, done, 62.0),
               _flight("18 m/s point alone", 0.0, ExitStatus.DIVERGED, 61.5)]
    fig = schedule_flights_figure(flights, load_scenario("accelerate"))
    pl.fit_width(fig, width_in)
    fig.canvas.draw()
    box = fig.bbox
    (legend,) = fig.legends
    extent = legend.get_window_extent()
    # inside the figure, with 5 % to spare: text drawn at the files' 200 dpi is a little wider than at 100
    assert extent.x0 >= box.x0 and extent.x1 <= box.x1 and extent.width <= 0.95 * box.width, (extent, box)
    assert "18 m/s point alone\n(diverged at 61.5 s)" in [t.get_text() for t in legend.get_texts()]
    assert "0 m/s point alone (linear)" in [t.get_text() for t in legend.get_texts()]
    # the stretch after the stopped flight hatched, the advance ratio beyond the model's validity shaded
    texts = [t.get_text() for t in legend.get_texts()]
    assert "not flown: after a flight stopped" in texts and "a flight's advance ratio beyond the model's 0.15" in texts
