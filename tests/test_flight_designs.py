"""The flight designs judged from their exported design folders, on the nonlinear helicopter at nominal mass
and at -20 % and +20 % (re-trimmed): the criteria of the flight designs (docs/designs.md, "Flight designs").

Behaviour, not today's numbers: each test states a requirement and flies or analyses the exported controller.
"""

from __future__ import annotations

import json
from pathlib import Path

import control
import numpy as np
import pytest

from helirobust.heli.airframe import load_airframe
from helirobust.heli.design import load_design, load_design_config, run_design, write_design
from helirobust.heli.flight import LoopController, simulate_nonlinear
from helirobust.heli.flight.criteria import held_loop, model_at_mass, output_feedback
from helirobust.heli.flight.velocity_hold import VelocityHold
from helirobust.heli.scenarios import Disturbance, NoiseSpec, Reference, Scenario, load_scenario
from helirobust.heli.signals import NONLINEAR_STATES
from helirobust.heli.trim import trim
from helirobust.robust.margins import loop_at_a_time, multiloop_disk_margin
from helirobust.robust.recovery import recovery_metrics
from helirobust.robust.step_metrics import step_metrics

MASS_FRACTIONS = (1.0, 0.8, 1.2)   # nominal, -20 %, +20 %


HOVER_FLIGHT = ("hover-velocity", "hover-attitude")   # the hover flight designs


@pytest.fixture(scope="module")
def flight_designs(tmp_path_factory):
    """Preset name -> its exported design folder, read back (each preset synthesized once per module)."""
    cache = {}

    def get(name):
        if name not in cache:
            out = tmp_path_factory.mktemp("designs") / name
            write_design(run_design(load_design_config(name)), out)
            cache[name] = load_design(out)
        return cache[name]
    return get


@pytest.fixture(scope="module")
def hover_velocity(flight_designs):
    return flight_designs("hover-velocity")


@pytest.fixture(scope="module")
def hover_attitude(flight_designs):
    return flight_designs("hover-attitude")


@pytest.fixture(scope="module")
def hover_paper(flight_designs):
    return flight_designs("hover")


def _fly(design, scenario, fraction, *, seed=0, noise=True, **kw):
    """The exported controller flown at ``fraction`` of the mass (re-trimmed), with the design's velocity hold
    (design.json's ``velocity_hold``) unless ``kw`` names another."""
    af0 = load_airframe("xcell60")
    af = af0.with_mass(af0.mass.m * fraction)
    kw.setdefault("velocity_hold", VelocityHold.from_summary(design.summary.get("velocity_hold")))
    return simulate_nonlinear(af, scenario, [LoopController(design.controller, name="K")],
                              trim_point=trim(af, speed=design.config.plant.speed),
                              rng=np.random.default_rng(seed), heading_heave=False, noise=noise, **kw)


def _deviation(res, ch):
    return np.asarray(res.states[ch]) - res.trim.x[NONLINEAR_STATES.index(ch)]


@pytest.mark.parametrize("name", HOVER_FLIGHT)
def test_exported_poles_flag_the_paper_design_and_clear_the_flight_design(flight_designs, hover_paper, name):
    """No flight design keeps an open-loop pole with zeta < 0.5; the paper's S/KS hover design keeps all eight
    of its plant's poles (the cancellation the pole table is there to show)."""
    fl = json.loads((Path(flight_designs(name).directory) / "design.json").read_text())
    kept = fl["closed_loop_poles"]["open_loop_kept"]
    assert [p for p in kept if p["zeta"] < 0.5] == []
    paper = hover_paper.summary["closed_loop_poles"]
    assert len(paper["open_loop_kept"]) == len(paper["open_loop_poles"]) == 8
    assert min(p["zeta"] for p in paper["open_loop_kept"]) < 0.2   # the 0.16 rad/s mode, zeta 0.10


@pytest.mark.parametrize("control_input", ["delta_c", "delta_a"])
@pytest.mark.parametrize("fraction", MASS_FRACTIONS)
@pytest.mark.parametrize("name", HOVER_FLIGHT)
def test_cyclic_input_disturbance_is_rejected(flight_designs, name, control_input, fraction):
    """A 0.01 rad step on each cyclic in hover: attitude peak <= 0.05 rad, back within 10 % of the peak in 5 s."""
    sc = Scenario(name="cyclic-step", description="", flight="hover", duration_s=12.0, dt_s=0.01, references=(),
                  disturbances=(Disturbance(control_input, 1.0, 0.01, entry="input"),), noise=NoiseSpec())
    res = _fly(flight_designs(name), sc, fraction, noise=False)
    assert res.status.name == "COMPLETED"
    for ch in ("phi", "theta"):
        m = recovery_metrics(res.t, _deviation(res, ch), 1.0)
        assert m.peak <= 0.05
        assert m.recovery_time_s <= 5.0


def _step_end_errors(design, fraction, channels, **kw):
    """Fly hover-velocity-small (the velocity-command version of hover-small, with its sensor noise): the exit
    status and, per reference step of ``channels``, |error| / |step| at its end (mean of the true state over the
    last 0.5 s of the step: the sensor noise makes a single sample wander by several percent of a step). A step
    ends at the next step of its channel or at the first disturbance. ``kw`` goes to simulate_nonlinear
    (e.g. a sensor delay)."""
    sc = load_scenario("hover-velocity-small")
    res = _fly(design, sc, fraction, **kw)
    first_disturbance = min(d.time_s for d in sc.disturbances)
    errors = {}
    for ref in sc.references:
        if ref.channel not in channels:
            continue
        x = _deviation(res, ref.channel)
        ends = [min(t, first_disturbance) for t in list(ref.times_s[1:]) + [first_disturbance]]
        prev = 0.0
        for t0, t_end, value in zip(ref.times_s, ends, ref.values):
            assert t_end - t0 >= 9.0   # the scenario holds every step 9 s before the next event
            win = (res.t >= t_end - 0.5) & (res.t < t_end)   # as the criteria: the next step is not in it
            errors[f"{ref.channel}@{t0:g}"] = abs(np.mean(x[win]) - value) / abs(value - prev)
            prev = value
    return res.status.name, errors


@pytest.mark.parametrize("fraction", MASS_FRACTIONS)
def test_velocity_and_heading_steps_end_within_ten_percent(hover_velocity, fraction):
    """hover-velocity-small completes and every velocity and heading step ends within 10 % of its size."""
    status, errors = _step_end_errors(hover_velocity, fraction, ("u", "v", "psi"))
    assert status == "COMPLETED"
    assert len(errors) == 9
    assert max(errors.values()) <= 0.10, errors


@pytest.mark.xfail(strict=True, reason="known gap: the first height step ends 11 % off: 2 s after the 0.4 rad "
                                       "heading step, which the nonlinear helicopter couples into its height, "
                                       "plus the wander of the 0.1 m height noise")
def test_height_steps_end_within_ten_percent(hover_velocity):
    status, errors = _step_end_errors(hover_velocity, 1.0, ("z",))
    assert status == "COMPLETED"
    assert len(errors) == 3
    assert max(errors.values()) <= 0.10, errors


@pytest.mark.parametrize("fraction", MASS_FRACTIONS)
def test_attitude_design_flies_hover_small(hover_attitude, fraction):
    """hover-small (attitude steps of 0.05 rad, output disturbances, sensor noise) completes, and the attitude
    steps judged before its first disturbance end within 10 % of their size (mean of the true angle over the
    last 0.5 s)."""
    sc = load_scenario("hover-small")
    res = _fly(hover_attitude, sc, fraction)
    assert res.status.name == "COMPLETED"
    first_disturbance = min(d.time_s for d in sc.disturbances)
    judged = 0
    for ref in sc.references:
        t0, value = ref.times_s[0], ref.values[0]
        assert t0 < first_disturbance
        win = (res.t > first_disturbance - 0.5) & (res.t <= first_disturbance)
        assert abs(np.mean(_deviation(res, ref.channel)[win]) - value) <= 0.10 * abs(value), ref.channel
        judged += 1
    assert judged == 2


@pytest.mark.parametrize("fraction", MASS_FRACTIONS)
@pytest.mark.parametrize("channel", ["theta", "phi"])
def test_attitude_steps_match_table_1_of_the_paper(hover_attitude, channel, fraction):
    """A 0.05 rad attitude step alone, no noise: rise time (10-90 %) at most 1.75 s and overshoot at most 14 %,
    the paper's hover design in its Table 1 (theta and phi)."""
    sc = Scenario(name="step", description="", flight="hover", duration_s=11.0, dt_s=0.01,
                  references=(Reference(channel, (1.0,), (0.05,)),), disturbances=(), noise=NoiseSpec())
    res = _fly(hover_attitude, sc, fraction, noise=False)
    assert res.status.name == "COMPLETED"
    m = step_metrics(res.t, _deviation(res, channel), t0=1.0, y0=0.0, y_final_ref=0.05, t_end=11.0)
    assert m.rise_time_s <= 1.75
    assert m.overshoot_pct <= 14.0


def _pulse(design, channel, fraction, **kw):
    """The drift manoeuvre of the criteria: 0.05 rad on ``channel`` from 1 s for DRIFT_PULSE_S, then the stick
    centred for DRIFT_SETTLE_S, no noise; the horizontal speed (body u, v) over time."""
    from helirobust.heli.flight.criteria import DRIFT_PULSE_S, DRIFT_SETTLE_S
    t_off = 1.0 + DRIFT_PULSE_S
    sc = Scenario(name="pulse", description="", flight="hover", duration_s=t_off + DRIFT_SETTLE_S, dt_s=0.01,
                  references=(Reference(channel, (1.0, t_off), (0.05, 0.0)),), disturbances=(), noise=NoiseSpec())
    res = _fly(design, sc, fraction, noise=False, **kw)
    assert res.status.name == "COMPLETED"
    return res.t, np.hypot(_deviation(res, "u"), _deviation(res, "v"))


@pytest.mark.parametrize("fraction", MASS_FRACTIONS)
@pytest.mark.parametrize("channel", ["theta", "phi"])
def test_attitude_design_does_not_drift_after_a_manoeuvre(hover_attitude, channel, fraction):
    """A 0.05 rad attitude command held 3 s, then the stick centred: 20 s later the horizontal speed it built is
    back within 20 % of its peak (mean over the last 0.5 s). The design's velocity hold brakes it."""
    t, speed = _pulse(hover_attitude, channel, fraction)
    assert np.mean(speed[t > t[-1] - 0.5]) <= 0.2 * speed.max()


@pytest.mark.parametrize("channel", ["theta", "phi"])
def test_without_its_velocity_hold_the_attitude_design_drifts(hover_attitude, channel):
    """The same manoeuvre with the hold switched off: the speed decays only through the airframe's drag and is
    still above 20 % of its peak (the attitude controller alone does not hold the velocity), and the hold is
    what the exported design carries (an outer loop well below the 1 s attitude loop)."""
    hold = VelocityHold.from_summary(hover_attitude.summary["velocity_hold"])
    assert hold is not None and {(a.attitude, a.velocity) for a in hold.axes} == {("theta", "u"), ("phi", "v")}
    assert 0.1 <= hold.bandwidth_rad_s <= 0.4
    t, speed = _pulse(hover_attitude, channel, 1.0, velocity_hold=None)
    assert np.mean(speed[t > t[-1] - 0.5]) > 0.2 * speed.max()


def test_the_velocity_hold_brakes_with_the_attitude_that_decelerates(hover_attitude):
    """While the stick is centred after a pitch-up command (nose up: the helicopter flies backwards, u < 0)
    the hold commands nose down (theta below trim) until the speed is gone: the sign comes from the model's
    gravity term, u' = -g theta."""
    from helirobust.heli.flight.criteria import DRIFT_PULSE_S
    t_off = 1.0 + DRIFT_PULSE_S
    sc = Scenario(name="pulse", description="", flight="hover", duration_s=t_off + 6.0, dt_s=0.01,
                  references=(Reference("theta", (1.0, t_off), (0.05, 0.0)),), disturbances=(), noise=NoiseSpec())
    res = _fly(hover_attitude, sc, 1.0, noise=False)
    u, theta = _deviation(res, "u"), _deviation(res, "theta")
    k = np.searchsorted(res.t, t_off)
    assert u[k] < -0.5                              # the command built a backward speed
    after = slice(k + 200, k + 400)                 # 2-4 s after the stick was centred
    assert np.all(theta[after] < -0.005)            # braking: nose down
    assert abs(u[-1]) < 0.5 * abs(u[k])


def _loop(design, fraction):
    """The exported controller closed on the design model (``fraction`` 1: the exported model itself) or on the
    design model re-linearized at ``fraction`` of the mass (re-trimmed)."""
    af = load_airframe(design.config.plant.airframe)
    model = None if fraction == 1.0 else model_at_mass(design, af.mass.m * fraction)
    return output_feedback(design, model)


def test_relinearized_model_at_the_design_mass_is_the_exported_model(hover_velocity):
    """Re-linearizing at the design's own mass reproduces the exported model.json (so the other masses differ
    from it by the mass alone), and +20 % of mass changes the model."""
    af = load_airframe("xcell60")
    G1 = model_at_mass(hover_velocity, af.mass.m)
    assert list(G1.output_labels) == list(hover_velocity.model.output_labels)
    np.testing.assert_allclose(np.asarray(G1.A), np.asarray(hover_velocity.model.A), atol=1e-9)
    np.testing.assert_allclose(np.asarray(G1.B), np.asarray(hover_velocity.model.B), atol=1e-9)
    G2 = model_at_mass(hover_velocity, af.mass.m * 1.2)
    assert np.max(np.abs(np.asarray(G2.A) - np.asarray(G1.A))) > 1e-3


@pytest.mark.parametrize("fraction", MASS_FRACTIONS)
@pytest.mark.parametrize("name", HOVER_FLIGHT)
def test_no_lightly_damped_plant_pole_is_kept_at_any_mass(flight_designs, name, fraction):
    """Closed on the model at each mass, no plant pole with zeta < 0.5 reappears in the closed loop (within the
    pole table's relative distance 1e-6)."""
    from helirobust.robust.pole_table import pole_table
    Gy, Ky = _loop(flight_designs(name), fraction)
    cl = control.feedback(Gy, Ky, sign=+1)
    table = pole_table(np.linalg.eigvals(np.asarray(cl.A)), np.linalg.eigvals(np.asarray(Gy.A)))
    assert table.kept_below(0.5) == ()


def _held(design, fraction):
    """The loop of :func:`_loop` with the design's velocity hold engaged (the outer velocity loop closed)."""
    Gy, Ky = _loop(design, fraction)
    return Gy, held_loop(Ky, VelocityHold.from_summary(design.summary["velocity_hold"]))


@pytest.mark.parametrize("fraction", MASS_FRACTIONS)
@pytest.mark.parametrize("name, held", [("hover-velocity", False), ("hover-attitude", False),
                                        ("hover-attitude", True)])
def test_loop_at_a_time_margins_at_the_plant_input(flight_designs, name, held, fraction):
    """Gain margin >= 6 dB and phase margin >= 45 deg at each control, the others closed, at every mass; for
    the attitude design also with its velocity hold engaged."""
    Gy, Ky = (_held if held else _loop)(flight_designs(name), fraction)
    assert np.max(np.linalg.eigvals(np.asarray(control.feedback(Gy, Ky, sign=+1).A)).real) < 0
    for lm in loop_at_a_time(Gy, Ky, location="input", sign=+1):
        assert lm.classical.gain_margin_db >= 6.0, lm.channel
        assert lm.classical.phase_margin_deg >= 45.0, lm.channel


@pytest.mark.slow
@pytest.mark.parametrize("name, location", [("hover-velocity", "input"), ("hover-velocity", "output"),
                                            ("hover-attitude", "input"), ("hover-attitude", "output"),
                                            ("hover-attitude-held", "input"), ("hover-attitude-held", "output")])
@pytest.mark.parametrize("fraction", MASS_FRACTIONS)
def test_multiloop_disk_margin(flight_designs, name, location, fraction):
    """Simultaneous independent perturbations of every channel: disk margin alpha >= 0.4 (Seiler, Packard &
    Gahinet 2020), at the plant input and output, at every mass (``-held``: the velocity hold engaged)."""
    held = name.endswith("-held")
    Gy, Ky = (_held if held else _loop)(flight_designs(name.removesuffix("-held")), fraction)
    assert multiloop_disk_margin(Gy, Ky, location=location, sign=+1).disk.alpha >= 0.4


@pytest.mark.parametrize("fraction", MASS_FRACTIONS)
@pytest.mark.parametrize("name", HOVER_FLIGHT)
def test_a_20_ms_delay_is_tolerated(flight_designs, name, fraction):
    """The loop stays stable with a 20 ms delay on every measurement (5th-order Pade, Franklin, Powell &
    Workman, Digital Control, Sec. 4.3), at every mass; the attitude design's with its velocity hold engaged
    too."""
    loops = [_loop(flight_designs(name), fraction)]
    if name == "hover-attitude":
        loops.append(_held(flight_designs(name), fraction))
    for Gy, Ky in loops:
        _stable_with_delay(Gy, Ky)


def _stable_with_delay(Gy, Ky):
    num, den = control.pade(0.02, 5)
    delay = control.append(*[control.ss(control.tf(num, den))] * Gy.noutputs)
    for loop in (Gy, delay * Gy):
        cl = control.feedback(loop, Ky, sign=+1)
        assert np.max(np.linalg.eigvals(np.asarray(cl.A)).real) < 0


@pytest.mark.parametrize("fraction", MASS_FRACTIONS)
def test_hover_velocity_flies_its_scenario_with_a_20_ms_sensor_delay(hover_velocity, fraction):
    """The 20 ms delay inside the nonlinear loop (every measurement two 100 Hz samples late): the velocity
    scenario still completes and the velocity and heading steps still end within 10 %."""
    status, errors = _step_end_errors(hover_velocity, fraction, ("u", "v", "psi"), sensor_delay_s=0.02)
    assert status == "COMPLETED"
    assert max(errors.values()) <= 0.10, errors


# --- forward-velocity: the forward-flight (12 m/s) velocity design, judged by helirobust.heli.flight.criteria
# (the same measurements as above, at the design's trim speed, each at the three masses).

@pytest.fixture(scope="module")
def forward_criteria(tmp_path_factory):
    from helirobust.heli.flight.criteria import flight_criteria
    out = tmp_path_factory.mktemp("designs") / "forward-velocity"
    write_design(run_design(load_design_config("forward-velocity")), out)
    design = load_design(out)
    assert design.config.plant.speed >= 10.0 and design.config.plant.speed <= 15.0   # the 10-15 m/s
    return flight_criteria(design, load_scenario("forward-velocity-small"), mass_fractions=MASS_FRACTIONS)


@pytest.mark.slow
def test_forward_flight_keeps_no_lightly_damped_plant_pole(forward_criteria):
    assert forward_criteria.kept_lightly_damped == ()


@pytest.mark.slow
def test_forward_flight_cyclic_input_disturbance_is_rejected(forward_criteria):
    """A 0.01 rad step on each cyclic at 12 m/s, every mass: attitude peak <= 0.05 rad, back in 5 s."""
    for m in forward_criteria.masses:
        for control_input, att in m.disturbance.items():
            for ch, v in att.items():
                assert v["status"] == "completed"
                assert v["peak"] <= 0.05, (m.mass_fraction, control_input, ch, v)
                assert v["recovery_time_s"] <= 5.0, (m.mass_fraction, control_input, ch, v)


@pytest.mark.slow
def test_forward_flight_scenario_completes_at_every_mass(forward_criteria):
    assert [m.tracking_status for m in forward_criteria.masses] == ["completed"] * len(MASS_FRACTIONS)


@pytest.mark.slow
def test_forward_flight_steps_end_within_ten_percent(forward_criteria):
    """Every reference step of forward-velocity-small, the ones 2-3 s after another channel's step included (a
    v step yaws the heading, a height step pulls the speed), ends within 10 % of its size at every mass."""
    for m in forward_criteria.masses:
        assert m.worst_step_error <= 0.10, (m.mass_fraction, m.tracking_errors)


@pytest.mark.slow
def test_forward_flight_loop_at_a_time_margins(forward_criteria):
    """GM >= 6 dB and PM >= 45 deg at each control, on the design model and re-linearized at each mass."""
    for ch, v in forward_criteria.loop_margins.items():
        assert v["gain_margin_db"] >= 6.0, ch
        assert v["phase_margin_deg"] >= 45.0, ch
    for m in forward_criteria.masses:
        assert m.loop.passed()["loop_at_a_time_margins"], (m.mass_fraction, m.loop.loop_margins)


@pytest.mark.slow
def test_forward_flight_input_disk_margin(forward_criteria):
    assert forward_criteria.disk_alpha_input >= 0.4


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known gap: alpha is about 0.32 at the plant output (0.58 at the input): "
                                       "the INS speed, AHRS pitch and IMU pitch rate perturbed together")
def test_forward_flight_output_disk_margin(forward_criteria):
    assert forward_criteria.disk_alpha_output >= 0.4


@pytest.mark.slow
def test_forward_flight_tolerates_a_20_ms_delay(forward_criteria):
    """20 ms on every measurement: the linear loop stays stable (design model and every mass), and the tracking
    scenario flown on the nonlinear helicopter with that delay completes at every mass with its step end errors
    within 2 points of percent of the undelayed flight's."""
    assert forward_criteria.delay_s == 0.02 and forward_criteria.delay_stable
    for m in forward_criteria.masses:
        assert m.loop.delay_stable, m.mass_fraction
        assert m.delayed_status == "completed", m.mass_fraction
        assert m.delayed_worst_step_error <= m.worst_step_error + 0.02, m.mass_fraction


def test_criteria_report_the_loop_at_every_mass_relinearized(hover_velocity):
    """``flight_criteria`` measures the loop criteria on the design model and on the model re-linearized at each
    mass, with the same margins as the controller closed on those models here; a velocity design has no Table 1
    attitude steps and no drift manoeuvre; the flights' sensor delay is none (the preset names none)."""
    from helirobust.heli.flight.criteria import flight_criteria
    fc = flight_criteria(hover_velocity, load_scenario("hover-velocity-small"), mass_fractions=(1.2,),
                         multiloop=False)
    (m,) = fc.masses
    assert m.loop is not None and m.attitude_steps == {}
    assert m.drift == {} and "no_drift" not in fc.passed()   # its stick commands the velocity
    assert fc.sensor_delay == {"seconds": None, "source": "none"}
    Gy, Ky = _loop(hover_velocity, 1.2)
    for lm in loop_at_a_time(Gy, Ky, location="input", sign=+1):
        assert m.loop.loop_margins[lm.channel]["gain_margin_db"] == pytest.approx(lm.classical.gain_margin_db)
    assert "table1" not in fc.passed()
    assert fc.passed()["loop_at_a_time_margins"] == (m.loop.passed()["loop_at_a_time_margins"]
                                                     and all(v["gain_margin_db"] >= 6 and v["phase_margin_deg"] >= 45
                                                             for v in fc.loop_margins.values()))


def test_criteria_check_table_1_for_an_attitude_design(hover_attitude):
    """An attitude design's criteria carry the Table 1 check: the rise time and overshoot of each tracked
    attitude angle, the same numbers as a step flown here."""
    from helirobust.heli.flight.criteria import flight_criteria
    fc = flight_criteria(hover_attitude, load_scenario("hover-small"), mass_fractions=(1.0,), multiloop=False)
    (m,) = fc.masses
    assert set(m.attitude_steps) == {"phi", "theta"}
    sc = Scenario(name="step", description="", flight="hover", duration_s=11.0, dt_s=0.01,
                  references=(Reference("theta", (1.0,), (0.05,)),), disturbances=(), noise=NoiseSpec())
    res = _fly(hover_attitude, sc, 1.0, noise=False)
    rise = step_metrics(res.t, _deviation(res, "theta"), t0=1.0, y0=0.0, y_final_ref=0.05, t_end=11.0).rise_time_s
    assert m.attitude_steps["theta"]["rise_time_s"] == pytest.approx(rise, rel=0.02)
    assert fc.passed()["table1"] == all(v["rise_time_s"] <= 1.75 and v["overshoot_pct"] <= 14.0
                                        for v in m.attitude_steps.values())


def test_criteria_measure_the_drift_of_an_attitude_design(hover_attitude):
    """An attitude design's criteria carry the drift check, with the speeds of the manoeuvre flown here; the
    verdict follows the 20 % limit."""
    from helirobust.heli.flight.criteria import flight_criteria
    fc = flight_criteria(hover_attitude, load_scenario("hover-small"), mass_fractions=(1.0,), multiloop=False)
    (m,) = fc.masses
    assert set(m.drift) == {"phi", "theta"}
    t, speed = _pulse(hover_attitude, "theta", 1.0)
    v = m.drift["theta"]
    assert v["peak_speed_m_s"] == pytest.approx(speed.max(), rel=1e-6) and v["peak_speed_m_s"] > 0.3
    assert v["end_speed_m_s"] == pytest.approx(np.mean(speed[t > t[-1] - 0.5]), rel=1e-6)
    assert fc.passed()["no_drift"] == all(d["speed_ratio"] <= 0.2 for d in m.drift.values())


def test_the_attitude_design_loop_carries_its_hold_and_the_linear_run_says_it_flies_without(hover_attitude):
    """The design's LoopModel carries the hold (so its nonlinear flights fly it); the linear run, which cannot
    switch modes, flies the controller alone and says so in its notes."""
    from helirobust.heli.closed_loop import simulate_linear
    from helirobust.heli.loop_model import loop_from_design
    loop = loop_from_design(hover_attitude)
    assert loop.velocity_hold == VelocityHold.from_summary(hover_attitude.summary["velocity_hold"])
    res = simulate_linear(loop, load_scenario("hover-small"), np.random.default_rng(0), duration_s=2.0)
    assert any("velocity hold" in n for n in res.notes)


def test_loop_criteria_measure_the_hold_engaged_unless_asked_not_to(hover_attitude):
    """The attitude design's loop criteria carry the loop with the hold engaged (its margins those of the
    controller in series with the hold's prefilter, computed here), and leave it out with hold_margins=False;
    a design without a hold has none."""
    from helirobust.heli.flight.criteria import loop_criteria
    lc = loop_criteria(hover_attitude, multiloop=False)
    assert lc.held is not None and lc.held.delay_stable
    Gy, Kh = _held(hover_attitude, 1.0)
    for lm in loop_at_a_time(Gy, Kh, location="input", sign=+1):
        assert lc.held.loop_margins[lm.channel]["gain_margin_db"] == pytest.approx(lm.classical.gain_margin_db)
    assert lc.summary()["velocity_hold_engaged"]["delay_stable"] is True
    assert loop_criteria(hover_attitude, multiloop=False, hold_margins=False).held is None


def test_simulate_flies_a_flight_design_over_the_mass_range(hover_attitude, tmp_path, capsys):
    """`helirobust simulate --nonlinear --deltas` on a design whose model has its servos (issue: "Nonlinear runs
    over the mass range"): the linear mass family has the servos in series like the design model, each delta is
    flown on the re-trimmed nonlinear helicopter with its own history and exit status, and a step back to the
    centre of an axis the velocity hold takes over is not measured as a reference step."""
    from helirobust.cli import main

    out = tmp_path / "run"
    code = main(["simulate", "--design", hover_attitude.directory, "--scenario", "hover-small", "--nonlinear",
                 "--deltas", "1", "--out", str(out), "--json", "--no-figures", "--quiet"])
    stdout, err = capsys.readouterr()
    assert code == 0, err
    m = json.loads(stdout)
    assert m["family"]["delta=1"]["exit_status"] == "completed"       # the linear family member, servos included
    member = m["nonlinear_family"]["delta=1"]
    assert member["exit_status"] == "completed"
    assert member["mass_kg"] == pytest.approx(1.2 * load_airframe("xcell60").mass.m)   # m0 (1 + 0.2 delta)
    assert (out / "nonlinear_delta=1.csv").is_file()
    threshold = hover_attitude.summary["velocity_hold"]["threshold_rad"]
    refs = {r.channel: r for r in load_scenario("hover-small").references}
    handed = 0
    for run in (m["nonlinear"], member):
        for ch in ("theta", "phi"):
            ends = [v for t, v in zip(refs[ch].times_s, refs[ch].values) if t > 0]
            assert len(run[ch]) == len(ends)
            for k, step in run[ch].items():
                centred = abs(ends[int(k)]) <= threshold
                assert ("velocity_hold" in step) == centred, (ch, k, step)
                assert (step["overshoot_pct"] is None) == centred, (ch, k, step)
                handed += centred
    assert handed > 0   # hover-small steps both angles back to the centre: the test sees the handover
