"""Disk margins and classical margins (helirobust.robust.margins)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from helirobust.errors import InputError, NumericalError
from helirobust.robust import margins as mg

s = control.tf("s")


def _named(sys, inputs, outputs):
    sys = control.ss(sys)
    return control.ss(sys.A, sys.B, sys.C, sys.D, inputs=inputs, outputs=outputs)


def _static(D):
    D = np.atleast_2d(np.asarray(D, dtype=float))
    return control.ss(np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0)), D)


def _dense_peak(num, den, omega, shift):
    """max_w |S(jw) + shift| with S = 1/(1 + L), L = num/den polynomials evaluated by numpy (independent of
    SLICOT and of the state-space realization)."""
    Lw = np.polyval(num, 1j * omega) / np.polyval(den, 1j * omega)
    return np.max(np.abs(1 / (1 + Lw) + shift))


def test_alpha_to_gain_and_phase_closed_forms():
    # Seiler, Packard & Gahinet (2020), Eqs. 3-5: sigma = 0 gives [(2 - a)/(2 + a), (2 + a)/(2 - a)], 2 atan(a/2).
    d = mg.disk_margin_from_alpha(0.5)
    assert d.gain_margin_low == pytest.approx(1.5 / 2.5)
    assert d.gain_margin_high == pytest.approx(2.5 / 1.5)
    assert d.phase_margin_deg == pytest.approx(np.degrees(2 * np.arctan(0.25)))
    assert d.gain_margin_high_db == pytest.approx(-d.gain_margin_low_db)  # balanced disk: symmetric in dB
    # sigma = 1 (gain increase skew): f = 1/(1 - delta), so [1/(1 + a), 1/(1 - a)] and cos PM = 1 - a^2/2.
    d1 = mg.disk_margin_from_alpha(0.5, skew=1.0)
    assert d1.gain_margin_low == pytest.approx(1 / 1.5)
    assert d1.gain_margin_high == pytest.approx(1 / 0.5)
    assert d1.phase_margin_deg == pytest.approx(np.degrees(np.arccos(1 - 0.125)))
    big = mg.disk_margin_from_alpha(2.5)  # alpha >= 2: every positive gain is tolerated
    assert big.gain_margin_low == 0.0 and big.gain_margin_high == np.inf
    with pytest.raises(InputError, match="skew"):
        mg.disk_margin_from_alpha(0.5, skew=2.0)


def test_siso_disk_margin_of_integrator_with_lag_closed_form():
    # L = 1/(s(s+1)): |S - 1/2|^2 = ((w^2+k)^2 + w^2) / (4 ((k-w^2)^2 + w^2)), maximal at w^2 = k with value
    # (1 + 4k)/4 (derived by hand), so alpha = 2/sqrt(1 + 4k) = 2/sqrt(5) at w = 1 for k = 1.
    d = mg.disk_margin_siso(control.ss(1 / (s * (s + 1))))
    assert d.alpha == pytest.approx(2 / np.sqrt(5), rel=1e-8)
    assert d.frequency_rad_s == pytest.approx(1.0, rel=1e-5)
    assert d.phase_margin_deg == pytest.approx(np.degrees(2 * np.arctan(1 / np.sqrt(5))), rel=1e-8)


@pytest.mark.parametrize("skew", [0.0, 0.5, -0.7])
def test_siso_disk_margin_matches_dense_sweep(skew):
    # Independent evaluation: 1 / max |S + (sigma - 1)/2| on a dense grid of the transfer function.
    omega = np.linspace(0, 20, 400001)
    ref = 1 / _dense_peak([2.0], [1, 3, 3, 1], omega, (skew - 1) / 2)
    d = mg.disk_margin_siso(control.ss(2 / (s + 1) ** 3), skew=skew)
    assert d.alpha == pytest.approx(ref, rel=1e-6)


def test_unstable_loop_has_zero_disk_margin():
    d = mg.disk_margin_siso(control.ss(10 / (s + 1) ** 3))  # 10 > 8 = the gain margin of 1/(s+1)^3
    assert d.alpha == 0.0 and d.gain_margin_low == d.gain_margin_high == 1.0


def test_classical_margins_closed_forms_and_python_control():
    # L = 2/(s+1)^3: phase -180 deg at w = tan(60 deg) = sqrt(3), |L| = 2/8, so GM = 4 (closed form);
    # |L| = 1 at w^2 = 2^(2/3) - 1 and PM = 180 - 3 atan(w) (closed form); python-control as a second method.
    L = control.ss(2 / (s + 1) ** 3)
    c = mg.classical_margins(L)
    assert c.gain_margin == pytest.approx(4.0, rel=1e-9)
    assert c.gain_margin_frequency_rad_s == pytest.approx(np.sqrt(3), rel=1e-9)
    wc = np.sqrt(2 ** (2 / 3) - 1)
    assert c.phase_margin_frequency_rad_s == pytest.approx(wc, rel=1e-9)
    assert c.phase_margin_deg == pytest.approx(180 - 3 * np.degrees(np.arctan(wc)), rel=1e-9)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(L)
    assert c.gain_margin == pytest.approx(gm, rel=1e-6)
    assert c.phase_margin_deg == pytest.approx(pm, rel=1e-6)
    assert c.gain_margin_frequency_rad_s == pytest.approx(wpc, rel=1e-6)
    # L = 1/(s(s+1)): no phase crossover; |L| = 1 at w^2 = (sqrt(5) - 1)/2, PM = 90 - atan(w) (closed form)
    c2 = mg.classical_margins(control.ss(1 / (s * (s + 1))))
    w2 = np.sqrt((np.sqrt(5) - 1) / 2)
    assert c2.gain_margin == np.inf and c2.lower_gain_margin == 0.0
    assert c2.phase_margin_deg == pytest.approx(90 - np.degrees(np.arctan(w2)), rel=1e-9)


def test_lower_gain_margin_of_conditionally_stable_loop():
    # L = k (s + 1)^2 / s^3 is conditionally stable: the characteristic polynomial s^3 + k s^2 + 2k s + k is
    # Hurwitz iff k * 2k > k, i.e. k > 1/2 (Routh). With k = 2, reducing the gain by 1/4 destabilizes.
    L = control.ss(2 * (s + 1) ** 2 / s**3)
    c = mg.classical_margins(L)
    assert c.lower_gain_margin == pytest.approx(0.25, rel=1e-8)
    assert c.gain_margin == np.inf


# ---------------------------------------------------------------------------------------------------------------
# MIMO
# ---------------------------------------------------------------------------------------------------------------


def _diag_plant():
    G = control.ss(control.tf([[[1], [0]], [[0], [2]]], [[[1, 1], [1]], [[1], [1, 3]]]))
    return _named(G, ["u1", "u2"], ["y1", "y2"])


def test_decoupled_loops_reduce_to_siso():
    G, K = _diag_plant(), _static(np.diag([3.0, 1.0]))
    rep = mg.margins(G, K)
    siso = [mg.disk_margin_siso(control.ss(3 / (s + 1))), mg.disk_margin_siso(control.ss(2 / (s + 3)))]
    for loops in (rep.input_loops, rep.output_loops):
        assert [lm.channel for lm in loops] in (["u1", "u2"], ["y1", "y2"])
        for lm, ref in zip(loops, siso):
            assert lm.disk.alpha == pytest.approx(ref.alpha, rel=1e-8)
    # diagonal S: mu of a diagonal matrix over diagonal complex scalars is max |S_kk - 1/2| (closed form)
    assert rep.input_multiloop.disk.alpha == pytest.approx(min(r.alpha for r in siso), rel=1e-6)
    # the classical phase margin of 3/(s+1): |L| = 1 at w = sqrt(8), PM = 180 - atan(sqrt(8))
    assert rep.input_loops[0].classical.phase_margin_deg == pytest.approx(180 - np.degrees(np.arctan(np.sqrt(8))))


def test_multiloop_margin_never_exceeds_loop_at_a_time_even_on_a_coarse_grid():
    G, K = _diag_plant(), _static(np.diag([3.0, 1.0]))
    coarse = np.array([1e-3, 1e3])  # misses both loops' peaks (at 0 rad/s for these first-order loops)
    rep = mg.margins(G, K, omega=coarse)
    li = min(lm.disk.alpha for lm in rep.input_loops)
    # a perturbation of one channel is in the multiloop structure (theory, Seiler et al. 2020): the loop peak
    # frequencies join the grid, so alpha_multi <= alpha_loop holds whatever the grid
    assert rep.input_multiloop.disk.alpha <= li * (1 + 1e-9)
    withf = mg.multiloop_disk_margin(G, K, omega=coarse, refine=False,
                                     extra_frequencies=[lm.disk.frequency_rad_s for lm in rep.input_loops])
    assert withf.disk.alpha == pytest.approx(li, rel=1e-6)  # diagonal S: closed form max |S_kk - 1/2|


def _satellite(a=10.0):
    # Spinning satellite (Doyle; Skogestad & Postlethwaite, Example 3.12): good loop-at-a-time margins,
    # poor margins for simultaneous perturbations.
    num = [[[1, -a * a], [a, a]], [[-a, -a], [1, -a * a]]]
    den = [[[1, 0, a * a]] * 2] * 2
    G = control.ss(control.tf(num, den))
    return _named(G, ["u1", "u2"], ["y1", "y2"]), _static(np.eye(2))


def test_satellite_loop_at_a_time_versus_multiloop():
    G, K = _satellite()
    rep = mg.margins(G, K, omega=np.logspace(-2, 3, 150))
    # Skogestad & Postlethwaite Eq. (3.80): with one loop broken at the input, L1 = 1/s, so alpha = 2 and
    # PM = 90 deg, GM infinite.
    for lm in rep.input_loops:
        assert lm.disk.alpha == pytest.approx(2.0, rel=1e-6)
        assert lm.classical.phase_margin_deg == pytest.approx(90.0, rel=1e-6)
        assert lm.classical.gain_margin == np.inf
    mm = rep.input_multiloop
    assert mm.disk.alpha <= min(lm.disk.alpha for lm in rep.input_loops)
    assert mm.alpha_destabilizing >= mm.disk.alpha * (1 - 1e-9)
    # Independent check: simultaneous input gains 1.1 and 0.9 destabilize the loop (closed-loop eigenvalues of
    # the direct interconnection), so the multiloop gain interval cannot contain both.
    Kp = control.series(_static(np.diag([1.1, 0.9])), K)
    cl = control.feedback(control.series(Kp, G), _static(np.eye(2)))
    assert np.max(np.linalg.eigvals(cl.A).real) > 0
    assert not (mm.disk.gain_margin_low <= 0.9 and mm.disk.gain_margin_high >= 1.1)


def test_broken_loop_satisfies_sensitivity_identity():
    # S_kk = 1/(1 + L_k) for the loop broken at channel k with the others closed (definition).
    G, K = _satellite()
    K = _static([[2.0, 0.3], [-0.1, 1.5]])
    S = mg.sensitivity(G, K, location="output")
    for k in range(2):
        Lk = mg.loop_transfer(G, K, k, location="output")
        for w in (0.3, 4.0, 25.0):
            Skk = complex(S(1j * w)[k, k])
            assert Skk == pytest.approx(1 / (1 + complex(np.squeeze(Lk(1j * w)))), rel=1e-9)


def test_sign_convention_is_explicit():
    G, K = _diag_plant(), _static(np.diag([3.0, 1.0]))
    neg = mg.margins(G, K, sign=-1)
    pos = mg.margins(G, -K, sign=+1)  # u = (-K) y written in the positive convention
    assert pos.input_loops[0].disk.alpha == pytest.approx(neg.input_loops[0].disk.alpha, rel=1e-12)
    with pytest.raises(NumericalError, match="unstable"):
        mg.margins(G, K, sign=+1)  # positive feedback of this K is unstable
    with pytest.raises(InputError, match="sign"):
        mg.margins(G, K, sign=0)
    with pytest.raises(InputError, match="no plant input"):
        mg.loop_transfer(G, K, "nope")
