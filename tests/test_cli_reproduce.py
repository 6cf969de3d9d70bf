"""Tests of ``helirobust reproduce``: flags, progress on stderr, one-line failures, and (slow) the whole study
with ``--quick`` into a temporary folder, its summary.json schema (docs/summary-schema.md) and its report."""

from __future__ import annotations

import html
import json
import math
import re
from pathlib import Path

import pytest

from helirobust import study
from helirobust.cli import main
from helirobust.errors import TrimError
from helirobust.fileio import write_json
from helirobust.study import STAGES, StageSpec, background
from helirobust.study import run as study_run

from report_helpers import assert_links_resolve, assert_no_temporary_files


def _cheap_stages(monkeypatch, first):
    """Replace the stages by a cheap first stage (``first(ctx)``) and the real report stage."""
    report = next(s for s in STAGES if s.name == "report")
    monkeypatch.setattr(study_run, "STAGES", (StageSpec("model", "a cheap stand-in", first), report))


def test_help_lists_the_flags(capsys):
    assert main(["reproduce", "--help"]) == 0
    text = capsys.readouterr().out
    for flag in ("--out", "--seed", "--quick", "--quiet"):
        assert flag in text


def test_out_that_is_a_file_is_one_line_and_nothing_written(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("mine\n")
    assert main(["reproduce", "--quick", "--quiet", "--out", str(afile)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("helirobust: error: --out") and "not a folder" in err
    assert afile.read_text() == "mine\n" and sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


@pytest.mark.parametrize("seed", ["-1", "two", "1.5"])
def test_a_bad_seed_is_one_line(seed, tmp_path, capsys):
    assert main(["reproduce", "--seed", seed, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("helirobust: error: --seed")
    assert not (tmp_path / "o").exists()


def test_progress_goes_to_stderr_and_quiet_silences_it(tmp_path, monkeypatch, capsys):
    def stage(ctx):
        with ctx.progress.loop("counting", 3) as advance:
            for _ in range(3):
                advance()

    _cheap_stages(monkeypatch, stage)
    assert main(["reproduce", "--out", str(tmp_path / "a")]) == 0
    cap = capsys.readouterr()
    assert "[1/2] model" in cap.err and "[2/2] report" in cap.err and "done in" in cap.err
    assert f"report: {tmp_path / 'a' / 'report.html'}" in cap.out
    assert (tmp_path / "a" / "summary.json").is_file()

    assert main(["reproduce", "--quiet", "--out", str(tmp_path / "b")]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""
    assert "summary:" in cap.out


def test_a_rerun_removes_temporaries_and_other_formats_of_its_figures(tmp_path, monkeypatch, capsys):
    import matplotlib.pyplot as plt

    def stage(ctx):
        fig, _ = plt.subplots()
        ctx.save_figure("fig02_nominal_sigma", fig)
        plt.close(fig)

    _cheap_stages(monkeypatch, stage)
    out = tmp_path / "out"
    (out / "figures").mkdir(parents=True)
    (out / "designs" / ".hover.k2j.tmp").mkdir(parents=True)  # a design folder a kill left half-written
    left = ["figures/fig02_nominal_sigma.svg", "figures/.fig02_nominal_sigma.png.x1.tmp", ".summary.json.y2.tmp",
            "designs/.hover.k2j.tmp/model.json"]
    kept = ["notes.txt", "figures/mine.svg", "designs/hover.txt"]  # files no run of the package wrote
    for rel in left + kept:
        (out / rel).write_text("earlier\n")
    assert main(["reproduce", "--quick", "--quiet", "--out", str(out)]) == 0  # --quick: PNG only
    capsys.readouterr()
    assert (out / "figures" / "fig02_nominal_sigma.png").is_file()
    for rel in left:
        assert not (out / rel).exists(), rel
    assert not (out / "designs" / ".hover.k2j.tmp").exists()
    for rel in kept:
        assert (out / rel).read_text() == "earlier\n", rel
    assert_no_temporary_files(out)


def test_a_failing_stage_is_one_line_naming_it(tmp_path, monkeypatch, capsys):
    def stage(ctx):
        (ctx.out / "figures").mkdir(parents=True, exist_ok=True)
        ctx.wrote(write_json(ctx.out / "figures" / "early.json", {"written": True}))
        raise TrimError("trim did not converge: residual 3e-2 above 1e-8 (try a lower speed)")

    _cheap_stages(monkeypatch, stage)
    out = tmp_path / "out"
    assert main(["reproduce", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == ("helirobust: error: stage 'model' failed: trim did not converge: residual 3e-2 above 1e-8 "
                   "(try a lower speed)\n")
    assert "Traceback" not in err
    assert json.loads((out / "figures" / "early.json").read_text()) == {"written": True}   # what ran stays
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["failure"]["stage"] == "model"
    assert summary["stages"][0]["outputs"] == ["figures/early.json"]
    assert_no_temporary_files(out)


# ---------------------------------------------------------------------------------------------------------
# The whole study (slow)
# ---------------------------------------------------------------------------------------------------------

_PAPER_FIGURES = ("Fig. 2", "Fig. 3", "Fig. 4", "Fig. 7", "Fig. 8", "Fig. 9", "Fig. 10", "Fig. 11", "Fig. 12",
                  "Fig. 13", "Fig. 14", "Fig. 15", "Fig. 16", "Fig. 17", "Fig. 18", "Fig. 19", "Fig. 20", "Fig. 21")
_STEP_KEYS = {"rise_time_s", "overshoot_pct", "peak_time_s", "settling_time_s"}


def _number_or_null(x) -> bool:
    return x is None or (isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x))


def check_summary_schema(s: dict) -> None:
    """summary.json against docs/summary-schema.md (schema version 1), for a completed full run."""
    assert s["schema_version"] == 2 and s["status"] == "completed" and s["failure"] is None
    assert {"seed", "quick", "command", "created", "platform", "figure_formats", "analysis_available"} <= set(s["run"])
    names = [st["name"] for st in s["stages"]]
    assert names[:5] == ["model", "uncertainty", "design", "simulate", "nonlinear"] and names[-1] == "report"
    assert set(names) | {"total"} == set(s["timing_s"])
    assert all(isinstance(v, float) and v >= 0 for v in s["timing_s"].values())
    assert {"python", "helirobust", "numpy", "scipy", "control", "slycot", "matplotlib", "numba"} <= set(
        s["package_versions"])
    for design, tracked in (("hover", {"theta", "phi"}), ("translation", {"u", "v"})):
        d = s[design]
        assert d["gamma"] >= d["gamma_opt"] > 0
        for key in ("eq29_S", "eq32_KS"):
            c = d["conditions"][key]
            assert isinstance(c["holds"], bool) and isinstance(c["holds_scaled"], bool)
            assert _number_or_null(c["margin_db"]) and _number_or_null(c["margin_scaled_db"])
            assert c["holds"] == (c["margin_db"] > 0)          # a bound holds iff its worst margin is positive
        assert isinstance(d["controller"]["order"], int) and isinstance(d["controller"]["stable"], bool)
        assert set(d["step_metrics"]) == tracked
        for m in d["step_metrics"].values():
            assert set(m) == _STEP_KEYS and all(_number_or_null(v) for v in m.values())
        nl = d["nonlinear"]
        assert nl["exit_status"] in {"completed", "diverged", "nonfinite", "left_validity", "solver_failed",
                                     "time_limit"}
        assert set(nl["metrics"]) == tracked
        assert set(nl["scenarios"]) == {design, f"{design}-small"}
        for sc in nl["scenarios"].values():
            assert sc["completed"] == (sc["exit_status"] == "completed")
            assert tracked <= set(sc["difference_from_linear"])
        assert Path(d["design_folder"]).as_posix() == f"designs/{design}"
    # the design beyond the paper: verified, in Table 1, flown on the realistic scenario only
    extra = s["translation-full"]
    assert extra["paper_design"] is False and s["hover"]["paper_design"] is True
    assert extra["gamma"] >= extra["gamma_opt"] > 0 and set(extra["step_metrics"]) == {"u", "v"}
    assert extra["paper_step_metrics"] == s["translation"]["paper_step_metrics"]
    assert "family" not in extra and "linear" not in extra
    assert extra["nonlinear"]["scenario"] == "translation-small"
    assert set(extra["nonlinear"]["scenarios"]) == {"translation-small"}
    verdicts = {"holds", "does not hold", "outside model validity", "not checked"}
    assert all(c[w]["status"] in verdicts for c in s["claims"] for w in ("verdict_linear", "verdict_nonlinear"))
    # every paper time-history claim (Figs 10-13, 16-19) is judged on the nonlinear flight too
    histories = [c for c in s["claims"] if ".history-" in c["id"] and not c["id"].endswith("-att")]
    assert len(histories) == 7 and all(c["verdict_nonlinear"]["status"] != "not checked" for c in histories)
    # the realistic flight of the design beyond the paper is a claim of its own, with both verdicts
    assert any(c["id"] == "translation-full.translation-small.tracking" for c in s["claims"])
    assert "analysis" in s and "analysis" in names
    for design, a in s.get("analysis", {}).items():
        assert design in ("hover", "translation")
        assert 0 <= a["mu"]["peak_lower"] <= a["mu"]["peak_upper"] * (1 + 1e-6)   # lower bound <= upper bound
        # the guaranteed margin is 100 r / mu_peak (docs/robustness.md), r the mass range of the run
        r = 100 * s["uncertainty"]["mass_range"]
        assert a["robust_stability_margin_pct"] == pytest.approx(r / a["mu"]["peak_upper"], rel=1e-3)
        assert [b["name"] for b in a["baselines"]][0] == "hinf"
    assert s["departures"] == [d.topic for d in study.DEPARTURES]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "out"
    rc = main(["reproduce", "--quick", "--quiet", "--out", str(out)])
    return rc, out


@pytest.mark.slow
def test_quick_reproduction_writes_a_complete_report(quick_run):
    rc, out = quick_run
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    check_summary_schema(summary)
    assert summary["run"]["quick"] is True and summary["run"]["figure_formats"] == ["png"]
    src = assert_links_resolve(out)
    assert sorted(src) == sorted(summary["figures"])
    html = (out / "report.html").read_text(encoding="utf-8")
    for ref in _PAPER_FIGURES + ("Table 1",):
        assert f"(paper {ref})" in html, f"{ref} is not reproduced in the report"
    for design in ("hover", "translation", "translation-full"):
        folder = out / "designs" / design
        assert json.loads((folder / "design.json").read_text())["gamma"] == pytest.approx(summary[design]["gamma"])
    for design, a in summary.get("analysis", {}).items():
        full = json.loads((out / a["file"]).read_text())
        assert full["robust_stability_margin_pct"] == pytest.approx(a["robust_stability_margin_pct"])
        # every stable controller of the reduction table and every baseline was flown on the nonlinear model
        flown = [r["nonlinear"] for r in full["reduction"] if r["closed_loop_stable"]]
        flown += [b["nonlinear"] for b in full["baselines"]["comparison"]]
        assert flown and all(f is not None and f["kind"] == "nonlinear" for f in flown), design
    assert_no_temporary_files(out)


@pytest.mark.slow
def test_the_same_seed_gives_the_same_numbers(quick_run, tmp_path, monkeypatch):
    rc, out = quick_run
    assert rc == 0
    first = json.loads((out / "summary.json").read_text())
    # The second run makes the analysis inline (one core), the first one in a worker process where the machine
    # has two cores: both give the same numbers.
    monkeypatch.setattr(background, "cores", lambda: 1)
    stages = ("design", "simulate", "nonlinear", "analysis")
    second = study.run_pipeline(study.PipelineOptions(
        out_dir=tmp_path, quick=True, seed=first["run"]["seed"], stages=stages)).summary
    for design in ("hover", "translation", "translation-full"):
        a, b = dict(first[design]), dict(second[design])
        for d in (a, b):
            d.pop("synthesis_time_s")
        assert a == b
    assert second["run"]["analysis_in_background"] is False
    for d in (first, second):
        for a in d.get("analysis", {}).values():
            a.pop("seconds")
    assert first.get("analysis") == second.get("analysis")


@pytest.mark.slow
@pytest.mark.browser
def test_the_reproduced_report_loads_in_chromium(quick_run, tmp_path):
    import browser_helpers as browser

    if browser.CHROMIUM is None:
        pytest.skip("headless Chromium is not installed (looked for $CHROMIUM, chromium, chromium-browser, "
                    "/usr/bin/chromium); run `bash scripts/ensure-browser` as root to install Debian's chromium")
    rc, out = quick_run
    assert rc == 0
    result = browser.check_in_browser(tmp_path, out / "report.html")
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(im["src"] for im in result["images"]) == sorted(summary["figures"])
    broken = [im for im in result["images"] if not (im["complete"] and im["naturalWidth"] > 0)]
    assert not broken, f"images that did not load: {broken}"
    assert not result["errors"], f"page errors: {result['errors']}"
    assert not result["console"], f"console messages: {result['console']}"
    # The claims table as the browser parsed it: a design column and both verdict columns, one row per claim.
    dom = browser.chromium(tmp_path, (out / "report.html").as_uri(), "--dump-dom").stdout
    table = dom[dom.index('<section id="claims"'):]
    table = table[:table.index("</table>")]
    heads = [html.unescape(re.sub(r"<[^>]+>", "", h))
             for h in re.findall(r"<th scope=\"col\"[^>]*>(.*?)</th>", table)]
    assert heads == ["claim", "design", "linear model", "nonlinear helicopter", "shown in"]
    assert table.count("<tr>") == 1 + len(summary["claims"])
