"""``helirobust design`` through ``helirobust.cli.main``.

The design is the Skogestad & Postlethwaite Example 2.11 plant given as a plant file (fast; gamma = 1.37 is the
textbook value), with a 100 Hz discrete controller as well, so every file the command writes is produced.
"""

from __future__ import annotations

import contextlib
import io
import json
import os

import numpy as np
import pytest
import scipy.io

from helirobust.cli import main

from cli_helpers import assert_one_line_error
from design_helpers import write_sp

def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err




@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    return write_sp(tmp_path_factory.mktemp("sp_cli"), "[synthesis]\nsample_time_s = 0.01\n")


@pytest.fixture(scope="module")
def json_run(design_file, tmp_path_factory):
    """One CLI run for the file checks (capsys is function scoped, so stdout is captured by hand)."""
    out = tmp_path_factory.mktemp("out") / "sp"
    buf_out, buf_err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf_out), contextlib.redirect_stderr(buf_err):
        code = main(["design", "--config", str(design_file), "--out", str(out), "--json"])
    assert code == 0, buf_err.getvalue()
    return out, buf_out.getvalue()


def test_json_output_is_design_json(json_run):
    out, stdout = json_run
    data = json.loads(stdout)  # exactly one JSON object
    assert data == json.loads((out / "design.json").read_text())
    assert data["gamma_opt"] == pytest.approx(1.37, abs=0.006)  # S&P Example 2.11
    assert data["gamma"] == pytest.approx(1.05 * data["gamma_opt"])
    for key in ("S", "KS"):
        chk = data["conditions"][key]
        assert isinstance(chk["satisfied"], bool) and isinstance(chk["margin_db"], float)
        assert chk["satisfied_scaled"] is True
    assert data["conditions"]["S"]["equation"] == "Eq. 29" and data["conditions"]["KS"]["equation"] == "Eq. 32"
    c = data["controller"]
    assert c["order"] == 4 and c["stable"] is True and len(c["poles"]) == 4
    assert all(len(p) == 2 and p[0] < 0 for p in c["poles"])  # [re, im], stable
    assert data["closed_loop_stable"] is True
    assert data["crossover"]["loop_crossover_rad_s"] > 0 and data["crossover"]["per_input"][0]["channel"] == "u"
    assert data["synthesis_time_s"] > 0 and data["scheme"] == "S/KS"
    d = data["discrete"]
    assert d["sample_time_s"] == 0.01 and d["closed_loop_stable"] is True and d["controller"]["order"] == 4


def test_files_written(json_run):
    out, _ = json_run
    for f in ("design.toml", "design.json", "controller.json", "controller.mat", "plant.json", "plant.mat",
              "model.json", "controller_discrete.json", "controller_discrete.mat", "plant_discrete.json",
              "plant_discrete.mat"):
        assert (out / f).is_file(), f
    assert not (out / "trim.json").exists()  # a plant file has no trim point
    k = json.loads((out / "controller.json").read_text())
    assert {"A", "B", "C", "D", "inputs", "outputs", "states", "dt"} <= set(k)
    assert k["inputs"] == ["e_y"] and k["outputs"] == ["u"] and k["dt"] == 0.0
    assert np.array(k["A"]).shape == (4, 4)
    kd = json.loads((out / "controller_discrete.json").read_text())
    assert kd["dt"] == 0.01
    p = json.loads((out / "plant.json").read_text())
    assert {"A", "B", "C", "D", "w", "u", "z", "y", "nmeas", "ncon"} <= set(p)
    assert p["w"] == ["r_y"] and p["u"] == ["u"] and p["z"] == ["W1_y", "W2_u"] and p["y"] == ["e_y"]
    assert p["nmeas"] == 1 and p["ncon"] == 1
    mat = scipy.io.loadmat(out / "plant.mat")
    np.testing.assert_allclose(mat["A"], np.array(p["A"]))
    assert int(mat["nmeas"].ravel()[0]) == 1
    km = scipy.io.loadmat(out / "controller_discrete.mat")
    assert float(km["dt"].ravel()[0]) == 0.01


def test_text_output(design_file, tmp_path, capsys):
    code, out, err = run(capsys, "design", "--config", str(design_file), "--out", str(tmp_path / "o"))
    assert code == 0, err
    assert "gamma_opt" in out and "Eq. 29" in out and "Eq. 32" in out and "discrete, 0.01 s" in out
    assert "written to" in out and (tmp_path / "o" / "design.json").is_file()


def test_bad_field_is_one_line(design_file, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(design_file.read_text().replace("w0 = 10.0", "w0 = -10.0"))
    (tmp_path / "plant.json").write_text((design_file.parent / "plant.json").read_text())
    code, out, err = run(capsys, "design", "--config", str(bad), "--out", str(tmp_path / "o"))
    assert_one_line_error(code, out, err, "weights.S.w0", "positive", "bad.toml")
    assert not (tmp_path / "o").exists()  # nothing written


def test_assumption_failure_is_one_line(design_file, tmp_path, capsys):
    bad = tmp_path / "nokS.toml"
    bad.write_text(design_file.read_text().replace('[weights.KS]\nform = "constant"\ngain = 1.0\n', ""))
    (tmp_path / "plant.json").write_text((design_file.parent / "plant.json").read_text())
    code, out, err = run(capsys, "design", "--config", str(bad), "--out", str(tmp_path / "o"))
    assert_one_line_error(code, out, err, "A2", "weight")


def test_unknown_preset_and_missing_flags(tmp_path, capsys):
    code, out, err = run(capsys, "design", "--config", "no-such", "--out", str(tmp_path / "o"))
    assert_one_line_error(code, out, err, "no-such", "hover")
    code, out, err = run(capsys, "design", "--config", "hover")
    assert_one_line_error(code, out, err, "--out")
    (tmp_path / "file").write_text("x")
    code, out, err = run(capsys, "design", "--config", "hover", "--out", str(tmp_path / "file"))
    assert_one_line_error(code, out, err, "--out", "not a folder")


@pytest.mark.skipif(not os.path.isfile("/proc/self/status"), reason="needs Linux procfs")
def test_out_on_a_virtual_file_system_names_the_cause(tmp_path, capsys):
    """Reliability probe (issue 18): ``--out /proc/x`` used to run the synthesis and then report 'No such file
    or directory' for a temporary name; it is refused before any work (the config is not even read, so a
    missing one is not what is reported) with what is wrong with the path."""
    code, out, err = run(capsys, "design", "--config", str(tmp_path / "missing.toml"), "--out", "/proc/x")
    assert_one_line_error(code, out, err, "--out", "/proc", "takes no new files or folders")
    assert "No such file" not in err


def test_out_below_a_file_names_the_file(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    code, out, err = run(capsys, "design", "--config", "hover", "--out", str(tmp_path / "file" / "sub" / "d"))
    assert_one_line_error(code, out, err, "--out", f"{tmp_path / 'file'} is a file, not a folder")
    assert (tmp_path / "file").read_text() == "x"


def test_output_folder_probe_leaves_nothing(tmp_path):
    """The writability probe removes its folder; a path that does not exist yet is accepted, not made."""
    from helirobust.cli._common import output_folder

    assert output_folder(str(tmp_path / "a" / "b")) == tmp_path / "a" / "b"
    assert list(tmp_path.iterdir()) == []


def test_designs_lists_every_preset_with_its_role(capsys):
    from helirobust.heli.design import DESIGN_DIR

    assert main(["designs", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert {d["name"] for d in listed} == {p.stem for p in DESIGN_DIR.glob("*.toml")}
    roles = {d["name"]: d["role"] for d in listed}
    assert roles["hover"] == roles["translation"] == "paper" and roles["hover-velocity"] == "flight"
    hv = next(d for d in listed if d["name"] == "hover-velocity")
    # the flight design measures what a small helicopter carries: no flapping angles
    assert not {"Bc", "Bs"} & set(hv["measurements"] + hv["tracked"])
    assert hv["controls"] == ["delta_e", "delta_c", "delta_a", "delta_p"]
    # every preset with a [schedule] table is a flight design and says that it is scheduled
    from helirobust.heli.design import load_design_config

    scheduled = [p.stem for p in DESIGN_DIR.glob("*.toml") if "schedule" in load_design_config(p).raw]
    assert "scheduled" in scheduled
    for name in scheduled:
        d = next(d for d in listed if d["name"] == name)
        assert d["role"] == "flight" and d["scheme"].startswith("scheduled ")
    assert main(["designs"]) == 0
    out = capsys.readouterr().out
    assert "hover-velocity [flight, loop-shaping]" in out
    assert "forward-velocity [flight, signal-based]" in out
    assert "scheduled [flight, scheduled signal-based]" in out


def test_criteria_needs_a_design_folder(tmp_path, capsys):
    code = main(["criteria", "--design", str(tmp_path / "none"), "--scenario", "hover-velocity-small"])
    out, err = capsys.readouterr()
    assert_one_line_error(code, out, err, "--design")


def test_worst_case_flight_lines_give_each_channel_its_unit(capsys):
    """A translation mu design tracks the forward and side speeds u, v (m/s), an attitude design angles (rad): each
    tracking RMS is printed in its channel's unit (heli.signals.UNITS), not all in rad."""
    from helirobust.cli.design import _print_musyn

    v = {"peak_upper": 1.0, "nominal_performance": 1.0}
    _print_musyn({"level": 1.0, "performance_level": "gamma", "reduction": None,
                  "dk_iteration": {"iterations": [], "stop_reason": "converged", "time_s": 1.0},
                  "verification": {"hinf": v, "mu": v},
                  "worst_case_flights": [{"label": "mu at mass", "status": "completed",
                                          "tracking_rms": {"u": 0.25, "v": 0.125, "psi": 0.5}}]})
    line = capsys.readouterr().out.splitlines()[-1]
    assert line.endswith("tracking RMS u 0.25 m/s, v 0.125 m/s, psi 0.5 rad"), line


@pytest.mark.parametrize("mu, improved", [(1.362, False), (1.05, True)])
def test_a_mu_design_that_does_not_improve_is_flagged(capsys, mu, improved):
    """The independent check decides: a mu design whose verified robust-performance mu is not below the
    H-infinity start's (forward-velocity-musyn: 1.362 against 1.239) is said to be no improvement, on stderr."""
    from helirobust.cli.design import _print_musyn

    _print_musyn({"level": 1.0, "performance_level": "gamma", "reduction": None,
                  "dk_iteration": {"iterations": [], "stop_reason": "converged", "time_s": 1.0},
                  "verification": {"hinf": {"peak_upper": 1.239, "nominal_performance": 0.99},
                                   "mu": {"peak_upper": mu, "nominal_performance": 1.3}, "improved": improved},
                  "worst_case_flights": []})
    err = capsys.readouterr().err
    assert ("does not improve" in err) == (not improved), err
    if not improved:
        assert "1.362" in err and "1.239" in err and "controller_hinf" in err
