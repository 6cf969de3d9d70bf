"""The helicopter's multi-parameter uncertain plant (heli.uncertain_plant), its mu-synthesis (heli.mu_design), the
``[synthesis.musyn]`` settings and ``helirobust design`` with ``method = "musyn"``."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest

from helirobust.errors import ConfigError, InputError
from helirobust.heli.airframe import load_airframe
from helirobust.heli.design import DESIGN_DIR, load_design_config, parse_design_config
from helirobust.heli.design.musyn_settings import MuSynthesisSettings, parse_musyn_settings
from helirobust.heli.mu_design import mu_generalized_plant, robust_performance_check, run_mu_design
from helirobust.heli.uncertain_plant import (UNMODELLED, multi_parameter_plant, servo_bank, servo_model,
                                            unmodelled_dynamics_weight)
from helirobust.robust.freqresp import freqresp
from helirobust.robust.mu import mu_bounds
from helirobust.robust.musyn import relaxed_structure

W = np.logspace(-2, 3, 80)


# ------------------------------------------------------------------------------------------------------------
# The unmodelled-dynamics weight
# ------------------------------------------------------------------------------------------------------------


def test_unmodelled_weight_covers_the_servo_family_tightly():
    af = load_airframe("xcell60")
    wt = unmodelled_dynamics_weight(af, r0=0.05, servo_range=0.3)
    s = 1j * W
    # closed form of the servos (G15 'Actuators': 36 rad/s, zeta 0.5, lag (s/104 + 1)/(s/33 + 1))
    lag = (s / 104.0 + 1) / (s / 33.0 + 1)
    Wi = np.abs((wt.tau * s + 0.05) / (wt.tau / 2.0 * s + 1))
    for wn in (36.0 * 0.7, 36.0, 36.0 * 1.3):
        S = wn ** 2 / (s ** 2 + 2 * 0.5 * wn * s + wn ** 2) * lag
        assert np.all(np.abs(S - 1) <= Wi * (1 + 1e-9))
    assert 0.99 <= wt.coverage <= 1.0  # the smallest tau: the bound touches the family
    # the weight's own state space agrees with its formula
    np.testing.assert_allclose(np.abs(freqresp(wt.weight, W)[:, 0, 0]), Wi, rtol=1e-10)
    np.testing.assert_allclose(np.abs(np.ravel(servo_model(af)(s))), np.abs(36.0 ** 2 / (s ** 2 + 36.0 * s + 36.0 ** 2)
                                                                            * lag), rtol=1e-10)


def test_unmodelled_weight_rejects_bad_settings():
    af = load_airframe("xcell60")
    for kw in ({"r0": 0.0}, {"r0": 1.5}, {"servo_range": 1.0}, {"r_inf": 0.5}):
        with pytest.raises(InputError):
            unmodelled_dynamics_weight(af, **kw)


# ------------------------------------------------------------------------------------------------------------
# The multi-parameter plant (mass and I_xx only, three re-trims each: the cheap version of the default set)
# ------------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def plant():
    return multi_parameter_plant("xcell60", {"mass.m": 0.2, "inertia.I_xx": 0.2}, grid=(-1.0, 0.0, 1.0))


def test_plant_structure_and_nominal(plant):
    st = plant.structure
    names = [b.name for b in st]
    assert names[0] == UNMODELLED and st[UNMODELLED].kind == "full"
    assert (st[UNMODELLED].rows, st[UNMODELLED].cols) == (2, 2)
    assert {"mass", "I_xx"} <= set(names) and all(st[n].kind == "real" for n in ("mass", "I_xx"))
    N = plant.system.nominal()
    G0 = plant.model.nominal
    ref = freqresp(control.ss(G0.A, G0.B, G0.C, G0.D), W)
    np.testing.assert_allclose(freqresp(N, W), ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    d = plant.describe()
    assert d["servos_in_linear_model"] is False and d["unmodelled"]["coverage"] <= 1.0


def test_unmodelled_block_is_input_multiplicative(plant):
    """At a constant Delta_I = 0.5 I (parameters nominal) the plant is G (I + 0.5 W_I): built here directly."""
    U = plant.system
    vals = {b.name: 0.0 for b in plant.structure if b.kind == "real"}
    vals[UNMODELLED] = 0.5 * np.eye(2)
    Gp = U.evaluate(vals)
    G0 = plant.model.nominal
    Wi = plant.unmodelled.weight
    s = 1j * W
    wi = freqresp(Wi, W)[:, 0, 0]
    assert np.allclose(wi, (plant.unmodelled.tau * s + plant.unmodelled.r0) / (plant.unmodelled.tau / 2 * s + 1))
    ref = freqresp(G0, W) * (1 + 0.5 * wi)[:, None, None]
    np.testing.assert_allclose(freqresp(Gp, W), ref, rtol=1e-8, atol=1e-12 * np.abs(ref).max())


# ------------------------------------------------------------------------------------------------------------
# The nominal servos in the model
# ------------------------------------------------------------------------------------------------------------


def _servo(wn, zeta, s):
    return wn ** 2 / (s ** 2 + 2 * zeta * wn * s + wn ** 2)


def test_servo_bank_is_the_simulators_servo():
    """Closed form of G15 'Actuators': swashplate servos 36 rad/s, zeta 0.5; tail servo 7 Hz, zeta 0.6."""
    af = load_airframe("xcell60")
    S = servo_bank(af, ["delta_a", "delta_c", "delta_p"])
    assert list(S.input_labels) == list(S.output_labels) == ["delta_a", "delta_c", "delta_p"]
    H = freqresp(S, W)
    s = 1j * W
    act = af.actuators
    for i, (wn, z) in enumerate(((36.0, 0.5), (36.0, 0.5), (act.tail_servo_wn, act.tail_servo_zeta))):
        np.testing.assert_allclose(H[:, i, i], _servo(wn, z, s), rtol=1e-10)
    assert abs(act.tail_servo_wn - 2 * np.pi * 7) < 0.5 and act.tail_servo_zeta == 0.6
    np.testing.assert_allclose(H[:, 0, 1], 0.0, atol=1e-14)
    # with_servos (the flight designs' 12-state model) is G in series with the same bank
    from helirobust.heli.design.run import with_servos

    G = control.ss(-np.eye(1), [[1.0, 2.0]], [[1.0]], [[0.0, 0.0]], inputs=["delta_a", "delta_c"], outputs=["y"])
    Gs = freqresp(with_servos(G, af), W)
    np.testing.assert_allclose(Gs[:, 0, :], freqresp(G, W)[:, 0, :] * _servo(36.0, 0.5, s)[:, None], rtol=1e-9)


def test_weight_with_the_nominal_servo_covers_only_its_spread():
    af = load_airframe("xcell60")
    wt = unmodelled_dynamics_weight(af, r0=0.05, servo_range=0.1, nominal_servo=True)
    s = 1j * W
    Wi = np.abs((wt.tau * s + 0.05) / (wt.tau / 2.0 * s + 1))
    for wn in (36.0 * 0.9, 36.0 * 1.1):   # closed form |S_k / S_0 - 1|
        assert np.all(np.abs(_servo(wn, 0.5, s) / _servo(36.0, 0.5, s) - 1) <= Wi * (1 + 1e-9))
    assert 0.99 <= wt.coverage <= 1.0 and wt.nominal_servo
    # the spread alone: 14 % at 20 rad/s, against more than 100 % for the whole servo with its lead-lag
    w20 = np.abs((wt.tau * 20j + 0.05) / (wt.tau / 2.0 * 20j + 1))
    whole = unmodelled_dynamics_weight(af, r0=0.05, servo_range=0.1)
    assert 0.1 < w20 < 0.15 and np.abs((whole.tau * 20j + 0.05) / (whole.tau / 2.0 * 20j + 1)) > 1.0
    # with a transport delay each member is also covered delayed (closed form e^{-j omega d})
    wd = unmodelled_dynamics_weight(af, r0=0.05, r_inf=2.5, servo_range=0.1, nominal_servo=True, delay_s=0.01)
    Wd = np.abs((wd.tau * s + 0.05) / (wd.tau / 2.5 * s + 1))
    for wn in (36.0 * 0.9, 36.0, 36.0 * 1.1):
        assert np.all(np.abs(_servo(wn, 0.5, s) * np.exp(-0.01 * s) / _servo(36.0, 0.5, s) - 1) <= Wd * (1 + 1e-9))
    assert wd.tau > wt.tau and wd.describe()["delay_s"] == 0.01
    with pytest.raises(InputError):
        unmodelled_dynamics_weight(af, delay_s=-0.01)


def test_plant_with_servos_is_the_model_in_series_with_them(plant):
    """Nominal: G0(s) S(s) with the closed-form servo on each input; at Delta_I = 0.5 I: G0 S (1 + 0.5 W_I)."""
    sp = multi_parameter_plant("xcell60", {"mass.m": 0.2, "inertia.I_xx": 0.2}, grid=(-1.0, 0.0, 1.0),
                               model=plant.model, servos=True)
    assert sp.servos and sp.describe()["servos_in_linear_model"] is True and sp.unmodelled.nominal_servo
    s = 1j * W
    G0 = freqresp(plant.model.nominal, W)
    ref = G0 * _servo(36.0, 0.5, s)[:, None, None]
    np.testing.assert_allclose(freqresp(sp.system.nominal(), W), ref, rtol=1e-8, atol=1e-12 * np.abs(ref).max())
    vals = {b.name: 0.0 for b in sp.structure if b.kind == "real"}
    vals[UNMODELLED] = 0.5 * np.eye(2)
    wi = freqresp(sp.unmodelled.weight, W)[:, 0, 0]
    ref = ref * (1 + 0.5 * wi)[:, None, None]
    np.testing.assert_allclose(freqresp(sp.system.evaluate(vals), W), ref, rtol=1e-8, atol=1e-12 * np.abs(ref).max())


def test_sampled_loop_radius_of_a_first_order_loop():
    """G = 1/s, K = -k (design form: u = k e, e = r - y): the ZOH loop is x+ = (1 - k T) x, radius |1 - k T|
    (closed form), stable below k = 2/T and unstable above although the continuous loop is stable for any k."""
    from helirobust.heli.mu_design import sampled_loop_radius
    from helirobust.robust.plant import named_ss

    G = named_ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], 0.0, inputs=["u"], outputs=["y"])
    for k, T in ((50.0, 0.01), (250.0, 0.01), (250.0, 0.002)):
        K = named_ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[k]], 0.0, inputs=["e_y"], outputs=["u"])
        assert sampled_loop_radius(G, K, 1.0 / T) == pytest.approx(abs(1 - k * T), rel=1e-9)
        # a discrete controller is run as it is: the same static gain, sampled
        Kd = named_ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[k]], T, inputs=["e_y"], outputs=["u"])
        assert sampled_loop_radius(G, Kd, 1.0 / T) == pytest.approx(abs(1 - k * T), rel=1e-9)
    with pytest.raises(InputError) as exc:
        sampled_loop_radius(G, Kd, 100.0)  # Kd runs at 500 Hz
    assert exc.value.field == "K"


# ------------------------------------------------------------------------------------------------------------
# Settings
# ------------------------------------------------------------------------------------------------------------


def test_settings_defaults_and_errors():
    s = parse_musyn_settings({})
    assert s == MuSynthesisSettings()
    assert parse_musyn_settings({"order": "auto", "max_iter": 3}).order == "auto"
    assert parse_musyn_settings({"order": "per-block"}).order == "per-block"
    for table, field in (({"bogus": 1}, "synthesis.musyn.bogus"), ({"order": -1}, "synthesis.musyn.order"),
                         ({"parameters": {"mass.m": -0.1}}, "synthesis.musyn.parameters.mass.m"),
                         ({"omega_min": 10.0, "omega_max": 1.0}, "synthesis.musyn.omega_max"),
                         ({"performance_level": "loose"}, "synthesis.musyn.performance_level"),
                         ({"delay_s": 0.5}, "synthesis.musyn.delay_s"), ({"r_inf": 1.0}, "synthesis.musyn.r_inf"),
                         ({"sample_time_s": 0.5}, "synthesis.musyn.sample_time_s"),
                         # the grid must end below the Nyquist frequency pi/0.01 = 314 rad/s
                         ({"sample_time_s": 0.01, "omega_max": 400.0}, "synthesis.musyn.omega_max")):
        with pytest.raises(ConfigError) as exc:
            parse_musyn_settings(table)
        assert exc.value.field == field


def _musyn_config(**musyn):
    import tomllib

    data = tomllib.loads((DESIGN_DIR / "hover-musyn.toml").read_text())
    data["synthesis"]["musyn"].update(musyn)
    return data


def test_design_file_method_musyn():
    cfg = load_design_config("hover-musyn")
    assert cfg.synthesis.method == "musyn" and cfg.synthesis.sample_time_s is None
    assert cfg.synthesis.musyn.parameters["main_rotor.K_beta"] == 0.2
    # the D-K iteration on the plant sampled at the flights' 100 Hz; the verification grid ends below 314 rad/s
    assert cfg.synthesis.musyn.sample_time_s == 0.01
    assert cfg.synthesis.musyn.check_omega.max() < np.pi / 0.01
    assert cfg.to_dict()["synthesis"]["musyn"]["sample_time_s"] == 0.01
    assert cfg.to_dict()["synthesis"]["musyn"]["order"] == cfg.synthesis.musyn.order
    bad = _musyn_config()
    bad["synthesis"]["sample_time_s"] = 0.01
    with pytest.raises(ConfigError) as exc:
        parse_design_config(bad, source="x.toml", base_dir=DESIGN_DIR)
    assert exc.value.field == "synthesis.sample_time_s"
    other = _musyn_config()
    other["synthesis"]["method"] = "slycot"
    with pytest.raises(ConfigError) as exc:
        parse_design_config(other, source="x.toml", base_dir=DESIGN_DIR)
    assert exc.value.field == "synthesis.musyn"


# ------------------------------------------------------------------------------------------------------------
# The interconnection and the verification
# ------------------------------------------------------------------------------------------------------------


def test_mu_generalized_plant_is_the_design_plant_at_zero_delta(plant, hover_result):
    P = mu_generalized_plant(plant.system, hover_result.generalized_plant.spec, 2.0)
    st = plant.structure
    assert P.w[:st.rows] == st.row_names() and P.z[:st.cols] == st.col_names()
    # w -> z and u -> y with the Delta channels open is the design's generalized plant, z divided by the level
    Pd = hover_result.generalized_plant
    H = freqresp(P.system, W)
    Hd = freqresp(Pd.system, W)
    nz, nw = Pd.nz, Pd.nw
    sub = H[:, st.cols:, st.rows:]
    for blk, ref in ((sub[:, :nz, :nw], Hd[:, :nz, :nw] / 2.0), (sub[:, nz:, nw:], Hd[:, nz:, nw:])):
        np.testing.assert_allclose(blk, ref, rtol=1e-7, atol=1e-10 * np.abs(ref).max())


def test_mixed_mu_check_is_below_the_complex_relaxation(plant, hover_result):
    """Real parameters are a subset of complex ones: mixed mu is at most the complex mu of the iteration's relaxed
    structure on the same grid, so the mixed lower bound (an explicit perturbation) stays below AB13MD's complex
    upper bound (two independent computations: uncertain-system LFT and power iteration against a state-space
    closed loop and AB13MD); the D-G upper bound, not exactly optimal, may exceed it by its convergence only."""
    spec = hover_result.generalized_plant.spec
    w = np.logspace(-1, 2, 6)
    chk = robust_performance_check(plant.system, spec, hover_result.controller, 1.0, w, rng=np.random.default_rng(0))
    P = mu_generalized_plant(plant.system, spec, 1.0)
    rel = relaxed_structure(plant.structure, P.nw - plant.structure.rows, P.nz - plant.structure.cols)
    cx = mu_bounds(freqresp(P.close(hover_result.controller), w), rel, omega=w, method="ab13md")
    on = np.isin(chk.rp.omega, w)
    assert np.all(chk.rp.lower[on] <= cx.upper * (1 + 1e-6))
    assert np.all(chk.rp.upper[on] <= cx.upper * 1.01)
    assert chk.peak_lower <= chk.peak_upper * (1 + 1e-9)
    # the nominal performance is the design's achieved norm (it met gamma nominally)
    assert chk.nominal_performance == pytest.approx(hover_result.synthesis.checks.achieved_norm, rel=1e-4)


def test_sampled_check_approaches_the_continuous_one(plant, hover_result):
    """The check of the loop sampled at 1 kHz (uncertain interconnection and controller by ZOH, mu on the unit
    circle) against the continuous check (an independent construction: no sampling, no w-plane), on a grid
    more than two decades below the 3,142 rad/s Nyquist frequency: within 1 %."""
    spec = hover_result.generalized_plant.spec
    w = np.logspace(-1, 1, 4)
    K = hover_result.controller
    cont = robust_performance_check(plant.system, spec, K, 1.0, w, rng=np.random.default_rng(0))
    samp = robust_performance_check(plant.system, spec, control.sample_system(K, 1e-3, "zoh"), 1.0, w,
                                    rng=np.random.default_rng(0))
    np.testing.assert_allclose(samp.rp.omega, cont.rp.omega, rtol=1e-9)
    np.testing.assert_allclose(samp.rp.upper, cont.rp.upper, rtol=1e-2)
    assert samp.nominal_performance == pytest.approx(cont.nominal_performance, rel=1e-2)


@pytest.mark.slow
def test_run_mu_design_hover_lowers_the_verified_mu(tmp_path):
    from helirobust.heli.design import write_design

    cfg = parse_design_config(_musyn_config(max_iter=3, check_frequencies=8), source=str(DESIGN_DIR / "x.toml"),
                              base_dir=DESIGN_DIR, default_name="hover-musyn")
    res = run_mu_design(cfg)
    m = res.summary()["musyn"]
    its = m["dk_iteration"]["iterations"]
    assert its[0]["controller_order"] == res.hinf_controller.nstates
    assert m["dk_iteration"]["peak_upper"] < its[0]["peak_upper"]
    v = m["verification"]
    assert v["mu"]["peak_upper"] < v["hinf"]["peak_upper"] and v["improved"]
    out = write_design(res, tmp_path / "d")
    d = json.loads((out / "design.json").read_text())
    assert [i["iteration"] for i in d["musyn"]["dk_iteration"]["iterations"]] == list(range(1, len(its) + 1))
    assert (out / "controller_hinf.json").exists()
    K = json.loads((out / "controller.json").read_text())
    assert len(K["states"]) == res.controller.nstates
    # margins of both controllers on the nominal plant, and the nonlinear worst-case flights
    assert set(m["margins"]) == {"hinf", "mu"}
    from helirobust.heli.worst_case_flight import design_worst_case_flights, worst_case_parameters

    deltas = worst_case_parameters(res.mu.hinf_check, res.mu.plant)
    assert all(-1.0 <= d <= 1.0 for d in deltas.values()) and any(d != 0.0 for d in deltas.values())
    flown = design_worst_case_flights(res, quick=True)
    fl = flown.mu.worst_case_flights
    assert [f.label for f in fl] == ["hinf at hinf_worst_case", "mu at hinf_worst_case", "hinf at mu_worst_case",
                                     "mu at mu_worst_case"]
    # the slowest servo of the covered range (the preset: 36 rad/s +-10 %, G15 and the second X-Cell build)
    assert all(f.servo_wn_rad_s == pytest.approx(36.0 * (1 - cfg.synthesis.musyn.servo_range)) for f in fl)
    assert all(np.isfinite(v) for f in fl for v in f.tracking_rms.values())
    # the preset's D-K iteration runs on the plant sampled at 100 Hz: the mu controller is discrete, its sampled
    # loop stable, and it flies the worst cases to the end
    assert res.controller.dt == 0.01 and m["verification"]["loop"] == "sampled at 100 Hz"
    assert m["sampled_loop"]["mu"] < 1.0
    assert all(f.status == "completed" for f in fl if f.label.startswith("mu"))


# ------------------------------------------------------------------------------------------------------------
# The command
# ------------------------------------------------------------------------------------------------------------


def test_cli_musyn_bad_setting_is_one_line(tmp_path, capsys):
    from cli_helpers import assert_one_line_error

    from helirobust.cli import main

    text = (DESIGN_DIR / "hover-musyn.toml").read_text().replace('order = "per-block" ', "order = -3 ")
    assert "order = -3 " in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    code = main(["design", "--config", str(bad), "--out", str(tmp_path / "o")])
    out = capsys.readouterr()
    assert_one_line_error(code, out.out, out.err, "synthesis.musyn.order", "bad.toml")
    assert not (tmp_path / "o").exists()
