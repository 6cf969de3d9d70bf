"""The design and its baselines on several uncertain parameters at once (heli.multi_parameter_robustness) and the
report's table of it (study.sections.multi_parameter_blocks)."""

from __future__ import annotations

import numpy as np
import pytest

from helirobust.heli.design import load_design
from helirobust.report import Table
from helirobust.study.sections import multi_parameter_blocks


@pytest.mark.slow
def test_every_controller_gets_robust_stability_performance_and_the_worst_case_flight(quick_hover_design):
    from helirobust.heli.multi_parameter_robustness import multi_parameter_analysis

    loaded = load_design(quick_hover_design)
    mp = multi_parameter_analysis(loaded, rng=np.random.default_rng(0), quick=True,
                                  parameters={"mass.m": 0.2, "inertia.I_xx": 0.2})
    s = mp.summary()
    assert [c["name"] for c in s["controllers"]][:1] == ["hinf"] and len(s["controllers"]) >= 2
    for c in s["controllers"]:
        rs, rp = c["robust_stability"], c["robust_performance"]
        assert rs["peak_lower"] <= rs["peak_upper"] * (1 + 1e-9)
        # main loop theorem (Skogestad & Postlethwaite Sec. 8.10): robust stability is the Delta block of the
        # robust-performance problem, so its mu never exceeds the robust-performance mu
        assert rs["peak_lower"] <= rp["peak_upper"] * (1 + 1e-6)
        assert all(-1.0 <= d <= 1.0 for d in c["worst_deltas"].values()) and c["delay_margin_s"] > 0
    flown = s["controllers"][0]["flights"]
    assert flown and flown[0]["label"] == "hinf at the hinf worst case" and flown[0]["status"]


def _summary(margins):
    ctrl = [{"name": n, "order": 4, "robust_stability": {"peak_upper": 1 / m, "peak_lower": 0.9 / m,
                                                          "peak_frequency_rad_s": 2.0, "margin": m, "holds": m > 1},
             "robust_performance": {"peak_upper": 1.5, "peak_lower": 1.4}, "delay_margin_s": 0.2,
             "worst_deltas": {"mass": 1.0}, "flights": [
                 {"label": f"{n} at the hinf worst case", "deltas": {"mass": 1.0}, "servo_wn_rad_s": 25.2,
                  "status": "completed", "max_tracking_error": {"theta": 0.05},
                  "saturated_fraction": {"delta_a": 0.0}}]}
            for n, m in zip(("hinf", "lqi", "pid"), margins)]
    from helirobust.heli.airframe import load_airframe
    from helirobust.heli.uncertain_parameters import uncertain_parameters
    from helirobust.heli.uncertain_plant import unmodelled_dynamics_weight

    af = load_airframe("xcell60")   # the plant record as MultiUncertainPlant.describe writes it
    plant = {"parameters": [p.describe() for p in uncertain_parameters(af, {"mass.m": 0.2})],
             "unmodelled": unmodelled_dynamics_weight(af).describe()}
    return {"multi_parameter": {"plant": plant, "level": 0.78, "scenario": "hover-small", "controllers": ctrl}}


def test_the_report_shows_the_table_and_the_flights_and_says_whether_controllers_differ():
    table, flights = multi_parameter_blocks(_summary((0.95, 1.11, 0.64)), "hover")
    assert isinstance(table, Table) and isinstance(flights, Table)
    assert [r[0] for r in table.rows] == ["hinf", "lqi", "pid"] and "95 %" in table.rows[0][4]
    assert "separates the controllers" in table.notes and "`mass.m` ±20 %" in table.notes
    assert "servo bandwidth ±30 % covered" in table.notes
    assert flights.rows[0][0] == "hinf at the hinf worst case" and flights.rows[0][3] == "completed"
    alike, _ = multi_parameter_blocks(_summary((1.0, 1.0, 1.0)), "hover")
    assert "alike" in alike.notes
    # without the analysis, a note says how to run it
    (note,) = multi_parameter_blocks({"multi_parameter": None}, "hover")
    assert "--multi-parameter" in note.text


def test_a_default_run_without_the_baselines_robust_performance_says_so():
    s = _summary((0.95, 1.11, 0.64))
    for c in s["multi_parameter"]["controllers"][1:]:
        c["robust_performance"] = None      # what multi_parameter_analysis(baseline_performance=False) writes
    table, _ = multi_parameter_blocks(s, "hover")
    assert [r[5] for r in table.rows] == ["1.5 / 1.4", "not computed", "not computed"]
    assert "not computed in a default run" in table.notes and "--multi-parameter" in table.notes
