"""C99 and Python code of a scheduled controller (helirobust export --design SCHEDULE --format c|python,
docs/exports.md), against the scheduled controller of the package.

References: sample by sample, an independent numpy implementation of the law of
:class:`helirobust.heli.flight.scheduled.ScheduledController` as the flight kernel runs it (each point's
controllers in their own realization, discretized as the flight does, ``blend_weights`` and ``filter_alpha``);
in flight, :func:`helirobust.heli.flight.simulate_nonlinear` of the same schedule (the numba kernel's scheduled
path), with the same sensor noise.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess

import numpy as np
import pytest

from cli_helpers import assert_one_line_error
from helirobust.cli import main
from helirobust.heli.design.code_render import render_c, render_python
from helirobust.heli.design.controller_code import scheduled_code
from helirobust.heli.flight import simulate_nonlinear
from helirobust.heli.flight.external import CompiledController, simulate_nonlinear_external
from helirobust.heli.flight.scheduled import blend_weights
from helirobust.heli.folder_code import folder_code
from helirobust.heli.scenarios import load_scenario
from helirobust.heli.schedule import load_schedule
from helirobust.heli.trim import trim

DT = 0.01


def _cc():
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no system C compiler (cc or gcc) on this machine; scripts/ensure-cc (make test) installs gcc "
                    "where it can (root and apt-get)")
    return cc


@pytest.fixture(scope="module")
def schedule(three_point_schedule):
    ls = load_schedule(three_point_schedule)
    return ls, ls.controller(), folder_code(three_point_schedule, rate_hz=1 / DT)


def _sequence(code, n=1200, seed=0):
    """Recorded inputs: the scheduling variable a noisy ramp from -1 to 11 m/s (below the first point, across
    the three, beyond the last), measurements about the first point's trim with noise, noisy references."""
    rng = np.random.default_rng(seed)
    sched = np.linspace(-1.0, 11.0, n) + 0.1 * rng.standard_normal(n)
    meas = code.measured_trim + 0.02 * rng.standard_normal((n, len(code.measured)))
    meas[:, code.measured.index("u")] = sched
    ref = 0.02 * rng.standard_normal((n, len(code.references)))
    ref[:, code.references.index("u")] += np.linspace(-1.0, 11.0, n)
    return meas, ref, sched


def _python_schedule(sch, code, meas, ref, sched):
    """The scheduled controller's law in numpy, from the ScheduledController itself (not from the code)."""
    ctrls = [(c, i, tuple(np.array(m) for m in c.discretized(DT))) for i, p in enumerate(sch.points)
             for c in p.controllers]
    xs = [np.zeros(m[0].shape[0]) for _, _, m in ctrls]
    yprev = [np.zeros(m[2].shape[0]) for _, _, m in ctrls]
    alpha, usum, out, s = sch.filter_alpha(DT), {c: 0.0 for c in code.commands}, [], 0.0
    lim = dict(zip(code.commands, zip(code.command_min, code.command_max)))
    for k, (m, r, sv) in enumerate(zip(meas, ref, sched)):
        s = sv if k == 0 else s + alpha * (sv - s)
        w = blend_weights(sch.values, s)
        mabs = dict(zip(code.measured, m))
        rabs = dict(zip(code.references, r))
        xtrim = {ch: sum(w[i] * p.trim.states[ch] for i, p in enumerate(sch.points)) for ch in code.measured}
        utrim = {c: sum(w[i] * p.trim.inputs[c] for i, p in enumerate(sch.points)) for c in code.commands}
        for j, (c, i, (A, B, C, D)) in enumerate(ctrls):
            v = np.array([rabs[ci.channel] - mabs[ci.channel] if ci.kind == "error" else
                          mabs[ci.channel] - xtrim[ci.channel] for ci in c.mapping.inputs])
            y = C @ xs[j] + D @ v
            xs[j] = A @ xs[j] + B @ v
            for o, cmd in enumerate(c.mapping.outputs):
                usum[cmd] += w[i] * (y[o] - yprev[j][o])
            yprev[j] = y
        out.append([min(max(utrim[c] + usum[c], lim[c][0]), lim[c][1]) for c in code.commands])
    return np.array(out)


def _run_c(code, folder, precision, meas, ref, sched):
    c = CompiledController(code, folder, precision=precision, compiler=_cc())
    return np.array([c.step(m, r, s) for m, r, s in zip(meas, ref, sched)])


def test_scheduled_code_holds_every_point_and_the_blending(schedule):
    _, sch, code = schedule
    assert code.schedule is not None and code.schedule.npts == 3 and code.schedule.variable == "u"
    np.testing.assert_array_equal(code.schedule.values, sch.values)
    assert code.schedule.blending == sch.blending == "increments"
    assert code.schedule.alpha == sch.filter_alpha(DT)
    assert [b.point for b in code.blocks] == [0, 1, 2] and code.nx == sum(b.states[1] - b.states[0]
                                                                         for b in code.blocks)
    for i, p in enumerate(sch.points):  # each point's trim, in the code's channel orders
        np.testing.assert_array_equal(code.schedule.measured_trims[i], [p.trim.states[c] for c in code.measured])
        np.testing.assert_array_equal(code.schedule.command_trims[i], [p.trim.inputs[c] for c in code.commands])


def test_c_double_matches_the_scheduled_controller_sample_by_sample(schedule, tmp_path):
    _, sch, code = schedule
    meas, ref, sched = _sequence(code)
    c = _run_c(code, tmp_path, "double", meas, ref, sched)
    py = _python_schedule(sch, code, meas, ref, sched)
    assert np.all(c > code.command_min) and np.all(c < code.command_max)  # unsaturated: the law alone
    # the schedule's own controllers and law in numpy (realizations, wiring and arithmetic of their own)
    assert np.max(np.abs(c - py)) < 1e-12
    # the code's arithmetic in numpy (same realization): rounding only
    assert np.max(np.abs(c - code.run(meas, ref, sched))) < 1e-12
    # output blending too (the schedule's other law)
    out = scheduled_code(dataclasses.replace(sch, blending="outputs"), dt=DT, input_limits=dict(
        zip(code.commands, zip(code.command_min, code.command_max))), design="s", content_sha256="", version="")
    co = _run_c(out, tmp_path / "outputs", "double", meas, ref, sched)
    assert np.max(np.abs(co - out.run(meas, ref, sched))) < 1e-12
    assert np.max(np.abs(co - c)) > 1e-6  # the two laws differ while the weights move


def test_c_float_and_the_python_module(schedule, tmp_path):
    _, _, code = schedule
    meas, ref, sched = _sequence(code, n=300)  # the pure-Python module takes about 5 ms a sample
    c = _run_c(code, tmp_path / "d", "double", meas, ref, sched)
    f = _run_c(code, tmp_path / "f", "float", meas, ref, sched)
    # stated bound (docs/exports.md): 1e-3 rad on the commands in single precision
    assert np.max(np.abs(f - c)) < 1e-3
    ns: dict = {}
    exec(compile(render_python(code), "helirobust_controller.py", "exec"), ns)
    ctl = ns["Controller"]()
    assert ctl.scheduling_variable == "u"
    py = np.array([ctl.step(list(m), list(r), s) for m, r, s in zip(meas, ref, sched)])
    assert np.max(np.abs(py - c)) < 1e-13


def test_anti_windup_of_the_scheduled_code(schedule, tmp_path):
    """With a reference far beyond what the cyclic can follow the commands clip, and the anti-windup holds the
    slow states: C and numpy agree, saturated or not."""
    _, _, code = schedule
    meas, ref, sched = _sequence(code, n=400)
    ref[100:, code.references.index("v")] += 20.0
    for aw in (False, True):
        c = CompiledController(code, tmp_path / str(aw), anti_windup=aw, compiler=_cc())
        out = np.array([c.step(m, r, s) for m, r, s in zip(meas, ref, sched)])
        assert np.any(out == code.command_max) or np.any(out == code.command_min)
        assert np.max(np.abs(out - code.run(meas, ref, sched, anti_windup=aw))) < 1e-12


FLIGHT_S = 14.0  # the first 14 s of `accelerate`: hover, the ramp through 4 and 8 m/s to 14 m/s


def _flights(schedule, tmp_path, duration_s, precision="double"):
    ls, sch, code = schedule
    af = ls.airframe()
    sc = load_scenario("accelerate")
    start = trim(af, speed=0.0)
    ref = simulate_nonlinear(af, sc, sch, trim_point=start, rng=np.random.default_rng(1), duration_s=duration_s)
    run = simulate_nonlinear_external(af, sc, CompiledController(code, tmp_path, precision=precision,
                                                                 compiler=_cc()),
                                      trim_point=start, rng=np.random.default_rng(1), duration_s=duration_s)
    return ref, run


def _max_state_difference(a, b):
    return max(float(np.max(np.abs(a.states[n] - b.states[n]))) for n in a.states.names)


@pytest.mark.parametrize("precision, tol", [("double", 1e-9), ("float", 3e-5)])
def test_compiled_scheduled_controller_flies_accelerate_like_the_builtin_flight(schedule, tmp_path, precision, tol):
    ref, run = _flights(schedule, tmp_path, FLIGHT_S, precision)
    assert ref.status.value == "completed" and run.status == ref.status
    assert run.n_samples == ref.n_samples == int(FLIGHT_S * 100) + 1
    assert ref.states["u"][-1] > 12.0  # the flight crossed the points at 4 and 8 m/s
    # stated tolerances (docs/exports.md): 1e-9 in double, 3e-5 in float, on every state (SI units)
    assert _max_state_difference(run, ref) < tol
    for c in ("delta_a", "delta_c", "delta_e", "delta_p"):
        assert np.max(np.abs(run.commanded_inputs[c] - ref.commanded_inputs[c])) < tol


def test_cli_writes_the_scheduled_code(three_point_schedule, tmp_path, capsys):
    assert main(["export", "--design", str(three_point_schedule), "--format", "c", "--rate", "100", "--out",
                 str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "3-point scheduled controller of 'scheduled'" in out and "p2.K" in out
    h = (tmp_path / "c" / "helirobust_controller.h").read_text()
    assert "#define HR_NPOINTS 3" in h and "hr_real sched, hr_real cmd[]" in h and "Kaminer" in h
    run = subprocess.run([_cc(), "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-c", "-o",
                          str(tmp_path / "c.o"), str(tmp_path / "c" / "helirobust_controller.c")],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    files = render_c(schedule_code := folder_code(three_point_schedule, rate_hz=100))
    assert files["helirobust_controller.h"] == h and schedule_code.schedule is not None
    res = main(["export", "--design", str(three_point_schedule), "--format", "python", "--rate", "50", "--out",
                str(tmp_path / "p")])
    assert res == 0 and "SCHED_VALUES" in (tmp_path / "p" / "helirobust_controller.py").read_text()
    capsys.readouterr()
    assert_one_line_error(main(["export", "--design", str(three_point_schedule), "--format", "python", "--out",
                                str(tmp_path / "q")]), *capsys.readouterr(), "--rate")
    assert not (tmp_path / "q").exists()


@pytest.mark.slow
def test_the_whole_accelerate_flight_with_the_compiled_five_point_schedule(tmp_path_factory, tmp_path):
    """The shipped five-point schedule on the whole 62 s of `accelerate` (hover to 18 m/s and back)."""
    from helirobust.heli.design import load_design_config
    from helirobust.heli.schedule import build_schedule, write_schedule
    folder = write_schedule(build_schedule(load_design_config("scheduled")), tmp_path_factory.mktemp("s5") / "s")
    ls = load_schedule(folder)
    ref, run = _flights((ls, ls.controller(), folder_code(folder, rate_hz=100)), tmp_path, None)
    assert ref.status.value == "completed" and run.status == ref.status and run.n_samples == ref.n_samples
    assert float(np.max(ref.states["u"])) > 17.0
    assert _max_state_difference(run, ref) < 1e-9
