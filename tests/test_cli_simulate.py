"""``helirobust simulate`` through ``helirobust.cli.main``: files, metrics.json keys, seeds, families, the
nonlinear bridge and one-line errors.

The design folder comes from ``helirobust design`` on a small hover design (theta and phi tracked, q and p
measured, a loose gamma tolerance: about 2 s); the shipped ``hover`` preset is used by a slow test.
"""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from helirobust.cli import main
from helirobust.heli.scenarios import SCENARIO_DIR, load_scenario

from cli_helpers import assert_one_line_error

SMALL_HOVER = """
name = "small-hover"
[plant]
airframe = "xcell60"
subsystem = "lat-long"
[tracking]
tracked = ["theta", "phi"]
measurements = ["q", "p"]
noise = 0.0087
[weights.S]
form = "paper"
M = 2.0
w0 = 3.0
A = 1e-3
[weights.KS]
form = "constant"
gain = 0.5
[synthesis]
rtol = 0.05
"""

METRICS = ("rise_time_s", "overshoot_pct", "peak_time_s", "settling_time_s", "steady_state_error", "iae",
           "peak_control", "saturated_fraction", "step_time_s", "step_size")


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err




@pytest.fixture(scope="module")
def small_hover_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("design")
    cfg = folder / "small.toml"
    cfg.write_text(SMALL_HOVER)
    out = folder / "small-hover"
    assert main(["design", "--config", str(cfg), "--out", str(out)]) == 0
    return out


def _simulate(capsys, small_hover_dir, out, *extra):
    code, stdout, err = run(capsys, "simulate", "--design", str(small_hover_dir), "--scenario", "hover-small",
                            "--out", str(out), "--json", "--no-figures", "--quiet", *extra)
    assert code == 0, err
    return json.loads(stdout)


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_files_and_metrics_keys(capsys, small_hover_dir, tmp_path):
    out = tmp_path / "run"
    data = _simulate(capsys, small_hover_dir, out)
    assert json.loads((out / "metrics.json").read_text()) == data  # --json prints metrics.json
    sc = load_scenario("hover-small")
    assert {"theta", "phi", "exit_status", "exit_reason", "run", "files"} <= set(data)
    assert data["exit_status"] == "completed"
    for ch in ("theta", "phi"):
        # one entry per reference step of the scenario (hover-small: 3 steps per channel)
        assert list(data[ch]) == [str(k) for k in range(len(sc.reference(ch).times_s))]
        for step in data[ch].values():
            assert tuple(step) == METRICS
    assert data["run"]["scenario"] == "hover-small" and data["run"]["seed"] == 0
    header, values = _read_csv(out / "linear.csv")
    assert header[0] == "t" and {"ref.theta", "y.theta", "y.u", "u.delta_a", "ym.q", "n.p", "d_out.theta",
                                 "sat.delta_c"} <= set(header)
    assert values.shape == (3001, len(header))  # 30 s at 0.01 s
    np.testing.assert_allclose(values[:, 0], np.arange(3001) * 0.01, atol=1e-12)
    assert data["files"] == ["linear.csv"]


def test_same_seed_same_files_other_seed_other_noise(capsys, small_hover_dir, tmp_path):
    a = _simulate(capsys, small_hover_dir, tmp_path / "a", "--seed", "5")
    b = _simulate(capsys, small_hover_dir, tmp_path / "b", "--seed", "5")
    c = _simulate(capsys, small_hover_dir, tmp_path / "c", "--seed", "6")
    assert (tmp_path / "a" / "linear.csv").read_bytes() == (tmp_path / "b" / "linear.csv").read_bytes()
    assert {k: v for k, v in a.items() if k != "run"} == {k: v for k, v in b.items() if k != "run"}
    assert (tmp_path / "a" / "linear.csv").read_bytes() != (tmp_path / "c" / "linear.csv").read_bytes()
    assert a["theta"] != c["theta"]


def _read_parquet(path):
    import pyarrow.parquet as pq

    return pq.read_table(path)


def test_family_entries_per_delta(capsys, small_hover_dir, tmp_path):
    out = tmp_path / "fam"
    data = _simulate(capsys, small_hover_dir, out, "--deltas", "-1,0,1", "--samples", "2", "--seed", "2")
    fam = data["family"]
    assert list(fam) == ["delta=-1", "delta=0", "delta=1"]  # the grid members, whole
    assert fam["delta=1"]["deltas"] == {"mass": 1.0}
    for m in fam.values():
        assert m["exit_status"] == "completed" and list(m["theta"]) == ["0", "1", "2"]
    # delta = 0 is the nominal plant with the same noise draw: the nominal run's metrics
    assert fam["delta=0"]["theta"] == data["theta"] and fam["delta=0"]["phi"] == data["phi"]
    assert fam["delta=1"]["theta"] != data["theta"]
    summary = data["family_summary"]
    assert summary["members"] == 5 and summary["exit_status"] == {"completed": 5}
    assert data["files"] == ["linear.csv", "family.parquet", "family_metrics.parquet"]
    assert not (out / "family").exists()  # no file per member
    hist = _read_parquet(out / "family.parquet")
    labels = hist.column("member").to_pylist()
    assert list(dict.fromkeys(labels)) == ["delta=-1", "delta=0", "delta=1", "sample 0", "sample 1"]
    assert labels.count("sample 1") == 3001  # every member's whole 30 s history
    header, nominal = _read_csv(out / "linear.csv")
    zero = hist.filter(np.array([lab == "delta=0" for lab in labels]))
    for j, name in enumerate(header):
        np.testing.assert_allclose(np.asarray(zero.column(name).to_pylist(), dtype=float), nominal[:, j],
                                   rtol=0, atol=1e-12, err_msg=name)
    table = _read_parquet(out / "family_metrics.parquet").to_pylist()
    assert len(table) == 5 * 2 * 3  # members x channels x steps
    row = next(r for r in table if r["member"] == "delta=1" and r["channel"] == "theta" and r["step"] == 0)
    assert row["delta.mass"] == 1.0 and row["exit_status"] == "completed"
    step = fam["delta=1"]["theta"]["0"]
    keys = [k for k in METRICS if k in row]   # the metrics table holds the metrics; metrics.json adds the step time
    assert len(keys) >= 8 and {k: row[k] for k in keys} == pytest.approx({k: step[k] for k in keys}, nan_ok=True)
    samples = {r["member"]: r["delta.mass"] for r in table if r["member"].startswith("sample")}
    assert len(samples) == 2 and all(-1 <= d <= 1 for d in samples.values())
    spread = summary["spread"]["theta"]["0"]["overshoot_pct"]
    overshoots = [r["overshoot_pct"] for r in table if r["channel"] == "theta" and r["step"] == 0]
    assert spread["min"] == min(overshoots) and spread["max"] == max(overshoots) and spread["defined"] == 5


def test_family_chunks_equal_one_batch(small_hover_dir):
    """Streaming the family a few members at a time gives the members of one batch, bit for bit."""
    from helirobust.heli.closed_loop import family_chunks, simulate_family
    from helirobust.heli.loop_model import loop_from_design
    from helirobust.heli.design import load_design

    loop = loop_from_design(load_design(small_hover_dir), uncertainty="mass", mass_range=0.2)
    sc = load_scenario("hover-small")
    whole = simulate_family(loop, sc, np.random.default_rng(3), deltas=(-1.0, 0.5), samples=3)
    chunks = list(family_chunks(loop, sc, np.random.default_rng(3), deltas=(-1.0, 0.5), samples=3, chunk_size=2))
    assert [len(c) for c in chunks] == [2, 2, 1]
    streamed = [r for c in chunks for r in c]
    assert [r.label for r in streamed] == [r.label for r in whole.results]
    for a, b in zip(streamed, whole.results):
        assert a.deltas == b.deltas
        np.testing.assert_array_equal(a.outputs.values, b.outputs.values)
        np.testing.assert_array_equal(a.controls.values, b.controls.values)


def test_nonlinear_entry_and_comparison(capsys, small_hover_dir, tmp_path):
    out = tmp_path / "nl"
    data = _simulate(capsys, small_hover_dir, out, "--nonlinear")
    nl = data["nonlinear"]
    assert nl["exit_status"] == "completed" and nl["controller_rate_hz"] == 100.0
    assert list(nl["theta"]) == ["0", "1", "2"] and tuple(nl["theta"]["0"]) == METRICS
    chans = {row["channel"] for row in nl["comparison"]}
    assert chans == {"u", "q", "theta", "v", "p", "phi", "Bc", "Bs", "delta_a", "delta_c"}
    assert set(nl["saturated_fraction"]) == {"delta_a", "delta_c"}
    header, values = _read_csv(out / "nonlinear.csv")
    lheader, _ = _read_csv(out / "nonlinear_linear.csv")
    assert header == lheader  # the same signal names as the linear prediction
    assert values.shape[0] == 3001


def test_sensor_delay_flag_is_flown_and_its_rounding_reported(capsys, small_hover_dir, tmp_path):
    """--sensor-delay 0.015 at 100 Hz is 1.5 samples: flown as 2 (20 ms), and metrics.json says so."""
    data = _simulate(capsys, small_hover_dir, tmp_path / "d", "--nonlinear", "--sensor-delay", "0.015")
    d = data["nonlinear"]["sensor_delay"]
    assert data["nonlinear"]["exit_status"] == "completed"
    assert set(d["samples"].values()) == {2} and set(d["requested_s"].values()) == {0.015}
    assert "rounded" in d["note"]


def test_parquet_histories(capsys, small_hover_dir, tmp_path):
    import pyarrow.parquet as pq

    out = tmp_path / "pq"
    data = _simulate(capsys, small_hover_dir, out, "--format", "parquet")
    assert data["files"] == ["linear.parquet"]
    table = pq.read_table(out / "linear.parquet")
    assert table.num_rows == 3001 and "y.theta" in table.column_names


def test_human_output(capsys, small_hover_dir, tmp_path):
    code, stdout, err = run(capsys, "simulate", "--design", str(small_hover_dir), "--scenario", "hover-small",
                            "--out", str(tmp_path / "h"))
    assert code == 0, err
    # reference steps by their time and size (hover-small: theta steps by 0.05 rad at 1 s), no nan anywhere
    assert "linear: completed" in stdout and "theta reference step of 0.05 at 1 s" in stdout
    assert not re.search(r"\bnan\b", stdout, re.IGNORECASE)
    # a figure of the run
    assert (tmp_path / "h" / "run.png").is_file() and (tmp_path / "h" / "run.pdf").is_file()


def test_progress_lines_appear_only_for_parts_that_run_long():
    import io
    import time

    from helirobust.cli._common import stage_printer

    buf = io.StringIO()
    say = stage_printer(file=buf, delay_s=0.05)
    say("quick part")          # ended at once by the next part: no line
    say("slow part")
    time.sleep(0.5)
    say.close()
    assert "quick part" not in buf.getvalue() and "] slow part" in buf.getvalue()
    quiet = io.StringIO()
    q = stage_printer(file=quiet, delay_s=0.0, enabled=False)
    q("anything")
    time.sleep(0.1)
    q.close()
    assert quiet.getvalue() == ""


@pytest.mark.parametrize("extra,fragments", [
    (("--samples", "-1"), ("--samples",)),
    (("--samples", "two"), ("--samples", "whole number")),
    (("--deltas", "a,b"), ("--deltas",)),
    (("--seed", "1.5"), ("--seed",)),
    (("--rate", "0"), ("--rate",)),
    (("--mass-range", "1.5"), ("--mass-range",)),
    (("--format", "xlsx"), ("--format",)),
    # reliability probe (issue 18): a rate whose grid cannot fit memory is refused before any work
    (("--rate", "1e6"), ("--rate", "fit memory")),
    # deltas outside the modelled [-1, 1] mass range, and a widened range that reaches a negative mass
    (("--deltas", "-10"), ("--deltas", "--delta-limit")),
    (("--deltas", "2"), ("--deltas", "outside")),
    (("--deltas", "1e6"), ("--deltas", "must lie in [-100, 100]")),
    (("--deltas", "-10", "--delta-limit", "20"), ("--deltas", "nonphysical mass")),
    (("--delta-limit", "0"), ("--delta-limit", "(0, 100]")),
    (("--samples", "200000"), ("--samples", "campaign")),
    (("--sensor-delay", "20"), ("--sensor-delay", "[0, 0.5] s")),
    (("--sensor-delay", "0.02"), ("--sensor-delay", "add --nonlinear")),
])
def test_bad_flags_are_one_line_errors(capsys, small_hover_dir, tmp_path, extra, fragments):
    code, out, err = run(capsys, "simulate", "--design", str(small_hover_dir), "--scenario", "hover-small",
                         "--out", str(tmp_path / "x"), *extra)
    assert_one_line_error(code, out, err, *fragments)


def test_bad_folders_and_scenarios_are_one_line_errors(capsys, small_hover_dir, tmp_path):
    code, out, err = run(capsys, "simulate", "--design", str(tmp_path / "missing"), "--scenario", "hover",
                         "--out", str(tmp_path / "x"))
    assert_one_line_error(code, out, err, "--design", "missing")
    not_design = tmp_path / "empty"
    not_design.mkdir()
    code, out, err = run(capsys, "simulate", "--design", str(not_design), "--scenario", "hover",
                         "--out", str(tmp_path / "x"))
    assert_one_line_error(code, out, err, "design.toml")
    code, out, err = run(capsys, "simulate", "--design", str(small_hover_dir), "--scenario", "no-such-scenario",
                         "--out", str(tmp_path / "x"))
    assert_one_line_error(code, out, err, "no-such-scenario")
    a_file = tmp_path / "file"
    a_file.write_text("x")
    code, out, err = run(capsys, "simulate", "--design", str(small_hover_dir), "--scenario", "hover",
                         "--out", str(a_file))
    assert_one_line_error(code, out, err, "--out")
    # a scenario tracking channels this design does not track
    code, out, err = run(capsys, "simulate", "--design", str(small_hover_dir), "--scenario", "translation",
                         "--out", str(tmp_path / "x"))
    assert_one_line_error(code, out, err, "tracks")


@pytest.mark.slow
def test_hover_preset_design(capsys, tmp_path):
    """The shipped hover preset, designed and simulated on the paper's scenario with its family."""
    assert main(["design", "--config", "hover", "--out", str(tmp_path / "hover")]) == 0
    capsys.readouterr()
    data = _simulate(capsys, tmp_path / "hover", tmp_path / "run", "--deltas", "-1,0,1")
    assert data["exit_status"] == "completed"
    assert set(data["family"]) == {"delta=-1", "delta=0", "delta=1"}
    assert all(m["exit_status"] == "completed" for m in data["family"].values())


def test_a_second_run_replaces_the_first(capsys, small_hover_dir, tmp_path):
    out = tmp_path / "again"
    _simulate(capsys, small_hover_dir, out, "--deltas", "-1,1")
    (out / "notes.txt").write_text("mine")
    (out / "family").mkdir()
    (out / "family" / "sample_000.csv").write_text("t\n0\n")  # a member file of an earlier version
    data = _simulate(capsys, small_hover_dir, out)
    assert not (out / "family" / "sample_000.csv").exists()  # stale histories removed
    assert not (out / "family.parquet").exists() and not (out / "family_metrics.parquet").exists()
    assert data["files"] == ["linear.csv"]
    assert (out / "notes.txt").read_text() == "mine"  # files that are not histories are left alone
    assert not list(out.glob(".*.tmp"))


def test_a_diverging_sampled_loop_is_not_completed(capsys, small_hover_dir, tmp_path):
    """Reliability probe (issue 18): a 1 Hz controller destabilizes the loop (the crossover is ~1 rad/s, far
    beyond what a 1 s zero-order hold allows); the run must not read 'completed' and the exit code is 1."""
    code, stdout, err = run(capsys, "simulate", "--design", str(small_hover_dir), "--scenario", "hover-small",
                            "--out", str(tmp_path / "o"), "--json", "--rate", "1")
    m = json.loads(stdout)
    assert code == 1
    assert m["exit_status"] == "diverged" and m["exit_reason"]
    assert "warning" in err and "diverged" in err


def test_a_widened_delta_range_is_accepted(capsys, small_hover_dir, tmp_path):
    m = _simulate(capsys, small_hover_dir, tmp_path / "o", "--deltas", "2", "--delta-limit", "2")
    assert "delta=2" in m["family"]


@pytest.fixture(scope="module")
def delayed_hover_dir(tmp_path_factory):
    """The small hover design with ``[sensors] delay_s = 0.03`` in its design file."""
    folder = tmp_path_factory.mktemp("design")
    cfg = folder / "delayed.toml"
    cfg.write_text(SMALL_HOVER + "[sensors]\ndelay_s = 0.03\n")
    out = folder / "delayed"
    assert main(["design", "--config", str(cfg), "--out", str(out)]) == 0
    return out


def test_the_design_files_sensor_delay_is_flown_unless_the_flag_or_the_scenario_says_otherwise(
        capsys, delayed_hover_dir, tmp_path):
    """Precedence of the nonlinear flights' sensor delay: --sensor-delay, else the scenario's [sensor_delay],
    else the design file's [sensors] delay_s (recorded in design.json). 30 ms at 100 Hz is 3 samples."""
    assert json.loads((delayed_hover_dir / "design.json").read_text())["sensor_delay_s"] == 0.03
    d = _simulate(capsys, delayed_hover_dir, tmp_path / "a", "--nonlinear")["nonlinear"]["sensor_delay"]
    assert d["source"] == "design" and set(d["samples"].values()) == {3}
    assert {"theta", "phi", "q", "p"} <= set(d["requested_s"])   # and the heading-heave stabilizer's r, w
    d = _simulate(capsys, delayed_hover_dir, tmp_path / "b", "--nonlinear",
                  "--sensor-delay", "0.01")["nonlinear"]["sensor_delay"]
    assert d["source"] == "caller" and set(d["samples"].values()) == {1}
    sc = tmp_path / "delayed-scenario.toml"
    sc.write_text((SCENARIO_DIR / "hover-small.toml").read_text() + "\n[sensor_delay]\nseconds = 0.05\n")
    code, stdout, err = run(capsys, "simulate", "--design", str(delayed_hover_dir), "--scenario", str(sc),
                            "--out", str(tmp_path / "c"), "--json", "--no-figures", "--quiet", "--nonlinear")
    assert code == 0, err
    d = json.loads(stdout)["nonlinear"]["sensor_delay"]
    assert d["source"] == "scenario" and set(d["samples"].values()) == {5}


def test_a_bad_sensor_delay_in_a_design_file_names_the_field(capsys, tmp_path):
    for text, fragment in (("delay_s = 0.7", "sensors.delay_s"), ("delay_s = -0.01", "sensors.delay_s"),
                           ("delay = 0.02", "sensors")):
        cfg = tmp_path / "bad.toml"
        cfg.write_text(SMALL_HOVER + "[sensors]\n" + text + "\n")
        code, stdout, err = run(capsys, "design", "--config", str(cfg), "--out", str(tmp_path / "x"))
        assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1, err
