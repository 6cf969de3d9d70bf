"""Uncertain elements and uncertain systems (helirobust.robust.uncertain, helirobust.robust.structure).

Expected values come from closed forms (the scalar LFT of a parameter, transfer functions written with the
sampled physical parameter values), from python-control's ``feedback`` / ``interconnect`` applied to the
sampled certain models (an independent implementation of the same loops), and from numpy's SVD for the
affine factorization.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from helirobust.errors import InputError, UnsupportedError, WeightError, WellPosednessError
from helirobust.robust.affine import fit_affine, model_mismatch
from helirobust.robust.lft import lft_lower, lft_upper
from helirobust.robust.structure import Block, BlockStructure, merge_structures
from helirobust.robust.uncertain import (
    UComplex,
    UDynamic,
    UncertainSystem,
    UReal,
    append,
    feedback,
    hstack,
    interconnect,
    parallel,
    series,
    vstack,
)

W = np.array([0.0, 0.05, 0.5, 1.7, 9.0, 60.0])


def fr(sys, w=W):
    """Frequency response by the textbook formula C (sI - A)^-1 B + D (z = e^{jw dt} in discrete time)."""
    A, B, C, D = (np.asarray(x) for x in (sys.A, sys.B, sys.C, sys.D))
    out = []
    for wk in w:
        s = np.exp(1j * wk * sys.dt) if sys.isdtime(strict=True) else 1j * wk
        out.append(C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D if A.size else D.astype(complex))
    return np.array(out)


def tf_fr(num, den, w=W):
    s = 1j * w
    return np.polyval(num, s) / np.polyval(den, s)


def first_order_plant():
    """G = k / (tau s + 1) with k = 2 +- 0.5 and tau = 0.5 +- 20 %, built by arithmetic."""
    k = UReal("k", 2.0, plusminus=0.5)
    tau = UReal("tau", 0.5, percent=20)
    integ = control.tf([1.0], [1.0, 0.0])
    G = k * feedback(tau.inv() * integ, 1)  # k * (1/(tau s)) / (1 + 1/(tau s)) = k / (tau s + 1)
    return G, k, tau


# ------------------------------------------------------------------------------------------------ elements


def test_mutools_example_as_element_and_by_arithmetic():
    # p = 2.4 + 0.4 delta has M = [[0, 1], [0.4, 2.4]] (Mu-tools convention, docs/architecture.md)
    p = UReal("p", 2.4, plusminus=0.4)
    np.testing.assert_allclose(p.lft_matrix, [[0.0, 1.0], [0.4, 2.4]], atol=1e-15)
    np.testing.assert_allclose(p.as_uncertain().M.D, [[0.0, 1.0], [0.4, 2.4]], atol=1e-15)
    # the same M built from a normalized element by arithmetic: 2.4 + 0.4 * d
    d = UReal("d", 0.0, range=(-1.0, 1.0))
    q = 2.4 + 0.4 * d
    np.testing.assert_allclose(q.M.D, [[0.0, 1.0], [0.4, 2.4]], atol=1e-15)
    assert q.structure == BlockStructure((Block.real("d"),))


def test_ureal_ranges_and_normalization():
    # closed forms: percent 20 of 5 -> [4, 6]; plusminus (-1, 3) of 2 -> [1, 5]
    a = UReal("a", 5.0, percent=20)
    assert (a.lower, a.upper) == pytest.approx((4.0, 6.0))
    b = UReal("b", 2.0, plusminus=(-1.0, 3.0))
    assert (b.lower, b.upper) == (1.0, 5.0)
    c = UReal("c", -3.0, percent=(-10, 50))  # |nominal| scales: [-3.3, -1.5]
    assert (c.lower, c.upper) == pytest.approx((-3.3, -1.5))
    for el in (a, b, c):
        # p(-1) = lower, p(0) = nominal, p(1) = upper by construction of the bilinear map
        assert el.physical(-1.0) == pytest.approx(el.lower)
        assert el.physical(0.0) == pytest.approx(el.nominal)
        assert el.physical(1.0) == pytest.approx(el.upper)
        grid = np.linspace(-1, 1, 21)
        vals = [el.physical(x) for x in grid]
        assert np.all(np.diff(vals) > 0)  # monotonic
        for x in grid:
            assert el.normalize(el.physical(x)) == pytest.approx(x, abs=1e-12)
            # the element's LFT matrix reproduces the parameter (second route: lft_upper)
            assert lft_upper(el.lft_matrix, x)[0, 0] == pytest.approx(el.physical(x), rel=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    ({}, "exactly one"),
    ({"percent": 10, "plusminus": 1}, "exactly one"),
    ({"range": (3.0, 4.0)}, "strictly inside"),
    ({"percent": -5}, "positive"),
    ({"plusminus": (1.0, 2.0)}, "strictly inside"),
])
def test_ureal_rejects_bad_ranges(kwargs, match):
    with pytest.raises(InputError, match=match):
        UReal("m", 2.0, **kwargs)


def test_element_names_and_weights_are_checked():
    with pytest.raises(InputError, match="identifier"):
        UReal("mass[0]", 1.0, percent=10)
    with pytest.raises(InputError, match="zero nominal"):
        UReal("z", 0.0, percent=10)
    with pytest.raises(InputError, match="radius"):
        UComplex("c", 1.0, 0.0)
    with pytest.raises(WeightError, match="stable"):
        UDynamic("d", 1, 1, weight=control.tf([1.0], [1.0, -1.0]))
    with pytest.raises(WeightError, match="SISO or 2x2"):
        UDynamic("d", 2, 1, weight=control.ss([[-1.0]], [[1.0, 1.0, 1.0]], [[1.0]], [[0.0, 0.0, 0.0]]))


# ------------------------------------------------------------------------------------------ evaluation


def test_delta_zero_gives_the_nominal_model():
    G, k, tau = first_order_plant()
    nom = G.nominal()
    # nominal closed form: 2 / (0.5 s + 1)
    np.testing.assert_allclose(fr(nom)[:, 0, 0], tf_fr([2.0], [0.5, 1.0]), rtol=1e-12)
    np.testing.assert_allclose(fr(G.evaluate({"k": 0.0, "tau": 0.0})), fr(nom), rtol=1e-12)


def test_sampling_equals_direct_substitution():
    G, k, tau = first_order_plant()
    rng = np.random.default_rng(7)
    deltas = G.sample_deltas(6, np.random.default_rng(7))
    samples = G.sample(6, rng)  # same seed: the same draws
    assert len(samples) == 6
    for d, S in zip(deltas, samples):
        assert -1.0 <= d["k"] <= 1.0 and -1.0 <= d["tau"] <= 1.0
        # closed form with the physical values: k / (tau s + 1)
        expected = tf_fr([k.physical(d["k"])], [tau.physical(d["tau"]), 1.0])
        np.testing.assert_allclose(fr(S)[:, 0, 0], expected, rtol=1e-10)
    # the draws are uniform on [-1, 1]: sample mean and variance of many draws (1/3 for U[-1, 1])
    many = np.array([d["k"] for d in G.sample_deltas(4000, np.random.default_rng(1))])
    assert abs(many.mean()) < 0.05 and abs(many.var() - 1.0 / 3.0) < 0.03


def test_substitute_physical_values_and_partial_substitution():
    G, k, tau = first_order_plant()
    d = G.normalize({"k": 2.3, "tau": 0.45})
    S = G.evaluate(d)
    np.testing.assert_allclose(fr(S)[:, 0, 0], tf_fr([2.3], [0.45, 1.0]), rtol=1e-10)  # closed form
    part = G.substitute({"tau": d["tau"]})
    assert part.structure.names == ("k",)
    np.testing.assert_allclose(fr(part.evaluate({"k": d["k"]})), fr(S), rtol=1e-10)
    with pytest.raises(InputError, match="no value for tau"):
        G.evaluate({"k": 0.1})
    with pytest.raises(InputError, match="no uncertain element named 'mass'"):
        G.substitute({"mass": 0.1})


def test_ill_posed_lft_raises():
    # Fu([[1, 1], [1, 0]], delta) = delta / (1 - delta): singular at delta = 1 (closed form)
    M = control.ss([], [], [], np.array([[1.0, 1.0], [1.0, 0.0]]))
    a = UReal("a", 0.0, plusminus=1.0)
    U = UncertainSystem(M, BlockStructure((Block.real("a"),)), (a,))
    assert U.evaluate({"a": 0.5}).D[0, 0] == pytest.approx(0.5 / (1 - 0.5))
    with pytest.raises(WellPosednessError, match=r"I - D11 Delta is singular"):
        U.evaluate({"a": 1.0})
    # a feedback loop around a unit feedthrough with positive unit feedback: I - D_K D_G = 0
    with pytest.raises(WellPosednessError, match=r"I - D_K D_G"):
        feedback(2.0 * a + 1.0, 1.0, sign=+1)


# -------------------------------------------------------------------------------------------- feedback


def test_feedback_of_uncertain_plant_sampled_equals_feedback_of_sampled_plant():
    G, k, tau = first_order_plant()
    Kc = control.tf([3.0, 1.0], [0.1, 1.0])  # lead compensator with feedthrough
    L = feedback(G * Kc, 1)
    assert L.structure.names == ("k", "tau")  # the closed loop is still uncertain
    for d in G.sample_deltas(5, np.random.default_rng(11)):
        ref = control.feedback(G.evaluate(d) * Kc, 1)  # python-control on the sampled plant
        np.testing.assert_allclose(fr(L.evaluate(d)), fr(ref), rtol=1e-9, atol=1e-12)
    # the controller is uncertain too and shares k with the plant: k merges into one repeated block
    Ku = k * control.tf([1.0], [0.2, 1.0])
    L2 = feedback(G, Ku)
    assert [(b.name, b.repeat) for b in L2.structure] == [("k", 2), ("tau", 1)]
    for d in L2.sample_deltas(4, np.random.default_rng(12)):
        ref = control.feedback(G.evaluate(d), Ku.evaluate({"k": d["k"]}))
        np.testing.assert_allclose(fr(L2.evaluate(d)), fr(ref), rtol=1e-9, atol=1e-12)


def test_discrete_time_feedback_keeps_timebase_and_uncertainty():
    dt = 0.02
    a = UReal("a", 0.9, plusminus=0.05)
    z1 = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], dt=dt)  # one-step delay 1/z
    G = a * z1 * control.ss([[0.5]], [[1.0]], [[0.5]], [[0.2]], dt=dt)
    L = feedback(G, 0.5)
    assert L.dt == dt
    for d in L.sample_deltas(3, np.random.default_rng(3)):
        ref = control.feedback(G.evaluate(d), 0.5)
        np.testing.assert_allclose(fr(L.evaluate(d)), fr(ref), rtol=1e-10, atol=1e-12)
    with pytest.raises(InputError, match="timebase"):
        series(G, control.tf([1.0], [1.0, 1.0]))


def test_lft_lower_with_controller_matches_interconnect_of_samples():
    G, k, tau = first_order_plant()
    Gs = G.rename(inputs=["u"], outputs=["y"], name="G")
    # generalized plant P: inputs (r, u), outputs (z = y, e = r - y)
    P = interconnect(
        [Gs, control.summing_junction(["r", "-y"], "e", name="sum")],
        inplist=["r", "G.u"], outlist=["G.y", "sum.e"], inputs=["r", "u"], outputs=["z", "e"], name="P")
    assert P.input_labels == ["r", "u"] and P.output_labels == ["z", "e"]
    K = control.ss([[-1.0]], [[1.0]], [[4.0]], [[0.0]], inputs=["e"], outputs=["u"], name="K")  # 4/(s+1)
    T = P.lft_lower(K)
    assert T.input_labels == ["r"] and T.output_labels == ["z"]
    assert T.structure.names == ("k", "tau")
    for d in G.sample_deltas(4, np.random.default_rng(5)):
        Gd = G.evaluate(d)
        ref = control.feedback(Gd * K, 1)  # python-control: T = G K / (1 + G K)
        np.testing.assert_allclose(fr(T.evaluate(d)), fr(ref), rtol=1e-9, atol=1e-12)
        # closing the sampled generalized plant gives the same (sample and close commute)
        np.testing.assert_allclose(fr(lft_lower(P.evaluate(d), K)), fr(ref), rtol=1e-9, atol=1e-12)
    # by names, with the loop channels picked explicitly
    T2 = P.lft_lower(K, measurements=["e"], controls=["u"])
    np.testing.assert_allclose(fr(T2.nominal()), fr(T.nominal()), rtol=1e-12)
    # P22 = g (nominal 1) closed with K = 1: I - D22 K = 0 at the nominal (closed form)
    Pbad = UReal("g", 1.0, plusminus=0.5) * control.ss([], [], [], [[1.0, 1.0], [1.0, 1.0]])
    with pytest.raises(WellPosednessError, match="I - D22 K"):
        Pbad.lft_lower(control.ss([], [], [], [[1.0]]))


# --------------------------------------------------------------------------- structure and interconnect


def two_uncertain_systems():
    a = UReal("a", 1.0, percent=10)
    b = UReal("b", -2.0, plusminus=0.3)
    c = UReal("c", 0.5, range=(0.2, 0.6))
    s1 = control.ss([[-1.0, 0.3], [0.0, -2.0]], [[1.0], [0.5]], [[1.0, 1.0]], [[0.1]])
    s2 = control.ss([[-3.0]], [[1.0]], [[2.0]], [[0.0]])
    G1 = ((a * a) * s1 + b * s2).rename(inputs=["u1"], outputs=["y1"], name="G1")  # a twice, b once
    G2 = (b * control.tf([1.0], [1.0, 4.0]) + c).rename(inputs=["u2"], outputs=["y2"], name="G2")
    return G1, G2, (a, b, c)


def test_repeated_and_multiple_parameters_keep_order_and_names_through_interconnection():
    G1, G2, (a, b, c) = two_uncertain_systems()
    assert [(blk.name, blk.repeat) for blk in G1.structure] == [("a", 2), ("b", 1)]
    H = interconnect([G1, G2], connections=[["G2.u2", "G1.y1"]], inplist=["G1.u1"], outlist=["G2.y2", "G1.y1"],
                     inputs=["r"], outputs=["y", "m"], name="H")
    assert [(blk.name, blk.kind, blk.repeat) for blk in H.structure] == [("a", "real", 2), ("b", "real", 2),
                                                                         ("c", "real", 1)]
    assert H.M.input_labels[:5] == ["a[0]", "a[1]", "b[0]", "b[1]", "c[0]"]
    assert H.M.output_labels[:5] == ["a[0]", "a[1]", "b[0]", "b[1]", "c[0]"]
    assert H.input_labels == ["r"] and H.output_labels == ["y", "m"]
    assert H.elements == (a, b, c)
    for d in H.sample_deltas(4, np.random.default_rng(21)):
        S1, S2 = G1.evaluate({"a": d["a"], "b": d["b"]}), G2.evaluate({"b": d["b"], "c": d["c"]})
        ref = control.interconnect([S1, S2], connections=[["G2.u2", "G1.y1"]], inplist=["G1.u1"],
                                   outlist=["G2.y2", "G1.y1"])  # python-control on the samples
        np.testing.assert_allclose(fr(H.evaluate(d)), fr(ref), rtol=1e-8, atol=1e-10)
    # the element order is the order of first appearance
    H2 = interconnect([G2, G1], connections=[["G2.u2", "G1.y1"]], inplist=["G1.u1"], outlist=["G2.y2"])
    assert H2.structure.names == ("b", "c", "a")
    # series / append / feedback keep the same bookkeeping
    assert series(G1, G2).structure.names == ("a", "b", "c")
    Ap = append(G1, G2)
    assert Ap.input_labels == ["u1", "u2"] and Ap.output_labels == ["y1", "y2"]
    assert [blk.repeat for blk in feedback(G1, G2).structure] == [2, 2, 1]


def test_interconnect_solves_algebraic_loops_exactly():
    # both systems have feedthrough around the loop (python-control's own interconnect fails here with
    # "algebraic loop detected"); reference: the closed form of a static loop y = g (r - h y) -> g/(1+gh)
    g = UReal("g", 2.0, plusminus=0.5)
    G = (g * control.ss([], [], [], [[1.0]])).rename(inputs=["e"], outputs=["y"], name="G")
    Hh = control.ss([], [], [], [[3.0]], inputs=["y"], outputs=["f"], name="H")
    S = control.summing_junction(["r", "-f"], "e", name="S")
    L = interconnect([G, Hh, S], inplist=["r"], outlist=["y"])
    for dg in (-1.0, 0.0, 0.7):
        gv = g.physical(dg)
        assert L.evaluate({"g": dg}).D[0, 0] == pytest.approx(gv / (1 + 3.0 * gv), rel=1e-12)


def test_parallel_hstack_vstack_and_inverse():
    G1, G2, (a, b, c) = two_uncertain_systems()
    P = parallel(G1, G2.rename(inputs=["u1"], outputs=["y1"]))
    V = vstack(G1, G2.rename(inputs=["u1"]))
    Hs = hstack(G1, G2)
    for d in P.sample_deltas(3, np.random.default_rng(2)):
        f1 = fr(G1.evaluate({"a": d["a"], "b": d["b"]}))
        f2 = fr(G2.evaluate({"b": d["b"], "c": d["c"]}))
        np.testing.assert_allclose(fr(P.evaluate(d)), f1 + f2, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(fr(V.evaluate(d)), np.concatenate([f1, f2], axis=1), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(fr(Hs.evaluate(d)), np.concatenate([f1, f2], axis=2), rtol=1e-10,
                                   atol=1e-12)
        # inverse: 1 / G2(jw) pointwise (G2 has feedthrough c)
        Gi = G2.inv()
        dd = {"b": d["b"], "c": d["c"]}
        np.testing.assert_allclose(fr(Gi.evaluate(dd)), 1.0 / fr(G2.evaluate(dd)), rtol=1e-10)
    assert V.output_labels == ["y1", "y2"] and Hs.input_labels == ["u1", "u2"]


def test_merging_rules():
    m = merge_structures([BlockStructure((Block.real("a", 2), Block.complex("c"))),
                          BlockStructure((Block.real("b"), Block.real("a", 1)))])
    assert [(blk.name, blk.repeat) for blk in m.structure] == [("a", 3), ("c", 1), ("b", 1)]
    # rows of the merged Delta come from (part, row): a from part 0 rows 0,1 then part 1 row 1
    assert m.row_source == ((0, 0), (0, 1), (1, 1), (0, 2), (1, 0))
    with pytest.raises(UnsupportedError, match="repeated full block"):
        merge_structures([BlockStructure((Block.full("d", 2, 1),)), BlockStructure((Block.full("d", 2, 1),))])
    with pytest.raises(InputError, match="one name must mean one element"):
        merge_structures([BlockStructure((Block.real("x"),)), BlockStructure((Block.complex("x"),))])
    # two different elements under one name
    with pytest.raises(InputError, match="two different elements"):
        UReal("p", 1.0, percent=10) + UReal("p", 1.0, percent=20)
    # the structure as records for reports
    assert m.structure.describe()[0] == {"name": "a", "kind": "real", "rows": 3, "cols": 3, "repeat": 3,
                                         "repeated": True}


# ------------------------------------------------------------------------------------ complex, dynamic


def test_dynamic_uncertainty_samples_stay_inside_the_weighted_ball():
    # multiplicative uncertainty G (1 + W Delta) with W = 0.2 (s + 1) / (0.05 s + 1): every sample
    # satisfies |G_s - G| <= |W G| at each frequency (||Delta||_inf <= 1, closed-form bound)
    G = control.tf([4.0], [1.0, 2.0, 4.0])
    Wt = control.tf([0.2, 0.2], [0.05, 1.0])
    dyn = UDynamic("unmod", 1, 1, weight=Wt)
    Gu = G * (1 + dyn)
    assert [(blk.name, blk.kind, blk.rows, blk.cols) for blk in Gu.structure] == [("unmod", "full", 1, 1)]
    Gw, Ww = fr(control.ss(G))[:, 0, 0], fr(control.ss(Wt))[:, 0, 0]
    samples = Gu.sample(20, np.random.default_rng(4))
    reached = 0.0
    for S in samples:
        dev = np.abs(fr(S)[:, 0, 0] - Gw)
        assert np.all(dev <= np.abs(Ww * Gw) * (1 + 1e-9) + 1e-12)
        reached = max(reached, float(np.max(dev / np.abs(Ww * Gw))))
    assert reached > 0.5  # the samples are not all trivially small
    np.testing.assert_allclose(fr(Gu.nominal()), fr(control.ss(G)), rtol=1e-12, atol=1e-14)


def test_complex_block_samples_and_frequency_domain_substitution():
    c = UComplex("c", 1.5, 0.5)
    U = c * control.tf([1.0], [1.0, 1.0])
    for S in U.sample(10, np.random.default_rng(8)):
        # |p(jw) - 1.5| <= 0.5 for the sampled p(s) = S(s) (s + 1) (closed form of the block)
        p = fr(S)[:, 0, 0] * (1j * W + 1.0)
        assert np.all(np.abs(p - 1.5) <= 0.5 + 1e-9)
    # a complex delta acts through the frequency response: Fu(M(jw), Delta) = (1.5 + 0.5 delta)/(jw + 1)
    delta = 0.6 * np.exp(0.8j)
    Dl = U.delta_matrix({"c": delta})
    Mw = fr(U.M)
    for k, wk in enumerate(W):
        np.testing.assert_allclose(lft_upper(Mw[k], Dl), [[(1.5 + 0.5 * delta) / (1j * wk + 1.0)]], rtol=1e-12)
    with pytest.raises(UnsupportedError, match="complex value"):
        U.evaluate({"c": 0.3j})


def test_dynamic_mimo_block_and_shared_dynamic_block_rejected():
    dyn = UDynamic("D", 2, 3)
    U = dyn.as_uncertain()
    assert (U.noutputs, U.ninputs) == (2, 3)
    N = np.array([[0.1, 0.2, 0.0], [0.0, -0.3, 0.4]])
    np.testing.assert_allclose(U.evaluate({"D": N}).D, N)  # y = Delta u with Delta = N
    for S in U.sample(5, np.random.default_rng(9)):
        for F in fr(S):
            assert np.linalg.norm(F, 2) <= 1 + 1e-12  # ||Delta||_inf <= 1
    with pytest.raises(UnsupportedError, match="repeated full block"):
        U + U


# ------------------------------------------------------------------------------------------- affine


def random_named_ss(rng, n, m, p):
    A = rng.standard_normal((n, n)) - 3 * np.eye(n)
    return control.ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), np.zeros((p, m)),
                      states=[f"s{i}" for i in range(n)], inputs=[f"in{i}" for i in range(m)],
                      outputs=[f"out{i}" for i in range(p)], name="plant")


def test_from_affine_factors_to_numerical_rank():
    rng = np.random.default_rng(13)
    n, m, p = 4, 2, 3
    sys0 = random_named_ss(rng, n, m, p)
    mass = UReal("mass", 1.2, percent=20)
    ixx = UReal("Ixx", 0.3, percent=10)
    # mass term of rank 2 with a tiny third singular value; Ixx term of rank 1 in A only
    U_, _ = np.linalg.qr(rng.standard_normal((n + p, 3)))
    V_, _ = np.linalg.qr(rng.standard_normal((n + m, 3)))
    sv = np.array([3.0, 0.7, 1e-13])
    phi = U_ @ np.diag(sv) @ V_.T
    dA, dB, dC, dD = phi[:n, :n], phi[:n, n:], phi[n:, :n], phi[n:, n:]
    dA2 = np.outer(rng.standard_normal(n), rng.standard_normal(n))
    res = UncertainSystem.from_affine(sys0, [(mass, dA, dB, dC, dD), (ixx, dA2, None, None, None)], rtol=1e-10)
    assert res.ranks == {"mass": 2, "Ixx": 1}
    disc = res.discarded["mass"]
    assert len(disc) == 4  # min(7, 6) = 6 singular values, 2 kept
    assert disc[0] == pytest.approx(1e-13, rel=1e-3)  # the constructed third value
    assert max(disc[1:]) < 1e-14  # the rest are round-off of an exactly rank-3 matrix
    np.testing.assert_allclose(res.factors[0].singular_values[:2], [3.0, 0.7], rtol=1e-12)
    U = res.system
    assert [(blk.name, blk.repeat) for blk in U.structure] == [("mass", 2), ("Ixx", 1)]
    assert U.state_labels == sys0.state_labels and U.input_labels == sys0.input_labels
    assert U.output_labels == sys0.output_labels
    for dm, di in ((0.7, -0.4), (-1.0, 1.0), (0.0, 0.0)):
        S = U.evaluate({"mass": dm, "Ixx": di})
        # closed form: A0 + dm dA + di dA2, etc. (up to the dropped 1e-13 singular value)
        np.testing.assert_allclose(S.A, sys0.A + dm * dA + di * dA2, atol=1e-12)
        np.testing.assert_allclose(S.B, sys0.B + dm * dB, atol=1e-12)
        np.testing.assert_allclose(S.C, sys0.C + dm * dC, atol=1e-12)
        np.testing.assert_allclose(S.D, sys0.D + dm * dD, atol=1e-12)
    # a looser tolerance drops the 0.7 singular value too
    loose = UncertainSystem.from_affine(sys0, [(mass, dA, dB, dC, dD)], rtol=0.5)
    assert loose.ranks == {"mass": 1} and loose.discarded["mass"][0] == pytest.approx(0.7, rel=1e-12)
    with pytest.raises(InputError, match="shape"):
        UncertainSystem.from_affine(sys0, [(mass, np.zeros((2, 2)), None, None, None)])


def test_from_affine_discrete_and_feedback_keeps_bookkeeping():
    rng = np.random.default_rng(17)
    sys0 = control.ss([[0.5, 0.1], [0.0, 0.8]], [[1.0], [0.5]], [[1.0, 0.0]], [[0.0]], dt=0.1)
    m = UReal("m", 2.0, percent=30)
    dA = 0.05 * rng.standard_normal((2, 2))
    dB = 0.1 * rng.standard_normal((2, 1))
    U = UncertainSystem.from_affine(sys0, [(m, dA, dB, None, None)]).system
    assert U.dt == 0.1
    L = U.feedback(0.4)
    for dm in (-1.0, 0.3, 1.0):
        direct = control.ss(sys0.A + dm * dA, sys0.B + dm * dB, sys0.C, sys0.D, dt=0.1)
        np.testing.assert_allclose(fr(L.evaluate({"m": dm})), fr(control.feedback(direct, 0.4)), rtol=1e-10,
                                   atol=1e-12)


def test_fit_affine_and_model_mismatch_against_closed_forms():
    # models with a known quadratic term: A(delta) = diag(-1 + 0.1 d + 0.05 d^2, -2 + 0.3 d), B(delta) = B0 (1 + 0.2 d)
    B0 = np.array([[1.0], [0.5]])

    def model(dl):
        return control.ss(np.diag([-1 + 0.1 * dl + 0.05 * dl ** 2, -2 + 0.3 * dl]), B0 * (1 + 0.2 * dl),
                          [[1.0, 0.0]], [[0.0]], states=["p", "q"], inputs=["u"], outputs=["y"], name="m")

    grid = [-1.0, -0.5, 0.5, 1.0]
    fit = fit_affine(grid, [model(x) for x in grid], nominal=model(0.0))
    # symmetric deltas: sum d^3 = 0, so the slope is exactly the linear coefficient (closed form)
    np.testing.assert_allclose(fit.dA, np.diag([0.1, 0.3]), atol=1e-14)
    np.testing.assert_allclose(fit.dB, 0.2 * B0, atol=1e-14)
    np.testing.assert_allclose(fit.nominal.A, np.diag([-1.0, -2.0]), atol=0)
    assert fit.nominal.state_labels == ["p", "q"]
    # without a nominal the intercept absorbs mean(d^2) * 0.05 = 0.3125 * 0.05 (least squares, closed form)
    free = fit_affine(grid, [model(x) for x in grid])
    assert free.nominal.A[0, 0] == pytest.approx(-1 + 0.05 * np.mean(np.square(grid)), abs=1e-14)
    # the fitted model against the true one at delta = 1: eigenvalue error 0.05 (the dropped d^2 term)
    m = UReal("m", 2.0, percent=20)
    U = UncertainSystem.from_affine(fit.nominal, [(m, fit.dA, fit.dB, fit.dC, fit.dD)]).system
    mm = model_mismatch(U, {"m": 1.0}, model(1.0))
    assert mm.eig_error == pytest.approx(0.05, abs=1e-12)
    np.testing.assert_allclose(np.sort(mm.eig_reference.real), [-1.7, -0.85], atol=1e-12)
    ref = model(1.0)
    Sref = np.block([[ref.A, ref.B], [ref.C, ref.D]])
    diff = np.zeros_like(Sref)
    diff[0, 0] = -0.05
    assert mm.rel_matrix_error == pytest.approx(np.linalg.norm(diff, 2) / np.linalg.norm(Sref, 2), rel=1e-10)
    assert fit.rel_errors[-1] == pytest.approx(mm.rel_matrix_error, rel=1e-10)  # two routes agree
    with pytest.raises(InputError, match="two distinct"):
        fit_affine([0.5, 0.5], [model(0.5), model(0.5)])


def test_evaluate_batch_matches_evaluate_one_at_a_time():
    from helirobust.robust.plant import named_ss

    # second method: UncertainSystem.evaluate one sample at a time
    G = named_ss([[-1.0, 2.0], [0.0, -3.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.5]], 0.0, inputs=["u"], outputs=["y"])
    k = UReal("k", 2.0, percent=30)
    a = UReal("a", 1.0, range=(0.5, 2.0))  # asymmetric: its LFT has M11 != 0
    sysu = (k * G).feedback(a)  # two real elements, one inside a feedback loop (D11 != 0)
    deltas = np.array([[-1.0, 0.3], [0.0, 0.0], [0.7, -0.9], [1.0, 1.0]])
    names = list(sysu.structure.names)
    A, B, C, D = sysu.evaluate_batch(deltas[:, [("k", "a").index(n) for n in names]])
    for i, d in enumerate(deltas):
        ref = sysu.evaluate({"k": d[0], "a": d[1]})
        for got, want in zip((A[i], B[i], C[i], D[i]), (ref.A, ref.B, ref.C, ref.D)):
            np.testing.assert_allclose(got, np.asarray(want), rtol=1e-12, atol=1e-12)
    with pytest.raises(InputError, match="shape"):
        sysu.evaluate_batch(np.zeros((3, 5)))
    with pytest.raises(InputError, match="finite"):
        sysu.evaluate_batch(np.full((2, 2), np.nan))


def test_evaluate_batch_names_an_ill_posed_sample_and_refuses_complex_blocks():
    # Fu([[1, 1], [1, 0]], delta) = delta / (1 - delta): singular at delta = 1 (closed form)
    M = control.ss([], [], [], np.array([[1.0, 1.0], [1.0, 0.0]]))
    U = UncertainSystem(M, BlockStructure((Block.real("a"),)), (UReal("a", 0.0, plusminus=1.0),))
    D = U.evaluate_batch(np.array([0.5, -0.5]))[3]
    np.testing.assert_allclose(D[:, 0, 0], [0.5 / (1 - 0.5), -0.5 / (1 + 0.5)])
    with pytest.raises(WellPosednessError, match="sample 1"):
        U.evaluate_batch(np.array([0.5, 1.0]))
    Uc = UncertainSystem(M, BlockStructure((Block.complex("c"),)), (UComplex("c", 0.0, radius=1.0),))
    with pytest.raises(UnsupportedError, match="real"):
        Uc.evaluate_batch(np.zeros((1, 1)))


def test_with_state_order_is_a_similarity_transform():
    """Permuting the states by name changes no member of the family: the frequency response of the system at a
    drawn delta is the same before and after (independent evaluation at s = 0.7j), and the names follow."""
    k = UReal("k", 2.0, percent=30)
    G = control.ss([[-1.0, 2.0], [0.0, -3.0]], [[0.0], [1.0]], [[1.0, 0.0]], 0, states=["a", "b"],
                   inputs=["u"], outputs=["y"])
    U = series(k * control.ss([[-5.0]], [[1.0]], [[5.0]], 0, states=["c"], inputs=["u"], outputs=["w"]), G)
    order = ["b", "c", "a"] if set(U.state_labels) == {"a", "b", "c"} else list(reversed(U.state_labels))
    P = U.with_state_order(order)
    assert list(P.state_labels) == order
    for d in (-1.0, 0.3, 1.0):
        a, b = U.evaluate({"k": d}), P.evaluate({"k": d})
        np.testing.assert_allclose(a(0.7j), b(0.7j), rtol=1e-12)
    with pytest.raises(InputError, match="states"):
        U.with_state_order(order[:-1])
