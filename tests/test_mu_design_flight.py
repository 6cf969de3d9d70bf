"""Mu-synthesis of the flight designs (hover-velocity-musyn, forward-velocity-musyn): the presets, the uncertain
plant on the flight designs' 12-state model with servos, and (slow) the D-K iteration end to end."""

from __future__ import annotations

import json
import tomllib

import control
import numpy as np
import pytest

from helirobust.heli.design import DESIGN_DIR, load_design_config, parse_design_config
from helirobust.heli.design.run import build_model
from helirobust.heli.mu_design import design_plant, run_mu_design
from helirobust.robust.freqresp import freqresp
from helirobust.robust.plant import reorder

PAIRS = (("forward-velocity-musyn", "forward-velocity"),)   # hover-velocity is loop-shaping now (the preset's header)
W = np.logspace(-2, 3, 60)


@pytest.mark.parametrize("preset, flight", PAIRS)
def test_preset_is_the_flight_design_with_musyn(preset, flight):
    """A mu preset keeps its signal-based flight design's plant, tracking, sensors and weights exactly (a weight
    changed in the flight design must be carried over), with method "musyn" and the flight design's own scenario
    for the worst-case flights."""
    mu, base = load_design_config(preset), load_design_config(flight)
    a, b = mu.to_dict(), base.to_dict()
    for key in ("plant", "tracking", "weights"):
        assert a[key] == b[key], key
    assert mu.scheme == base.scheme == "signal-based"
    assert mu.synthesis.method == "musyn" and mu.synthesis.gamma_rel == base.synthesis.gamma_rel
    s = mu.synthesis.musyn
    assert s.flight_scenario == f"{flight}-small"
    assert {"mass.m", "inertia.I_xx", "inertia.I_yy", "inertia.I_zz", "main_rotor.K_beta",
            "flapping.gamma_fb"} <= set(s.parameters)


def test_hover_velocity_musyn_is_signal_based_on_the_flight_designs_plant_and_sensors():
    """hover-velocity-musyn keeps the signal-based form of hover-velocity (the flight design is loop-shaping now,
    which the D-K iteration does not start from): the same plant, tracked outputs and sensors."""
    mu, base = load_design_config("hover-velocity-musyn"), load_design_config("hover-velocity")
    assert mu.scheme == "signal-based" and mu.synthesis.method == "musyn"
    assert mu.to_dict()["plant"] == base.to_dict()["plant"]
    assert (mu.tracking.tracked, mu.tracking.measurements) == (base.tracking.tracked, base.tracking.measurements)
    assert mu.synthesis.musyn.flight_scenario == "hover-velocity-small"


def test_uncertain_plant_of_a_flight_design_is_its_design_model():
    """The multi-parameter plant on the 12-state full-nav model with the nominal servos: at Delta = 0 it is the
    design model G that the H-infinity synthesis used (build_model: trim, 14-state linearization, navigation
    subsystem, servos; an independent construction from the re-trimmed sweep's nominal)."""
    cfg = load_design_config("hover-velocity-musyn")
    settings = cfg.synthesis.musyn.__class__(parameters={"mass.m": 0.2, "inertia.I_zz": 0.2},
                                             servo_range=cfg.synthesis.musyn.servo_range)
    plant = design_plant(cfg, settings)
    G = build_model(cfg)[0]
    N = reorder(plant.system.nominal(), list(G.input_labels), list(G.output_labels), field_name="N")
    ref = freqresp(control.ss(G.A, G.B, G.C, G.D), W)
    # the two trims are solved separately (tolerance 1e-9): agreement to 1e-4 of the largest gain
    np.testing.assert_allclose(freqresp(N, W), ref, atol=1e-4 * np.abs(ref).max())
    st = plant.structure
    assert st["unmodelled"].rows == 4 and st["I_zz"].kind == "real"
    assert plant.describe()["servos_in_linear_model"] is True


def _quick(preset: str, **musyn):
    data = tomllib.loads((DESIGN_DIR / f"{preset}.toml").read_text())
    data["synthesis"]["musyn"].update(musyn)
    return parse_design_config(data, source=str(DESIGN_DIR / f"{preset}.toml"), base_dir=DESIGN_DIR,
                               default_name=preset)


@pytest.mark.slow
def test_hover_velocity_musyn_end_to_end(tmp_path):
    """D-K iteration from the flight design's H-infinity controller, the independent mixed-mu verification of
    both, the reduction, margins, sampled-loop radius, the record in design.json and the worst-case flights."""
    from helirobust.heli.design import write_design
    from helirobust.heli.worst_case_flight import design_worst_case_flights

    # a 6-point verification grid and no reduction below the full order's mu (reduction_tol 0) keep it inside the
    # suite's 10 min on the shared machine; the verified comparison of the two controllers needs the preset's
    # 20-point grid (a coarse one misses the H-infinity design's peak near 55 rad/s; docs/robustness.md)
    cfg = _quick("hover-velocity-musyn", max_iter=2, check_frequencies=6, reduction_tol=0.0)
    res = design_worst_case_flights(run_mu_design(cfg), quick=True)
    m = res.summary()["musyn"]
    its = m["dk_iteration"]["iterations"]
    assert its[0]["controller_order"] == res.hinf_controller.nstates
    assert m["dk_iteration"]["peak_upper"] < its[0]["peak_upper"]
    v = m["verification"]
    # the verification is the exact mixed structure of the rebuilt loop: lower <= upper for both controllers
    for k in ("hinf", "mu"):
        assert v[k]["peak_lower"] <= v[k]["peak_upper"] * (1 + 1e-6)
    # real parameters are a subset of complex ones: the mixed mu of each controller is below the complex mu the
    # iteration found for it (iteration 1: the H-infinity start; the best iteration: the mu design), up to the
    # two grids (the check's includes omega = 0)
    best = next(i for i in its if i["iteration"] == m["dk_iteration"]["best_iteration"])
    assert v["hinf"]["peak_upper"] <= its[0]["peak_upper"] * 1.02
    assert v["mu"]["peak_upper"] <= best["peak_upper"] * 1.02
    assert {b["name"] for b in m["uncertainty"]["structure"]} >= {"unmodelled", "mass", "I_zz", "gamma_fb"}
    assert set(m["sampled_loop"]) == {"rate_hz", "hinf", "mu"} and set(m["margins"]) == {"hinf", "mu"}
    fl = m["worst_case_flights"]
    assert len(fl) == 4 and all(np.isfinite(x) for f in fl for x in f["tracking_rms"].values())
    assert all(set(f["tracking_rms"]) == {"u", "v", "z", "psi"} for f in fl)
    out = write_design(res, tmp_path / "d")
    d = json.loads((out / "design.json").read_text())
    assert d["musyn"]["verification"]["mu"]["peak_upper"] == pytest.approx(v["mu"]["peak_upper"])
    assert (out / "controller_hinf.json").exists()


def _record(order: int) -> dict:
    """A design.json["musyn"] record with the keys the section reads (made-up numbers: the section's own logic)."""
    check = {"peak_upper": 1.5, "peak_lower": 1.5, "peak_frequency_rad_s": 0.0, "nominal_performance": 1.4,
             "holds": False}
    loop = {"multiloop_alpha": 0.5, "gain_margin_db_min": 9.0, "phase_margin_deg_min": 45.0}
    flight = {"status": "completed", "tracking_rms": {"u": 0.5, "z": 0.6}, "deltas": {"mass": 1.0},
              "servo_wn_rad_s": 32.4}
    it = {"iteration": 1, "peak_upper": 2.2, "peak_lower": 2.2, "peak_frequency_rad_s": 29.0,
          "controller_order": 28, "fit_ratio": 1.04, "time_s": 20.0}
    return {"level": 1.19, "verification": {"hinf": check, "mu": check},
            "uncertainty": {"parameters": [{"parameter": "mass.m", "percent": 20.0}], "unmodelled": None,
                            "servos_in_linear_model": True},
            "dk_iteration": {"iterations": [it], "peak_upper": 2.2, "best_iteration": 1, "stop_reason": "max_iter"},
            "reduction": None, "controller_order": order, "full_controller_order": order,
            "margins": {"hinf": {"input": loop, "output": loop}, "mu": {"input": loop, "output": loop}},
            "sampled_loop": {"rate_hz": 100.0, "hinf": 0.9997, "mu": 0.9997},
            "worst_case_flights": [{**flight, "label": f"{c} at {w}"} for w in ("hinf_worst_case", "mu_worst_case")
                                   for c in ("hinf", "mu")]}


def test_the_report_section_has_a_table_per_flight_design():
    """The musyn section (study.mu_synthesis) adds one comparison table per flight design of the stage, with
    the rows of the hover-musyn table and the tracking RMS in the flight designs' mixed units."""
    from types import SimpleNamespace

    from helirobust.report import Table
    from helirobust.study.context import FigureFile
    from helirobust.study.mu_synthesis import FLIGHT_MUSYN_DESIGNS, MuSynthesisOutcome, section_musyn

    flight = tuple({"design": n, "folder": f"designs/{n}", "musyn": _record(29), "hinf_order": 28, "seconds": 60.0}
                   for n in FLIGHT_MUSYN_DESIGNS)
    o = MuSynthesisOutcome(design="hover-musyn", folder="designs/hover-musyn", musyn=_record(40), hinf_order=16,
                           figures={k: FigureFile(f"figures/musyn_rp_{k}.png", ()) for k in ("hinf", "mu")},
                           seconds={"design": 1.0, "flights": 1.0, "figures": 1.0}, flight_designs=flight)
    tables = [b for b in section_musyn(SimpleNamespace(musyn=o)).blocks if isinstance(b, Table)]
    assert len(tables) == 2 + len(FLIGHT_MUSYN_DESIGNS)
    for t, n in zip(tables[2:], FLIGHT_MUSYN_DESIGNS):
        assert f"`{n}`" in t.caption
        rows = {r[0]: r[1:] for r in t.rows}
        assert rows["controller order"] == ("28", "29")
        assert rows["nonlinear flight at the μ design's worst case: tracking RMS (m/s, m, rad)"][1].startswith("u 0.5")
    assert [f["design"] for f in o.summary()["flight_designs"]] == list(FLIGHT_MUSYN_DESIGNS)
