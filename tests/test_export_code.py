"""C99 and Python code of a design's discrete controller (helirobust export --format c|python, docs/exports.md).

The generated C is compiled with the system C compiler and run through ctypes on a recorded input sequence;
the reference is the design's own discrete controller (``controller_discrete`` of the export, in the design's
realization) stepped in numpy, an independent realization of the same transfer function.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

import helirobust
from cli_helpers import assert_one_line_error
from helirobust.cli import main
from helirobust.errors import InputError
from helirobust.heli.design.code_render import render_c, render_python
from helirobust.heli.design.controller_code import controller_code


@pytest.fixture(scope="module")
def code(hover_design_folder):
    return controller_code(helirobust.load_design(hover_design_folder).export)


def _sequence(code, n=1500, seed=0, step=0.0):
    """Recorded inputs: measurements about the trim with noise, references with noise and a step on the first."""
    rng = np.random.default_rng(seed)
    meas = code.measured_trim + 0.02 * rng.standard_normal((n, len(code.measured)))
    ref = 0.02 * rng.standard_normal((n, len(code.references)))
    ref[n // 3:, 0] += step
    return meas, ref


def _design_controller(export, meas, ref, code):
    """The design's discrete controller in its own realization, unsaturated, numpy."""
    K = export.controller_discrete
    x, out = np.zeros(K.nstates), []
    for m, r in zip(meas, ref):
        v = np.array([r[ri] - m[mi] if ri >= 0 else m[mi] - code.measured_trim[mi] for _, mi, ri in code.inputs])
        out.append(code.command_trim + K.C @ x + K.D @ v)
        x = K.A @ x + K.B @ v
    return np.array(out)


def _compile(code, tmp_path, precision):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no system C compiler (cc or gcc) on this machine; scripts/ensure-cc (make test) installs gcc "
                    "where it can (root and apt-get)")
    files = render_c(code, precision=precision)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    lib = tmp_path / f"libctl_{precision}.so"
    subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-shared", "-fPIC", "-o",
                    str(lib), str(tmp_path / "helirobust_controller.c")], check=True, capture_output=True)
    return ctypes.CDLL(str(lib)), (ctypes.c_double if precision == "double" else ctypes.c_float)


def _run_c(code, lib, real, meas, ref, anti_windup=0):
    class State(ctypes.Structure):
        _fields_ = [("x", real * max(code.nx, 1)), ("anti_windup", ctypes.c_int)]

    s = State()
    lib.hr_init(ctypes.byref(s))
    assert s.anti_windup == 0 and list(s.x) == [0.0] * code.nx  # init at the trim, plain controller
    s.anti_windup = anti_windup
    Mt, Rt, Ct = real * len(code.measured), real * len(code.references), real * len(code.commands)
    out = []
    for m, r in zip(meas, ref):
        c = Ct()
        lib.hr_step(ctypes.byref(s), Mt(*m), Rt(*r), c)
        out.append(list(c))
    return np.array(out)


def test_c_double_matches_the_design_controller_sample_by_sample(hover_design_folder, code, tmp_path):
    export = helirobust.load_design(hover_design_folder).export
    meas, ref = _sequence(code)
    lib, real = _compile(code, tmp_path, "double")
    c = _run_c(code, lib, real, meas, ref)
    assert np.all(np.abs(c - code.command_trim) < 0.09)  # unsaturated: the design's controller exactly
    # same realization and arithmetic in numpy: rounding only
    np.testing.assert_allclose(c, code.run(meas, ref), rtol=0, atol=1e-12)
    # the design's own realization (independent of the modal transformation, cond(T) ~ 1e4)
    np.testing.assert_allclose(c, _design_controller(export, meas, ref, code), rtol=0, atol=1e-11)


def test_c_float_within_its_stated_bound(code, tmp_path):
    meas, ref = _sequence(code)
    lib, real = _compile(code, tmp_path, "float")
    c = _run_c(code, lib, real, meas, ref)
    # stated bound (docs/exports.md): 1e-3 rad on the commands, about 1 % of the cyclic's range
    assert np.max(np.abs(c - code.run(meas, ref))) < 1e-3


def test_c_saturates_at_the_limits_and_the_python_export_matches_it(code, tmp_path):
    meas, ref = _sequence(code, step=2.0)  # a reference step far beyond what the cyclic can follow
    lib, real = _compile(code, tmp_path, "double")
    for aw in (0, 1):
        c = _run_c(code, lib, real, meas, ref, anti_windup=aw)
        assert np.all(c <= code.command_max) and np.all(c >= code.command_min)
        assert np.any(c == code.command_max) or np.any(c == code.command_min)
        np.testing.assert_allclose(c, code.run(meas, ref, anti_windup=bool(aw)), rtol=0, atol=1e-12)
        ns: dict = {}
        exec(compile(render_python(code), "helirobust_controller.py", "exec"), ns)
        ctl = ns["Controller"](anti_windup=bool(aw))
        py = np.array([ctl.step(list(m), list(r)) for m, r in zip(meas, ref)])
        np.testing.assert_allclose(py, c, rtol=0, atol=1e-13)


def _cli(capsys, *argv):
    code = main(["export", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_export_writes_code_and_refuses_bad_input_by_name(hover_design_folder, quick_hover_design, tmp_path,
                                                               capsys):
    code, out, _ = _cli(capsys, "--design", str(hover_design_folder), "--format", "c", "--out", str(tmp_path / "c"))
    assert code == 0 and "modal realization, cond(T)" in out
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == ["helirobust_controller.c",
                                                                   "helirobust_controller.h"]
    bad = [(["--format", "cobol"], "--format"), (["--format", "c", "--precision", "half"], "--precision"),
           (["--format", "c", "--rate", "50"], "--rate"), (["--format", "c", "--rate", "-1"], "--rate")]
    for extra, field in bad:
        res = _cli(capsys, "--design", str(hover_design_folder), "--out", str(tmp_path / "x"), *extra)
        assert_one_line_error(*res, field)
        assert not (tmp_path / "x").exists()  # nothing half-written
    assert_one_line_error(*_cli(capsys, "--design", str(tmp_path / "nope"), "--format", "c", "--out",
                                str(tmp_path / "x")), "--design", "no such design folder")
    (tmp_path / "notdesign").mkdir()
    assert_one_line_error(*_cli(capsys, "--design", str(tmp_path / "notdesign"), "--format", "c", "--out",
                                str(tmp_path / "x")), "not a design folder")
    # a continuous-only design needs a rate; with one it is discretized like the nonlinear flight does
    assert_one_line_error(*_cli(capsys, "--design", str(quick_hover_design), "--format", "python", "--out",
                                str(tmp_path / "y")), "--rate")
    assert not (tmp_path / "y").exists()
    code, _, _ = _cli(capsys, "--design", str(quick_hover_design), "--format", "python", "--rate", "100", "--out",
                      str(tmp_path / "y"))
    assert code == 0 and (tmp_path / "y" / "helirobust_controller.py").is_file()
    # dependency-free: it imports and steps in an isolated interpreter (no site-packages, no helirobust)
    import sys
    run = subprocess.run([sys.executable, "-I", "-S", "-c",
                          "import sys; sys.path.insert(0, '.'); import helirobust_controller as h; "
                          "c = h.Controller(); "
                          "print(len(c.step(h.MEAS_TRIM, [0.0] * len(h.REFERENCES))) == len(h.COMMANDS))"],
                         cwd=tmp_path / "y", capture_output=True, text=True, timeout=60)
    assert run.stdout.strip() == "True", run.stderr
    (tmp_path / "file").write_text("")
    assert_one_line_error(*_cli(capsys, "--design", str(hover_design_folder), "--format", "json", "--out",
                                str(tmp_path / "file")), "--out", "not a folder")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        res = _cli(capsys, "--design", str(hover_design_folder), "--format", "json", "--out", str(ro / "sub"))
        import os
        if os.geteuid() != 0:  # root writes anywhere
            assert_one_line_error(*res, "--out")
            assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o700)


def test_unstable_controller_is_refused(code, hover_design_folder):
    import dataclasses

    import control
    e = helirobust.load_design(hover_design_folder).export
    K = e.controller_discrete
    bad = control.ss(K.A * 1.01, K.B, K.C, K.D, K.dt, inputs=K.input_labels, outputs=K.output_labels)
    with pytest.raises(InputError, match="not stable"):
        controller_code(dataclasses.replace(e, controller_discrete=bad))
