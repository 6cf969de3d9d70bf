"""The signal-based loop around an uncertain plant (helirobust.robust.signal_based.uncertain_signal_based_plant)
and the robust-performance generalized plant of a signal-based design (helirobust.heli.mu_design)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from helirobust.errors import InputError
from helirobust.heli.mu_design import mu_generalized_plant
from helirobust.robust.freqresp import freqresp
from helirobust.robust.mixsyn import sks_plant
from helirobust.robust.plant import reorder
from helirobust.robust.signal_based import signal_based_plant, uncertain_signal_based_plant
from helirobust.robust.structure import Block, BlockStructure
from helirobust.robust.uncertain import UncertainSystem, UReal

# x1' = x2, x2' = -a x2 + k (u + d_u), k = K0 + R delta; outputs y = x1 (tracked), q = x2 (measured, weighted)
A_, K0, R = 0.8, 2.0, 0.5
WE, WU, WD, WP, WN_Y, WN_Q = 3.0, 0.4, 0.7, 1.5, 0.05, 0.02
W = np.logspace(-2, 2, 25)


def _uncertain_plant() -> UncertainSystem:
    """``G_k = Fu(M, delta)`` written out: the Delta channel takes the plant input, its output enters x2' times R
    (the UReal convention ``k = K0 + R delta``, M = [[0, 1], [R, K0]], docs/architecture.md)."""
    M = control.ss([[0.0, 1.0], [0.0, -A_]], [[0.0, 0.0], [R, K0]], [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
                   [[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]], inputs=["k_out", "u"], outputs=["k_in", "y", "q"])
    return UncertainSystem(M, BlockStructure((Block.real("k"),)), (UReal("k", K0, plusminus=R),))


def _spec():
    G = _uncertain_plant().nominal()
    P = signal_based_plant(G, tracked=["y"], measurements=["q"], We=WE, Wu=WU, Wd=WD, Wn={"y": WN_Y, "q": WN_Q},
                           Wp=WP, performance=["q"])
    return P, P.spec


def _hand_lft() -> control.StateSpace:
    """The uncertain generalized plant written by hand (module docstring of robust.signal_based):
    inputs ``[v, r_y, d_u, n_y, n_q, u]``, outputs ``[e_delta, We_y, Wu_u, Wp_q, e_y, q]`` with
    ``e_delta = u + Wd d``, ``We_y = We (r - x1)``, ``Wu_u = Wu u``, ``Wp_q = Wp x2``, ``e_y = r - x1 - Wn_y n_y``,
    ``q = x2 + Wn_q n_q``."""
    A = [[0.0, 1.0], [0.0, -A_]]
    B = [[0, 0, 0, 0, 0, 0], [R, 0, K0 * WD, 0, 0, K0]]
    C = [[0, 0], [-WE, 0], [0, 0], [0, WP], [-1, 0], [0, 1]]
    D = [[0, 0, WD, 0, 0, 1], [0, WE, 0, 0, 0, 0], [0, 0, 0, 0, 0, WU], [0, 0, 0, 0, 0, 0], [0, 1, 0, -WN_Y, 0, 0],
         [0, 0, 0, 0, WN_Q, 0]]
    return control.ss(A, B, C, D)


def test_uncertain_signal_based_plant_is_the_hand_written_lft():
    P, spec = _spec()
    U = _uncertain_plant()
    Pu = uncertain_signal_based_plant(U, spec)
    assert list(Pu.input_labels) == list(P.w) + list(P.u) and list(Pu.output_labels) == list(P.z) + list(P.y)
    assert [b.name for b in Pu.structure] == ["k"]
    # the Delta channels first, then w, u and z, y in the order of the hand-written LFT
    ins = ["k[0]", "r_y", "d_u", "n_y", "n_q", "u"]
    outs = ["k[0]", "We_y", "Wu_u", "Wp_q", "e_y", "q"]
    got = freqresp(reorder(Pu.M, ins, outs, field_name="M"), W)
    ref = freqresp(_hand_lft(), W)
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-12)


def test_uncertain_signal_based_plant_at_a_delta_is_the_plant_of_that_model():
    """At ``delta = 0.6`` the uncertain loop equals the signal-based plant built on ``G`` with ``k = K0 + 0.6 R``
    (an independent construction: the certain builder on the perturbed model)."""
    P, spec = _spec()
    Pu = uncertain_signal_based_plant(_uncertain_plant(), spec)
    Gk = control.ss([[0.0, 1.0], [0.0, -A_]], [[0.0], [K0 + 0.6 * R]], [[1.0, 0.0], [0.0, 1.0]], [[0.0], [0.0]],
                    inputs=["u"], outputs=["y", "q"])
    Pk = signal_based_plant(Gk, tracked=["y"], measurements=["q"], We=WE, Wu=WU, Wd=WD, Wn={"y": WN_Y, "q": WN_Q},
                            Wp=WP, performance=["q"])
    np.testing.assert_allclose(freqresp(Pu.evaluate({"k": 0.6}), W), freqresp(Pk.system, W), rtol=1e-10, atol=1e-12)


def test_mu_generalized_plant_of_a_signal_based_design_scales_the_performance_outputs():
    P, spec = _spec()
    level = 2.5
    Pm = mu_generalized_plant(_uncertain_plant(), spec, level)
    assert Pm.w == ("k[0]",) + P.w and Pm.z == ("k[0]",) + P.z and Pm.u == P.u and Pm.y == P.y
    ref = freqresp(_hand_lft(), W)
    ref[:, 1:4, :] /= level   # the weighted errors z over the level; e_delta and y unscaled
    np.testing.assert_allclose(freqresp(Pm.system, W), ref, rtol=1e-10, atol=1e-12)


def test_uncertain_signal_based_plant_rejects_bad_inputs():
    P, spec = _spec()
    U = _uncertain_plant()
    mixsyn = sks_plant(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]], inputs=["u"], outputs=["y"]), ["y"],
                       W1=1.0, W2=1.0)
    with pytest.raises(InputError, match="spec"):
        uncertain_signal_based_plant(U, mixsyn.spec)
    with pytest.raises(InputError, match="lacks"):
        uncertain_signal_based_plant(U.select(outputs=["y"]), spec)
    with pytest.raises(InputError, match="UncertainSystem"):
        uncertain_signal_based_plant(P.system, spec)
