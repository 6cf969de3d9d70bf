"""``helirobust campaign run`` / ``campaign report``: exit codes, one-line errors, progress, output."""

from __future__ import annotations

import json

import pytest

from campaign_helpers import assert_tables_equal, campaign, write_campaign
from cli_helpers import ctrl_c_reaches_the_child
from helirobust.campaign import load_results, summarize
from helirobust.cli import main


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("helirobust: error: ")
    return lines[0]


def test_run_then_report(tmp_path, capsys):
    path = write_campaign(tmp_path / "c.toml", campaign())
    out = tmp_path / "out"
    assert main(["campaign", "run", str(path), "--out", str(out), "--workers", "1", "--json"]) == 0
    captured = capsys.readouterr()
    run = json.loads(captured.out)
    # 25 samples (nominal + 24) x 2 scenarios in chunks of 5
    assert (run["rows"], run["chunks_total"], run["executor"]) == (50, 5, "in-process")
    assert "chunk 5/5" in captured.err and "flights" in captured.err  # the progress bar, on stderr
    assert main(["campaign", "report", str(out), "--no-figures", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    report = json.loads((out / "campaign.json").read_text())
    assert doc["report"] == str(out / "campaign.json") and doc["complete"] is True and doc["figures"] == []
    p = summarize(load_results(out)).designs[0].probability()
    assert (doc["overall"]["successes"], doc["overall"]["trials"]) == (p.successes, p.trials)
    assert report["campaign"]["rows"] == 50


def test_text_output_and_no_progress(tmp_path, capsys):
    path = write_campaign(tmp_path / "c.toml", campaign())
    assert main(["campaign", "run", str(path), "--out", str(tmp_path / "o"), "--workers", "1",
                 "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert "50 flights in 5 chunks" in captured.out and "campaign report" in captured.out
    assert main(["campaign", "report", str(tmp_path / "o"), "--no-figures"]) == 0
    assert "P(all) = " in capsys.readouterr().out


def test_malformed_file_is_one_line_exit_2_before_any_work(tmp_path, capsys):
    path = write_campaign(tmp_path / "bad.toml", campaign(campaign={"samples": 0}))
    out = tmp_path / "out"
    assert main(["campaign", "run", str(path), "--out", str(out)]) == 2
    line = _one_line_error(capsys)
    assert "campaign.samples: must be at least 1, got 0" in line and str(path) in line
    assert not out.exists()


def test_missing_file(tmp_path, capsys):
    assert main(["campaign", "run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "no such campaign file" in _one_line_error(capsys)


@pytest.mark.parametrize("flags, message", [
    (["--workers", "0"], "--workers: must lie in [1, 1024], got 0"),
    (["--workers", "two"], "--workers: expected a whole number in [1, 1024], got 'two'"),
    (["--scheduler", "localhost:8786"], "--scheduler: expected an address like tcp://HOST:PORT"),
    (["--scheduler", "tcp://host:99999"], "--scheduler: expected tcp://HOST:PORT with a port in 1..65535"),
])
def test_bad_flags(tmp_path, capsys, flags, message):
    path = write_campaign(tmp_path / "c.toml", campaign())
    assert main(["campaign", "run", str(path), "--out", str(tmp_path / "o"), *flags]) == 2
    assert message in _one_line_error(capsys)


def test_missing_out_flag_is_a_usage_error(tmp_path, capsys):
    path = write_campaign(tmp_path / "c.toml", campaign())
    assert main(["campaign", "run", str(path)]) == 2
    assert "--out" in _one_line_error(capsys)


def test_existing_folder_needs_resume(tmp_path, capsys):
    path = write_campaign(tmp_path / "c.toml", campaign())
    out = tmp_path / "out"
    assert main(["campaign", "run", str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["campaign", "run", str(path), "--out", str(out), "--no-progress"]) == 2
    line = _one_line_error(capsys)
    assert "--out: " in line and "already holds a campaign; pass --resume" in line


def test_interrupted_run_report_and_resume(tmp_path, capsys):
    flag = tmp_path / "flag"
    flag.write_text("fail")
    data = campaign(campaign={"evaluator": "campaign_helpers:FAIL_WHEN_FLAGGED"},
                    options={"gust_std": 0.5, "flag": str(flag), "fail_sample": 12})
    path = write_campaign(tmp_path / "c.toml", data)
    out = tmp_path / "out"
    assert main(["campaign", "run", str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 2
    assert "raised RuntimeError: injected failure at design point 0, sample 12" in _one_line_error(capsys)
    assert main(["campaign", "report", str(out), "--no-figures"]) == 2
    assert "campaign incomplete, 3 of 5 chunks missing" in (line := _one_line_error(capsys)) and "--partial" in line
    assert main(["campaign", "report", str(out), "--no-figures", "--partial", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["complete"] is False
    flag.unlink()
    assert main(["campaign", "run", str(path), "--out", str(out), "--resume", "--workers", "1", "--no-progress",
                 "--json"]) == 0
    run = json.loads(capsys.readouterr().out)
    assert (run["chunks_skipped"], run["chunks_computed"]) == (2, 3)


@pytest.mark.parametrize("text", ["{not json", "[1, 2]", "\udcff"])
def test_a_corrupt_manifest_is_one_line_naming_the_file(tmp_path, capsys, text):
    path = write_campaign(tmp_path / "c.toml", campaign())
    out = tmp_path / "out"
    assert main(["campaign", "run", str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    capsys.readouterr()
    (out / "manifest.json").write_bytes(text.encode("utf-8", "surrogateescape"))
    assert main(["campaign", "report", str(out), "--no-figures"]) == 2
    assert f"{out / 'manifest.json'}: manifest: " in _one_line_error(capsys)
    assert main(["campaign", "run", str(path), "--out", str(out), "--resume", "--no-progress"]) == 2
    assert f"{out / 'manifest.json'}: manifest: " in _one_line_error(capsys)


def test_report_of_a_folder_without_campaign(tmp_path, capsys):
    assert main(["campaign", "report", str(tmp_path)]) == 2
    assert "holds no campaign" in _one_line_error(capsys)


def test_scheduler_flag_runs_on_an_existing_cluster(tmp_path, capsys):
    """--scheduler tcp://HOST:PORT against a (threaded, in-process) cluster gives the local rows."""
    import logging

    from distributed import LocalCluster

    path = write_campaign(tmp_path / "c.toml", campaign())
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp", dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=logging.ERROR) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://")
        assert main(["campaign", "run", str(path), "--out", str(tmp_path / "d"), "--scheduler", address,
                     "--no-progress", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["executor"] == address
    assert main(["campaign", "run", str(path), "--out", str(tmp_path / "s"), "--workers", "1", "--no-progress"]) == 0
    assert_tables_equal(load_results(tmp_path / "d").table, load_results(tmp_path / "s").table)


@pytest.mark.slow
def test_report_draws_figures(tmp_path, capsys):
    plotting = pytest.importorskip("helirobust.plotting")
    if not all(hasattr(plotting, f) for f in ("plot_histogram", "plot_scatter", "plot_pareto", "save_figure")):
        pytest.skip("helirobust.plotting lacks the campaign figures")
    data = campaign(campaign={"samples": 12, "chunk_size": 13, "scenarios": ["step"]},
                    parameters={"damping": None},
                    specs=[{"metric": "overshoot_pct", "channel": "x", "operator": "<=", "threshold": 6.0}],
                    sweep={"points": [{"damping_ratio": 0.6}, {"damping_ratio": 0.8}],
                           "objective": {"metric": "overshoot_pct", "channel": "x", "sense": "min"}})
    path = write_campaign(tmp_path / "c.toml", data)
    out = tmp_path / "out"
    assert main(["campaign", "run", str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["campaign", "report", str(out), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)["figures"]
    names = sorted({f.rsplit("/", 1)[-1].rsplit(".", 1)[0] for f in figures})
    # one spec'd metric, one parameter, one scenario: a histogram, a scatter, and the sweep's Pareto front
    assert names == ["hist_overshoot_pct-x_step", "pareto", "scatter_overshoot_pct-x_mass_step"]
    assert all((out / "figures").joinpath(f.rsplit("/", 1)[-1]).stat().st_size > 1000 for f in figures)
    report = json.loads((out / "campaign.json").read_text())
    assert sorted(report["figures"]) == sorted(f"figures/{f.rsplit('/', 1)[-1]}" for f in figures)


def test_executor_choice_is_printed_and_recorded(tmp_path, capsys):
    path = write_campaign(tmp_path / "c.toml", campaign())
    out = tmp_path / "o"
    assert main(["campaign", "run", str(path), "--out", str(out), "--workers", "1"]) == 0
    captured = capsys.readouterr()
    assert "executor: in-process (workers = 1 asked for)" in captured.err      # the line above the bar
    assert "executor: in-process (workers = 1 asked for)" in captured.out      # and in the summary
    assert json.loads((out / "manifest.json").read_text())["runs"][0]["reason"] == "workers = 1 asked for"
    assert main(["campaign", "run", str(path), "--out", str(out), "--resume", "--no-progress", "--json"]) == 0
    run = json.loads(capsys.readouterr().out)
    assert (run["executor"], run["executor_reason"]) == ("none", "nothing to compute: every chunk is on disk")
    assert main(["campaign", "report", str(out), "--no-figures"]) == 0
    capsys.readouterr()
    runs = json.loads((out / "campaign.json").read_text())["campaign"]["runs"]
    assert [r["executor"] for r in runs] == ["in-process", "none"]


def test_resume_of_a_changed_campaign_is_one_line_exit_2(tmp_path, capsys):
    path = write_campaign(tmp_path / "c.toml", campaign())
    out = tmp_path / "o"
    assert main(["campaign", "run", str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    capsys.readouterr()
    write_campaign(path, campaign(campaign={"samples": 30}))
    assert main(["campaign", "run", str(path), "--out", str(out), "--resume", "--no-progress"]) == 2
    line = _one_line_error(capsys)
    assert "cannot resume" in line and "(samples changed)" in line and "--out" in line


@pytest.mark.parametrize("resume", [False, True])
def test_out_is_a_file(tmp_path, capsys, resume):
    """Reliability probe (issue 18): --out naming a file is refused as such, not as 'not an empty folder'."""
    path = write_campaign(tmp_path / "c.toml", campaign())
    a_file = tmp_path / "afile"
    a_file.write_text("x")
    argv = ["campaign", "run", str(path), "--out", str(a_file), "--workers", "1"] + (["--resume"] if resume else [])
    assert main(argv) == 2
    line = _one_line_error(capsys)
    assert "--out" in line and "exists and is not a folder" in line
    assert a_file.read_text() == "x"


@pytest.mark.slow
def test_ctrl_c_of_a_local_cluster_is_one_line_and_resumable(tmp_path):
    """Reliability probe (issue 18): Ctrl-C (SIGINT to the process group) of a --workers 2 campaign printed
    four KeyboardInterrupt tracebacks from the Dask workers (67 lines); now one line, exit 130, and the folder
    resumes to the whole table."""
    import os
    import signal
    import subprocess
    import sys
    import time

    data = campaign(campaign={"samples": 6000, "chunk_size": 100})
    path = write_campaign(tmp_path / "c.toml", data)
    out = tmp_path / "out"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "helirobust", "campaign", "run", str(path), "--out", str(out),
                             "--workers", "2", "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, env=env, preexec_fn=ctrl_c_reaches_the_child)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "chunks").is_dir() and len(list((out / "chunks").glob("*.parquet"))) >= 2:
            break
        time.sleep(0.3)
    assert proc.poll() is None, "the campaign ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole process group
    _, err = proc.communicate(timeout=120)
    lines = err.decode().strip().splitlines()
    assert proc.returncode == 130
    assert lines == ["helirobust: error: interrupted"], err.decode()
    assert main(["campaign", "run", str(path), "--out", str(out), "--workers", "1", "--resume", "--no-progress"]) == 0
    results = load_results(out)
    assert results.complete and results.table.num_rows == (6000 + 1) * 2  # nominal + samples, two scenarios
