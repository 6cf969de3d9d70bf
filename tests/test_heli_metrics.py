"""Per-scenario step metrics (helirobust.heli.closed_loop_metrics) on closed loops with closed-form responses.

The loop is a pitch double integrator ``theta'' = delta_c`` under ``delta_c = kp (r - theta) - kd q``: the
closed loop ``theta'' + kd theta' + kp theta = kp r`` is second order with ``wn = sqrt(kp)`` and
``zeta = kd / (2 wn)``, whose step response has closed forms (Ogata, Modern Control Engineering, 5th ed.,
Sec. 5-3): overshoot ``exp(-pi zeta / sqrt(1 - zeta^2))``, peak time ``pi / (wn sqrt(1 - zeta^2))``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.optimize

from helirobust.errors import InputError
from helirobust.heli import closed_loop as S
from helirobust.heli import loop_model as LM
from helirobust.heli import closed_loop_metrics as HM
from helirobust.heli.scenarios import Disturbance, Reference, Scenario
from helirobust.robust.exit_status import ExitStatus
from helirobust.robust.plant import named_ss
from helirobust.robust.uncertain import UReal

KP, KD = 4.0, 2.0                      # wn = 2 rad/s, zeta = 0.5
WN, ZETA = math.sqrt(KP), KD / (2.0 * math.sqrt(KP))
WD = WN * math.sqrt(1.0 - ZETA ** 2)


def _unit_step(t):
    """Closed-form unit-step response of the second-order loop (Ogata Eq. 5-22)."""
    return 1.0 - np.exp(-ZETA * WN * t) * (np.cos(WD * t) + ZETA / math.sqrt(1 - ZETA ** 2) * np.sin(WD * t))


def _plant():
    return named_ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), np.zeros((2, 1)), 0,
                    inputs=["delta_c"], outputs=["theta", "q"], states=["theta", "q"], name="G")


def _loop(kp=KP, kd=KD, **kw):
    K = named_ss([], [], [], [[kp, -kd]], 0, inputs=["e_theta", "q"], outputs=["delta_c"], name="K")
    return LM.LoopModel(_plant(), K, **kw)


def _scenario(duration=20.0, disturbances=()):
    # theta steps 0 -> 1 at 1 s and 1 -> 0.5 at 11 s
    return Scenario(name="pitch", description="", flight="hover", duration_s=duration, dt_s=0.01,
                    references=(Reference("theta", (1.0, 11.0), (1.0, 0.5)),), disturbances=tuple(disturbances))


def _rise_time():
    """Second method for the 10-90 % rise time: root finding on the closed form."""
    t10 = scipy.optimize.brentq(lambda t: _unit_step(t) - 0.1, 0.0, 1.0)
    t90 = scipy.optimize.brentq(lambda t: _unit_step(t) - 0.9, 0.0, math.pi / WD)
    return t90 - t10


def _settling_time():
    """Second method for the 2 % settling time: the last crossing of the band, by root finding on the closed
    form between the extrema of the response (which lie at multiples of pi / wd)."""
    last = 0.0
    for k in range(1, 40):
        a, b = k * math.pi / WD, (k + 1) * math.pi / WD
        for level in (0.98, 1.02):
            fa, fb = _unit_step(a) - level, _unit_step(b) - level
            if fa * fb < 0:
                last = max(last, scipy.optimize.brentq(lambda t, lv: _unit_step(t) - lv, a, b, args=(level,)))
    for level in (0.98, 1.02):
        f0, f1 = _unit_step(1e-9) - level, _unit_step(math.pi / WD) - level
        if f0 * f1 < 0:
            last = max(last, scipy.optimize.brentq(lambda t, lv: _unit_step(t) - lv, 1e-9, math.pi / WD,
                                                   args=(level,)))
    return last


def test_second_order_steps_match_closed_forms():
    res = S.simulate_linear(_loop(), _scenario())
    table = HM.metrics_table(res)
    assert table.keys() == (("pitch", "theta", 0), ("pitch", "theta", 1))
    overshoot = 100.0 * math.exp(-math.pi * ZETA / math.sqrt(1 - ZETA ** 2))  # closed form: 16.303 %
    peak = math.pi / WD                                                        # closed form: 1.8138 s
    for k in (0, 1):  # the downward step 1 -> 0.5 is measured like an upward one (normalized response)
        m = table["pitch", "theta", k].metric_values()
        assert m["overshoot_pct"] == pytest.approx(overshoot, abs=0.02)
        assert m["peak_time_s"] == pytest.approx(peak, abs=2e-3)
        assert m["rise_time_s"] == pytest.approx(_rise_time(), abs=2e-3)
        assert m["settling_time_s"] == pytest.approx(_settling_time(), abs=2e-3)
    # steady-state error: r - mean(y) over the window's last 10 %; the loop has unit DC gain, so it is what is
    # left of the transient there (closed form sampled on the grid): step 0 at 9-10 s after the step, step 1
    # (size -0.5) at 8.1-9 s after it
    def y(t):  # superposition of the two steps
        return _unit_step(t - 1.0) - 0.5 * np.where(t >= 11.0, _unit_step(np.maximum(t - 11.0, 0.0)), 0.0)

    sse0 = 1.0 - np.mean(y(np.arange(1000, 1101) * 0.01))
    sse1 = 0.5 - np.mean(y(np.arange(1910, 2001) * 0.01))
    assert table["pitch", "theta", 0].metric_values()["steady_state_error"] == pytest.approx(sse0, rel=1e-4)
    assert table["pitch", "theta", 1].metric_values()["steady_state_error"] == pytest.approx(sse1, rel=1e-4)
    row = table["pitch", "theta", 1]
    assert (row.reference_from, row.reference_to, row.step_size) == (1.0, 0.5, -0.5)
    assert (row.t0_s, row.t_end_s) == (11.0, 20.0)
    # IAE of a unit step, closed form for zeta = 0.5 by quadrature of |1 - y| (second method: scipy.integrate)
    import scipy.integrate

    iae0 = scipy.integrate.quad(lambda t: abs(1 - _unit_step(t)), 0.0, 10.0, limit=200)[0]
    assert table["pitch", "theta", 0].metric_values()["iae"] == pytest.approx(iae0, rel=1e-3)
    assert table["pitch", "theta", 1].metric_values()["iae"] == pytest.approx(0.5 * _iae_tail(9.0), rel=1e-3)


def _iae_tail(T):
    import scipy.integrate

    return scipy.integrate.quad(lambda t: abs(1 - _unit_step(t)), 0.0, T, limit=200)[0]


def test_peak_control_and_saturated_fraction():
    # limits [-0.5, 0.5] rad about a trim input of 0.1 rad: the command may deviate by -0.6 .. +0.4 rad
    lp = _loop(input_limits={"delta_c": (-0.5, 0.5)}, trim_inputs={"delta_c": 0.1})
    res = S.simulate_linear(lp, _scenario())
    rows = HM.metrics_table(res)
    u = res.controls["delta_c"]
    m0, m1 = rows["pitch", "theta", 0].metric_values(), rows["pitch", "theta", 1].metric_values()
    # closed form: at the step the proportional term alone acts, kp * (step) (theta and q still ~ at rest)
    assert m0["peak_control"] == pytest.approx(KP * 1.0, rel=1e-6)
    assert m1["peak_control"] == pytest.approx(KP * 0.5, rel=1e-3)
    # second method: count the window's samples at or beyond the limits directly
    w0 = (res.t >= 1.0 - 1e-9) & (res.t <= 11.0 + 1e-9)
    frac0 = np.mean((u[w0] >= 0.4 - 1e-9) | (u[w0] <= -0.6 + 1e-9))
    assert 0 < frac0 < 1 and m0["saturated_fraction"] == pytest.approx(frac0)
    # the run's own saturation flags say the same over the whole run
    assert res.saturated_fraction["delta_c"] == pytest.approx(np.mean((u + 0.1 > 0.5) | (u + 0.1 < -0.5)))
    # without limits the fraction is undefined, with a reason
    free = HM.metrics_table(S.simulate_linear(_loop(), _scenario()))["pitch", "theta", 0]
    assert math.isnan(free.metric_values()["saturated_fraction"])
    assert "limits" in free.metrics.undefined["saturated_fraction"]


def test_output_disturbance_measured_as_the_paper_output():
    # a persistent 0.1 output disturbance on theta at 15 s: the loop drives theta + d to the reference, so the
    # plant's own theta settles 0.1 below it (closed form of the type-1 loop: y + d -> r)
    res = S.simulate_linear(_loop(), _scenario(duration=30.0, disturbances=(Disturbance("theta", 15.0, 0.1),)))
    paper = HM.metrics_table(res)["pitch", "theta", 1].metric_values()
    true = HM.metrics_table(res, measure="true")["pitch", "theta", 1].metric_values()
    assert abs(paper["steady_state_error"]) < 1e-5
    assert true["steady_state_error"] == pytest.approx(0.1, abs=1e-5)
    with pytest.raises(InputError, match="measure"):
        HM.metrics_table(res, measure="noisy")


def test_disturbance_steps_get_recovery_metrics_not_step_metrics():
    # the output disturbance of the test above: the plant's own theta must move 0.1 to cancel it (type-1 loop,
    # closed form y + d -> r) and stays there, so its peak deviation is at least 0.1 and it never returns to
    # 10 % of it
    res = S.simulate_linear(_loop(), _scenario(duration=30.0, disturbances=(Disturbance("theta", 15.0, 0.1),)))
    d = HM.metrics_json(res)
    assert list(d["theta"]) == ["0", "1"]   # the reference steps only
    (ev,) = d["disturbances"]
    assert (ev["entry"], ev["channel"], ev["size"]) == ("output", "theta", pytest.approx(0.1))
    assert ev["time_s"] == pytest.approx(15.0, abs=0.02)
    theta = ev["response"]["theta"]
    assert theta["peak"] >= 0.1 * (1 - 1e-3)
    assert theta["recovery_time_s"] != theta["recovery_time_s"]   # nan: it never comes back


def test_metrics_json_schema():
    res = S.simulate_linear(_loop(), _scenario())
    d = HM.metrics_json(res)
    assert set(d) == {"theta", "disturbances", "exit_status", "exit_reason"}
    assert d["disturbances"] == []          # reference steps only: no disturbance in this scenario
    assert list(d["theta"]) == ["0", "1"]
    for step in d["theta"].values():
        assert tuple(step) == HM.METRIC_KEYS + ("step_time_s", "step_size")
        assert HM.METRIC_KEYS == ("rise_time_s", "overshoot_pct", "peak_time_s", "settling_time_s",
                                  "steady_state_error", "iae", "peak_control", "saturated_fraction")
    rows = HM.metrics_table(res).rows   # each step says when it happens and how large it is
    assert [d["theta"][str(r.step)]["step_time_s"] for r in rows] == [r.t0_s for r in rows]
    assert d["exit_status"] == "completed"
    rec = HM.metrics_table(res).summary()[0]
    assert {"scenario", "run", "kind", "channel", "step", "t0_s", "t_end_s", "step_size", "complete",
            "undefined"} <= set(rec)


def test_a_step_back_to_the_centre_of_a_held_axis_is_not_measured():
    """With a velocity hold on theta (threshold 0.005 rad), a step whose reference ends at the centre hands the
    axis to the hold: its metrics are undefined and it says why; a step away from the centre keeps its metrics,
    the same numbers as without the hold argument."""
    sc = Scenario(name="pitch", description="", flight="hover", duration_s=20.0, dt_s=0.01,
                  references=(Reference("theta", (1.0, 11.0), (0.05, 0.0)),))
    res = S.simulate_linear(_loop(), sc)
    plain = HM.metrics_json(res)
    held = HM.metrics_json(res, held={"theta": 0.005})
    np.testing.assert_equal(held["theta"]["0"], plain["theta"]["0"])   # 0 -> 0.05: away from the centre
    back = held["theta"]["1"]                                    # 0.05 -> 0: the hold's
    assert back["velocity_hold"] == HM.HOLD_HANDOVER_NOTE
    assert all(math.isnan(back[k]) for k in HM.METRIC_KEYS)
    assert not math.isnan(plain["theta"]["1"]["rise_time_s"])   # measured when nothing holds the axis
    assert back["step_time_s"] == plain["theta"]["1"]["step_time_s"]
    # a step that ends off the centre by more than the threshold stays a reference step
    off = dataclasses.replace(sc, references=(Reference("theta", (1.0, 11.0), (0.05, 0.02)),))
    step = HM.metrics_json(S.simulate_linear(_loop(), off), held={"theta": 0.005})["theta"]["1"]
    assert "velocity_hold" not in step and not math.isnan(step["rise_time_s"])


def test_diverged_run_has_undefined_metrics_with_reasons():
    bad = _loop(kp=-KP)  # positive feedback on theta: theta grows like exp(2 t)
    res = S.simulate_linear(bad, _scenario(), divergence_bound=1e3)
    assert res.status is ExitStatus.DIVERGED
    d = HM.metrics_json(res)
    assert d["exit_status"] == "diverged"
    table = HM.metrics_table(res)
    first = table["pitch", "theta", 0]
    assert not first.metrics.complete
    assert math.isnan(first.metric_values()["steady_state_error"])
    assert "ends" in first.metrics.undefined["steady_state_error"]
    # the second step (at 11 s) lies after the stop: no row for it
    assert table.keys() == (("pitch", "theta", 0),)


def test_family_and_unit_step_tables():
    G = _plant()
    U = G * UReal("gain", 1.0, percent=20)   # an uncertain actuator gain, nominal 1
    lp = _loop(uncertain=U)
    fam = S.simulate_family(lp, _scenario(), deltas=(-1.0, 0.0, 1.0))
    tabs = HM.family_metrics(fam)
    assert list(tabs) == ["delta=-1", "delta=0", "delta=1"]
    # gain 0.8 / 1.2: wn = sqrt(kp g), zeta = kd g / (2 wn); overshoot closed form
    for label, g in (("delta=-1", 0.8), ("delta=1", 1.2)):
        wn = math.sqrt(KP * g)
        z = KD * g / (2 * wn)
        assert tabs[label]["pitch", "theta", 0].metric_values()["overshoot_pct"] == pytest.approx(
            100 * math.exp(-math.pi * z / math.sqrt(1 - z * z)), abs=0.05)
    fj = HM.family_metrics_json(fam)
    assert fj["delta=1"]["deltas"] == {"gain": 1.0}
    np.testing.assert_equal(fj["delta=0"]["theta"], HM.metrics_json(fam.at(0.0))["theta"])  # NaN == NaN here
    with pytest.raises(InputError, match="two rows"):
        HM.metrics_table(fam.results)  # same scenario twice: tabulate the members separately
    steps = HM.unit_step_metrics(S.unit_step_responses(lp, duration_s=10.0))
    assert steps.keys() == (("unit-step-theta", "theta", 0),)
    m = steps["unit-step-theta", "theta", 0].metric_values()
    assert m["overshoot_pct"] == pytest.approx(100.0 * math.exp(-math.pi * ZETA / math.sqrt(1 - ZETA ** 2)), abs=0.02)
    assert m["rise_time_s"] == pytest.approx(_rise_time(), abs=2e-3)
