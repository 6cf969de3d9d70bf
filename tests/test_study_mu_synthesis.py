"""The report's mu-synthesis section and its optional stage (helirobust.study.mu_synthesis)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from helirobust import study
from helirobust.report import Figure, Prose, Section, Table
from helirobust.study.context import STAGE_NAMES, FigureFile, PipelineOptions
from helirobust.study.mu_synthesis import (MUSYN_DESIGN, QUICK_SETTINGS, MuSynthesisOutcome, musyn_config,
                                           section_musyn)


def _iteration(k: int, mu: float, order: int, fit) -> dict:
    return {"iteration": k, "gamma": mu, "gamma_opt": mu, "gamma_rel": 1.01, "peak_upper": mu, "peak_lower": mu,
            "peak_frequency_rad_s": 0.05, "controller_order": order, "dscale_orders": {}, "fit_ratio": fit,
            "fit_orders": None, "time_s": 1.0}


def _check(upper: float, lower: float, nominal: float) -> dict:
    return {"peak_upper": upper, "peak_lower": lower, "peak_frequency_rad_s": 0.1, "nominal_performance": nominal,
            "holds": upper < 1.0, "structure": [], "method": "dg", "time_s": 1.0}


def _margins(alpha: float) -> dict:
    loc = {"disk_alpha_min": alpha, "disk_phase_margin_deg_min": 30.0, "gain_margin_db_min": 8.0,
           "phase_margin_deg_min": 45.0, "multiloop_alpha": alpha, "multiloop_phase_margin_deg": 30.0}
    return {"input": dict(loc), "output": dict(loc)}


def _flight(label: str, rms: float) -> dict:
    return {"label": label, "deltas": {"mass": -1.0, "I_xx": 0.5}, "parameters": {}, "servo_wn_rad_s": 32.4,
            "status": "completed", "reason": "", "tracking_rms": {"theta": rms, "phi": rms},
            "max_tracking_error": {}, "saturated_fraction": {}}


def _outcome() -> MuSynthesisOutcome:
    """A mu design record with the layout of design.json["musyn"] (made-up numbers: the section's own logic)."""
    musyn = {
        "level": 1.0, "performance_level": "weights", "settings": {},
        "uncertainty": {"parameters": [{"parameter": "mass.m", "percent": 20.0}], "structure": [], "rank_rtol": 1e-3,
                        "ranks": {}, "servos_in_linear_model": True,
                        "unmodelled": {"r0": 0.05, "crossover_rad_s": 154.0, "servo_range": 0.1,
                                       "covers": "the servo bandwidth spread about the nominal servo of the model"}},
        "dk_iteration": {"iterations": [_iteration(1, 1.9, 16, 1.03), _iteration(2, 0.99, 80, None)],
                         "peak_upper": 0.99, "peak_lower": 0.99, "best_iteration": 2,
                         "stop_reason": "reached max_iter = 2"},
        "verification": {"hinf": _check(1.47, 1.41, 0.84), "mu": _check(0.995, 0.994, 0.98), "improved": True},
        "reduction": {"order": 40, "full_order": 80,
                      "rows": [{"order": 60, "stable": True, "rp_peak_upper": 0.996, "meets": True},
                               {"order": 40, "stable": True, "rp_peak_upper": 0.998, "meets": True},
                               {"order": 28, "stable": True, "rp_peak_upper": 1.2, "meets": False}]},
        "margins": {"hinf": _margins(0.7), "mu": _margins(0.6)},
        "sampled_loop": {"rate_hz": 100.0, "hinf": 0.9998, "mu": 1.16},
        "worst_case_flights": [_flight("hinf at hinf_worst_case", 0.02), _flight("mu at hinf_worst_case", 0.01),
                               _flight("hinf at mu_worst_case", 0.03), _flight("mu at mu_worst_case", 0.015)],
        "controller_order": 40, "full_controller_order": 80, "time_s": 100.0,
    }
    figs = {k: FigureFile(f"figures/musyn_rp_{k}.png", ()) for k in ("hinf", "mu")}
    return MuSynthesisOutcome(design=MUSYN_DESIGN, folder=f"designs/{MUSYN_DESIGN}", musyn=musyn, hinf_order=16,
                              figures=figs, seconds={"design": 90.0, "flights": 10.0, "figures": 1.0})


def test_the_section_sets_the_hinf_start_against_the_mu_design():
    sec = section_musyn(SimpleNamespace(musyn=_outcome()))
    assert isinstance(sec, Section) and sec.id == "musyn"
    comparison, iterations = [b for b in sec.blocks if isinstance(b, Table)]
    assert comparison.columns == ("", "H∞", "μ design")
    rows = {r[0]: r[1:] for r in comparison.rows}
    assert rows["verified robust-performance μ, continuous loop, upper / lower bound"] == ("1.47 / 1.41",
                                                                                         "0.995 / 0.994")
    assert rows["robust performance holds (verified μ < 1)"] == (False, True)
    assert rows["controller order"] == ("16", "80, reduced to 40 (verified)")
    assert rows["verified μ of the reduced controller"][1] == "0.998"   # the lowest order that met the tolerance
    assert rows["multiloop disk margin α at the plant input"] == ("0.7", "0.6")
    assert rows["nominal loop sampled at 100 Hz (ZOH): spectral radius (< 1 stable)"] == ("0.9998", "1.1600")
    flown = rows["nonlinear flight at the μ design's worst case: tracking RMS (rad)"]
    assert flown[0].startswith("theta 0.03") and flown[1].startswith("theta 0.015")
    assert [r[0] for r in iterations.rows] == [1, 2]
    assert [b.path for b in sec.blocks if isinstance(b, Figure)] == ["figures/musyn_rp_hinf.png",
                                                                     "figures/musyn_rp_mu.png"]
    assert "nominal servos in the design model" in sec.blocks[0].text
    json.dumps(_outcome().summary())


def test_the_section_of_a_sampled_design_says_which_loops_it_checked():
    o = _outcome()
    m = o.musyn
    m["dk_iteration"]["sample_time_s"] = 0.01
    m["verification"].update(loop="sampled at 100 Hz", hinf_continuous=_check(1.466, 1.41, 0.84))
    m["sampled_loop"]["mu"] = 0.99997
    sec = section_musyn(SimpleNamespace(musyn=o))
    rows = {r[0]: r[1:] for r in [b for b in sec.blocks if isinstance(b, Table)][0].rows}
    assert rows["verified robust-performance μ, loop sampled at 100 Hz, upper / lower bound"] == ("1.47 / 1.41",
                                                                                                "0.995 / 0.994")
    assert rows["continuous loop (the design model without the sampling): verified μ / nominal performance"] == (
        "1.47 / 0.84", "—")
    assert rows["multiloop disk margin α at the plant input (sampled loop)"] == ("0.7", "0.6")
    key = "nominal loop sampled at 100 Hz (H∞ by ZOH, μ controller discrete as designed): spectral radius (< 1 stable)"
    assert rows[key] == ("0.9998", "1.0000")
    assert "discrete and flown as designed" in sec.blocks[0].text


def test_without_the_stage_the_report_says_how_to_get_the_section(tmp_path):
    sec = section_musyn(SimpleNamespace(musyn=None))
    assert sec.id == "musyn" and "`helirobust reproduce --musyn`" in sec.blocks[0].text
    # the stage is optional: not selected by default, selected by its option or by name
    assert "musyn" in STAGE_NAMES and "musyn" not in PipelineOptions(out_dir=tmp_path).selected()
    sel = PipelineOptions(out_dir=tmp_path, musyn=True).selected()
    assert "musyn" in sel and sel[-1] == "report"
    assert PipelineOptions(out_dir=tmp_path, stages=("musyn",)).selected() == ("musyn", "report")


def test_quick_settings_change_only_the_iteration_and_the_check_grid():
    full, quick = musyn_config(False), musyn_config(True)
    assert quick.synthesis.musyn.max_iter == QUICK_SETTINGS["max_iter"]
    assert quick.synthesis.musyn.check_frequencies == QUICK_SETTINGS["check_frequencies"]
    a, b = full.synthesis.musyn.to_dict(), quick.synthesis.musyn.to_dict()
    assert {k for k in a if a[k] != b[k]} == set(QUICK_SETTINGS)
    assert quick.plant.servos and full.plant.servos


def test_reproduce_passes_the_option(monkeypatch, tmp_path):
    from helirobust.cli import main

    seen = {}

    def fake(options, progress=None):
        seen["options"] = options
        return SimpleNamespace(report=None, summary_path=tmp_path / "o" / "summary.json", seconds=0.0)

    monkeypatch.setattr(study, "run_pipeline", fake)
    assert main(["reproduce", "--out", str(tmp_path / "o"), "--musyn", "--quiet"]) == 0
    assert seen["options"].musyn is True and "--musyn" in seen["options"].command
    assert main(["reproduce", "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert seen["options"].musyn is False


@pytest.mark.slow
def test_the_stage_designs_verifies_and_reports(tmp_path):
    """The pipeline's musyn stage alone (quick settings): the design folder with the mu controller and its
    H-infinity start, the verified mu of both (the mu design's lower), the worst-case flights, the figures, the
    section in report.html and the record in summary.json."""
    res = study.run_pipeline(study.PipelineOptions(out_dir=tmp_path, quick=True, stages=("musyn",)))
    s = res.summary["musyn"]
    folder = tmp_path / s["folder"]
    d = json.loads((folder / "design.json").read_text())
    assert (folder / "controller_hinf.json").is_file() and d["musyn"]["verification"]["improved"]
    v = s["musyn"]["verification"]
    assert v["mu"]["peak_upper"] < v["hinf"]["peak_upper"]
    assert len(s["musyn"]["worst_case_flights"]) == 4
    # the D-K iteration on the plant sampled at 100 Hz: a stable sampled loop, and every worst-case flight of
    # the mu controller (flown as the discrete controller it is) completes
    assert s["musyn"]["dk_iteration"]["sample_time_s"] == 0.01 and s["musyn"]["sampled_loop"]["mu"] < 1.0
    assert all(f["status"] == "completed" for f in s["musyn"]["worst_case_flights"])
    for f in s["figures"].values():
        assert (tmp_path / f).is_file()
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert 'id="musyn"' in html and "verified robust-performance μ" in html


def test_the_section_says_which_flight_mu_design_is_no_improvement():
    """The independent check decides the verdict on each flight design's mu preset: one that is less robust than
    its H-infinity start (forward-velocity-musyn: 1.36 against 1.24) is said to be no improvement, with the
    controller to fly; one that is more robust is said to be."""
    import copy

    o = _outcome()
    better = {"design": "hover-velocity-musyn", "folder": "designs/hover-velocity-musyn", "hinf_order": 28,
              "seconds": 100.0, "musyn": copy.deepcopy(o.musyn)}
    worse = copy.deepcopy(better)
    worse["design"] = "forward-velocity-musyn"
    worse["musyn"]["verification"] = {"hinf": _check(1.24, 1.23, 0.99), "mu": _check(1.36, 1.36, 1.34),
                                      "improved": False}
    o = MuSynthesisOutcome(**{**o.__dict__, "flight_designs": (better, worse)})
    sec = section_musyn(SimpleNamespace(musyn=o))
    (verdict,) = [b for b in sec.blocks if isinstance(b, Prose) and "musyn`: the μ design" in b.text]
    text = verdict.text
    assert "`hover-velocity-musyn`: the μ design is the more robust controller" in text
    assert "`forward-velocity-musyn`: the μ design is **not** more robust" in text and "controller_hinf" in text
    assert "1.36" in text and "1.24" in text
