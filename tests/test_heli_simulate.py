"""Closed-loop scenario simulation (helirobust.heli.closed_loop): the linear loop against independent references
(scipy's ZOH discretization and recursion of a closed loop derived by hand), the sampled-data loop against a
step-by-step reference, seeds, divergence as an exit status, the uncertainty family, unit steps and the
nonlinear bridge."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from helirobust.errors import ConfigError, InputError
from helirobust.heli import closed_loop as S
from helirobust.heli import loop_model as LM
from helirobust.heli import closed_loop_results as R
from helirobust.heli.flight import design_flight as NL
from helirobust.heli.parameter_uncertainty import mass_uncertainty
from helirobust.heli.scenarios import Disturbance, NoiseSpec, Reference, Scenario, load_scenario
from helirobust.heli.subsystems import lat_long
from helirobust.robust.hinf import hinfsyn
from helirobust.robust.exit_status import ExitStatus
from helirobust.robust.mixsyn import mixsyn_plant
from helirobust.robust.plant import named_ss
from helirobust.robust.weights import performance_weight

NOISE = NoiseSpec({"theta": 0.0035, "phi": 0.0035, "p": 0.0087, "q": 0.0087}, 30.0)


def _scenario(duration=6.0, dt=0.01, references=None, disturbances=(), noise=NOISE, absolute=False):
    refs = references if references is not None else (
        Reference("theta", (0.5, 3.0), (0.05, -0.02)), Reference("phi", (1.0,), (0.04,)))
    return Scenario(name="test", description="", flight="hover", duration_s=duration, dt_s=dt, references=refs,
                    disturbances=tuple(disturbances), noise=noise, references_absolute=absolute)


DIST = (Disturbance("theta", 2.0, 0.01), Disturbance("p", 4.0, -0.02), Disturbance("delta_a", 2.5, 0.003, "input"))


@pytest.fixture(scope="module")
def hover_hinf(xcell60, hover_trim, hover_lin):
    """X-Cell hover, lateral-longitudinal model, and an S/KS H-inf controller tracking theta and phi and
    measuring q and p (one suboptimal solve at gamma = 1; gamma_opt is about 0.6 for these weights):
    (airframe, trim, plant, controller)."""
    af, tp = xcell60, hover_trim
    G = lat_long(hover_lin.sys)
    P = mixsyn_plant(G, ["theta", "phi"], W1=performance_weight(M=2.0, w0=3.0, A=1e-3), W2=0.5,
                     extra_measurements=["q", "p"], noise_weight=1e-3)
    K = hinfsyn(P, gamma=1.0).controller
    return af, tp, G, K


@pytest.fixture(scope="module")
def loop(hover_hinf):
    af, tp, G, K = hover_hinf
    um = mass_uncertainty(af, 0.2, subsystem="lat-long", grid=(-1.0, 0.0, 1.0))
    return LM.LoopModel(G, K, uncertain=um, trim_point=tp, airframe=af, name="test-hover")


def _reference_closed_loop(G, K):
    """The closed loop derived by hand from the loop equations (module docstring), matrices only.

    State [x_G; x_K]; inputs [ref_t, dy_m, n_m, du_c]; outputs the plant outputs y = C x.
    """
    A, B, C, D = (np.asarray(M, float) for M in (G.A, G.B, G.C, G.D))
    assert not D.any()
    Ak, Bk, Ck, Dk = (np.asarray(M, float) for M in (K.A, K.B, K.C, K.D))
    outs, ins = list(G.output_labels), list(G.input_labels)
    tracked = [s[2:] for s in K.input_labels if s.startswith("e_")]
    measured = list(dict.fromkeys(tracked + [s for s in K.input_labels if not s.startswith("e_")]))
    nt, nm, nc, n = len(tracked), len(measured), len(ins), A.shape[0]
    # controller input v = Cv x + Fv w
    Cv = np.zeros((K.ninputs, n))
    Fv = np.zeros((K.ninputs, nt + 2 * nm + nc))
    for i, lab in enumerate(K.input_labels):
        ch, sign = (lab[2:], -1.0) if lab.startswith("e_") else (lab, 1.0)
        Cv[i] = sign * C[outs.index(ch)]
        Fv[i, nt + measured.index(ch)] = sign                      # output disturbance
        Fv[i, nt + nm + measured.index(ch)] = sign               # noise
        if sign < 0:
            Fv[i, tracked.index(ch)] = 1.0                      # reference
    Bu = B[:, [ins.index(c) for c in K.output_labels]]          # plant columns driven by the controller
    Bdu = np.hstack([np.zeros((n, nt + 2 * nm)), B])             # input disturbance on every plant input
    Acl = np.block([[A + Bu @ Dk @ Cv, Bu @ Ck], [Bk @ Cv, Ak]])
    Bcl = np.vstack([Bu @ Dk @ Fv + Bdu, Bk @ Fv])
    Ccl = np.hstack([C, np.zeros((C.shape[0], Ak.shape[0]))])
    return Acl, Bcl, Ccl, np.zeros((C.shape[0], Bcl.shape[1]))


def _inputs(res):
    """The exogenous histories of a result in the reference loop's input order."""
    return np.hstack([res.references.values, res.output_disturbances.values, res.noise.values,
                      res.input_disturbances.values])


def test_linear_loop_matches_scipy_zoh_of_hand_derived_closed_loop(hover_hinf, loop):
    _, _, G, K = hover_hinf
    res = S.simulate_linear(loop, _scenario(disturbances=DIST), np.random.default_rng(3))
    assert res.status is ExitStatus.COMPLETED and res.n_samples == 601  # 6 s at 0.01 s, both ends
    assert res.noise.values.any() and res.input_disturbances["delta_a"].any()
    Acl, Bcl, Ccl, Dcl = _reference_closed_loop(G, K)
    # Independent reference: scipy's ZOH discretization and its own recursion (scipy.signal.dlsim).
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((Acl, Bcl, Ccl, Dcl), 0.01, method="zoh")
    _, y_ref, _ = scipy.signal.dlsim((Ad, Bd, Cd, Dd, 0.01), _inputs(res))
    scale = np.abs(y_ref).max(axis=0)
    np.testing.assert_allclose(res.outputs.values, y_ref, rtol=0, atol=1e-8 * scale.max())
    # and the measurement / error / applied-input algebra of the loop (module docstring)
    np.testing.assert_allclose(res.measurements["q"], res.outputs["q"] + res.output_disturbances["q"]
                               + res.noise["q"], atol=1e-12)
    np.testing.assert_allclose(res.errors["theta"], res.references["theta"] - res.measurements["theta"], atol=1e-12)
    np.testing.assert_allclose(res.applied_inputs.values, res.controls.values + res.input_disturbances.values,
                               atol=1e-15)


def test_linear_loop_matches_control_forced_response_for_smooth_inputs(hover_hinf, loop):
    """control.forced_response interpolates inputs linearly; with inputs constant between grid samples except
    at the grid points themselves the ZOH and its FOH differ only inside the step intervals, so compare a
    scenario whose only input is a reference step at t = 0 (constant thereafter: both holds agree)."""
    import control

    _, _, G, K = hover_hinf
    sc = _scenario(references=(Reference("theta", (0.0,), (0.03,)),), noise=NoiseSpec())
    res = S.simulate_linear(loop, sc)
    Acl, Bcl, Ccl, Dcl = _reference_closed_loop(G, K)
    U = _inputs(res)
    out = control.forced_response(control.ss(Acl, Bcl, Ccl, Dcl), T=res.t, U=U.T)
    np.testing.assert_allclose(res.outputs.values, out.outputs.T, atol=1e-7 * np.abs(out.outputs).max())


def test_sampled_data_loop_matches_step_by_step_reference(hover_hinf, loop):
    _, _, G, K = hover_hinf
    res = S.simulate_linear(loop, _scenario(disturbances=DIST), np.random.default_rng(5), controller_rate_hz=50.0)
    assert res.sampled_data and res.dt == pytest.approx(0.02) and res.t.size == 301
    # Reference: plant and controller discretized by scipy (ZOH at 0.02 s), the loop run one sample at a time.
    Ts = 0.02
    Ad, Bd, Cd, _, _ = scipy.signal.cont2discrete((G.A, G.B, G.C, G.D), Ts, method="zoh")
    Akd, Bkd, Ckd, Dkd, _ = scipy.signal.cont2discrete((K.A, K.B, K.C, K.D), Ts, method="zoh")
    outs, ins = list(G.output_labels), list(G.input_labels)
    x, xk = np.zeros(G.nstates), np.zeros(K.nstates)
    Y = []
    for k in range(res.t.size):
        y = Cd @ x
        Y.append(y)
        v = []
        for lab in K.input_labels:
            ch = lab[2:] if lab.startswith("e_") else lab
            ym = y[outs.index(ch)] + res.output_disturbances[ch][k] + res.noise[ch][k]
            v.append(res.references[ch][k] - ym if lab.startswith("e_") else ym)
        v = np.array(v)
        u = Ckd @ xk + Dkd @ v
        up = np.array([u[list(K.output_labels).index(c)] for c in ins]) + res.input_disturbances.values[k]
        x, xk = Ad @ x + Bd @ up, Akd @ xk + Bkd @ v
    Y = np.array(Y)
    np.testing.assert_allclose(res.outputs.values, Y, atol=1e-9 * np.abs(Y).max())
    cl = LM.closed_loop(loop, controller_rate_hz=50.0)
    assert cl.dt == pytest.approx(0.02)


def test_discrete_controller_runs_at_its_own_rate(hover_hinf, loop):
    import dataclasses

    from helirobust.robust.discretize import discretize

    Kd = discretize(loop.controller, 0.02, "zoh").statespace()
    dloop = dataclasses.replace(loop, controller=Kd)
    a = S.simulate_linear(dloop, _scenario(noise=NoiseSpec()))
    b = S.simulate_linear(loop, _scenario(noise=NoiseSpec()), controller_rate_hz=50.0)
    np.testing.assert_array_equal(a.outputs.values, b.outputs.values)  # same ZOH controller, same loop
    with pytest.raises(InputError, match="cannot run at"):
        S.simulate_linear(dloop, _scenario(noise=NoiseSpec()), controller_rate_hz=100.0)


def test_same_seed_same_run_and_noise_needs_rng(loop):
    sc = _scenario(disturbances=DIST)
    a = S.simulate_linear(loop, sc, np.random.default_rng(11))
    b = S.simulate_linear(loop, sc, np.random.default_rng(11))
    c = S.simulate_linear(loop, sc, np.random.default_rng(12))
    np.testing.assert_array_equal(a.outputs.values, b.outputs.values)
    np.testing.assert_array_equal(a.noise.values, b.noise.values)
    assert not np.array_equal(a.noise.values, c.noise.values)
    with pytest.raises(InputError, match="numpy.random.Generator"):
        S.simulate_linear(loop, sc)
    quiet = S.simulate_linear(loop, sc, noise=False)
    assert not quiet.noise.values.any()


def test_unstable_loop_ends_with_its_exit_status(hover_hinf, loop):
    import dataclasses

    af, tp, G, K = hover_hinf
    # Positive feedback of 40 x the controller: the loop is unstable (checked below from its eigenvalues).
    Kbad = named_ss(K.A, K.B, -40.0 * np.asarray(K.C), -40.0 * np.asarray(K.D), 0, inputs=K.input_labels,
                    outputs=K.output_labels, states=K.state_labels)
    bad = dataclasses.replace(loop, controller=Kbad, uncertain=None)
    assert np.linalg.eigvals(LM.closed_loop(bad).A).real.max() > 0
    res = S.simulate_linear(bad, _scenario(duration=30.0), np.random.default_rng(0), divergence_bound=1e3)
    assert res.status is ExitStatus.DIVERGED and "diverged" in res.reason
    assert res.t[-1] < 30.0 and res.n_samples < res.n_requested
    assert res.outputs.values.shape[0] == res.n_samples == res.references.values.shape[0]
    assert np.all(np.isfinite(res.outputs.values))


def test_unstable_loop_below_the_bound_is_diverged_not_completed(hover_hinf, loop):
    """Issue 18: an unstable linear loop whose state stays under the divergence bound (the run is short) is still
    'diverged', with the pole named; the same loop with a huge bound and a short run is not 'completed'."""
    import dataclasses

    af, tp, G, K = hover_hinf
    Kbad = named_ss(K.A, K.B, -40.0 * np.asarray(K.C), -40.0 * np.asarray(K.D), 0, inputs=K.input_labels,
                    outputs=K.output_labels, states=K.state_labels)
    bad = dataclasses.replace(loop, controller=Kbad, uncertain=None)
    growth = np.linalg.eigvals(LM.closed_loop(bad).A).real.max()  # independent: the largest pole's growth rate
    dur = 1.0
    assert growth * dur > np.log(S.UNSTABLE_GROWTH)
    res = S.simulate_linear(bad, _scenario(duration=dur), np.random.default_rng(0), divergence_bound=1e300)
    assert res.status is ExitStatus.DIVERGED and "unstable" in res.reason
    # the stable design over the same run completes (the check does not flag a stable loop)
    ok = S.simulate_linear(dataclasses.replace(loop, uncertain=None), _scenario(duration=dur),
                           np.random.default_rng(0))
    assert ok.status is ExitStatus.COMPLETED


def test_absolute_references_have_the_trim_subtracted(hover_hinf, loop):
    _, tp, _, _ = hover_hinf
    sc = _scenario(references=(Reference("theta", (0.0, 2.0), (tp.states["theta"] + 0.02, tp.states["theta"])),),
                   absolute=True, noise=NoiseSpec())
    res = S.simulate_linear(loop, sc)
    # value - trim: 0.02 rad, then 0 (exactly the trim)
    assert res.references["theta"][10] == pytest.approx(0.02, abs=1e-12)
    assert res.references["theta"][-1] == pytest.approx(0.0, abs=1e-12)
    assert not res.references["phi"].any()


def test_disturbances_enter_where_the_scenario_says(loop):
    dist = (Disturbance("theta", 1.0, 0.01), Disturbance("u", 1.0, 0.5), Disturbance("delta_e", 1.0, 0.01, "input"))
    res = S.simulate_linear(loop, _scenario(disturbances=dist), noise=False)
    k = int(round(1.0 / 0.01))
    assert res.output_disturbances["theta"][k] == 0.01 and res.output_disturbances["theta"][k - 1] == 0.0
    # the measurement jumps by the disturbance; the true output is continuous
    jump_meas = res.measurements["theta"][k] - res.measurements["theta"][k - 1]
    jump_true = res.outputs["theta"][k] - res.outputs["theta"][k - 1]
    assert jump_meas == pytest.approx(0.01 + jump_true, abs=1e-12) and abs(jump_true) < 1e-3
    # u is not measured by this controller, delta_e is not a plant input: both are reported, not silently lost
    assert len(res.notes) == 2 and "'u'" in res.notes[0] and "'delta_e'" in res.notes[1]


def test_untracked_scenario_reference_is_an_error(loop):
    sc = _scenario(references=(Reference("u", (0.0,), (1.0,)),))
    with pytest.raises(ConfigError, match="tracks"):
        S.simulate_linear(loop, sc, np.random.default_rng(0))


def test_family_delta_zero_equals_nominal_run(loop):
    sc = _scenario(disturbances=DIST)
    fam = S.simulate_family(loop, sc, np.random.default_rng(7), samples=3)
    nom = S.simulate_linear(loop, sc, np.random.default_rng(7))
    assert fam.labels == ("delta=-1", "delta=-0.5", "delta=0", "delta=0.5", "delta=1", "sample 0", "sample 1",
                          "sample 2")
    z = fam.at(0.0)
    # nominal of the uncertain model is the plant (checked by LoopModel), same noise draw: the same run
    np.testing.assert_allclose(z.outputs.values, nom.outputs.values, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(z.noise.values, nom.noise.values)
    one = S.simulate_linear(loop, sc, np.random.default_rng(7), delta=1.0)
    np.testing.assert_allclose(fam.at(1.0).outputs.values, one.outputs.values, rtol=0, atol=1e-12)
    assert not np.allclose(fam.at(1.0).outputs.values, z.outputs.values)  # the mass changes the response
    for r in fam.sample_results:
        assert -1.0 <= r.deltas["mass"] <= 1.0
        np.testing.assert_array_equal(r.noise.values, z.noise.values)  # common random numbers
    again = S.simulate_family(loop, sc, np.random.default_rng(7), samples=3)
    assert [r.deltas for r in again.sample_results] == [r.deltas for r in fam.sample_results]


def test_family_needs_uncertainty_and_valid_arguments(hover_hinf, loop):
    import dataclasses

    with pytest.raises(InputError, match="uncertain"):
        S.simulate_family(dataclasses.replace(loop, uncertain=None), _scenario(), np.random.default_rng(0))
    with pytest.raises(InputError, match="samples"):
        S.simulate_family(loop, _scenario(), np.random.default_rng(0), samples=-1)
    with pytest.raises(InputError, match="element"):
        S.simulate_linear(loop, _scenario(), np.random.default_rng(0), delta={"inertia": 1.0})


def test_unit_steps_one_channel_at_a_time(loop):
    st = S.unit_step_responses(loop, duration_s=8.0)
    assert st.channels == ("theta", "phi")
    th = st.results["theta"]
    assert th.references["theta"][0] == 1.0 and not th.references["phi"].any()
    assert not th.noise.values.any() and not th.output_disturbances.values.any()
    # W1 allows 0.1 % steady-state error (A = 1e-3, Eq. 33) and the loop's bandwidth is about w0 = 3 rad/s:
    # after 8 s the response is within 2 % of 1 (the bound is the weight's, not a pasted number)
    assert th.outputs["theta"][-1] == pytest.approx(1.0, abs=0.02)
    assert abs(st.response("theta", "phi")[-1]) < 0.02


def test_loop_model_validates_controller_names(hover_hinf):
    _, _, G, K = hover_hinf
    Kx = named_ss(K.A, K.B, K.C, K.D, 0, inputs=["e_theta", "e_phi", "q", "yaw"], outputs=K.output_labels,
                  states=K.state_labels)
    with pytest.raises(InputError, match="'yaw'"):
        LM.LoopModel(G, Kx)
    Ky = named_ss(K.A, K.B, K.C, K.D, 0, inputs=K.input_labels, outputs=["delta_a", "delta_p"],
                  states=K.state_labels)
    with pytest.raises(InputError, match="controller.outputs"):
        LM.LoopModel(G, Ky)


def test_history_columns_are_named(loop):
    res = S.simulate_linear(loop, _scenario(), np.random.default_rng(0))
    cols = R.history_columns(res)
    assert list(cols)[0] == "t"
    for name in ("ref.theta", "y.u", "y.Bs", "u.delta_a", "u_applied.delta_c", "ym.q", "e.phi", "d_out.p",
                 "n.theta", "d_in.delta_a", "sat.delta_c"):
        assert name in cols and cols[name].shape == res.t.shape
    assert not any(c.startswith("x.") for c in cols)  # the linearization's states are its outputs


def test_nonlinear_bridge_names_and_small_signal_agreement(loop):
    """Small steps, no noise, no saturation or servo: the nonlinear loop follows the linear sampled-data one
    (the difference is the model's nonlinearity and the heading-heave coupling, small at 0.02 rad)."""
    sc = _scenario(duration=4.0, references=(Reference("theta", (0.5,), (0.02,)), Reference("phi", (1.0,), (0.02,))),
                   noise=NoiseSpec())
    cmp_ = NL.compare_linear_nonlinear(loop, sc, None, saturate=False, servo=False)
    nl, li = cmp_.nonlinear, cmp_.linear
    assert nl.kind == "nonlinear" and nl.status is ExitStatus.COMPLETED
    for attr in ("references", "outputs", "states", "controls", "applied_inputs", "measurements", "errors",
                 "output_disturbances", "noise", "input_disturbances", "saturated"):
        assert getattr(nl, attr).names == getattr(li, attr).names, attr
    np.testing.assert_allclose(nl.t, li.t)
    d = cmp_.comparison.differences
    assert set(d) == set(loop.plant_outputs) | set(loop.plant_inputs)
    # measured 0.013 (theta) and 0.023 (phi) for this controller; the bound leaves room for the model's
    # nonlinearity but catches a wrong sign, offset, grid or noise wiring (each gives O(1) differences)
    assert d["theta"].relative_max < 0.1 and d["phi"].relative_max < 0.1


def test_nonlinear_bridge_uses_the_same_noise(loop):
    sc = _scenario(duration=2.0)
    cmp_ = NL.compare_linear_nonlinear(loop, sc, np.random.default_rng(4))
    np.testing.assert_array_equal(cmp_.linear.noise.values, cmp_.nonlinear.noise.values)
    assert cmp_.nonlinear.noise.values.any()
    assert set(cmp_.nonlinear.saturated_fraction) == {"delta_a", "delta_c"}


@pytest.mark.slow
def test_hover_preset_design_on_its_scenarios(tmp_path):
    """The shipped hover design, written and read back, on the paper's and the realistic hover scenario."""
    from helirobust.heli import design as D

    res = D.run_design(D.load_design_config("hover"))
    D.write_design(res, tmp_path / "hover")
    lp = LM.loop_from_design(tmp_path / "hover", uncertainty="mass")
    assert lp.tracked == ("theta", "phi")
    for name in ("hover", "hover-small"):
        r = S.simulate_linear(lp, load_scenario(name), np.random.default_rng(0))
        assert r.completed
        assert max(np.abs(r.controls.values).max(axis=0)) < 0.096  # within the cyclic travel
    fam = S.simulate_family(lp, load_scenario("hover-small"), np.random.default_rng(0))
    assert all(s is ExitStatus.COMPLETED for s in fam.statuses)
    nl = NL.simulate_nonlinear_design(LM.loop_from_design(tmp_path / "hover", controller="auto"),
                                     load_scenario("hover-small"), np.random.default_rng(0))
    assert nl.result.completed


def test_plant_at_delta_equals_uncertain_evaluate(loop):
    # second method: the uncertainty layer's own substitution (lft_upper on the state-space M)
    for d in (-1.0, 0.3, 1.0):
        fast = loop.plant_matrices(d)
        ref = loop.uncertain.evaluate({"mass": d})
        for got, nm in zip(fast, "ABCD"):
            want = np.asarray(getattr(ref, nm))
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    G = loop.plant_at(0.5)
    assert list(G.state_labels) == list(loop.plant.state_labels)


def test_states_that_are_not_outputs_are_kept():
    """A plant whose output is a scaled state: the state history is kept from the state itself
    (closed form check: q = q2 / 2)."""
    G = named_ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0], [0.0, 2.0]], np.zeros((2, 1)), 0,
                 inputs=["delta_c"], outputs=["theta", "q2"], states=["theta", "q"])
    K = named_ss([], [], [], [[4.0, -1.0]], 0, inputs=["e_theta", "q2"], outputs=["delta_c"])
    res = S.simulate_linear(LM.LoopModel(G, K), _scenario(references=(Reference("theta", (0.5,), (1.0,)),),
                                                             noise=NoiseSpec()))
    assert res.states.names == ("theta", "q") and res.outputs.names == ("theta", "q2")
    np.testing.assert_allclose(res.states["q"], res.outputs["q2"] / 2.0, atol=1e-14)
    np.testing.assert_allclose(res.states["theta"], res.outputs["theta"], atol=1e-14)
    assert "x.q" in R.history_columns(res) and "x.theta" not in R.history_columns(res)
