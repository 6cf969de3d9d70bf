"""The self-describing design export (export.json, export.mat), its reader and the Octave loader (docs/exports.md).

The expected numbers come from the design itself computed another way: the matrices and names of the
DesignResult, the closed-loop poles of design.json (computed by the condition checks, not by
``feedback``), the airframe file's actuator limits; and, for the Octave loader, GNU Octave's own ``feedback``,
``lft``, ``pole`` and ``norm(., inf)`` against Python's.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import helirobust
from helirobust.errors import ConfigError
from helirobust.heli.airframe import load_airframe
from helirobust.heli.design.exchange import EXPORT_VERSION, content_hash, load_export

ROOT = Path(__file__).resolve().parents[1]


def _same_system(a, b):
    assert a.input_labels == b.input_labels and a.output_labels == b.output_labels
    assert (a.state_labels if a.nstates else []) == (b.state_labels if b.nstates else [])
    for m in "ABCD":
        np.testing.assert_array_equal(np.asarray(getattr(a, m)), np.asarray(getattr(b, m)))
    assert (a.dt or 0) == (b.dt or 0)


@pytest.mark.parametrize("name", ["export.json", "export.mat"])
def test_export_round_trip_gives_the_design_objects_with_their_names(hover_result, hover_design_folder, name):
    e = load_export(hover_design_folder / name)
    _same_system(e.controller, hover_result.controller)
    _same_system(e.controller_discrete, hover_result.discrete.controller)
    _same_system(e.model, hover_result.model)
    _same_system(e.plant.system, hover_result.generalized_plant.system)
    _same_system(e.plant_discrete.system, hover_result.discrete.generalized_plant.system)
    P = hover_result.generalized_plant
    assert (e.plant.w, e.plant.u, e.plant.z, e.plant.y) == (P.w, P.u, P.z, P.y)
    assert e.sample_time_s == 0.01 and e.tracked == ("theta", "phi")
    assert e.version == helirobust.__version__
    # the airframe file's limits (xcell60.toml, [actuators]) and the trim point's inputs
    lims = load_airframe("xcell60").input_limits()
    assert e.actuator_limits == {c: {"min": lims[c][0], "max": lims[c][1], "unit": "rad"}
                                 for c in ("delta_a", "delta_c")}
    assert e.trim["inputs"] == hover_result.trim.inputs and e.trim["states"] == hover_result.trim.states
    assert e.signals["e_theta"]["unit"] == "rad" and e.signals["u"]["unit"] == "m/s"
    assert e.signals["q"]["unit"] == "rad/s"
    w = e.weights["W1"]["theta"]
    assert w.input_labels == ["theta"] and w.nstates == 1
    assert e.data["format_version"] == EXPORT_VERSION


def test_json_and_mat_carry_the_same_hash_and_the_hash_covers_the_content(hover_design_folder, tmp_path):
    ej, em = load_export(hover_design_folder / "export.json"), load_export(hover_design_folder / "export.mat")
    assert ej.content_sha256 == em.content_sha256 == content_hash(ej.data)
    data = json.loads((hover_design_folder / "export.json").read_text())
    data["systems"]["controller"]["D"][0][0] += 1e-9
    (tmp_path / "export.json").write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="content_sha256"):
        load_export(tmp_path / "export.json")


def test_the_convention_closes_the_loop_on_the_design_poles(hover_design_folder):
    """feedback(M G, K, +1) has the closed-loop poles that design.json records (the condition checks' loop)."""
    d = helirobust.load_design(hover_design_folder)
    e = d.export
    rec = d.summary["closed_loop_poles"]["poles"]
    expected = np.sort_complex(np.array([p["re"] + 1j * p["im"] for p in rec]))
    got = np.sort_complex(np.linalg.eigvals(e.closed_loop().A))
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-9)
    # the wrong sign is unstable, which is why the export names the convention
    import control
    MG = control.ss([], [], [], e.M) * e.model
    assert np.max(np.linalg.eigvals(control.feedback(MG, e.controller, sign=-1).A).real) > 0


def test_continuous_only_design_exports_nulls_that_read_back_as_none(quick_hover_design):
    for name in ("export.json", "export.mat"):
        e = load_export(quick_hover_design / name)
        assert e.controller_discrete is None and e.plant_discrete is None and e.sample_time_s is None
        assert e.weights_discrete is None and e.controller.nstates > 0


def test_load_export_refuses_what_is_not_an_export(tmp_path):
    (tmp_path / "x.json").write_text('{"format": "other"}')
    with pytest.raises(ConfigError, match="format"):
        load_export(tmp_path / "x.json")
    with pytest.raises(ConfigError, match="no such export file"):
        load_export(tmp_path / "missing.json")
    (tmp_path / "x.txt").write_text("")
    with pytest.raises(ConfigError, match=r"\.json or \.mat"):
        load_export(tmp_path / "x.txt")


def _octave() -> str | None:
    """octave-cli with the control package, installed by scripts/ensure-octave where it can be."""
    subprocess.run(["bash", str(ROOT / "scripts" / "ensure-octave")], capture_output=True, timeout=900)
    exe = shutil.which("octave-cli")
    if exe is None:
        return None
    ok = subprocess.run([exe, "--no-gui", "--quiet", "--eval", "pkg load control"], capture_output=True, timeout=120)
    return exe if ok.returncode == 0 else None


def test_octave_loader_closes_the_loop_with_pythons_poles_and_norms(hover_design_folder, hover_result):
    exe = _octave()
    if exe is None:
        pytest.skip("GNU Octave with its control package is not installed and scripts/ensure-octave could not "
                    "install it (needs root and apt-get)")
    script = ("d = load_helirobust_design(pwd);"
              "p = pole(d.loop); q = pole(d.CLd);"
              "printf('POLE %.17g %.17g\\n', [real(p) imag(p)]');"
              "printf('NORM %.17g %.17g\\n', norm(d.CL, inf), norm(d.CLd, inf));"
              "printf('NAMES %s\\n', strjoin(d.K.inname', ','));")
    run = subprocess.run([exe, "--no-gui", "--quiet", "--eval", script], cwd=hover_design_folder, capture_output=True,
                         text=True, timeout=300)
    assert "NORM" in run.stdout, run.stdout + run.stderr
    assert "Positive feedback u = K v" in run.stdout  # the loader prints the convention
    lines = run.stdout.splitlines()
    poles = np.array([complex(float(a), float(b)) for _, a, b in (ln.split() for ln in lines
                                                                  if ln.startswith("POLE "))])
    rec = json.loads((hover_design_folder / "design.json").read_text())["closed_loop_poles"]["poles"]
    expected = np.sort_complex(np.array([p["re"] + 1j * p["im"] for p in rec]))
    np.testing.assert_allclose(np.sort_complex(poles), expected, rtol=1e-6, atol=1e-9)
    n_c, n_d = (float(x) for x in next(ln for ln in lines if ln.startswith("NORM ")).split()[1:])
    # Python's verified closed-loop norms (helirobust.robust.norms, design.json's achieved_norm)
    assert n_c == pytest.approx(hover_result.summary()["achieved_norm"], rel=1e-3)
    assert n_d == pytest.approx(hover_result.summary()["discrete"]["achieved_norm"], rel=1e-3)
    names = next(ln for ln in lines if ln.startswith("NAMES ")).split()[1].split(",")
    assert names == list(hover_result.controller.input_labels)


def test_scheduled_design_exports_its_scheduling_and_every_point(three_point_schedule, tmp_path, capsys):
    from helirobust.cli import main
    from helirobust.heli.design.exchange import ScheduleExport
    summary = json.loads((three_point_schedule / "design.json").read_text())["schedule"]
    for fmt, name in (("json", "export.json"), ("mat", "export.mat")):
        assert main(["export", "--design", str(three_point_schedule), "--format", fmt, "--out",
                     str(tmp_path / fmt)]) == 0
        s = load_export(tmp_path / fmt / name)
        assert isinstance(s, ScheduleExport)
        assert s.scheduling["variable"] == summary["variable"] == "u" and s.scheduling["unit"] == "m/s"
        assert s.scheduling["values"] == [p["value"] for p in summary["points"]]
        assert s.scheduling["blending"] == summary["blending"] and len(s.points) == 3
        for i, p in enumerate(s.points):
            # each point is that point folder's own export, read the same way
            own = load_export(three_point_schedule / "points" / f"p{i}" / "export.json")
            _same_system(p.controller, own.controller)
            assert p.content_sha256 == own.content_sha256 == s.scheduling["point_sha256"][i]
            assert p.trim["states"]["u"] == pytest.approx(s.scheduling["values"][i])
    capsys.readouterr()
    # C code of a schedule of continuous point controllers needs the rate (tests/test_export_schedule.py has the rest)
    assert main(["export", "--design", str(three_point_schedule), "--format", "c", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert "--rate" in err and "continuous" in err and not (tmp_path / "c").exists()


def test_octave_loader_reads_a_scheduled_export(three_point_schedule, tmp_path, capsys):
    exe = _octave()
    if exe is None:
        pytest.skip("GNU Octave with its control package is not installed and scripts/ensure-octave could not "
                    "install it (needs root and apt-get)")
    from helirobust.cli import main
    assert main(["export", "--design", str(three_point_schedule), "--format", "octave", "--out",
                 str(tmp_path / "o")]) == 0
    script = ("d = load_helirobust_design(pwd, true);"
              "printf('KIND %s %d %s\\n', d.kind, numel(d.points), d.scheduling.variable);"
              "for i = 1:numel(d.points) printf('NORM %.17g\\n', norm(d.points{i}.CL, inf)); end")
    run = subprocess.run([exe, "--no-gui", "--quiet", "--eval", script], cwd=tmp_path / "o", capture_output=True,
                         text=True, timeout=300)
    assert "KIND scheduled 3 u" in run.stdout, run.stdout + run.stderr
    norms = [float(ln.split()[1]) for ln in run.stdout.splitlines() if ln.startswith("NORM ")]
    # Python's verified closed-loop norm of each point design (its design.json)
    expected = [json.loads((three_point_schedule / "points" / f"p{i}" / "design.json").read_text())["achieved_norm"]
                for i in range(3)]
    assert norms == pytest.approx(expected, rel=1e-3)


def test_export_of_a_folder_read_back_is_the_file_written_with_it(hover_design_folder):
    """helirobust export --format json rebuilds export.json from the folder's files: same content, same hash."""
    written = json.loads((hover_design_folder / "export.json").read_text())
    rebuilt = json.loads(json.dumps(helirobust.load_design(hover_design_folder).export_data()))
    assert rebuilt == written
