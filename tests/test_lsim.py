"""Tests of helirobust.robust.lsim: exact discretization, linear simulation, batches, exit status."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from helirobust.errors import InputError, UnsupportedError
from helirobust.robust import lsim, named_signals
from helirobust.robust.discretize import discretize
from helirobust.robust.exit_status import ExitStatus


def _stable_system(rng, n, m, ny, *, fastest=20.0, names=True, feedthrough=True):
    """Random stable model with poles in [-fastest, -0.3] rad/s (modal blocks under a random similarity)."""
    A = np.zeros((n, n))
    i = 0
    while i < n:
        sigma = -rng.uniform(0.3, fastest)
        if i + 1 < n:
            w = rng.uniform(0.2, 8.0)
            A[i:i + 2, i:i + 2] = [[sigma, w], [-w, sigma]]
            i += 2
        else:
            A[i, i] = sigma
            i += 1
    T = rng.standard_normal((n, n)) + 3 * np.eye(n)
    A = T @ A @ np.linalg.inv(T)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((ny, n))
    D = rng.standard_normal((ny, m)) if feedthrough else np.zeros((ny, m))
    if not names:
        return control.ss(A, B, C, D)
    return control.ss(A, B, C, D, states=[f"s{k}" for k in range(n)], inputs=[f"in{k}" for k in range(m)],
                      outputs=[f"out{k}" for k in range(ny)])


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)


# ---------------------------------------------------------------------------------------------------------------
# ExitStatus and named signals
# ---------------------------------------------------------------------------------------------------------------


def test_exit_status_codes_are_stable_and_round_trip():
    # the codes are stored in int8 arrays of batch results: their order is part of the format
    assert [s.code for s in ExitStatus] == list(range(len(ExitStatus)))
    assert ExitStatus.COMPLETED.code == 0 and ExitStatus.DIVERGED.code == 1 and ExitStatus.NONFINITE.code == 2
    assert all(ExitStatus.from_code(s.code) is s for s in ExitStatus)
    assert ExitStatus.COMPLETED.ok and not ExitStatus.DIVERGED.ok
    with pytest.raises(ValueError):
        ExitStatus.from_code(99)


def test_named_signals_select_by_name():
    values = np.arange(12.0).reshape(4, 3)
    sig = named_signals.NamedSignals(("a", "b", "c"), values)
    np.testing.assert_array_equal(sig["b"], values[:, 1])
    sub = sig.select(["c", "a"])
    assert sub.names == ("c", "a")
    np.testing.assert_array_equal(sub.values, values[:, [2, 0]])
    np.testing.assert_array_equal(named_signals.select_columns(("a", "b", "c"), values, ["b"]), values[:, [1]])
    assert "a" in sig and "z" not in sig and len(sig) == 3
    with pytest.raises(KeyError, match="available: a, b, c"):
        sig["z"]
    with pytest.raises(named_signals.SignalNameError):
        sig.select(["a", "nope"])
    with pytest.raises(InputError, match="unique"):
        named_signals.NamedSignals(("a", "a"), np.zeros((2, 2)))


def test_time_step_checks_the_grid():
    assert lsim.time_step(np.linspace(0, 1, 101)) == pytest.approx(0.01)  # 1 s over 100 steps
    with pytest.raises(InputError, match="uniform"):
        lsim.time_step(np.array([0.0, 0.1, 0.3]))
    with pytest.raises(InputError, match="increasing"):
        lsim.time_step(np.array([1.0, 0.5, 0.0]))
    with pytest.raises(InputError, match="at least 2"):
        lsim.time_step(np.array([0.0]))


# ---------------------------------------------------------------------------------------------------------------
# Discretization
# ---------------------------------------------------------------------------------------------------------------


def test_zoh_of_a_first_order_lag_matches_the_closed_form():
    # x' = -a x + b u sampled with a held input: Phi = exp(-a dt), Gamma = b (1 - exp(-a dt)) / a
    a, b, dt = 2.5, 1.7, 0.04
    d = discretize(control.ss([[-a]], [[b]], [[1.0]], [[0.0]]), dt)
    assert d.Phi[0, 0] == pytest.approx(math.exp(-a * dt), rel=1e-14)
    assert d.Gamma_now[0, 0] == pytest.approx(b * (1 - math.exp(-a * dt)) / a, rel=1e-14)
    assert d.Gamma_next[0, 0] == 0.0


def test_discretize_matches_scipy_cont2discrete(rng):
    sys = _stable_system(rng, 5, 2, 3)
    dt = 0.02
    args = (sys.A, sys.B, sys.C, sys.D)
    # independent library: scipy.signal.cont2discrete
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(args, dt, method="zoh")
    d = discretize(sys, dt, "zoh").statespace()
    np.testing.assert_allclose(d.A, Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(d.B, Bd, rtol=1e-12, atol=1e-14)
    assert d.dt == dt and list(d.state_labels) == list(sys.state_labels)
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(args, dt, method="foh")
    d = discretize(sys, dt, "foh").statespace()
    np.testing.assert_allclose(d.A, Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(d.B, Bd, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(d.D, Dd, rtol=1e-12, atol=1e-14)


def test_discrete_model_is_passed_through_and_its_sample_time_checked(rng):
    sysd = control.c2d(_stable_system(rng, 3, 1, 1), 0.05)
    d = discretize(sysd, 0.05)
    np.testing.assert_array_equal(d.Phi, sysd.A)
    with pytest.raises(UnsupportedError, match="sample time"):
        discretize(sysd, 0.01)
    with pytest.raises(UnsupportedError, match="zoh"):
        discretize(sysd, 0.05, "foh")


# ---------------------------------------------------------------------------------------------------------------
# One system against independent references
# ---------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("recursion", ["direct", "lifted"])
@pytest.mark.parametrize("method,interp", [("zoh", False), ("foh", True)])
def test_mimo_simulation_matches_scipy_lsim(rng, recursion, method, interp):
    sys = _stable_system(rng, 7, 3, 2)
    t = np.arange(503) * 0.01  # 503 samples: not a multiple of any lifted block length
    U = rng.standard_normal((t.size, 3))
    x0 = rng.standard_normal(7)
    # independent reference: scipy.signal.lsim (interp=False is a zero-order hold, True a first-order hold)
    _, yref, xref = scipy.signal.lsim((sys.A, sys.B, sys.C, sys.D), U, t, X0=x0, interp=interp)
    keep = recursion == "direct"
    r = lsim.simulate(sys, t, U, x0, method=method, keep_states=keep, recursion=recursion)
    assert r.status is ExitStatus.COMPLETED and r.t.size == t.size
    scale = np.abs(yref).max()
    np.testing.assert_allclose(r.y, yref, rtol=0, atol=1e-11 * scale)
    if keep:
        np.testing.assert_allclose(r.x, xref, rtol=0, atol=1e-11 * np.abs(xref).max())
    assert r.output_names == ("out0", "out1") and r.input_names == ("in0", "in1", "in2")
    np.testing.assert_array_equal(r.output("out1"), r.y[:, 1])


@pytest.mark.parametrize("method,interp", [("zoh", False), ("foh", True)])
def test_piecewise_constant_inputs_match_scipy_lsim(rng, method, interp):
    """Constant stretches (where the lifted recursion shares one input product between blocks) then changes."""
    sys = _stable_system(rng, 6, 2, 2)
    t = np.arange(701) * 0.01
    U = np.zeros((t.size, 2))
    U[100:400, 0] = 1.0  # a step and its end, not on block boundaries
    U[250:, 1] = -0.5
    U[550:600] = rng.standard_normal((50, 2))  # a stretch with no repetition at all
    x0 = rng.standard_normal(6)
    # independent reference: scipy.signal.lsim (interp=False is a zero-order hold, True a first-order hold)
    _, yref, _ = scipy.signal.lsim((sys.A, sys.B, sys.C, sys.D), U, t, X0=x0, interp=interp)
    r = lsim.simulate(sys, t, U, x0, method=method, keep_states=False, recursion="lifted")
    np.testing.assert_allclose(r.y, yref, rtol=0, atol=1e-11 * np.abs(yref).max())


def test_simulation_matches_control_forced_response(rng):
    sys = _stable_system(rng, 6, 2, 3)
    t = np.linspace(0, 4, 401)
    U = np.column_stack([np.sin(3 * t), (t > 1).astype(float)])
    x0 = rng.standard_normal(6)
    # independent reference: python-control interpolates the input linearly between samples (first-order hold)
    ref = control.forced_response(sys, t, U.T, X0=x0)
    r = lsim.simulate(sys, t, U, x0, method="foh")
    np.testing.assert_allclose(r.y, ref.outputs.T, rtol=0, atol=1e-10 * np.abs(ref.outputs).max())
    np.testing.assert_allclose(r.x, ref.states.T, rtol=0, atol=1e-10 * np.abs(ref.states).max())


def test_discrete_model_simulation_matches_control(rng):
    sysd = control.c2d(_stable_system(rng, 4, 2, 2), 0.1)
    t = np.arange(60) * 0.1
    U = rng.standard_normal((60, 2))
    x0 = rng.standard_normal(4)
    ref = control.forced_response(sysd, t, U.T, X0=x0)  # independent library, discrete recursion
    for recursion in ("direct", "lifted"):
        r = lsim.simulate(sysd, t, U, x0, keep_states=False, recursion=recursion)
        np.testing.assert_allclose(r.y, ref.outputs.T, rtol=0, atol=1e-12 * np.abs(ref.outputs).max())
    with pytest.raises(UnsupportedError, match="sample time"):
        lsim.simulate(sysd, np.arange(60) * 0.05, U)


def test_stiff_system_through_the_compiled_discretization(rng):
    # poles down to -2000 rad/s with dt = 0.01: ||A dt|| ~ 20, so the Taylor expm needs several squarings
    sys = _stable_system(rng, 6, 2, 2, fastest=2000.0)
    t = np.arange(300) * 0.01
    U = rng.standard_normal((t.size, 2))
    _, yref, _ = scipy.signal.lsim((sys.A, sys.B, sys.C, sys.D), U, t, interp=False)  # scipy's Pade expm
    b = lsim.simulate_batch([sys], t, U, recursion="direct")
    np.testing.assert_allclose(b.y[0], yref, rtol=0, atol=1e-10 * np.abs(yref).max())


def test_output_selection_and_partial_states(rng):
    sys = _stable_system(rng, 5, 2, 3)
    t = np.arange(100) * 0.02
    U = rng.standard_normal((100, 2))
    full = lsim.simulate(sys, t, U)
    part = lsim.simulate(sys, t, U, outputs=["out2", "out0"], keep_states=["s3"])
    assert part.output_names == ("out2", "out0") and part.state_names == ("s3",)
    np.testing.assert_allclose(part.y, full.y[:, [2, 0]], rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(part.state("s3"), full.state("s3"), rtol=1e-13, atol=1e-13)
    with pytest.raises(named_signals.SignalNameError, match="out9"):
        lsim.simulate(sys, t, U, outputs=["out9"])


def test_result_is_frozen_and_read_only(rng):
    r = lsim.simulate(_stable_system(rng, 2, 1, 2), np.arange(10) * 0.1, np.ones(10))
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.status = ExitStatus.DIVERGED
    with pytest.raises(ValueError):
        r.y[0, 0] = 1.0
    cols = r.columns()
    assert list(cols)[:3] == ["t", "y.out0", "y.out1"] and "u.in0" in cols and "x.s1" in cols


def test_bad_inputs_give_clear_errors(rng):
    sys = _stable_system(rng, 3, 2, 1)
    t = np.arange(50) * 0.01
    with pytest.raises(InputError, match=r"pass U\.T"):
        lsim.simulate(sys, t, np.ones((2, 50)))
    U = np.ones((50, 2))
    U[7, 1] = np.nan
    with pytest.raises(InputError, match=r"U: contains a non-finite value at index \(7, 1\)"):
        lsim.simulate(sys, t, U)
    with pytest.raises(InputError, match="x0"):
        lsim.simulate(sys, t, np.ones((50, 2)), x0=[0.0, np.inf, 0.0])
    with pytest.raises(InputError, match="method"):
        lsim.simulate(sys, t, np.ones((50, 2)), method="tustin")
    with pytest.raises(InputError, match="recursion"):
        lsim.simulate(sys, t, np.ones((50, 2)), recursion="fast")


def test_static_gain_has_no_state():
    sys = control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[2.0, -1.0]])
    t = np.arange(5) * 0.1
    U = np.column_stack([np.arange(5.0), np.ones(5)])
    r = lsim.simulate(sys, t, U)
    np.testing.assert_allclose(r.y[:, 0], 2 * U[:, 0] - U[:, 1])  # y = D u, by hand


# ---------------------------------------------------------------------------------------------------------------
# Exit status: divergence and non-finite states end the run with histories, not an exception
# ---------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("nt", [1001, 142])  # with 142 samples the stop falls in the grid's last lifted block
@pytest.mark.parametrize("recursion", ["direct", "lifted"])
def test_diverging_system_stops_with_status_and_histories(recursion, nt):
    # x' = 5 x, x(0) = 1: x = exp(5 t) exceeds 1e3 at t = ln(1000) / 5 = 1.3816 s, so the first sample above
    # the bound on a 0.01 s grid is t = 1.39 s (closed form)
    sys = control.ss([[5.0]], [[0.0]], [[1.0], [2.0]], [[0.0], [0.0]], outputs=["y", "2y"])
    t = np.arange(nt) * 0.01
    keep = recursion == "direct"
    r = lsim.simulate(sys, t, None, [1.0], divergence_bound=1e3, keep_states=keep, recursion=recursion)
    assert r.status is ExitStatus.DIVERGED and not r.completed
    assert r.t[-1] == pytest.approx(1.39, abs=1e-9)
    assert r.y.shape == (140, 2) and r.n_requested == nt
    assert abs(r.y[-1, 0]) > 1e3 >= abs(r.y[-2, 0])
    np.testing.assert_allclose(r.y[:, 0], np.exp(5 * r.t), rtol=1e-12)  # closed form up to the stop
    assert "diverged" in r.reason and "t = 1.39 s" in r.reason


def test_overflow_to_infinity_is_nonfinite_with_finite_histories():
    # x' = 800 x: exp(800 * 0.01) = e^8 per step, so |x| overflows float64 (1.8e308) after about 89 steps
    sys = control.ss([[800.0]], [[0.0]], [[1.0]], [[0.0]])
    t = np.arange(200) * 0.01
    r = lsim.simulate(sys, t, None, [1.0], divergence_bound=None)
    assert r.status is ExitStatus.NONFINITE
    assert np.all(np.isfinite(r.y)) and np.all(np.isfinite(r.x))
    k = r.t.size  # first non-finite sample: e^(8k) > 1.8e308 <=> k > 308.25 ln(10) / 8 = 88.7
    assert k == 89
    assert "NaN or infinite" in r.reason


# ---------------------------------------------------------------------------------------------------------------
# Batches
# ---------------------------------------------------------------------------------------------------------------


def _family(rng, N, n, m, ny):
    systems = [_stable_system(np.random.default_rng(int(rng.integers(1 << 31))), n, m, ny) for _ in range(N)]
    names = (systems[0].state_labels, systems[0].input_labels, systems[0].output_labels)
    # same names for all (StateSpaceBatch.from_systems requires it)
    return [control.ss(s.A, s.B, s.C, s.D, states=names[0], inputs=names[1], outputs=names[2]) for s in systems]


@pytest.mark.parametrize("recursion", ["direct", "lifted"])
@pytest.mark.parametrize("method", ["zoh", "foh"])
def test_batch_equals_one_at_a_time(rng, recursion, method):
    N, n, m, ny = 7, 9, 2, 3
    systems = _family(rng, N, n, m, ny)
    t = np.arange(230) * 0.01
    U = rng.standard_normal((N, t.size, m))
    x0 = rng.standard_normal((N, n))
    keep = ["s1", "s4"] if recursion == "direct" else False
    b = lsim.simulate_batch(systems, t, U, x0, method=method, outputs=["out2", "out0"], keep_states=keep,
                            chunk_size=3, threads=2, recursion=recursion)  # three chunks, two threads
    assert b.y.shape == (N, t.size, 2) and b.output_names == ("out2", "out0")
    assert b.completed.all() and b.recursion_block == (1 if recursion == "direct" else b.recursion_block)
    for i, s in enumerate(systems):
        one = lsim.simulate(s, t, U[i], x0[i], method=method, outputs=["out2", "out0"], keep_states=["s1", "s4"])
        scale = np.abs(one.y).max()
        np.testing.assert_allclose(b.y[i], one.y, rtol=0, atol=1e-12 * scale)
        if keep:
            np.testing.assert_allclose(b.x[i], one.x, rtol=0, atol=1e-12 * np.abs(one.x).max())
        np.testing.assert_allclose(b.sample(i).y, one.y, rtol=0, atol=1e-12 * scale)


def test_batch_with_shared_input_and_stacked_arrays(rng):
    base = _stable_system(rng, 6, 2, 2, names=False)
    N = 5
    A = base.A[None] + 0.05 * rng.standard_normal((N, 1, 1)) * np.eye(6)  # per-sample A, shared B, C, D
    batch = lsim.StateSpaceBatch(A, base.B, base.C, base.D)
    assert len(batch) == N and batch.output_names == ("y[0]", "y[1]")
    t = np.arange(150) * 0.02
    U = np.ones((t.size, 2))
    b = lsim.simulate_batch(batch, t, U, threads=1)
    b2 = lsim.simulate_batch((A, np.broadcast_to(base.B, (N, 6, 2)).copy(), np.broadcast_to(base.C, (N, 2, 6)).copy(),
                              np.broadcast_to(base.D, (N, 2, 2)).copy()), t, U)
    for i in range(N):
        one = lsim.simulate(batch[i], t, U)
        np.testing.assert_allclose(b.y[i], one.y, rtol=0, atol=1e-12 * np.abs(one.y).max())
    np.testing.assert_allclose(b2.y, b.y, rtol=0, atol=1e-13 * np.abs(b.y).max())


def test_float32_storage_keeps_the_values(rng):
    systems = _family(rng, 3, 4, 1, 2)
    t = np.arange(80) * 0.05
    b64 = lsim.simulate_batch(systems, t, np.ones((80, 1)))
    b32 = lsim.simulate_batch(systems, t, np.ones((80, 1)), dtype=np.float32)
    assert b32.y.dtype == np.float32 and b32.output_bytes * 2 == b64.output_bytes
    np.testing.assert_allclose(b32.y, b64.y, rtol=1e-6, atol=1e-6 * np.abs(b64.y).max())


def test_batch_mixes_diverging_and_stable_samples(rng):
    # sample 1 is x' = +3 x (diverges), samples 0 and 2 are stable lags x' = -x
    A = np.array([[[-1.0]], [[3.0]], [[-1.0]]])
    B = np.ones((3, 1, 1))
    C = np.ones((3, 1, 1))
    D = np.zeros((3, 1, 1))
    t = np.arange(1001) * 0.01
    for recursion in ("direct", "lifted"):
        b = lsim.simulate_batch((A, B, C, D), t, np.ones((t.size, 1)), x0=[1.0], divergence_bound=100.0,
                                recursion=recursion)
        assert b.statuses == (ExitStatus.COMPLETED, ExitStatus.DIVERGED, ExitStatus.COMPLETED)
        # x = exp(3 t) with the input's contribution (exp(3t) - 1)/3: x = (4 exp(3t) - 1)/3 > 100 first at
        # t = ln(301/4)/3 = 1.4401 s, i.e. the sample t = 1.45 s (closed form)
        assert b.stop_index[1] == 145 and b.stop_index[0] == 1000
        assert np.all(np.isnan(b.y[1, 146:])) and np.all(np.isfinite(b.y[1, :146]))
        assert b.stop_norm[1] > 100.0
        # the stable ones are unaffected: x = 1 for x' = -x + 1, x(0) = 1 (closed form)
        np.testing.assert_allclose(b.y[[0, 2]], 1.0, atol=1e-12)
        assert "diverged" in b.reason(1) and b.sample(1).t[-1] == pytest.approx(1.45)


def test_iter_simulate_batch_yields_the_same_chunks(rng):
    systems = _family(rng, 5, 3, 1, 1)
    t = np.arange(40) * 0.05
    full = lsim.simulate_batch(systems, t, np.ones((40, 1)))
    chunks = list(lsim.iter_simulate_batch(systems, t, np.ones((40, 1)), chunk_size=2))
    assert [c.offset for c in chunks] == [0, 2, 4] and [len(c) for c in chunks] == [2, 2, 1]
    np.testing.assert_array_equal(np.concatenate([c.y for c in chunks]), full.y)


def test_memory_estimate_is_bounded_by_the_chunk():
    small = lsim.batch_memory_bytes(1000, 1001, 20, 2, 2, chunk_size=256)
    large = lsim.batch_memory_bytes(100_000, 1001, 20, 2, 2, chunk_size=256)
    assert small["workspace"] == large["workspace"]  # independent of N at a fixed chunk
    assert large["outputs"] == 100 * small["outputs"] == 100 * 1000 * 1001 * 2 * 8  # N nt ny 8 bytes


def test_batch_rejects_mismatched_models(rng):
    a = _stable_system(rng, 3, 1, 1)
    b = _stable_system(rng, 4, 1, 1)
    with pytest.raises(InputError, match="systems\\[1\\]"):
        lsim.simulate_batch([a, b], np.arange(5) * 0.1)
    renamed = control.ss(a.A, a.B, a.C, a.D, outputs=["other"])
    with pytest.raises(InputError, match="names differ"):
        lsim.StateSpaceBatch.from_systems([a, control.ss(a.A, a.B, a.C, a.D, states=a.state_labels,
                                                         inputs=a.input_labels, outputs=["other"])])
    with pytest.raises(InputError, match="B"):
        lsim.StateSpaceBatch(np.zeros((2, 3, 3)), np.zeros((2, 4, 1)), np.zeros((2, 1, 3)), np.zeros((2, 1, 1)))
    assert renamed.output_labels == ["other"]
    with pytest.raises(InputError, match="per-sample inputs"):
        lsim.simulate_batch([a, a], np.arange(5) * 0.1, np.ones((3, 5, 1)))
    U = np.ones((4, 5, 1))
    U[3, 2, 0] = np.inf  # found in the second chunk, reported with its index in the whole batch
    with pytest.raises(InputError, match=r"non-finite value at index \(3, 2, 0\)"):
        lsim.simulate_batch([a] * 4, np.arange(5) * 0.1, U, chunk_size=2)


def test_compiled_taylor_expm_matches_scipy(rng):
    # the batch path's own matrix exponential against scipy's Pade implementation, across norms 1e-3 .. 50
    for scale in (1e-3, 0.3, 3.0, 50.0):
        E = rng.standard_normal((6, 6)) * scale / 6
        F = np.empty((6, 6))
        work = [np.empty((6, 6)) for _ in range(5)]
        lsim._expm_taylor(E.copy(), F, *work)
        ref = scipy.linalg.expm(E)
        np.testing.assert_allclose(F, ref, rtol=0, atol=2e-14 * np.abs(ref).max() * max(1.0, scale))


def test_taylor_expm_scales_non_normal_matrices_by_their_powers(rng):
    # A stable, strongly non-normal matrix (eigenvalues -0.2 .. -0.7, a coupling of 40 above the diagonal):
    # ||E||_1 = 40.7 would need 6 squarings, alpha_3 = max(||E^3||^(1/3), ||E^4||^(1/4)) far fewer
    # (Al-Mohy & Higham 2009); the result against scipy's Pade expm (an independent method).
    E = np.diag([-0.2, -0.3, -0.5, -0.7]) + np.diag([40.0, 0.5, 0.5], 1)
    work = [np.empty((4, 4)) for _ in range(5)]
    F = np.empty((4, 4))
    s = lsim._expm_taylor(E.copy(), F, *work)
    norm_based = int(np.ceil(np.log2(np.abs(E).sum(axis=0).max() / lsim._TAYLOR_THETA)))
    assert s < norm_based - 2
    ref = scipy.linalg.expm(E)
    np.testing.assert_allclose(F, ref, rtol=0, atol=1e-15 * np.abs(ref).max())
    # a norm so large that E^4 would overflow is scaled by its norm first and stays finite
    big = np.diag([-1.0, -2.0]) * 1e80
    lsim._expm_taylor(big.copy(), F[:2, :2], *[np.empty((2, 2)) for _ in range(5)])
    np.testing.assert_allclose(F[:2, :2], 0.0, atol=0)


def test_long_grid_lifted_equals_direct(rng):
    # 9000 samples: the lifted output products run in several row blocks (second method: the direct recursion)
    sys = _stable_system(rng, 10, 2, 2)
    t = np.arange(9000) * 0.01
    U = np.column_stack([np.sign(np.sin(0.5 * t)), np.cos(0.2 * t)])
    direct = lsim.simulate(sys, t, U, keep_states=False, recursion="direct")
    lifted = lsim.simulate(sys, t, U, keep_states=False, recursion="lifted")
    np.testing.assert_allclose(lifted.y, direct.y, rtol=0, atol=1e-11 * np.abs(direct.y).max())
