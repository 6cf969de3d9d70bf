"""The bilinear (w-plane) map of named discrete systems (helirobust.robust.w_plane) and mu of a discrete system.

Reference: Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, 3rd ed., Sec. 6.3.2: with
``z = (a + s)/(a - s)``, ``a = 2/dt``, ``Gw(j nu) = Gd(exp(j omega dt))`` at ``nu = a tan(omega dt / 2)``. The
discrete responses below are evaluated directly on the unit circle (freqresp of the discrete system), not
through the map.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from helirobust.errors import InputError
from helirobust.robust.freqresp import freqresp
from helirobust.robust.mu import mu_analysis
from helirobust.robust.plant import named_ss
from helirobust.robust.structure import Block, BlockStructure
from helirobust.robust.w_plane import from_w_plane, to_w_plane, unwarp, warp

DT = 0.01


def _discrete_plant():
    """A damped 36 rad/s mode and a slow real pole, sampled at 100 Hz by a zero-order hold: 2 inputs, 2 outputs."""
    G = control.ss(control.tf([[[1296.0], [1.0]], [[0.0], [2.0, 1.0]]],
                              [[[1.0, 36.0, 1296.0], [1.0, 0.5]], [[1.0], [1.0, 3.0]]]))
    Gd = control.sample_system(G, DT, "zoh")
    return named_ss(Gd.A, Gd.B, Gd.C, Gd.D, DT, inputs=["u1", "u2"], outputs=["y1", "y2"])


def test_w_plane_response_is_the_unit_circle_response_at_warped_frequencies():
    Gd = _discrete_plant()
    Gw = to_w_plane(Gd)
    assert Gw.dt == 0 and list(Gw.input_labels) == ["u1", "u2"] and list(Gw.output_labels) == ["y1", "y2"]
    omega = np.array([0.0, 0.1, 3.0, 36.0, 200.0, 310.0])
    np.testing.assert_allclose(freqresp(Gw, warp(omega, DT)), freqresp(Gd, omega), rtol=1e-9, atol=1e-12)
    # stability is preserved: the unit disc maps onto the left half-plane
    assert np.max(np.abs(np.linalg.eigvals(Gd.A))) < 1 and np.max(np.linalg.eigvals(Gw.A).real) < 0


def test_round_trip_and_frequency_warping():
    Gd = _discrete_plant()
    back = from_w_plane(to_w_plane(Gd), DT)
    assert back.dt == DT
    for a, b in zip((back.A, back.B, back.C, back.D), (Gd.A, Gd.B, Gd.C, Gd.D)):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    w = np.array([0.0, 1.0, 100.0, 314.0])
    np.testing.assert_allclose(unwarp(warp(w, DT), DT), w, rtol=1e-12)
    # below a tenth of the Nyquist frequency the warping is within 1 % (tan x ~ x)
    assert warp(np.array([31.4]), DT)[0] == pytest.approx(31.4, rel=1e-2)


@pytest.mark.parametrize("call, field", [
    (lambda: to_w_plane(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])), "sys"),
    (lambda: from_w_plane(_discrete_plant(), DT), "sys"),
    (lambda: warp(np.array([400.0]), DT), "omega"),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(InputError) as exc:
        call()
    assert exc.value.field == field


def test_mu_of_a_discrete_system_is_taken_on_the_unit_circle():
    """One full complex block: mu is sigma_max (closed form), here of ``M(exp(j omega dt))``."""
    M = _discrete_plant()
    st = BlockStructure((Block.full("D", 2, 2),))
    omega = np.array([0.0, 1.0, 30.0, 36.0, 300.0])
    r = mu_analysis(M, st, omega, refine=False)
    np.testing.assert_allclose(r.omega, omega, rtol=1e-12, atol=1e-12)
    sv = np.linalg.svd(freqresp(M, omega), compute_uv=False)[:, 0]
    np.testing.assert_allclose(r.upper, sv, rtol=1e-6)
    assert r.peak_frequency_rad_s == pytest.approx(omega[int(np.argmax(sv))], rel=1e-9)
