"""Design files, presets and design folders (helirobust.heli.design).

One synthesis per preset (module-scoped fixtures). Independent references: closed loops are rebuilt here with
python-control's ``interconnect`` (not the engine's LFT), discretized with ``scipy.signal.cont2discrete``,
norms checked by a dense frequency sweep, step metrics by ``control.step_info``; the textbook plant is
Skogestad & Postlethwaite, Multivariable Feedback Control, 2nd ed., Example 2.11 (gamma = 1.37).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import control
import numpy as np
import pytest
import scipy.io
import scipy.signal

from helirobust.errors import AssumptionError, ConfigError, InputError
from helirobust.heli.design import (DESIGN_DIR, DesignConfig, DesignResult, FilePlant, list_designs,
                                    load_design, load_design_config, parse_design_config, run_design, write_design)
from helirobust.heli.linearize import linearize
from helirobust.heli.airframe import load_airframe
from helirobust.heli import subsystems
from helirobust.heli.scenarios import load_scenario
from helirobust.heli.trim import trim

from design_helpers import sp_plant_dict, write_sp

CYCLIC_LIMIT = 0.096  # rad, X-Cell cyclic travel (airframes.md, xcell60.toml actuators block)


# ---------------------------------------------------------------------------------------------------------
# Independent helpers
# ---------------------------------------------------------------------------------------------------------
def tracking_loop(G, K, tracked, measured, *, with_disturbance=False):
    """Closed loop u = K [r - y_t - d_t; y_x] built with control.interconnect (independent of the engine's LFT).

    Inputs r_<t> (and d_<t>: output disturbances on the tracked measurements); outputs all of G's outputs
    and its inputs.
    """
    dt = G.dt
    Gs = control.ss(G.A, G.B, G.C, G.D, dt, inputs=list(G.input_labels), outputs=list(G.output_labels), name="G")
    Ks = control.ss(K.A, K.B, K.C, K.D, dt, inputs=[f"e_{t}" for t in tracked] + list(measured),
                    outputs=list(K.output_labels), name="K")
    errs = [control.summing_junction(inputs=[f"r_{t}", f"-{t}"] + ([f"-d_{t}"] if with_disturbance else []),
                                     output=f"e_{t}", name=f"err_{t}", dt=dt) for t in tracked]
    ins = [f"r_{t}" for t in tracked] + ([f"d_{t}" for t in tracked] if with_disturbance else [])
    outs = list(G.output_labels) + list(G.input_labels)
    return control.interconnect([Gs, Ks, *errs], inplist=ins, outlist=outs, inputs=ins, outputs=outs)


def sweep_peak(sys, omega):
    """max over omega of sigma_max(H(j w)) (or on the unit circle for a discrete system), by direct solves."""
    A, B, C, D = (np.asarray(m, dtype=complex) for m in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    dt = sys.dt or 0
    peak = 0.0
    for w in omega:
        s = np.exp(1j * w * dt) if dt else 1j * w
        H = C @ np.linalg.solve(s * np.eye(n) - A, B) + D
        peak = max(peak, np.linalg.svd(H, compute_uv=False)[0])
    return peak


# ---------------------------------------------------------------------------------------------------------
# Fixtures: one synthesis per preset
# ---------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def translation_result() -> DesignResult:
    return run_design(load_design_config("translation"))


@pytest.fixture(scope="module")
def sp_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("sp")


@pytest.fixture(scope="module")
def sp_result(sp_dir) -> DesignResult:
    return run_design(load_design_config(write_sp(sp_dir)))


PRESETS = ["hover", "translation"]


def test_presets_are_listed():
    names = {p.name for p in list_designs()}
    assert {"hover", "translation", "translation-full"} <= names
    for p in list_designs():
        assert p.description and p.path.endswith(f"{p.name}.toml")


def test_preset_configs():
    h = load_design_config("hover")
    assert h.plant.airframe == "xcell60" and h.plant.speed == 0.0 and h.plant.subsystem == "lat-long"
    assert h.tracking.tracked == ("theta", "phi") and len(h.tracking.measurements) == 6
    assert h.scheme == "S/KS" and h.synthesis.sample_time_s == 0.01
    t = load_design_config(DESIGN_DIR / "translation.toml")  # by path as well as by name
    assert t.plant.speed == 15.0 and t.tracking.tracked == ("u", "v") and t.scheme == "S/KS"
    assert set(h.tracking.tracked) | set(h.tracking.measurements) == set(h.plant.outputs)  # K sees all 8 states


@pytest.mark.parametrize("name", PRESETS)
def test_preset_synthesizes_and_stabilizes(name, request):
    r = request.getfixturevalue(f"{name}_result")
    G, K = r.model, r.controller
    cfg = r.config
    # the paper's K: 8 inputs (2 errors + 6 states), 2 outputs (the cyclics)
    assert K.ninputs == 8 and K.noutputs == 2
    assert list(K.output_labels) == ["delta_a", "delta_c"]
    CL = tracking_loop(G, K, cfg.tracking.tracked, cfg.tracking.measurements)
    assert np.max(np.linalg.eigvals(CL.A).real) < 0  # independent closed loop (interconnect), stable
    assert r.closed_loop_stable
    # full-order controller: plant (8) + W1 (1 per tracked) + W2 (1 per control) states (closed form)
    assert r.controller_order == 8 + 2 + 2
    assert r.controller_stable and np.all(r.controller_poles.real < 0)
    # no near-infinite poles (the optimal controller's defect); all below 3x the 36 rad/s servo
    assert np.max(np.abs(r.controller_poles)) < 3 * 36.0
    assert r.gamma == pytest.approx(1.05 * r.gamma_opt)


@pytest.mark.parametrize("name", PRESETS)
def test_achieved_norm_within_gamma(name, request):
    r = request.getfixturevalue(f"{name}_result")
    CL = r.generalized_plant.close(r.controller)
    omega = np.logspace(-4, 3, 1500)
    peak = sweep_peak(CL, omega)  # second method: dense sweep, a lower bound of the norm
    assert peak <= r.gamma * (1 + 1e-9)
    assert peak == pytest.approx(r.synthesis.checks.achieved_norm, rel=2e-2)  # Hamiltonian norm agrees


@pytest.mark.parametrize("name", PRESETS)
def test_conditions_reported_and_scaled_ones_hold(name, request):
    r = request.getfixturevalue(f"{name}_result")
    assert [c.role for c in r.checks] == ["S", "KS"]
    for c in r.checks:
        assert isinstance(c.satisfied, bool) and math.isfinite(c.worst_margin_db) and c.frequency_rad_s > 0
        # ||W S||_inf <= gamma implies sigma(S) <= gamma / sigma(W): the scaled bound must hold
        assert c.satisfied_scaled and c.worst_margin_scaled_db > 0
        assert c.worst_margin_scaled_db == pytest.approx(c.worst_margin_db + 20 * math.log10(r.gamma))
        assert c.satisfied == (c.worst_margin_db > 0)
    # independent check of Eq. 29 scaled: sigma_max(S) * |W1| <= gamma on a grid, S from interconnect
    cfg = r.config
    CL = tracking_loop(r.model, r.controller, cfg.tracking.tracked, cfg.tracking.measurements)
    rows = [list(CL.output_labels).index(t) for t in cfg.tracking.tracked]
    S = control.ss(CL.A, CL.B, -CL.C[rows], np.eye(2) - CL.D[rows])  # e = r - y_t
    p = cfg.S.default
    W1 = control.tf([1 / p.param("M"), p.param("w0")], [1, p.param("w0") * p.param("A")])  # paper Eq. 33
    omega = np.logspace(-3, 3, 400)
    sS = [np.linalg.svd(S(1j * w), compute_uv=False)[0] for w in omega]
    w1 = np.abs(W1(1j * omega))
    assert np.max(np.array(sS) * w1) <= r.gamma * (1 + 1e-6)


def test_hover_gamma_by_second_method(hover_result):
    """The Glover-Doyle formulas (method dgkf) find the same gamma_opt as SLICOT SB10AD, to the bisection rtol."""
    data = hover_result.config.to_dict()
    data["synthesis"]["method"] = "dgkf"
    del data["synthesis"]["sample_time_s"]
    r = run_design(parse_design_config(data))
    assert r.synthesis.method == "dgkf"
    assert r.gamma_opt == pytest.approx(hover_result.gamma_opt, rel=3e-4)  # second method, rtol 1e-4 each


@pytest.mark.parametrize("name", PRESETS)
def test_crossover_below_servo_with_margin(name, request):
    r = request.getfixturevalue(f"{name}_result")
    assert 0.3 < r.crossover_rad_s < 30.0  # below the servo limit near 30 rad/s (servo w_n 36 rad/s)
    for c in r.crossovers:
        assert c.crossover_rad_s < 30.0 and c.phase_margin_deg > 45.0
    assert 0 < r.bandwidth_rad_s < 30.0
    assert r.synthesis_time_s > 0


@pytest.mark.parametrize("name", PRESETS)
def test_discrete_controller_stabilizes_discretized_plant(name, request):
    r = request.getfixturevalue(f"{name}_result")
    d = r.discrete
    assert d is not None and d.sample_time_s == 0.01 and d.controller.dt == 0.01
    G = r.model
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((G.A, G.B, G.C, G.D), 0.01, method="zoh")  # independent ZOH
    Gd = control.ss(Ad, Bd, Cd, Dd, 0.01, inputs=list(G.input_labels), outputs=list(G.output_labels))
    CL = tracking_loop(Gd, d.controller, r.config.tracking.tracked, r.config.tracking.measurements)
    assert np.max(np.abs(np.linalg.eigvals(CL.A))) < 1.0  # inside the unit circle
    assert d.synthesis.checks.time_domain == "discrete" and d.synthesis.checks.norm_within_gamma
    assert d.synthesis.checks.achieved_norm <= d.synthesis.gamma * (1 + 1e-6)
    # the continuous and discrete designs are nearly the same problem at 100 Hz (loop well below 314 rad/s)
    assert d.synthesis.gamma_opt == pytest.approx(r.gamma_opt, rel=0.03)
    assert all(c.satisfied_scaled for c in d.conditions.checks)


def _step(CL, channel, T, k):
    u = np.zeros((CL.ninputs, T.size))
    u[k] = 1.0
    resp = control.forced_response(CL, T, u)
    outs = list(CL.output_labels)
    y = np.asarray(resp.outputs)
    return y[outs.index(channel)], np.abs(y[[outs.index(c) for c in ("delta_a", "delta_c")]]).max()


def test_hover_beats_table_1_and_keeps_cyclic_for_realistic_steps(hover_result):
    tr, meas = hover_result.config.tracking.tracked, hover_result.config.tracking.measurements
    CL = tracking_loop(hover_result.model, hover_result.controller, tr, meas)
    T = np.linspace(0, 15, 3001)
    for k, ch in enumerate(tr):
        y, peak_u = _step(CL, ch, T, k)
        info = control.step_info(y, T)  # independent step metrics (10-90 % rise)
        assert info["RiseTime"] < 1.75  # paper Table 1, hover theta/phi rise time 1.75 s
        assert info["Overshoot"] < 14.0  # paper Table 1, overshoot 14 %
        # the largest output disturbance of the paper (0.3 rad) stays within the cyclic travel
        assert 0.3 * peak_u < CYCLIC_LIMIT
    # the realistic scenario: cyclic within limits (linear simulation of references and disturbances)
    assert _scenario_peak_cyclic(hover_result, "hover-small") < CYCLIC_LIMIT


def _scenario_peak_cyclic(r, scenario):
    sc = load_scenario(scenario)
    tr, meas = r.config.tracking.tracked, r.config.tracking.measurements
    CL = tracking_loop(r.model, r.controller, tr, meas, with_disturbance=True)
    t = np.arange(0.0, sc.duration_s + 1e-9, sc.dt_s)
    U = np.zeros((CL.ninputs, t.size))
    ins = list(CL.input_labels)
    for ref in sc.references:
        v = ref.evaluate(t)
        if sc.references_absolute:
            v = v - r.trim.states[ref.channel]
        U[ins.index(f"r_{ref.channel}")] += v
    for d in sc.disturbances:
        assert d.entry == "output"
        U[ins.index(f"d_{d.channel}")] += d.evaluate(t)
    y = np.asarray(control.forced_response(CL, t, U).outputs)
    outs = list(CL.output_labels)
    return float(np.abs(y[[outs.index("delta_a"), outs.index("delta_c")]]).max())


def test_translation_cyclic_budget_and_overshoot(translation_result):
    tr, meas = translation_result.config.tracking.tracked, translation_result.config.tracking.measurements
    CL = tracking_loop(translation_result.model, translation_result.controller, tr, meas)
    T = np.linspace(0, 15, 3001)
    for k, ch in enumerate(tr):
        y, peak_u = _step(CL, ch, T, k)
        info = control.step_info(y, T)
        assert info["Overshoot"] < 17.0  # paper Table 1: u 27 %, v 17 %
        assert 5.0 * peak_u < CYCLIC_LIMIT  # the paper's largest disturbance step, 5 m/s
    assert _scenario_peak_cyclic(translation_result, "translation-small") < CYCLIC_LIMIT


def test_translation_operating_point(translation_result):
    tp = translation_result.trim
    assert tp.speed == 15.0 and tp.residual < 1e-8
    assert translation_result.linearization.operating_point != "hover"
    # level flight at 15 m/s: the body velocity has magnitude 15 m/s (ground speed, no wind)
    assert math.hypot(tp.states["u"], tp.states["v"], tp.states["w"]) == pytest.approx(15.0, rel=1e-9)


def test_beating_table_1_rise_costs_the_cyclic_budget(translation_result):
    """docs/designs.md: relaxing the translation weights until the rise time beats Table 1 needs more cyclic per
    m/s than the 5 m/s disturbance budget allows (the trade-off behind the preset's choice)."""
    data = translation_result.config.to_dict()
    data["weights"]["S"]["w0"] = 3.0
    data["weights"]["KS"].update({"M": 0.05, "w0": 1.0, "A": 0.005})
    del data["synthesis"]["sample_time_s"]
    r = run_design(parse_design_config(data))
    tr, meas = r.config.tracking.tracked, r.config.tracking.measurements
    CL = tracking_loop(r.model, r.controller, tr, meas)
    T = np.linspace(0, 15, 3001)
    for k, (ch, paper_rise) in enumerate(zip(tr, (0.39, 0.49))):  # paper Table 1, u and v rise times
        y, peak_u = _step(CL, ch, T, k)
        assert control.step_info(y, T)["RiseTime"] < paper_rise
        assert 5.0 * peak_u > CYCLIC_LIMIT  # a 5 m/s disturbance would saturate the cyclic
    assert r.controller_stable and r.closed_loop_stable


def test_translation_full_uses_all_four_controls():
    r = run_design(load_design_config("translation-full"))
    cfg = r.config
    assert cfg.plant.subsystem == "full" and cfg.plant.controls == ("delta_e", "delta_c", "delta_a", "delta_p")
    assert r.controller.ninputs == 10 and r.controller.noutputs == 4  # 2 errors + 8 states -> 4 controls
    assert r.controller_order == 10 + 2 + 4  # plant + W1 (2 channels) + W2 (4 channels)
    CL = tracking_loop(r.model, r.controller, cfg.tracking.tracked, cfg.tracking.measurements)
    assert np.max(np.linalg.eigvals(CL.A).real) < 0 and r.controller_stable
    assert r.synthesis.checks.achieved_norm <= r.gamma * (1 + 1e-6)
    T = np.linspace(0, 15, 3001)
    outs = list(CL.output_labels)
    u = np.zeros((CL.ninputs, T.size))
    u[1] = 1.0  # unit v reference
    y = np.asarray(control.forced_response(CL, T, u).outputs)
    assert control.step_info(y[outs.index("v")], T)["Overshoot"] < 17.0  # paper Table 1, v
    # sideslip is held with the tail rotor: the pedal moves more than the lateral cyclic for a v step
    assert np.abs(y[outs.index("delta_p")]).max() > 10 * np.abs(y[outs.index("delta_a")]).max()
    finite = [c for c in r.crossovers if math.isfinite(c.crossover_rad_s)]
    assert finite and all(c.crossover_rad_s < 30.0 and c.phase_margin_deg > 45.0 for c in finite)
    d = r.discrete
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((r.model.A, r.model.B, r.model.C, r.model.D), 0.01)
    Gd = control.ss(Ad, Bd, Cd, Dd, 0.01, inputs=list(r.model.input_labels), outputs=list(r.model.output_labels))
    CLd = tracking_loop(Gd, d.controller, cfg.tracking.tracked, cfg.tracking.measurements)
    assert np.max(np.abs(np.linalg.eigvals(CLd.A))) < 1.0


@pytest.mark.parametrize("name", PRESETS)
def test_robust_to_mass_and_servo(name, request):
    """The design holds the loop stable at +-20 % mass (re-trimmed) and with the 36 rad/s servos in series."""
    r = request.getfixturevalue(f"{name}_result")
    cfg = r.config
    af = load_airframe("xcell60")
    for f in (0.8, 1.2):
        a = af.with_mass(af.mass.m * f)
        Gm = subsystems.lat_long(linearize(a, trim(a, speed=cfg.plant.speed)).sys)
        CL = tracking_loop(Gm, r.controller, cfg.tracking.tracked, cfg.tracking.measurements)
        assert np.max(np.linalg.eigvals(CL.A).real) < 0
    servo = control.tf([36.0 ** 2], [1, 2 * 0.5 * 36.0, 36.0 ** 2])  # xcell60 servo_wn, servo_zeta
    Sv = control.ss(control.append(servo, servo))
    Gs = control.series(Sv, control.ss(r.model.A, r.model.B, r.model.C, r.model.D))
    Gs = control.ss(Gs.A, Gs.B, Gs.C, Gs.D, inputs=list(r.model.input_labels),
                    outputs=list(r.model.output_labels))
    CL = tracking_loop(Gs, r.controller, cfg.tracking.tracked, cfg.tracking.measurements)
    assert np.max(np.linalg.eigvals(CL.A).real) < 0


# ---------------------------------------------------------------------------------------------------------
# A plant file: a textbook plant
# ---------------------------------------------------------------------------------------------------------
def test_plant_file_design_textbook(sp_result):
    assert isinstance(sp_result.config.plant, FilePlant) and sp_result.trim is None and sp_result.linearization is None
    # S&P Example 2.11 reports gamma = 1.37 (textbook value, two digits)
    assert sp_result.gamma_opt == pytest.approx(1.37, abs=0.006)
    CL = tracking_loop(sp_result.model, sp_result.controller, ["y"], [])
    assert np.max(np.linalg.eigvals(CL.A).real) < 0
    assert sp_result.controller_order == 3 + 1  # plant (3) + W1 (1); the constant W2 adds none
    assert [c.role for c in sp_result.checks] == ["S", "KS"]
    assert sp_result.discrete is None and sp_result.config.scheme == "S/KS"


def test_plant_file_s_ks_t_and_discrete(tmp_path):
    path = write_sp(tmp_path, """
[weights.T]
form = "makeweight"
dc = 0.1
freq = 50.0
hf = 10.0
[synthesis]
sample_time_s = 0.005
""")
    r = run_design(load_design_config(path))
    assert r.config.scheme == "S/KS/T"
    assert [c.role for c in r.checks] == ["S", "KS", "T"]
    assert r.synthesis.checks.achieved_norm <= r.gamma * (1 + 1e-6)
    assert r.controller_order == 3 + 1 + 1  # plant + W1 + W3
    d = r.discrete
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((r.model.A, r.model.B, r.model.C, r.model.D), 0.005)
    Gd = control.ss(Ad, Bd, Cd, Dd, 0.005, inputs=["u"], outputs=["y"])
    CL = tracking_loop(Gd, d.controller, ["y"], [])
    assert np.max(np.abs(np.linalg.eigvals(CL.A))) < 1.0


def test_assumption_failure_from_the_engine(tmp_path):
    """No KS weight on a strictly proper plant: D12 = 0, the engine names assumption A2 before solving."""
    path = write_sp(tmp_path)
    text = path.read_text().replace('[weights.KS]\nform = "constant"\ngain = 1.0\n', "")
    path.write_text(text)
    cfg = load_design_config(path)
    assert cfg.scheme == "S"
    with pytest.raises(AssumptionError, match="A2"):
        run_design(cfg)


# ---------------------------------------------------------------------------------------------------------
# Design folders
# ---------------------------------------------------------------------------------------------------------
def test_design_folder_round_trip(hover_result, tmp_path):
    out = write_design(hover_result, tmp_path / "hover")
    for f in ("design.toml", "design.json", "controller.json", "controller.mat", "plant.json", "plant.mat",
              "model.json", "trim.json", "controller_discrete.json", "controller_discrete.mat",
              "plant_discrete.json", "plant_discrete.mat"):
        assert (out / f).is_file(), f
    L = load_design(out)
    for a, b in ((L.controller, hover_result.controller), (L.controller_discrete, hover_result.discrete.controller),
                 (L.model, hover_result.model), (L.generalized_plant.system, hover_result.generalized_plant.system)):
        for m in "ABCD":
            np.testing.assert_array_equal(np.asarray(getattr(a, m)), np.asarray(getattr(b, m)))  # exact (repr)
        assert list(a.input_labels) == list(b.input_labels) and list(a.output_labels) == list(b.output_labels)
        assert (a.dt or 0) == (b.dt or 0)
    assert L.generalized_plant.w == hover_result.generalized_plant.w
    assert L.generalized_plant.y == hover_result.generalized_plant.y
    assert L.config.to_dict() == hover_result.config.to_dict()
    assert L.summary["gamma"] == hover_result.gamma
    tp = L.trim_point()
    np.testing.assert_array_equal(tp.x, hover_result.trim.x)
    np.testing.assert_array_equal(tp.u, hover_result.trim.u)
    # second route to the conditions: rebuilt from the stored model, controller and weights
    rep = L.conditions()
    for a, b in zip(rep.checks, hover_result.checks):
        assert a.worst_margin_db == pytest.approx(b.worst_margin_db, abs=1e-9)
    mat = scipy.io.loadmat(out / "controller.mat")
    np.testing.assert_allclose(mat["A"], hover_result.controller.A)
    assert [str(x[0]) for x in mat["inputs"].ravel()] == list(hover_result.controller.input_labels)
    pm = scipy.io.loadmat(out / "plant.mat")
    assert int(pm["nmeas"].ravel()[0]) == 8 and int(pm["ncon"].ravel()[0]) == 2


def test_plant_file_folder_is_self_contained(sp_result, sp_dir, tmp_path):
    out = tmp_path / "sp_out"
    out.mkdir()
    (out / "controller_discrete.json").write_text("{}")  # left by an earlier design in the same folder
    write_design(sp_result, out)
    assert not (out / "controller_discrete.json").exists() and not (out / "trim.json").exists()
    (sp_dir / "plant.json").unlink()  # the folder must not depend on the original plant file
    try:
        L = load_design(out)
        assert L.config.plant.path == str((out / "model.json").resolve())
        assert L.trim is None and L.trim_point() is None and L.airframe() is None
        again = run_design(L.config)
        assert again.gamma_opt == pytest.approx(sp_result.gamma_opt, rel=1e-12)  # same problem, deterministic
    finally:
        (sp_dir / "plant.json").write_text(json.dumps(sp_plant_dict()))


def test_user_airframe_file_is_copied(hover_result, tmp_path):
    """A design naming an airframe file by a relative path gets a copy of it, and the folder loads alone."""
    src = load_airframe("xcell60").path
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "my_heli.toml").write_bytes(open(src, "rb").read())
    data = hover_result.config.to_dict()
    data["plant"]["airframe"] = "my_heli.toml"
    cfg = parse_design_config(data, base_dir=tmp_path / "src")
    assert cfg.plant.airframe == str((tmp_path / "src" / "my_heli.toml").resolve())
    out = write_design(dataclasses.replace(hover_result, config=cfg), tmp_path / "out")
    assert (out / "airframe.toml").read_bytes() == (tmp_path / "src" / "my_heli.toml").read_bytes()
    (tmp_path / "src" / "my_heli.toml").unlink()
    L = load_design(out)
    assert L.config.plant.airframe == str((out / "airframe.toml").resolve())
    assert L.airframe().mass.m == load_airframe("xcell60").mass.m


def test_rewrite_keeps_user_files_and_swaps_whole(hover_result, tmp_path, monkeypatch):
    """Issue 18: rewriting a design folder keeps files the package did not write (a user's airframe.toml and
    notes), and an interrupted rewrite leaves the old folder whole, with no temporary sibling."""
    from helirobust.heli.design import folder as folder_mod

    out = tmp_path / "d"
    out.mkdir()
    (out / "airframe.toml").write_text("# my own airframe notes\n")  # the user's, not the package's
    (out / "notes.txt").write_text("flight log\n")
    write_design(hover_result, out)
    assert (out / "airframe.toml").read_text() == "# my own airframe notes\n"
    assert (out / "notes.txt").read_text() == "flight log\n"
    assert "airframe.toml" not in json.loads((out / "design.json").read_text())["files"]
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def boom(*a, **k):
        raise KeyboardInterrupt  # an interruption in the middle of the rewrite

    monkeypatch.setattr(folder_mod, "write_mat", boom)
    with pytest.raises(KeyboardInterrupt):
        write_design(hover_result, out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]  # no temporary sibling left
    load_design(out)


def test_rewrite_removes_leftovers_of_killed_writes(hover_result, tmp_path):
    """Issue 18 (reliability probe): a SIGKILL during a write leaves a hidden per-file temporary inside the folder
    (earlier versions wrote file by file) or a hidden sibling folder of the whole-folder swap; the next write
    removes both, and leaves other hidden names alone."""
    out = write_design(hover_result, tmp_path / "d")
    (out / ".design.toml.k2j3h4.tmp").write_text("")
    stale = tmp_path / ".d.a1b2c3d4.tmp"
    stale.mkdir()
    (stale / "design.toml").write_text("half")
    (tmp_path / ".d.a1b2c3d4.old").mkdir()
    (tmp_path / ".dd.a1b2c3d4.tmp").mkdir()  # the temporary of another folder, dd: not ours
    write_design(hover_result, out)
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert sorted(p.name for p in tmp_path.iterdir()) == [".dd.a1b2c3d4.tmp", "d"]
    load_design(out)


def test_mixed_folder_is_refused_by_name(hover_result, tmp_path):
    """Issue 18: a file of another design in the folder (content hash mismatch) is refused, naming the file."""
    out = write_design(hover_result, tmp_path / "d")
    data = json.loads((out / "controller.json").read_text())
    data["D"] = (np.asarray(data["D"], dtype=float) * 2).tolist()
    (out / "controller.json").write_text(json.dumps(data))
    with pytest.raises(ConfigError, match=r"mixes files of two designs: controller.json differs"):
        load_design(out)
    (out / "trim.json").unlink()
    with pytest.raises(ConfigError, match=r"mixes files of two designs"):
        load_design(out)


def test_a_user_file_with_a_needed_name_is_not_overwritten(hover_result, tmp_path):
    src = tmp_path / "my_heli.toml"
    src.write_bytes(open(load_airframe("xcell60").path, "rb").read())
    data = hover_result.config.to_dict()
    data["plant"]["airframe"] = str(src)
    cfg = parse_design_config(data, base_dir=tmp_path)
    out = tmp_path / "d"
    out.mkdir()
    (out / "airframe.toml").write_text("# someone else's file\n")
    with pytest.raises(InputError, match="airframe.toml was not written by helirobust"):
        write_design(dataclasses.replace(hover_result, config=cfg), out)
    assert (out / "airframe.toml").read_text() == "# someone else's file\n"


def test_tracked_string_is_a_type_error_naming_the_field():
    """Issue 18: ``tracked = "theta"`` is refused as a wrong type, not taken as a one-element list."""
    data = copy.deepcopy(load_design_config("hover").to_dict())
    data["tracking"]["tracked"] = "theta"
    with pytest.raises(ConfigError, match=r"tracking.tracked.*list of signal names, got the string 'theta'"):
        parse_design_config(data)


def test_load_design_errors(tmp_path):
    with pytest.raises(ConfigError, match="no such design folder"):
        load_design(tmp_path / "missing")
    with pytest.raises(ConfigError, match="design.toml is missing"):
        load_design(tmp_path)


# ---------------------------------------------------------------------------------------------------------
# Validation: each bad design file gets its own error
# ---------------------------------------------------------------------------------------------------------
BASE = {
    "name": "base",
    "plant": {"airframe": "xcell60", "speed": 0.0, "subsystem": "lat-long"},
    "tracking": {"tracked": ["theta", "phi"], "measurements": ["q", "p"], "noise": {"q": 0.01, "p": 0.01}},
    "weights": {"S": {"form": "paper", "M": 2.0, "w0": 3.0, "A": 1e-3},
                "KS": {"form": "makeweight", "dc": 0.1, "freq": 30.0, "hf": 10.0}},
    "synthesis": {"sample_time_s": 0.01},
}


def _set(d, path, value):
    parts = path.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
    if value is _DELETE:
        del d[parts[-1]]
    else:
        d[parts[-1]] = value


_DELETE = object()

BAD = [
    ("bogus", 1, "bogus", "unknown key"),
    ("plant", _DELETE, "plant", "missing"),
    ("plant.file", "p.json", "plant", "not both"),
    ("plant.airframe", "no-such-heli", "plant.airframe", "no preset"),
    ("plant.speed", -1.0, "plant.speed", "nonnegative"),
    ("plant.direction", "upward", "plant.direction", "expected"),
    ("plant.subsystem", "yaw", "plant.subsystem", "must be one of"),
    ("plant.controls", ["delta_p"], "plant.controls", "not inputs"),
    ("plant.mass", 0.0, "plant.mass", "positive"),
    ("tracking.tracked", ["theta", "w"], "tracking.tracked", "not outputs"),
    ("tracking.tracked", ["theta", "phi", "u"], "tracking.tracked", "independent outputs"),
    ("tracking.measurements", ["q", "theta"], "tracking.measurements", "tracked already"),
    ("tracking.noise", _DELETE, "tracking.noise", "need a noise weight"),
    ("tracking.noise", {"q": 0.01}, "tracking.noise", "no noise weight"),
    ("tracking.noise.r", 0.01, "tracking.noise.r", "not a measurement"),
    ("tracking.noise", -1.0, "tracking.noise", "positive"),
    ("weights.S", _DELETE, "weights.S", "missing"),
    ("weights.W", {"form": "constant", "gain": 1.0}, "weights.W", "unknown key"),
    ("weights.S.form", "pid", "weights.S.form", "must be one of"),
    ("weights.S.M", _DELETE, "weights.S.M", "missing"),
    ("weights.S.A", 0.0, "weights.S.A", "integrator"),
    ("weights.S.A", 3.0, "weights.S.A", "below M"),
    ("weights.S.Q", 1.0, "weights.S.Q", "unknown key"),
    ("weights.S.w0", "fast", "weights.S.w0", "must be a number"),
    ("weights.KS.mag", 20.0, "weights.KS.mag", "strictly between"),
    ("weights.S.channels.q", {"w0": 2.0}, "weights.S.channels.q", "not one of the tracked"),
    ("weights.KS.channels.theta", {"hf": 5.0}, "weights.KS.channels.theta", "not one of the controls"),
    ("weights.S.channels.phi", {"w0": -2.0}, "weights.S.channels.phi.w0", "positive"),
    ("weights.T", {"form": "constant", "gain": 0.0}, "weights.T.gain", "positive"),
    ("synthesis.gamma_rel", 0.9, "synthesis.gamma_rel", "at least 1"),
    ("synthesis.method", "lmi", "synthesis.method", "must be one of"),
    ("synthesis.rtol", 0.0, "synthesis.rtol", "positive"),
    ("synthesis.sample_time_s", 0.5, "synthesis.sample_time_s", "Nyquist"),
    ("synthesis.timeout", 3.0, "synthesis.timeout", "unknown key"),
]


@pytest.mark.parametrize("path,value,field,fragment", BAD, ids=[f"{b[0]}={b[1]!r}"[:40] for b in BAD])
def test_bad_design_fields(path, value, field, fragment):
    data = copy.deepcopy(BASE)
    _set(data, path, value)
    with pytest.raises(ConfigError) as exc:
        parse_design_config(data, source="bad.toml")
    assert exc.value.field == field
    assert fragment in exc.value.reason
    assert "bad.toml" in str(exc.value)


def test_base_design_is_valid():
    cfg = parse_design_config(copy.deepcopy(BASE))
    assert isinstance(cfg, DesignConfig) and cfg.scheme == "S/KS" and cfg.name == "base"


def test_identified_airframe_rules():
    data = copy.deepcopy(BASE)
    data["plant"] = {"airframe": "r50", "speed": 5.0}
    with pytest.raises(ConfigError) as exc:
        parse_design_config(data)
    assert exc.value.field == "plant.speed" and "hover-only" in exc.value.reason
    data["plant"] = {"airframe": "r50"}
    cfg = parse_design_config(data)
    assert cfg.plant.identified and "a" in cfg.plant.outputs  # the R-50 flapping states


def test_bad_plant_files(tmp_path):
    data = copy.deepcopy(BASE)
    data["plant"] = {"file": "nothere.json"}
    with pytest.raises(ConfigError) as exc:
        parse_design_config(data, base_dir=tmp_path)
    assert exc.value.field == "plant.file" and "no such file" in exc.value.reason
    bad = sp_plant_dict()
    bad["B"] = [[1.0], [2.0]]  # 2 rows for 3 states
    (tmp_path / "p.json").write_text(json.dumps(bad))
    data["plant"] = {"file": "p.json"}
    with pytest.raises(ConfigError) as exc:
        parse_design_config(data, base_dir=tmp_path)
    assert exc.value.field == "plant.file.B" and "3x1" in exc.value.reason
    (tmp_path / "p.json").write_text("{not json")
    with pytest.raises(ConfigError, match="not valid JSON"):
        parse_design_config(data, base_dir=tmp_path)
    ok = sp_plant_dict()
    ok["dt"] = 0.1
    (tmp_path / "p.json").write_text(json.dumps(ok))
    with pytest.raises(ConfigError) as exc:
        parse_design_config(data, base_dir=tmp_path)
    assert exc.value.field == "plant.file.dt"
    data["plant"] = {"file": "p.json", "speed": 3.0}
    with pytest.raises(ConfigError) as exc:
        parse_design_config(data, base_dir=tmp_path)
    assert exc.value.field == "plant.speed" and "plant file" in exc.value.reason


def test_bad_toml_and_missing_preset(tmp_path):
    (tmp_path / "x.toml").write_text("name = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_design_config(tmp_path / "x.toml")
    with pytest.raises(ConfigError, match="neither a preset"):
        load_design_config("no-such-design")


def test_with_values_revalidates():
    cfg = load_design_config("hover")
    c2 = cfg.with_values({"weights.S.w0": 2.5, "weights.KS.channels.delta_c.A": 0.05, "plant.mass": 5.0})
    assert c2.S.default.param("w0") == 2.5 and cfg.S.default.param("w0") == 3.0
    assert c2.KS.for_channel("delta_c").param("A") == 0.05 and c2.KS.for_channel("delta_a").param("A") == 0.1
    assert c2.plant.mass == 5.0
    with pytest.raises(ConfigError) as exc:
        cfg.with_values({"weights.S.A": 0.0})
    assert exc.value.field == "weights.S.A"
    with pytest.raises(ConfigError) as exc:
        cfg.with_values({"weights.Q.w0": 1.0})
    assert exc.value.field == "weights.Q"


def test_decoupled_copies_of_the_hover_plant_keep_gamma_opt(hover_result):
    """Two decoupled copies of the hover plant: the optimum of a block-diagonal problem is its blocks' (theory:
    the closed-loop norm is the largest block's). The copies' exact Y Riccati solution is zero, which rounding
    makes +-2e-8 in the large Hamiltonian of the 1e-3 noise weights: the sign test must allow for it."""
    from helirobust.bench import plant_copies
    from helirobust.robust.hinf import hinfsyn

    P = hover_result.generalized_plant
    g1 = hinfsyn(P).gamma_opt
    g2 = hinfsyn(plant_copies(P, 2)).gamma_opt
    assert g2 == pytest.approx(g1, rel=2e-4)  # both within rtol = 1e-4 of the same optimum


def test_output_uncertainty_weight_of_a_signal_based_design():
    """``[weights.output]`` (Wt) is keyed by the sensed signals (tracked outputs and measurements), survives
    ``to_dict``, reaches the generalized plant as the ``o_<s>`` inputs and ``t_<s>`` outputs, and is refused by
    name in a mixed-sensitivity design and for a channel that is not sensed."""
    from helirobust.heli.design.run import build_model, build_weights, synthesize
    base = load_design_config("forward-velocity")
    data = copy.deepcopy(base.raw)
    data["weights"]["output"] = {"form": "makeweight", "dc": 1e-4, "freq": 2.0, "mag": 0.5, "hf": 1.0,
                                 "channels": {"theta": {"form": "constant", "gain": 0.3}}}
    cfg = parse_design_config(data)
    sensed = cfg.tracking.tracked + cfg.tracking.measurements
    Wt = build_weights(cfg)["Wt"]
    assert set(Wt) == set(sensed) and Wt["theta"] == 0.3
    assert parse_design_config(cfg.to_dict()).output == cfg.output
    assert build_weights(base)["Wt"] is None
    P = synthesize(cfg, build_model(cfg)[0], time_limit_s=60.0).plant
    assert P.spec.outputs == tuple(f"o_{s}" for s in sensed)
    assert set(f"t_{s}" for s in sensed) <= set(P.z)
    bad = copy.deepcopy(data)
    bad["weights"]["output"]["channels"] = {"delta_e": {"gain": 0.3}}
    with pytest.raises(ConfigError, match=r"weights\.output\.channels\.delta_e.*sensed signals"):
        parse_design_config(bad)
    mixed = copy.deepcopy(load_design_config("hover").raw)
    mixed["weights"]["output"] = {"form": "constant", "gain": 0.5}
    with pytest.raises(ConfigError, match=r"weights\.output.*does not belong to the mixed-sensitivity scheme"):
        parse_design_config(mixed)
