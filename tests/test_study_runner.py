"""Tests of helirobust.study.runner and the pipeline's options and stage selection (helirobust.study.context,
helirobust.study.run): randomness by purpose, bad options, stage dependencies, and failures named by stage."""

from __future__ import annotations

import json

import numpy as np
import pytest

from helirobust.errors import InputError
from helirobust.study import STAGES, PipelineOptions, StageError, StageSpec, run_pipeline, stage_rng
from helirobust.study.context import OPTIONAL_STAGES, STAGE_NAMES

from report_helpers import RecordingProgress, assert_links_resolve, assert_no_temporary_files


def test_stage_rng_depends_only_on_seed_and_purpose():
    a = stage_rng(7, "hover/noise").standard_normal(5)
    b = stage_rng(7, "hover/noise").standard_normal(5)
    c = stage_rng(7, "translation/noise").standard_normal(5)
    d = stage_rng(8, "hover/noise").standard_normal(5)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c) and not np.allclose(a, d)


@pytest.mark.parametrize("kwargs, field", [
    ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"), ({"stages": ("model", "fly")}, "stages"),
    ({"designs": {"hovering": "x.toml"}}, "designs"), ({"mass_range": 1.2}, "mass_range"),
])
def test_bad_options_name_the_field(tmp_path, kwargs, field):
    with pytest.raises(InputError) as exc:
        PipelineOptions(out_dir=tmp_path, **kwargs)
    assert exc.value.field == field


def test_a_stage_without_its_inputs_is_refused_before_anything_runs(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(InputError, match="'simulate' needs the results of 'design'"):
        run_pipeline(PipelineOptions(out_dir=out, stages=("simulate",)))
    assert not out.exists()


def test_report_always_runs_and_every_stage_is_selected_by_default(tmp_path):
    sel = PipelineOptions(out_dir=tmp_path, stages=("model",)).selected()
    assert sel == ("model", "report")
    full = PipelineOptions(out_dir=tmp_path).selected()
    assert STAGE_NAMES == tuple(s.name for s in STAGES)
    assert full == tuple(n for n in STAGE_NAMES if n not in OPTIONAL_STAGES)   # optional stages only when asked
    assert PipelineOptions(out_dir=tmp_path, musyn=True).selected() == STAGE_NAMES
    assert full[0] == "model" and "analysis" in full and full[-1] == "report"


def test_a_failing_stage_is_named_and_earlier_outputs_stay(tmp_path):
    bad = tmp_path / "bad-design.toml"
    bad.write_text('name = "broken"\n[plant]\nairframe = "xcell60"\nspeed = -3.0\n', encoding="utf-8")
    out = tmp_path / "out"
    progress = RecordingProgress()
    with pytest.raises(StageError) as exc:
        run_pipeline(PipelineOptions(out_dir=out, quick=True, stages=("model", "uncertainty", "design"),
                                     designs={"hover": bad}), progress)
    err = exc.value
    assert err.stage == "design"
    assert str(err).startswith("stage 'design' failed: ")
    assert "\n" not in str(err)
    # what ran before stays: the figures of the uncertainty stage
    for f in ("fig02_nominal_sigma.png", "fig03_uncertain_sigma.png", "fig04_latlong_sigma.png"):
        assert (out / "figures" / f).stat().st_size > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert summary["failure"]["stage"] == "design" and summary["failure"]["error"] == str(err)
    assert [(s["name"], s["status"]) for s in summary["stages"]] == [
        ("model", "ok"), ("uncertainty", "ok"), ("design", "failed"), ("report", "skipped")]
    assert "uncertainty" in summary and "hover" not in summary
    # a report of what ran, saying so, whose figures all exist
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "This run did not complete" in html and "design" in html
    assert_links_resolve(out)
    assert_no_temporary_files(out)
    assert ("end", "design", "failed") in progress.events
    assert not any(e[0] == "start" and e[1] == "report" for e in progress.events)


def test_an_unexpected_exception_is_reported_with_its_type(tmp_path):
    def boom(ctx):
        raise ZeroDivisionError("division by zero in a stage")

    stages = tuple(StageSpec(s.name, s.title, boom) if s.name == "model" else s for s in STAGES)
    with pytest.raises(StageError, match=r"^stage 'model' failed: ZeroDivisionError: division by zero") as exc:
        run_pipeline(PipelineOptions(out_dir=tmp_path, stages=("model",)), stages=stages)
    assert isinstance(exc.value.__cause__, ZeroDivisionError)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["failure"]["cause_type"] == "ZeroDivisionError"


def test_a_full_run_has_the_hover_design_on_several_parameters_and_a_quick_run_none(tmp_path):
    from helirobust.study.stages import multi_parameter_designs

    d = ("hover", "translation")
    # design -> whether its baselines get their own robust-performance check
    assert multi_parameter_designs(PipelineOptions(out_dir=tmp_path), d) == {"hover": False}
    assert multi_parameter_designs(PipelineOptions(out_dir=tmp_path, quick=True), d) == {}
    assert multi_parameter_designs(PipelineOptions(out_dir=tmp_path, multi_parameter=True), d) == \
        {"hover": True, "translation": True}
    assert multi_parameter_designs(PipelineOptions(out_dir=tmp_path), ("translation",)) == {}
    # the analysis is collected last, so that its worker process works beside every other stage
    assert STAGE_NAMES[-2:] == ("analysis", "report")
