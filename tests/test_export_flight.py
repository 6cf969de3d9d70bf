"""The compiled C controller (helirobust export --format c) flown on the nonlinear helicopter through ctypes,
against the package's own flight of the same discrete controller; and its anti-windup against the plain
controller on a saturating step.

The reference of the flight comparison is :func:`helirobust.heli.flight.simulate_nonlinear` (the numba kernel)
with the design's discrete controller in its own realization: an independent implementation of the controller
(realization, arithmetic, language) in the same loop, with the same sensor noise.
"""

from __future__ import annotations

import shutil

import control
import numpy as np
import pytest

import helirobust
from helirobust.heli.design.code_render import render_c, render_python
from helirobust.heli.design.controller_code import controller_code
from helirobust.heli.flight import LoopController, simulate_nonlinear
from helirobust.heli.flight.external import CompiledController, simulate_nonlinear_external
from helirobust.heli.folder_code import folder_code
from helirobust.heli.scenarios import load_scenario

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no system C compiler (cc or gcc) on this machine; scripts/ensure-cc (make "
                                       "test) installs gcc where it can (root and apt-get)")

FLIGHT_S = 10.0


@pytest.fixture(scope="module")
def exported_hover(hover_design_folder):
    d = helirobust.load_design(hover_design_folder)
    return d, controller_code(d.export)


@pytest.fixture(scope="module")
def builtin_flight(exported_hover):
    d, _ = exported_hover
    return simulate_nonlinear(d.airframe(), load_scenario("hover-small"),
                              LoopController(d.export.controller_discrete, name="K"), trim_point=d.trim_point(),
                              rng=np.random.default_rng(7), duration_s=FLIGHT_S)


def _fly(exported_hover, controller):
    d, _ = exported_hover
    return simulate_nonlinear_external(d.airframe(), load_scenario("hover-small"), controller,
                                       trim_point=d.trim_point(), rng=np.random.default_rng(7), duration_s=FLIGHT_S)


def _max_state_difference(a, b):
    return max(float(np.max(np.abs(a.states[n] - b.states[n]))) for n in a.states.names)


@pytest.mark.parametrize("precision, tol", [("double", 1e-9), ("float", 1e-5)])
def test_compiled_controller_flies_like_the_builtin_flight(exported_hover, builtin_flight, tmp_path, precision, tol):
    _, code = exported_hover
    run = _fly(exported_hover, CompiledController(code, tmp_path, precision=precision))
    ref = builtin_flight
    assert run.status == ref.status and run.n_samples == ref.n_samples == int(FLIGHT_S * 100) + 1
    # stated tolerances (docs/exports.md): 1e-9 in double, 1e-5 in float, on every state (SI units)
    assert _max_state_difference(run, ref) < tol
    for c in ("delta_a", "delta_c", "delta_e", "delta_p"):
        assert np.max(np.abs(run.commanded_inputs[c] - ref.commanded_inputs[c])) < tol
    np.testing.assert_allclose(run.controller_outputs["K.delta_c"], ref.controller_outputs["K.delta_c"], rtol=0,
                               atol=tol)


def test_the_code_with_its_stabilizer_flies_the_helicopter_alone(exported_hover, builtin_flight, hover_design_folder,
                                                                tmp_path, capsys):
    """The hover design drives the cyclics only: its code holds the heading-heave LQI as a second block, and
    flown without the flight's own stabilizer it flies as the built-in flight (design controller + LQI)."""
    code = folder_code(hover_design_folder)
    assert [b.name for b in code.blocks] == ["K", "heading_heave"]
    assert set(code.commands) == {"delta_a", "delta_c", "delta_e", "delta_p"}
    assert set(code.references) >= {"w", "r"} and code.nx == exported_hover[1].nx + 2
    assert int(code.slow[-2:].sum()) == 2  # the LQI's integrators are held by the anti-windup
    d, _ = exported_hover
    run = simulate_nonlinear_external(d.airframe(), load_scenario("hover-small"), CompiledController(code, tmp_path),
                                      trim_point=d.trim_point(), rng=np.random.default_rng(7), duration_s=FLIGHT_S,
                                      heading_heave=False)
    ref = builtin_flight
    assert run.status == ref.status and run.n_samples == ref.n_samples
    # stated tolerance (docs/exports.md): 1e-9 on every state and command
    assert _max_state_difference(run, ref) < 1e-9
    for c in ("delta_a", "delta_c", "delta_e", "delta_p"):
        assert np.max(np.abs(run.commanded_inputs[c] - ref.commanded_inputs[c])) < 1e-9
    # without the stabilizer the code is the design controller's alone
    from helirobust.cli import main
    assert main(["export", "--design", str(hover_design_folder), "--format", "c", "--no-stabilizer", "--out",
                 str(tmp_path / "k")]) == 0
    assert f"{exported_hover[1].nx} states" in capsys.readouterr().out
    assert "#define HR_NU 2 " in (tmp_path / "k" / "helirobust_controller.h").read_text()


def test_python_export_flies_like_the_compiled_one(exported_hover, tmp_path):
    _, code = exported_hover
    ns: dict = {}
    exec(compile(render_python(code), "helirobust_controller.py", "exec"), ns)
    a = _fly(exported_hover, ns["Controller"]())
    b = _fly(exported_hover, CompiledController(code, tmp_path))
    assert a.status == b.status and _max_state_difference(a, b) < 1e-12


def _recovery_s(code, controller, G, step_rad, on_k=100, off_k=1100, n=3000):
    """Pitch back within 5 % of the step after the reference returns to zero, on the design's sampled-data
    linear loop (the design model at the sample time, zero-order hold); and the number of clipped samples."""
    yi = [list(G.output_labels).index(c) for c in code.measured]
    th = list(G.output_labels).index("theta")
    controller.reset()
    x, pitch, clipped = np.zeros(G.nstates), [], 0
    for k in range(n):
        y = G.C @ x
        ref = code.measured_trim[:len(code.references)].copy()
        ref[code.references.index("theta")] += step_rad if on_k <= k < off_k else 0.0
        cmd = controller.step(code.measured_trim + y[yi], ref)
        clipped += bool(np.any((cmd <= code.command_min) | (cmd >= code.command_max)))
        x = G.A @ x + G.B @ (cmd - code.command_trim)
        pitch.append(y[th])
    late = np.flatnonzero(np.abs(np.array(pitch[off_k:])) > 0.05 * step_rad)
    return (late[-1] + 1) * code.dt if late.size else 0.0, clipped


def test_anti_windup_recovers_faster_from_a_saturating_step(exported_hover, tmp_path):
    d, code = exported_hover
    G = control.sample_system(d.export.model, code.dt, "zoh")
    plain, n_plain = _recovery_s(code, CompiledController(code, tmp_path / "p"), G, 2.0)
    aw, n_aw = _recovery_s(code, CompiledController(code, tmp_path / "a", anti_windup=True), G, 2.0)
    assert n_plain > 20 and n_aw > 20  # saturation is active
    # measured (docs/exports.md): 0.78 s plain, 0.63 s with anti-windup
    assert aw < plain - 0.05
    # a step that does not saturate: the anti-windup changes nothing
    small = [_recovery_s(code, CompiledController(code, tmp_path / f"s{i}", anti_windup=bool(i)), G, 0.2)
             for i in (0, 1)]
    assert small[0] == small[1] and small[0][1] == 0


def _limited_cyclics(d, code, fraction):
    """The airframe and the code with the cyclics' limits cut to ``fraction`` of their travel about zero (a
    flight computer's authority limit, stated as such: on the X-Cell in hover the full travel never saturates)."""
    import dataclasses
    af = d.airframe()
    kw = {}
    for c in ("delta_a", "delta_c"):
        lo, hi = af.input_limits()[c]
        kw[f"{c}_min"], kw[f"{c}_max"] = -fraction * (hi - lo) / 2, fraction * (hi - lo) / 2
    af = dataclasses.replace(af, actuators=dataclasses.replace(af.actuators, **kw))
    lim = af.input_limits()
    return af, dataclasses.replace(code, command_min=np.array([lim[c][0] for c in code.commands]),
                                   command_max=np.array([lim[c][1] for c in code.commands]))


def _nonlinear_recovery(d, af, code, folder, anti_windup, step=0.3, hold_s=4.0, within=0.02):
    """A pitch reference step of ``step`` rad from 1 s, held ``hold_s``, flown by the code alone (with its
    heading-heave stabilizer) on the nonlinear helicopter without noise: the time from the end of the step until
    the pitch stays within ``within`` of the step size, and the samples with a clipped cyclic."""
    from helirobust.heli.scenarios import Reference, Scenario
    sc = Scenario(name="pitch-step", description="", flight="hover", duration_s=1.0 + hold_s + 7.0, dt_s=0.01,
                  references=(Reference("theta", (1.0, 1.0 + hold_s), (step, 0.0)),))
    run = simulate_nonlinear_external(af, sc, CompiledController(code, folder, anti_windup=anti_windup),
                                      trim_point=d.trim_point(), heading_heave=False, noise=False)
    assert run.status.value == "completed"
    theta = run.states["theta"] - d.trim_point().states["theta"]
    k0 = int(round((1.0 + hold_s) / code.dt))
    late = np.flatnonzero(np.abs(theta[k0:]) > within * step)
    clipped = sum(int(np.sum((run.controller_outputs[f"K.{c}"] + d.trim_point().inputs[c] <= lo) |
                             (run.controller_outputs[f"K.{c}"] + d.trim_point().inputs[c] >= hi)))
                  for c, lo, hi in zip(code.commands, code.command_min, code.command_max) if c in ("delta_a",
                                                                                                  "delta_c"))
    return (late[-1] + 1) * code.dt if late.size else 0.0, clipped


def test_anti_windup_recovers_faster_on_the_nonlinear_helicopter(exported_hover, hover_design_folder, tmp_path):
    d, _ = exported_hover
    af, code = _limited_cyclics(d, folder_code(hover_design_folder), 0.1)
    plain, n_plain = _nonlinear_recovery(d, af, code, tmp_path / "p", False)
    aw, n_aw = _nonlinear_recovery(d, af, code, tmp_path / "a", True)
    assert n_plain > 100 and n_aw > 100  # the cyclic saturates for over a second
    # measured (docs/exports.md): 6.4 s plain, 1.6 s with anti-windup (pitch within 2 % of the step)
    assert aw < plain - 2.0


def test_a_flight_that_leaves_the_model_ends_alike(exported_hover, tmp_path):
    """The hover scenario from a 0.4 rad pitch offset leaves the model's validity (advance ratio): both flights
    stop at the same sample with the same status (regression check of the status, not a pasted number)."""
    d, code = exported_hover
    kw = dict(trim_point=d.trim_point(), duration_s=FLIGHT_S, initial_deviation={"theta": 0.4})
    ref = simulate_nonlinear(d.airframe(), load_scenario("hover"), LoopController(d.export.controller_discrete,
                                                                                  name="K"),
                             rng=np.random.default_rng(3), **kw)
    run = simulate_nonlinear_external(d.airframe(), load_scenario("hover"), CompiledController(code, tmp_path),
                                      rng=np.random.default_rng(3), **kw)
    assert ref.status.value != "completed"
    assert run.status == ref.status and run.n_samples == ref.n_samples and run.reason == ref.reason
    assert _max_state_difference(run, ref) < 1e-9


def test_a_delayed_flight_matches_too(exported_hover, tmp_path):
    """With a 20 ms sensor delay (two samples at 100 Hz) the compiled controller sees what the kernel's
    controller sees."""
    d, code = exported_hover
    kw = dict(trim_point=d.trim_point(), duration_s=5.0, sensor_delay_s=0.02)
    ref = simulate_nonlinear(d.airframe(), load_scenario("hover-small"),
                             LoopController(d.export.controller_discrete, name="K"), rng=np.random.default_rng(5),
                             **kw)
    run = simulate_nonlinear_external(d.airframe(), load_scenario("hover-small"), CompiledController(code, tmp_path),
                                      rng=np.random.default_rng(5), **kw)
    assert run.status == ref.status and run.n_samples == ref.n_samples
    assert _max_state_difference(run, ref) < 1e-9
    np.testing.assert_allclose(run.measurements["theta"], ref.measurements["theta"], rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def hover_attitude_folder(tmp_path_factory):
    """The shipped attitude design with its velocity hold ([velocity_hold]), as ``helirobust design`` writes
    it (continuous; its code is discretized at 100 Hz as the flight does)."""
    from helirobust.heli.design import load_design_config, run_design, write_design
    return write_design(run_design(load_design_config("hover-attitude")),
                        tmp_path_factory.mktemp("hover-attitude") / "hover-attitude")


def test_the_code_of_an_attitude_design_flies_its_velocity_hold(hover_attitude_folder, tmp_path):
    """The exported step function of hover-attitude holds the velocity hold: flown alone (no hold in the loop
    around it) through a pitch pulse, a centred stick and a roll pulse, it flies as the built-in flight with
    the design's hold (the kernel's law), and the Python module as the C; without its hold the code flies
    differently (the hold acts in the flight)."""
    from helirobust.heli.flight.velocity_hold import VelocityHold
    from helirobust.heli.scenarios import NoiseSpec, Reference, Scenario
    d = helirobust.load_design(hover_attitude_folder)
    hold = VelocityHold.from_summary(d.summary["velocity_hold"])
    code = folder_code(hover_attitude_folder, rate_hz=100)
    assert code.hold is not None and set(code.hold.attitudes) == {"phi", "theta"}
    sc = Scenario(name="pulses", description="", flight="hover", duration_s=14.0, dt_s=0.01,
                  references=(Reference("theta", (1.0, 3.0), (0.05, 0.0)), Reference("phi", (7.0, 9.0), (0.05, 0.0))),
                  disturbances=(), noise=NoiseSpec())
    kw = dict(trim_point=d.trim_point(), noise=False)
    ref = simulate_nonlinear(d.airframe(), sc, LoopController(d.controller, name="K"), velocity_hold=hold, **kw)
    run = simulate_nonlinear_external(d.airframe(), sc, CompiledController(code, tmp_path), **kw)
    assert ref.status.value == "completed" and run.status == ref.status and run.n_samples == ref.n_samples
    # stated tolerance (docs/exports.md): 1e-9 on every state and command
    assert _max_state_difference(run, ref) < 1e-9
    ns: dict = {}
    exec(compile(render_python(code), "helirobust_controller.py", "exec"), ns)
    py = simulate_nonlinear_external(d.airframe(), sc, ns["Controller"](), **kw)
    assert _max_state_difference(py, run) < 1e-12
    bare = simulate_nonlinear(d.airframe(), sc, LoopController(d.controller, name="K"), velocity_hold=None, **kw)
    assert _max_state_difference(bare, ref) > 1e-2
    assert "VELOCITY HOLD" in (render_c(code)["helirobust_controller.h"])
