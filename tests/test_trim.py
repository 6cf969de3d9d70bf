"""Trim: equilibrium at every trim point, continuity in speed, limits, errors, validity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from helirobust.errors import InputError, TrimError, UnsupportedError
from helirobust.heli.airframe import load_airframe
from helirobust.heli.model import Environment, rhs, rotor_outputs
from helirobust.heli.signals import INPUTS, NONLINEAR_STATES
from helirobust.heli.trim import MU_VALIDITY, equilibrium_residual, parse_direction, trim

I = {n: i for i, n in enumerate(NONLINEAR_STATES)}
POSITION = [I["x"], I["y"], I["z"]]
NOT_POSITION = [i for i in range(14) if i not in POSITION]


def test_hover_residual_is_below_1e_8(xcell60):
    tp = trim(xcell60)
    # Requirement of the issue: hover residual at most 1e-8 (norm of the scaled rhs).
    assert tp.residual <= 1e-8
    assert tp.speed == 0.0 and tp.climb == 0.0 and tp.within_validity
    assert tuple(tp.states) == NONLINEAR_STATES and tuple(tp.inputs) == INPUTS
    assert tp.x.shape == (14,) and tp.u.shape == (4,)
    assert not tp.x.flags.writeable
    # Hover: zero velocity and rates; the tail-rotor thrust to the left is held by a roll to the right
    # (a clockwise rotor seen from above hovers right side low).
    assert tp.x[[I["u"], I["v"], I["w"], I["p"], I["q"], I["r"]]] == pytest.approx(0.0, abs=1e-12)
    assert tp.states["phi"] > 0 and tp.tail_thrust_N > 0


CONDITIONS = [
    (0.0, "forward", 0.0), (3.0, "forward", 0.0), (10.0, "forward", 0.0), (18.0, "forward", 0.0),
    (10.0, "lateral", 0.0), (8.0, "left", 0.0), (6.0, "backward", 0.0), (10.0, 45.0, 0.0), (7.0, -120.0, 0.0),
    (0.0, "forward", 2.0), (0.0, "forward", -1.0), (10.0, "forward", 3.0), (12.0, "forward", -2.0),
]


@pytest.mark.parametrize("speed, direction, climb", CONDITIONS)
def test_rhs_is_zero_at_every_trim_point(xcell60, speed, direction, climb):
    tp = trim(xcell60, speed, direction, climb)
    xdot = rhs(0.0, tp.x, tp.u, xcell60)
    # Every state but position is at rest (accelerations in m/s^2, rad/s^2; rates in rad/s).
    assert np.max(np.abs(xdot[NOT_POSITION])) < 1e-9
    assert tp.residual < 1e-10
    # Position moves at the commanded velocity: NED (V cos chi, V sin chi, -climb) with heading north.
    chi = math.radians(parse_direction(direction))
    assert xdot[POSITION] == pytest.approx([speed * math.cos(chi), speed * math.sin(chi), -climb], abs=1e-9)
    assert tp.thrust_N == pytest.approx(rotor_outputs(tp.x, tp.u, xcell60).thrust_N)


def test_mass_override(xcell60):
    light, heavy = trim(xcell60), trim(xcell60, mass=9.5)
    assert heavy.mass == 9.5 and light.mass == 8.2
    # Thrust scales with weight (vertical balance T = m g cos(phi) cos(theta) + download, both nearly
    # proportional to m g): the ratio of thrusts is the mass ratio within 1 %.
    assert heavy.thrust_N / light.thrust_N == pytest.approx(9.5 / 8.2, rel=0.01)
    assert heavy.inputs["delta_e"] > light.inputs["delta_e"]
    assert equilibrium_residual(heavy.x, heavy.u, xcell60.with_mass(9.5)) < 1e-10


def test_trim_is_continuous_in_speed(xcell60):
    # Attitude, flapping and controls (the velocities follow the commanded speed by construction).
    def z(v):
        tp = trim(xcell60, v)
        return np.concatenate([tp.x[[I["phi"], I["theta"], I["Bc"], I["Bs"]]], tp.u])

    speeds = np.arange(0.0, 20.01, 1.0)
    Z = np.array([z(v) for v in speeds])
    jumps = np.max(np.abs(np.diff(Z, axis=0)), axis=1)
    k = int(np.argmax(jumps))
    # Continuity: refining the speed step around the largest change by 10 shrinks that change by about 10
    # (Lipschitz); a jump to another solution branch would not shrink.
    assert np.max(np.abs(z(speeds[k] + 0.1) - Z[k])) < 0.2 * jumps[k]
    assert np.max(np.abs(z(speeds[k] + 0.01) - Z[k])) < 0.02 * jumps[k]
    # No step of 1 m/s changes an angle or control by more than 0.04 rad (regression bound: the largest is
    # 0.025 rad of pitch between 19 and 20 m/s).
    assert np.max(jumps) < 0.04


def test_hover_in_wind_equals_flight_in_still_air(xcell60):
    # Galilean invariance: hovering in a 6 m/s wind from the north equals flying forward at 6 m/s in still air.
    still = trim(xcell60, 6.0)
    windy = trim(xcell60, 0.0, env=Environment(wind_ned=(-6.0, 0.0, 0.0)))
    for name in ("phi", "theta", "Bc", "Bs"):
        assert windy.states[name] == pytest.approx(still.states[name], abs=1e-9)
    for name in INPUTS:
        assert windy.inputs[name] == pytest.approx(still.inputs[name], abs=1e-9)
    assert windy.airspeed == pytest.approx(6.0, rel=1e-9)


def test_control_beyond_its_limit_is_named(xcell60):
    # 20 m/s sideways needs more collective than the 0.183 rad limit ([G15] actuators).
    with pytest.raises(TrimError, match=r"delta_e = 0\.\d+ rad is above its upper limit 0\.183"):
        trim(xcell60, 20.0, "lateral")
    tight = xcell60.with_parameter("actuators.delta_p_max", 0.05)
    with pytest.raises(TrimError, match="delta_p .* above its upper limit 0.05"):
        trim(tight)


def test_non_convergence_says_so(xcell60):
    # 22 kg weighs 216 N, a little more than the 213 N C_T_max allows (about 2.6 x the 8.2 kg weight), yet less
    # than the quick check's bound with the fuselage and surfaces' largest forces added: the search runs and fails.
    with pytest.raises(TrimError, match="did not converge for hover.*residual"):
        trim(xcell60, mass=22.0)


# The X-Cell's largest main-rotor thrust in closed form, C_T_max rho pi R^2 (Omega R)^2 ([G15] Table 15.1 values,
# ISA sea level): 0.0055 * 1.225 * pi 0.775^2 * (167 * 0.775)^2 = 212.9 N.
XCELL_T_MAX_N = 0.0055 * 1.225 * math.pi * 0.775 ** 2 * (167.0 * 0.775) ** 2


@pytest.mark.parametrize("mass, fragment", [
    (1e6, "more than 'xcell60' can carry"),
    (30.0, "more than 'xcell60' can carry"),
    (1e-9, "less than 1/100 of the largest thrust"),
    (0.2, "less than 1/100 of the largest thrust"),
])
def test_absurd_mass_is_refused_before_any_search(xcell60, mass, fragment, monkeypatch):
    """Reliability probe (issue 18): a 1e-9 or 1e6 kg airframe used to search for 18-29 s and report a residual
    without naming the mass. Now the check names ``mass.m`` and no model is evaluated."""
    import helirobust.heli.trim as trim_module

    def no_search(*args, **kwargs):
        raise AssertionError("the trim search ran")

    monkeypatch.setattr(trim_module, "_solve", no_search)
    with pytest.raises(TrimError, match="^mass.m: ") as exc:
        trim(xcell60, mass=mass)
    assert fragment in str(exc.value) and f"{XCELL_T_MAX_N:.4g} N" in str(exc.value)
    if mass in (1e6, 1e-9):   # an airframe file with that mass, at speed (where the surfaces add their lift)
        with pytest.raises(TrimError, match="^mass.m: "):
            trim(xcell60.with_mass(mass), 10.0)


def test_weight_check_leaves_the_trimmable_range(xcell60):
    # The trimmable hover masses 0.5-18 kg (the analysis's stable interval is trim-bounded there) pass the check.
    for m in (0.5, 18.0):
        assert trim(xcell60, mass=m).residual <= 1e-8


def test_outside_validity_is_flagged_or_refused(xcell60):
    tp = trim(xcell60, 25.0)
    assert tp.advance_ratio >= MU_VALIDITY
    assert not tp.within_validity and "advance ratio" in tp.validity_note
    with pytest.raises(UnsupportedError, match="advance ratio"):
        trim(xcell60, 25.0, strict=True)
    assert trim(xcell60, 15.0).within_validity


def test_bad_arguments(xcell60):
    with pytest.raises(InputError, match="speed: must be >= 0"):
        trim(xcell60, -1.0)
    # issue 18: 500 m/s is advance ratio 3.9 for the X-Cell (tip speed Omega R ~ 129 m/s): refused before a trim
    with pytest.raises(InputError, match="speed: 500 m/s is advance ratio 3.86"):
        trim(xcell60, 500.0)
    with pytest.raises(InputError, match="speed: must be finite"):
        trim(xcell60, float("nan"))
    with pytest.raises(InputError, match="direction"):
        trim(xcell60, 5.0, "upward")
    with pytest.raises(InputError, match="climb"):
        trim(xcell60, 0.0, climb="fast")
    with pytest.raises(UnsupportedError, match="hover-only identified"):
        trim(load_airframe("r50"))
    with pytest.raises(UnsupportedError, match="hover-only identified"):
        trim(load_airframe("r50"), 5.0)


def test_directions():
    assert parse_direction("forward") == 0.0
    assert parse_direction("lateral") == parse_direction("right") == 90.0
    assert parse_direction("backward") == 180.0
    assert parse_direction("left") == -90.0
    assert parse_direction("30") == 30.0 and parse_direction(-45) == -45.0
    with pytest.raises(InputError):
        parse_direction(float("inf"))


def test_summary_is_json_ready(xcell60):
    from helirobust.fileio import dumps_json

    s = trim(xcell60, 5.0).summary()
    assert set(s) >= {"states", "inputs", "residual", "thrust_N", "speed", "direction_deg", "climb", "mass"}
    assert "u" in dumps_json(s)
