"""The attitude command, velocity hold (helirobust.heli.flight.velocity_hold): the design-file table, the law
from the model's gravity terms, its linear form, and the kernel's switch against an independent loop."""

from __future__ import annotations

import copy
import math

import control
import numpy as np
import pytest

from helirobust.errors import ConfigError, InputError
from helirobust.heli.design import load_design_config
from helirobust.heli.design.config import parse_design_config
from helirobust.heli.flight import simulate_nonlinear, state_feedback
from helirobust.heli.flight.velocity_hold import (HoldAxis, VelocityHold, VelocityHoldSettings, parse_velocity_hold,
                                                   velocity_hold_law)
from helirobust.heli.scenarios import NoiseSpec, Reference, Scenario

G = 9.81  # m/s^2: the hover gravity terms u' = -g theta, v' = +g phi (Padfield, Helicopter Flight Dynamics, 4.2)


def _hover_like_model():
    """Four states u, v, phi, theta with only the hover gravity terms (and small cross terms to ignore)."""
    names = ["u", "v", "phi", "theta"]
    A = np.zeros((4, 4))
    A[0, 3], A[1, 2] = -G, G           # u' = -g theta, v' = +g phi
    A[0, 2], A[1, 3] = 0.01, -0.02     # cross terms far smaller: not the pairing
    return control.ss(A, np.eye(4), np.eye(4), np.zeros((4, 4)), states=names, inputs=names, outputs=names)


@pytest.mark.parametrize("table, field", [
    ({"threshold_rad": 0.005}, "velocity_hold.bandwidth_rad_s"),
    ({"bandwidth_rad_s": 0.2}, "velocity_hold.threshold_rad"),
    ({"bandwidth_rad_s": -0.2, "threshold_rad": 0.005}, "velocity_hold.bandwidth_rad_s"),
    ({"bandwidth_rad_s": 0.2, "threshold_rad": 0.5}, "velocity_hold.threshold_rad"),
    ({"bandwidth_rad_s": 0.2, "threshold_rad": 0.005, "filter_s": -1.0}, "velocity_hold.filter_s"),
    ({"bandwidth_rad_s": 0.2, "threshold_rad": 0.005, "washout_rad_s": 0.05}, "velocity_hold.washout_rad_s"),
    ({"bandwidth_rad_s": 0.2, "threshold_rad": 0.005, "gain": 1.0}, "velocity_hold.gain"),
    ({"bandwidth_rad_s": "fast", "threshold_rad": 0.005}, "velocity_hold.bandwidth_rad_s"),
])
def test_bad_tables_name_the_field(table, field):
    with pytest.raises(ConfigError) as exc:
        parse_velocity_hold(table, "design.toml")
    assert exc.value.field == field


def test_a_velocity_design_cannot_have_a_hold():
    """The hold brakes with the attitude reference: a design that tracks no attitude angle is refused."""
    raw = copy.deepcopy(load_design_config("hover-velocity").raw)
    raw["velocity_hold"] = {"bandwidth_rad_s": 0.2, "threshold_rad": 0.005}
    with pytest.raises(ConfigError) as exc:
        parse_design_config(raw, source="x.toml")
    assert exc.value.field == "velocity_hold"


def test_the_hover_attitude_preset_round_trips_its_hold():
    c = load_design_config("hover-attitude")
    assert c.velocity_hold is not None
    again = parse_design_config(c.to_dict(), source="again.toml")
    assert again.velocity_hold == c.velocity_hold


def test_law_pairs_each_attitude_with_the_velocity_gravity_drives():
    """theta brakes u and phi brakes v, each with gain -bandwidth / (dv'/da): +bw/g for theta, -bw/g for phi
    (closed form from the gravity terms), so that with the attitude following its reference v' = -bw v."""
    hold = velocity_hold_law(VelocityHoldSettings(0.2, 0.005, 0.5), _hover_like_model(), ("phi", "theta", "z"))
    axes = {a.attitude: a for a in hold.axes}
    assert (axes["theta"].velocity, axes["phi"].velocity) == ("u", "v")
    assert axes["theta"].gain == pytest.approx(0.2 / G, rel=1e-12)
    assert axes["phi"].gain == pytest.approx(-0.2 / G, rel=1e-12)
    # closing the ideal outer loop on the model: the velocity pole at -bandwidth
    for a in hold.axes:
        assert a.gravity_term * a.gain == pytest.approx(-0.2, rel=1e-12)


def test_law_refuses_a_model_without_gravity_coupling():
    M = _hover_like_model()
    A = np.zeros((4, 4))
    flat = control.ss(A, np.eye(4), np.eye(4), np.zeros((4, 4)), states=list(M.state_labels),
                      inputs=list(M.input_labels), outputs=list(M.output_labels))
    with pytest.raises(ConfigError) as exc:
        velocity_hold_law(VelocityHoldSettings(0.2, 0.005), flat, ("theta",))
    assert exc.value.field == "velocity_hold"


@pytest.mark.parametrize("tau, wo", [(0.0, 0.0), (0.5, 0.0), (0.5, 1e-3), (0.0, 1e-3)])
def test_prefilter_is_the_law_in_the_frequency_domain(tau, wo):
    """y'_theta = y_theta - K/(tau s + 1) * s/(s + wo) * y_u (the transfer function written out by hand);
    the other channels pass through."""
    hold = VelocityHold((HoldAxis("theta", "u", 0.02, -G),), 0.2, 0.005, tau, wo)
    P = hold.prefilter(["theta", "q", "u"])
    for w in (1e-4, 1e-2, 0.2, 3.0):
        s = 1j * w
        F = 0.02 / (tau * s + 1) * (s / (s + wo) if wo > 0 else 1.0)
        H = P(s)
        assert H[0, 2] == pytest.approx(-F, rel=1e-9, abs=1e-14)
        assert H[0, 0] == pytest.approx(1.0) and H[1, 1] == pytest.approx(1.0) and H[2, 2] == pytest.approx(1.0)
        assert abs(H[1, 2]) < 1e-14 and abs(H[2, 0]) < 1e-14


def test_prefilter_needs_the_signals():
    hold = VelocityHold((HoldAxis("theta", "u", 0.02, -G),), 0.2, 0.005, 0.5)
    with pytest.raises(InputError):
        hold.prefilter(["theta", "q"])


def test_summary_round_trips():
    hold = velocity_hold_law(VelocityHoldSettings(0.3, 0.004, 0.5, 1e-3), _hover_like_model(), ("phi", "theta"))
    assert VelocityHold.from_summary(hold.summary()) == hold
    assert VelocityHold.from_summary(None) is None


def test_the_kernel_switches_as_the_law_says(xcell60, hover_trim):
    """A static pitch controller (e_theta, q, u -> delta_c; a roll damper beside it) flown with a hold on theta:
    from the recorded
    measurements, the command the law gives (stick while |r| > threshold, else the filtered braking attitude
    with its washout, written out here sample by sample) equals the command the kernel applied."""
    ctrl = state_feedback([[0.08, -0.02, 0.0]], ["theta", "q", "u"], ["delta_c"], tracked=["theta"], name="K")
    roll = state_feedback([[0.1, 0.1, 0.0]], ["phi", "p", "v"], ["delta_a"], name="L")  # keeps the roll upright
    hold = VelocityHold((HoldAxis("theta", "u", 0.03, -G),), 0.3, 0.005, 0.5, 1e-3)
    sc = Scenario(name="pulse", description="", flight="hover", duration_s=8.0, dt_s=0.01,
                  references=(Reference("theta", (0.5, 3.0), (0.04, 0.0)),), disturbances=(), noise=NoiseSpec())
    res = simulate_nonlinear(xcell60, sc, [ctrl, roll], trim_point=hover_trim, heading_heave=True, noise=False,
                             velocity_hold=hold)
    assert res.status.name == "COMPLETED"
    K = np.asarray(ctrl.sys.D)[0]          # the gains on (e_theta, q, u), as the loop sees them
    y_th, y_q, y_u = (np.asarray(res.measurements[c]) for c in ("theta", "q", "u"))
    r = np.asarray(res.references["theta"])
    alpha, beta = 1 - math.exp(-0.01 / 0.5), 1 - math.exp(-0.01 * 1e-3)
    f = lp = 0.0
    expected, engaged = [], []
    for k in range(res.t.size):
        b = 0.03 * y_u[k]
        lp += beta * (b - lp)
        if abs(r[k]) > 0.005:
            f, ref = r[k], r[k]
        else:
            f += alpha * ((b - lp) - f)
            ref = f
        engaged.append(abs(r[k]) <= 0.005)
        expected.append(K @ np.array([ref - y_th[k], y_q[k], y_u[k]]))
    got = np.asarray(res.controller_outputs["K.delta_c"])
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    # the hold did something: after the stick is centred the reference is the braking attitude, not zero
    late = np.asarray(engaged) & (res.t > 3.5)
    assert np.max(np.abs(np.asarray(expected)[late] - (K @ np.array([-y_th, y_q, y_u]))[late])) > 1e-4
    assert res.settings["velocity_hold"] == hold.summary()
