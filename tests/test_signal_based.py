"""Signal-based and four-block generalized plants (helirobust.robust.signal_based)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from helirobust.errors import InputError, WeightError
from helirobust.robust.freqresp import evaluate
from helirobust.robust.hinf import hinfsyn
from helirobust.robust.mixsyn import sks_plant
from helirobust.robust.signal_based import SignalBasedSpec, four_block_plant, signal_based_plant

WN, ZETA = 2.0, 0.05  # a lightly damped stable plant: the mode an S/KS design cancels


def _resonant():
    G = control.tf([WN ** 2], [1, 2 * ZETA * WN, WN ** 2])
    return control.ss(G, inputs=["u"], outputs=["y"], name="G")


def _two_output():
    """y = 1/(s+1) u and its derivative ydot = s/(s+1) u: one control, two outputs."""
    A = np.array([[-1.0]])
    return control.ss(A, [[1.0]], [[1.0], [-1.0]], [[0.0], [1.0]], inputs=["u"], outputs=["y", "ydot"])


W1 = control.tf([0.5, 1.0], [1, 1e-3])   # integral-like performance weight
W2 = control.tf([1, 1], [0.01, 10])      # control weight: 0.1 at low frequency, rising above 1 rad/s to 100


def test_the_plant_is_the_written_loop():
    """Each of the nine transfer blocks equals the module docstring's loop, evaluated by hand at one frequency
    (independent of the interconnection code)."""
    G = _two_output()
    Wd, Wn, Wp = 0.3, 0.02, 2.0
    P = signal_based_plant(G, tracked=["y"], measurements=["ydot"], We=W1, Wu=W2, Wd=Wd, Wn={"ydot": Wn},
                           Wp=Wp, performance=["ydot"])
    assert P.w == ("r_y", "d_u", "n_ydot") and P.u == ("u",)
    assert P.z == ("We_y", "Wu_u", "Wp_ydot") and P.y == ("e_y", "ydot")
    s = 0.7j
    g1, g2 = 1 / (s + 1), s / (s + 1)
    we = complex(control.evalfr(W1, s))
    wu = complex(control.evalfr(W2, s))
    # columns r, d, n, u; rows We_y, Wu_u, Wp_ydot, e_y, ydot
    expect = np.array([
        [we, -we * g1 * Wd, 0, -we * g1],
        [0, 0, 0, wu],
        [0, Wp * g2 * Wd, 0, Wp * g2],
        [1, -g1 * Wd, 0, -g1],
        [0, g2 * Wd, Wn, g2],
    ])
    H = evaluate(P.system, np.array([s]))[0]
    np.testing.assert_allclose(H, expect, atol=1e-12)
    assert isinstance(P.spec, SignalBasedSpec) and P.spec.scheme == "signal-based"


def test_sks_cancels_the_lightly_damped_mode_and_four_block_moves_it():
    """S/KS on a stable plant inverts it: its closed loop keeps the plant's poles (Sefton & Glover 1990; S&P
    Sec. 9.3.4). With a disturbance at the plant input (the four-block problem) the synthesis must damp them."""
    G = _resonant()
    ol = np.linalg.eigvals(np.asarray(G.A))

    def kept(P):
        res = hinfsyn(P)
        cl = np.linalg.eigvals(np.asarray(res.closed_loop.A))
        return [p for p in ol if np.min(np.abs(cl - p)) / abs(p) < 1e-6], cl

    k_sks, _ = kept(sks_plant(G, ["y"], W1, W2))
    assert len(k_sks) == 2                        # both poles of the mode stay, to rounding
    k_fb, cl = kept(four_block_plant(G, ["y"], W1=W1, W2=W2, Wd=1.0))
    assert k_fb == []
    zeta = [-p.real / abs(p) for p in cl if abs(p) > 1e-6]
    assert min(zeta) > 2 * ZETA                  # the resonance is damped, not kept


def test_noise_on_tracked_outputs_enters_the_measured_error_only():
    G = _two_output()
    P = signal_based_plant(G, tracked=["y"], measurements=["ydot"], We=W1, Wu=W2, Wn={"y": 0.1, "ydot": 0.01})
    H = evaluate(P.system, np.array([1j]))[0]
    iw = P.w.index("n_y")
    assert abs(H[P.nz + P.y.index("e_y"), iw] + 0.1) < 1e-12   # e = r - (y + n)
    assert abs(H[P.z.index("We_y"), iw]) < 1e-12               # the true error does not see it


def test_output_uncertainty_channel_is_the_complementary_sensitivity_at_the_plant_output():
    """``Wt``: an error ``Wt o`` at each sensed signal and the true plant outputs as error outputs ``t_<s>``.
    Open loop, each block as the module docstring writes it; closed by a designed controller, ``o -> t`` is the
    loop written out by hand at one frequency, ``G (I - K Gm)^-1 K D`` with ``Gm`` the measured plant
    (``e_y = -y`` at ``r = 0``) and ``D`` where ``o`` enters the measurements."""
    G = _two_output()
    wt = control.tf([1, 0.01], [1, 10])        # 1e-3 at low frequency, 1 at high frequency
    P = signal_based_plant(G, tracked=["y"], measurements=["ydot"], We=W1, Wu=W2, Wd=0.3, Wn={"ydot": 0.02},
                           Wt={"y": wt, "ydot": 0.5})
    assert P.w == ("r_y", "d_u", "n_ydot", "o_y", "o_ydot") and P.z == ("We_y", "Wu_u", "t_y", "t_ydot")
    assert P.spec.outputs == ("o_y", "o_ydot")
    s = 0.7j
    g = np.array([1 / (s + 1), s / (s + 1)])
    w_y = complex(control.evalfr(wt, s))
    H = evaluate(P.system, np.array([s]))[0]
    io = [P.w.index("o_y"), P.w.index("o_ydot")]
    rows = [P.z.index("t_y"), P.z.index("t_ydot")]
    ys = [P.nz + P.y.index("e_y"), P.nz + P.y.index("ydot")]
    D = np.diag([-w_y, 0.5])                   # e_y = r - (y + Wt o_y), ydot + 0.5 o_ydot
    np.testing.assert_allclose(H[np.ix_(ys, io)], D, atol=1e-12)
    np.testing.assert_allclose(H[np.ix_(rows, io)], 0, atol=1e-12)   # o reaches y only through the loop
    np.testing.assert_allclose(H[rows, P.nw], g, atol=1e-12)          # t = the true outputs G u
    res = hinfsyn(P, method="dgkf")   # SLICOT's final solve fails on this one-state toy at gamma_rel 1.05
    K = complex(0, 0) + evaluate(res.controller, np.array([s]))[0]   # 1 x 2
    Gm = np.array([[-g[0]], [g[1]]])
    expect = g.reshape(2, 1) @ np.linalg.solve(np.eye(1) - K @ Gm, K @ D)
    cl = evaluate(res.closed_loop, np.array([s]))[0]
    np.testing.assert_allclose(cl[np.ix_(rows, io)], expect, rtol=1e-8, atol=1e-10)


def test_errors_name_the_field():
    G = _two_output()
    with pytest.raises(InputError, match="tracked already"):
        signal_based_plant(G, tracked=["y"], measurements=["y"], We=W1, Wu=W2)
    with pytest.raises(InputError, match="not outputs of G"):
        signal_based_plant(G, tracked=["x"], We=W1, Wu=W2)
    with pytest.raises(WeightError, match="not among"):
        signal_based_plant(G, tracked=["y"], We=W1, Wu=W2, Wd={"delta": 0.1})
    with pytest.raises(InputError, match="performance"):
        signal_based_plant(G, tracked=["y"], We=W1, Wu=W2, Wp=1.0)
    with pytest.raises(InputError, match="noise weight"):
        four_block_plant(G, ["y"], W1=W1, W2=W2, Wd=1.0, measurements=["ydot"])
