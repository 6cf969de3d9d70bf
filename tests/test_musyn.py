"""Mu-synthesis by D-K iteration (helirobust.robust.musyn) and rational D-scales (helirobust.robust.dscale).

Published reference: Skogestad & Postlethwaite, *Multivariable Feedback Control*, 2nd ed., Wiley 2005,
Sec. 8.12.4 "Example: mu-synthesis with DK-iteration": the distillation column ``G(s) = G0 / (75 s + 1)`` with
diagonal complex input uncertainty ``w_I(s) = (s + 0.2) / (0.5 s + 1)`` and performance weight
``w_P(s) = 0.5 (10 s + 1) / (10 s + 1e-5)``, the generalized plant and settings of the book's MATLAB program for
the section (Table 8.2; S&P's files Sec8_124.m, updated 2008): 61 frequencies from 1e-3 to 1e3 rad/s,
structure ``diag(delta_1, delta_2, Delta_P)``, 4th-order D-scales. Reported numbers:

* iteration 1 (the H-infinity design, ``D = I``): gamma = 1.1823 and peak mu = 1.1818 with the Mu-Tools
  ``hinfsyn`` gamma tolerance 0.01 (book); mu = 1.1798 for a design within 1e-4 of gamma_opt (2008 re-run);
* iteration 2: mu = 1.0238 (book), 1.0275 (2008); iteration 3: 1.0189 (book), 1.0207 (2008); the 2008 re-run
  continues 1.0130, 1.0069, 1.0023, 0.9998, 0.9984, 0.9975; the toolbox's automated ``dksyn`` on the same
  problem gives 1.212, 1.049, 1.050, 1.053 (the file's remark): the path of a D-K iteration depends on the
  D-fits, the spread between two runs of the source is 3 %;
* the mu-optimal scaling of Lundstrom, Skogestad & Wang (book Eq. 8.144),
  ``d(s) = 2 (0.001 s + 1)(s + 0.25)(s + 0.054) / (((s + 0.67)^2 + 0.56^2)(s + 0.013))``: H-infinity synthesis
  on ``D P D^-1`` gives gamma = 0.9737 with Mu-Tools' tolerance 1e-3 (book) and mu = 0.9740 (2008).

Deviation: the weight's pole is moved from 1e-6 to 1e-4 rad/s (``w_P = (0.5 s + 0.05 - 5e-5) / (s + 1e-4)``,
the same weight to 0.1 % above 2e-3 rad/s and below the grid's lowest frequency where it differs): with the pole
at 1e-6 rad/s the verification of every near-optimal H-infinity controller (closed-loop stability, checked
against a tolerance of ``1e-12 ||A||``) cannot tell the weight's pole from an integrator.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from helirobust.errors import InputError
from helirobust.robust.dscale import DScaleFit, constant_dscale, fit_dscale
from helirobust.robust.freqresp import freqresp, sigma
from helirobust.robust.hinf import hinfsyn
from helirobust.robust.mu import mu_bounds
from helirobust.robust.musyn import fitted_scaling_bound, musyn, relaxed_structure, scaled_plant
from helirobust.robust.plant import GeneralizedPlant, named_ss
from helirobust.robust.structure import Block, BlockStructure

OMEGA = np.logspace(-3, 3, 61)  # the book's grid
STRUCT = BlockStructure((Block.complex("d1"), Block.complex("d2")))
WP_POLE = 1e-4


def distillation_plant(wp_pole: float = WP_POLE) -> GeneralizedPlant:
    """The generalized plant of S&P Table 8.2: inputs ``[di; w; u]``, outputs ``[W_I u; W_P (G(u + di) + w);
    -G(u + di) - w]``."""
    G0 = np.array([[87.8, -86.4], [108.2, -109.6]])
    I2 = np.eye(2)
    A = np.zeros((6, 6))
    B = np.zeros((6, 6))
    C = np.zeros((6, 6))
    D = np.zeros((6, 6))
    A[0:2, 0:2] = -I2 / 75.0  # G = G0 / (75 s + 1)
    B[0:2, 0:2] = G0 / 75.0
    B[0:2, 4:6] = G0 / 75.0
    A[2:4, 2:4] = -2.0 * I2  # W_I = (s + 0.2)/(0.5 s + 1) = 2 - 3.6 / (s + 2)
    B[2:4, 4:6] = I2
    C[0:2, 2:4] = -3.6 * I2
    D[0:2, 4:6] = 2.0 * I2
    A[4:6, 4:6] = -wp_pole * I2  # W_P = 0.5 + (0.05 - 0.5 p) / (s + p), input G x + w
    A[4:6, 0:2] = I2
    B[4:6, 2:4] = I2
    C[2:4, 4:6] = (0.05 - 0.5 * wp_pole) * I2
    C[2:4, 0:2] = 0.5 * I2
    D[2:4, 2:4] = 0.5 * I2
    C[4:6, 0:2] = -I2
    D[4:6, 2:4] = -I2
    ins = ["di1", "di2", "w1", "w2", "u1", "u2"]
    outs = ["zi1", "zi2", "zp1", "zp2", "v1", "v2"]
    sys = named_ss(A, B, C, D, 0.0, inputs=ins, outputs=outs, states=["g1", "g2", "wi1", "wi2", "wp1", "wp2"])
    return GeneralizedPlant(sys, ins[:4], ins[4:], outs[:4], outs[4:])


def lundstrom_dscale() -> DScaleFit:
    """Book Eq. 8.144 as a DScaleFit: 0.002 (s + 1000)(s + 0.25)(s + 0.054) / (((s + 0.67)^2 + 0.56^2)(s + 0.013))."""
    a = np.sqrt(0.25 * 0.054)
    b = np.hypot(0.67, 0.56)
    return DScaleFit(3, 0.002, ((a, (0.25 + 0.054) / (2 * a), b, 0.67 / b),), (1000.0, 0.013), 0.0, 0.0)


def _siso_response(sys, omega):
    return freqresp(sys, omega)[:, 0, 0]


# ------------------------------------------------------------------------------------------------------------
# D-scale fits
# ------------------------------------------------------------------------------------------------------------


def test_dscale_cascade_realizes_its_zeros_and_poles():
    d = lundstrom_dscale()
    s = 1j * OMEGA
    # closed form of Eq. 8.144, evaluated directly
    ref = 2 * (0.001 * s + 1) * (s + 0.25) * (s + 0.054) / (((s + 0.67) ** 2 + 0.56 ** 2) * (s + 0.013))
    np.testing.assert_allclose(_siso_response(d.system(), OMEGA), ref, rtol=1e-10)
    np.testing.assert_allclose(_siso_response(d.inverse(), OMEGA), 1 / ref, rtol=1e-10)
    np.testing.assert_allclose(d.magnitude(OMEGA), np.abs(ref), rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(d.zeros()), np.sort_complex(np.array([-1000, -0.25, -0.054])),
                               rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(d.poles()), np.sort_complex(np.array([-0.67 - 0.56j, -0.67 + 0.56j,
                                                                                     -0.013])), rtol=1e-12)


def test_fit_recovers_a_rational_scaling_of_its_order():
    # Eq. 8.144 is of order 3; an order-4 fit contains it (a cancelling pole-zero pair): exact up to rounding.
    target = lundstrom_dscale().magnitude(OMEGA)
    fits = [None]
    for n in range(5):
        fits.append(fit_dscale(OMEGA, target, n, lower=fits[-1]))
    errs = [f.rms_log_error for f in fits[1:]]
    assert errs[4] < 1e-8
    # the extension of the order n-1 fit is a start of the order n fit: the error never grows with the order
    assert all(b <= a * (1 + 1e-9) for a, b in zip(errs, errs[1:]))
    f4 = fits[-1]
    assert np.all(f4.poles().real < 0) and np.all(f4.zeros().real < 0)
    np.testing.assert_allclose(np.abs(_siso_response(f4.system(), OMEGA)), target, rtol=1e-7)


def test_fit_order_zero_is_the_weighted_geometric_mean():
    d = np.array([1.0, 4.0, 16.0])
    w = np.array([1.0, 1.0, 2.0])
    f = fit_dscale(np.array([1.0, 2.0, 3.0]), d, 0, weight=w)
    assert f.gain == pytest.approx(np.exp((np.log(1) + np.log(4) + 2 * np.log(16)) / 4), rel=1e-12)
    assert constant_dscale(2.0).magnitude(OMEGA) == pytest.approx(np.full(OMEGA.size, 2.0))


@pytest.mark.parametrize("kwargs, field", [
    ({"magnitude": -np.ones(61)}, "magnitude"),
    ({"magnitude": np.ones(5)}, "magnitude"),
    ({"order": -1}, "order"),
    ({"order": 1.5}, "order"),
    ({"weight": np.zeros(61)}, "weight"),
])
def test_fit_rejects_bad_input(kwargs, field):
    args = {"omega": OMEGA, "magnitude": np.ones(61), "order": 2} | kwargs
    with pytest.raises(InputError) as exc:
        fit_dscale(**args)
    assert exc.value.field == field


# ------------------------------------------------------------------------------------------------------------
# Structure and scaled plant
# ------------------------------------------------------------------------------------------------------------


def test_relaxed_structure_splits_repeated_reals_into_complex_scalars():
    st = BlockStructure((Block.real("m", 3), Block.complex("c"), Block.full("dyn", 2, 1)))
    rel = relaxed_structure(st, 4, 5)
    assert [(b.name, b.kind, b.rows, b.cols) for b in rel] == [
        ("m[0]", "complex", 1, 1), ("m[1]", "complex", 1, 1), ("m[2]", "complex", 1, 1),
        ("c", "complex", 1, 1), ("dyn", "full", 2, 1), ("performance", "full", 4, 5)]


def test_scaled_plant_is_the_frequency_by_frequency_scaling():
    P = distillation_plant()
    rel = relaxed_structure(STRUCT, 2, 2)
    d1 = lundstrom_dscale()
    d2 = fit_dscale(OMEGA, np.linspace(0.5, 2.0, OMEGA.size), 2)
    Ps = scaled_plant(P, rel, [d1, d2])
    assert Ps.w == P.w and Ps.u == P.u and Ps.z == P.z and Ps.y == P.y
    assert Ps.nstates == P.nstates + 2 * (d1.order + d2.order)
    # independent: D(jw) P(jw) D(jw)^-1 from the closed forms of the two scalings
    s = 1j * OMEGA
    g1 = 2 * (0.001 * s + 1) * (s + 0.25) * (s + 0.054) / (((s + 0.67) ** 2 + 0.56 ** 2) * (s + 0.013))
    g2 = _siso_response(d2.system(), OMEGA)
    one = np.ones_like(g1)
    left = np.stack([g1, g2, one, one, one, one], axis=1)
    right = np.stack([1 / g1, 1 / g2, one, one, one, one], axis=1)
    ref = left[:, :, None] * freqresp(P.system, OMEGA) * right[:, None, :]
    np.testing.assert_allclose(freqresp(Ps.system, OMEGA), ref, rtol=1e-8, atol=1e-10)


# ------------------------------------------------------------------------------------------------------------
# The published example
# ------------------------------------------------------------------------------------------------------------


def test_distillation_hinf_start_matches_the_book():
    P = distillation_plant()
    h = hinfsyn(P, gamma_rel=1.0, rtol=1e-4)
    # book: gamma = 1.1823 at Mu-Tools' bisection tolerance 0.01, so gamma_opt in [1.1723, 1.1823]; the 2008
    # re-run's design within 1e-4 of the optimum has mu = 1.1798; an independent bisection whose feasible gammas
    # are proven by verified controllers (tests/synthesis_reference.py) puts the optimum at 1.179733, so a search
    # to rtol = 1e-4 returns a value in [1.179733, 1.179851].
    assert 1.179733 <= h.gamma_opt <= 1.179733 * (1 + 1e-4)
    assert h.gamma_opt == pytest.approx(1.1798, abs=1e-3)


@pytest.fixture(scope="module")
def dk_two():
    """Two iterations (the start and one scaled design), the book's settings; gamma_rel = 1.002 reproduces
    the book's distance from the optimum (1.1823 against gamma_opt)."""
    return musyn(distillation_plant(), STRUCT, omega=OMEGA, order=4, max_iter=2, gamma_rel=1.002, hinf_rtol=1e-4)


def test_distillation_first_iteration_reproduces_table_8_2(dk_two):
    it1 = dk_two.iterations[0]
    assert it1.controller_order == 6 and it1.dscale_orders == {"d1": 0, "d2": 0}
    # book: gamma 1.1823, mu 1.1818 (4 digits); ours at the same distance from the optimum
    assert it1.gamma == pytest.approx(1.1823, abs=1e-3)
    assert it1.peak_upper == pytest.approx(1.1818, abs=1e-3)
    # complex scalars and one full block: the bounds meet (mu is exact up to the iteration's tolerance)
    assert it1.peak_lower == pytest.approx(it1.peak_upper, rel=1e-6)
    # book Fig. 8.17: the RP peak of iteration 1 is between 1 and 10 rad/s
    assert 1.0 <= it1.peak_frequency_rad_s <= 10.0


def test_distillation_second_iteration(dk_two):
    it2 = dk_two.iterations[1]
    # the scaled problem: 2 plant + 2 + 2 weight states + 4th-order D on each of 4 channels = 22 (book: "a 22
    # state controller")
    assert it2.controller_order == 22 and it2.dscale_orders == {"d1": 4, "d2": 4}
    # book 1.0238, 2008 re-run 1.0275, automated dksyn 1.049: the sources' own spread
    assert 1.0238 <= it2.peak_upper <= 1.05
    assert it2.peak_upper < dk_two.iterations[0].peak_upper
    assert dk_two.best_iteration == 2
    assert dk_two.peak_upper == it2.peak_upper


def test_dscale_fit_check_is_within_five_percent(dk_two):
    """The fitted scaling's bound, recomputed independently as the scaled closed loop ``Fl(D P D^-1, K)`` on the
    grid (a state-space product, not the fit's magnitudes), is within 5 % of the pointwise mu bound."""
    it1 = dk_two.iterations[0]
    assert it1.fit_orders == {"d1": 4, "d2": 4}
    assert 1.0 <= it1.fit_ratio <= 1.05
    P = distillation_plant()
    rel = dk_two.relaxed_structure
    fits = [dk_two.dscales["d1"], dk_two.dscales["d2"]]
    K1 = hinfsyn(P, gamma_rel=1.002, rtol=1e-4).controller
    N1 = P.close(K1)
    Mf = freqresp(N1, OMEGA)
    mu1 = mu_bounds(Mf, rel, omega=OMEGA, method="ab13md")
    scaled = sigma(scaled_plant(P, rel, fits).close(K1), OMEGA)[:, 0]
    np.testing.assert_allclose(scaled, fitted_scaling_bound(Mf, rel, OMEGA, fits), rtol=1e-7)
    assert np.all(scaled >= mu1.upper * (1 - 1e-9))  # a fixed D is a valid, hence larger, bound
    assert scaled.max() <= 1.05 * mu1.peak_upper
    assert scaled.max() / mu1.peak_upper == pytest.approx(it1.fit_ratio, rel=1e-6)


def test_result_is_consistent(dk_two):
    r = dk_two
    P = distillation_plant()
    N = P.close(r.controller)
    np.testing.assert_allclose(freqresp(N, OMEGA), freqresp(r.closed_loop, OMEGA), rtol=1e-9, atol=1e-12)
    # an independent sweep of the returned closed loop (exact structure: two complex scalars and Delta_P)
    rp = mu_bounds(freqresp(N, OMEGA), STRUCT.concat(BlockStructure((Block.full("P", 2, 2),))), method="auto")
    assert rp.peak_upper == pytest.approx(r.peak_upper, rel=1e-4)
    s = r.summary()
    assert [it["iteration"] for it in s["iterations"]] == [1, 2]
    assert s["stop_reason"].startswith("reached max_iter")
    assert all(it.peak_lower <= it.peak_upper * (1 + 1e-9) for it in r.iterations)


def test_lundstrom_optimal_scaling_reproduces_0_974():
    P = distillation_plant()
    rel = relaxed_structure(STRUCT, 2, 2)
    d = lundstrom_dscale()
    h = hinfsyn(scaled_plant(P, rel, [d, d]), gamma_rel=1.02, rtol=1e-5)
    # book: gamma = 0.9737 with tolerance 1e-3 (gamma_opt in [0.9727, 0.9737]); 2008 re-run 0.9740 with relative
    # tolerance 1e-3 (gamma_opt in [0.9730, 0.9740])
    assert 0.9730 <= h.gamma_opt <= 0.9737
    mu = mu_bounds(freqresp(P.close(h.controller), OMEGA), rel, omega=OMEGA, method="ab13md")
    assert mu.peak_upper <= h.checks.achieved_norm * (1 + 1e-9)
    assert mu.peak_upper < 1.0  # robust performance holds (book: "RP is satisfied")


@pytest.mark.slow
def test_distillation_dk_iteration_converges():
    r = musyn(distillation_plant(), STRUCT, omega=OMEGA, order=4, max_iter=10, gamma_rel=1.002, hinf_rtol=1e-4,
              tol=1e-3)
    peaks = [it.peak_upper for it in r.iterations]
    # book after 3 iterations 1.019, 2008 re-run 1.0207 (3) to 0.9975 (9), dksyn 1.05: within the sources' spread
    assert 0.9737 <= r.peak_upper <= 1.035
    assert r.peak_upper == min(peaks)
    assert r.stop_reason


def test_per_block_order_selection_passes_the_check_with_fewer_orders(dk_two):
    """Per-block order selection on the book's iteration-1 D-step (the H-infinity design's closed loop): the fit
    check passes (fitted bound recomputed here within 5 % of the pointwise peak) with a total D-scale order below
    one order for all blocks ("auto", 4 + 4 on this problem, the check of the test above), and each block gets
    its own order."""
    from helirobust.robust.musyn import _fit_all, _fit_weight, d_step

    P = distillation_plant()
    rel = dk_two.relaxed_structure
    N1 = P.close(hinfsyn(P, gamma_rel=1.002, rtol=1e-4).controller)
    Mf = freqresp(N1, OMEGA)
    ds = d_step(Mf, rel, OMEGA)
    fits, ratio = _fit_all(OMEGA, ds.dscales, _fit_weight(ds.upper / ds.peak_upper), rel, Mf, ds.peak_upper,
                           "per-block", 4, 0.05, None)
    bound = fitted_scaling_bound(Mf, rel, OMEGA, fits)
    assert bound.max() / ds.peak_upper == pytest.approx(ratio, rel=1e-12)
    assert ratio <= 1.05
    orders = [f.order for f in fits]
    assert sum(orders) < 8 and max(orders) <= 4
    assert orders[0] != orders[1]  # regression check: d1 needs a dynamic scaling at the peak, d2 a constant


# ------------------------------------------------------------------------------------------------------------
# Arguments
# ------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, field", [
    ({"order": -2}, "order"),
    ({"order": "high"}, "order"),
    ({"max_order": "per-block"}, "max_order"),
    ({"max_iter": 0}, "max_iter"),
    ({"tol": 0.0}, "tol"),
    ({"omega": [1.0]}, "omega"),
    ({"omega": [-1.0, 1.0]}, "omega"),
])
def test_musyn_rejects_bad_arguments(kwargs, field):
    with pytest.raises(InputError) as exc:
        musyn(distillation_plant(), STRUCT, **kwargs)
    assert exc.value.field == field


def test_musyn_needs_performance_channels():
    big = BlockStructure((Block.full("all", 4, 4),))
    with pytest.raises(InputError) as exc:
        musyn(distillation_plant(), big)
    assert exc.value.field == "P"


# ------------------------------------------------------------------------------------------------------------
# A sampled plant: the D-K iteration in the w-plane
# ------------------------------------------------------------------------------------------------------------

DT = 0.05  # s: Nyquist frequency 62.8 rad/s, a decade above the column's RP peak (1-10 rad/s)
OMEGA_D = np.logspace(-3, np.log10(60.0), 51)


@pytest.fixture(scope="module")
def dk_sampled():
    return musyn(distillation_plant().sample(DT, "zoh"), STRUCT, omega=OMEGA_D, order=4, max_iter=2,
                 gamma_rel=1.002, hinf_rtol=1e-4)


def test_sampled_dk_iteration_designs_the_sampled_loop(dk_sampled):
    r = dk_sampled
    Pd = distillation_plant().sample(DT, "zoh")
    assert r.sample_time_s == DT and r.controller.dt == DT
    N = Pd.close(r.controller)
    assert np.max(np.abs(np.linalg.eigvals(N.A))) < 1.0  # the sampled loop is stable
    # independent: mu of the sampled closed loop evaluated on the unit circle (no w-plane), exact structure
    rp = mu_bounds(freqresp(N, OMEGA_D), STRUCT.concat(BlockStructure((Block.full("P", 2, 2),))), method="auto")
    assert rp.peak_upper == pytest.approx(r.peak_upper, rel=1e-4)
    np.testing.assert_allclose(r.omega, OMEGA_D, rtol=1e-12)
    assert r.dstep.peak_frequency_rad_s == pytest.approx(OMEGA_D[int(np.argmax(rp.upper))], rel=1e-9)
    assert r.iterations[1].peak_upper < r.iterations[0].peak_upper
    assert r.summary()["sample_time_s"] == DT


def test_sampled_start_approaches_the_book_value():
    """Sampled fast (Nyquist 628 rad/s), the H-infinity start's mu is the continuous one within 1 % (book,
    Table 8.2: 1.1818 at gamma 1.1823); at the fixture's 20 Hz the hold's lag already costs more."""
    dt = 0.005
    r = musyn(distillation_plant().sample(dt, "zoh"), STRUCT, omega=np.logspace(-3, np.log10(600.0), 61),
              max_iter=1, gamma_rel=1.002, hinf_rtol=1e-4)
    assert r.peak_upper == pytest.approx(1.1818, rel=1e-2)


@pytest.mark.parametrize("kwargs, field", [
    ({"omega": [1.0, 70.0]}, "omega"),  # above the Nyquist frequency 62.8 rad/s
    ({"initial": control.ss([], [], [], np.zeros((2, 2)))}, "initial"),  # a continuous start
])
def test_sampled_musyn_rejects_bad_arguments(kwargs, field):
    with pytest.raises(InputError) as exc:
        musyn(distillation_plant().sample(DT, "zoh"), STRUCT, **kwargs)
    assert exc.value.field == field
