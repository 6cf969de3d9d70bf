"""Mixed-sensitivity plant builders (helirobust.robust.mixsyn)."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest

from helirobust.errors import InputError, WeightError
from helirobust.robust.freqresp import freqresp
from helirobust.robust.mixsyn import MixsynSpec, mixsyn_plant, sks_plant, sksst_plant, st_plant


def _sp_plant():
    """Skogestad & Postlethwaite Example 2.11: G = 200/((10s+1)(0.05s+1)^2)."""
    G = control.tf(200, [1]) * control.tf(1, [10, 1]) * control.tf(1, [0.05, 1]) ** 2
    return control.ss(G, inputs=["u"], outputs=["y"])


def _augw(G, W1, W2=None, W3=None):
    """python-control's augw (independent construction; it emits a FutureWarning from its use of connect)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return control.augw(G, W1, W2, W3)


W1_SP = control.tf([1 / 1.5, 10], [1, 1e-3])
W2_DYN = control.tf([1, 2], [0.01, 20])
W3_DYN = control.tf([1, 1], [0.05, 20])


@pytest.mark.parametrize(
    "builder,weights",
    [
        (sks_plant, dict(W1=W1_SP, W2=W2_DYN)),
        (st_plant, dict(W1=W1_SP, W3=W3_DYN)),
        (sksst_plant, dict(W1=W1_SP, W2=W2_DYN, W3=W3_DYN)),
    ],
)
def test_matches_python_control_augw(builder, weights):
    G = _sp_plant()
    P = builder(G, ["y"], **weights)
    ref = _augw(G, weights["W1"], weights.get("W2"), weights.get("W3"))
    w = np.logspace(-3, 3, 13)
    # same transfer matrix as the independent augw (inputs [r, u], outputs [z..., e])
    Href = freqresp(ref, w)
    np.testing.assert_allclose(freqresp(P.system, w), Href, rtol=1e-9, atol=1e-12 * np.abs(Href).max())
    assert isinstance(P.spec, MixsynSpec)
    assert P.spec.scheme == {"sks_plant": "S/KS", "st_plant": "S/T", "sksst_plant": "S/KS/T"}[builder.__name__]


def test_names_and_no_future_warning():
    G = _sp_plant()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no deprecated connect, no unused-signal warnings
        P = mixsyn_plant(G, ["y"], W1=W1_SP, W2=1.0)
    assert P.w == ("r_y",) and P.u == ("u",) and P.z == ("W1_y", "W2_u") and P.y == ("e_y",)
    assert P.spec.measured == ("e_y",)


def _mimo_plant():
    A = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]])
    B = np.array([[0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
    return control.ss(A, B, np.eye(3), 0.0, inputs=["a", "b"], outputs=["p", "q", "s"], states=["x1", "x2", "x3"])


def test_extra_measurements_and_noise():
    G = _mimo_plant()
    P = mixsyn_plant(G, ["p", "q"], W1=control.tf([0.5, 1], [1, 1e-3]), W2={"a": 0.1, "b": 0.2},
                     extra_measurements=["s"], noise_weight=1e-3)
    assert P.w == ("r_p", "r_q", "n_s") and P.y == ("e_p", "e_q", "s") and P.u == ("a", "b")
    b = P.blocks()
    # D21: the errors see the references with gain 1, the extra measurement sees its noise with 1e-3
    np.testing.assert_allclose(b.D21, np.diag([1.0, 1.0, 1e-3]))
    np.testing.assert_allclose(b.D12[2:], np.diag([0.1, 0.2]))  # W2 per control, by name
    # the extra measurement is the plant output itself: C2 row of 's' picks x3 (G's C = I)
    row = list(P.y).index("s")
    gstates = [list(P.states).index(f"G_{x}") for x in ("x1", "x2", "x3")]
    np.testing.assert_allclose(b.C2[row, gstates], [0.0, 0.0, 1.0])
    # the error measurement is e = r - y: its C2 row is minus the plant's output row
    np.testing.assert_allclose(b.C2[0, gstates], [-1.0, 0.0, 0.0])


def test_more_tracked_outputs_than_inputs_is_refused_with_the_reason():
    G = _mimo_plant()
    with pytest.raises(InputError, match="with 2 inputs at most 2 independent outputs") as exc:
        mixsyn_plant(G, ["p", "q", "s"], W1=1.0, W2=1.0)
    assert exc.value.field == "tracked"


def test_dependent_tracked_outputs_are_refused():
    A = -np.eye(2)
    B = np.eye(2)
    C = np.array([[1.0, 1.0], [2.0, 2.0]])  # second output = 2 x first: rank 1
    G = control.ss(A, B, C, 0.0, inputs=["a", "b"], outputs=["p", "q"])
    with pytest.raises(InputError, match="not independent"):
        mixsyn_plant(G, ["p", "q"], W1=1.0, W2=1.0)


@pytest.mark.parametrize(
    "kwargs,err,match",
    [
        (dict(tracked=["nope"]), InputError, "not outputs of G"),
        (dict(tracked=["p"], extra_measurements=["p"], noise_weight=1e-3), InputError, "tracked already"),
        (dict(tracked=["p"], extra_measurements=["q"]), InputError, "noise weight"),
        (dict(tracked=["p"], W1_override={"x": 1.0}), WeightError, "exactly"),
        (dict(tracked=["p", "q"], W1_override=[1.0]), WeightError, "1 channel weights given for 2"),
        (dict(tracked=["p"], W1_override=control.tf(1, [1, -1])), WeightError, "unstable"),
    ],
)
def test_input_errors(kwargs, err, match):
    G = _mimo_plant()
    W1 = kwargs.pop("W1_override", 1.0)
    with pytest.raises(err, match=match):
        mixsyn_plant(G, W1=W1, W2=1.0, **kwargs)


def test_discrete_plant_requires_discrete_weights():
    Gd = control.sample_system(_sp_plant(), 0.01)
    with pytest.raises(WeightError, match="sample time"):
        mixsyn_plant(Gd, ["y"], W1=W1_SP, W2=1.0)
    W1d = control.sample_system(W1_SP, 0.01, method="tustin")
    P = mixsyn_plant(Gd, ["y"], W1=W1d, W2=1.0)
    assert P.is_discrete and P.dt == 0.01


def test_mimo_plant_with_every_weight_matches_an_interconnection_of_the_blocks():
    """The written-out state space equals python-control's general interconnect of the loop's blocks."""
    rng = np.random.default_rng(3)
    A = rng.standard_normal((4, 4)) - 3.0 * np.eye(4)
    G = control.ss(A, rng.standard_normal((4, 2)), rng.standard_normal((3, 4)), 0.1 * rng.standard_normal((3, 2)),
                   inputs=["a", "b"], outputs=["p", "q", "s"])
    W1, W2, W3 = W1_SP, W2_DYN, W3_DYN
    Wn = control.tf([1, 1], [1, 10])
    P = mixsyn_plant(G, ["p", "q"], W1=W1, W2=W2, W3=W3, extra_measurements=["s"], noise_weight=Wn)
    # independent construction: the loop of the module docstring, block by block
    blocks = [control.ss(G, inputs=["u0", "u1"], outputs=["gp", "gq", "gs"], name="G")]
    for k, (i, o) in enumerate([("r0", "e0"), ("r1", "e1")]):
        blocks.append(control.ss([], [], [], [[1.0, -1.0]], inputs=[i, ["gp", "gq"][k]], outputs=[o], name=f"d{k}"))
        blocks.append(control.ss(W1, inputs=[o], outputs=[f"z1{k}"], name=f"W1{k}"))
        blocks.append(control.ss(W3, inputs=[["gp", "gq"][k]], outputs=[f"z3{k}"], name=f"W3{k}"))
    for k in range(2):
        blocks.append(control.ss(W2, inputs=[f"u{k}"], outputs=[f"z2{k}"], name=f"W2{k}"))
    blocks.append(control.ss(Wn, inputs=["n"], outputs=["nw"], name="Wn"))
    blocks.append(control.ss([], [], [], [[1.0, 1.0]], inputs=["gs", "nw"], outputs=["m"], name="meas"))
    ref = control.interconnect(blocks, inplist=["r0", "r1", "n", "u0", "u1"],
                               outlist=["z10", "z11", "z20", "z21", "z30", "z31", "e0", "e1", "m"])
    w = np.logspace(-3, 3, 17)
    Href = freqresp(ref, w)
    np.testing.assert_allclose(freqresp(P.system, w), Href, rtol=1e-9, atol=1e-12 * np.abs(Href).max())
    assert P.system.nstates == 4 + 2 + 2 + 2 + 1
    assert P.z == ("W1_p", "W1_q", "W2_a", "W2_b", "W3_p", "W3_q") and P.y == ("e_p", "e_q", "s")
