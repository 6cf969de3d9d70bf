"""The studio's evaluation of a design: the same synthesis as ``helirobust design``, and what the page shows
checked against independent facts (the H-infinity bound, modal residues, the sensitivity peak)."""

from __future__ import annotations

import numpy as np
import pytest

from helirobust.errors import AssumptionError
from helirobust.heli.design import load_design_config, run_design
from helirobust.heli.loop_model import LoopModel, closed_loop
from helirobust.robust.freqresp import freqresp
from helirobust.robust.plant import reorder
from helirobust.studio.compute import evaluate
from helirobust.studio.session import Session


def test_same_gamma_as_the_design_command(hover_evaluation):
    config, models, ev = hover_evaluation
    ref = run_design(config)  # what `helirobust design` runs
    assert ev.gamma == ref.gamma and ev.gamma_opt == ref.gamma_opt
    assert config in models and ev.timing["model"] > 0
    again = evaluate(config.with_values({"weights.S.w0": 2.5}), models)
    assert again.timing["model"] == 0.0  # the plant came from the cache
    assert again.gamma == run_design(config.with_values({"weights.S.w0": 2.5})).gamma


def test_sigma_lies_under_gamma_times_the_bound(hover_evaluation):
    # ||W F||_inf <= gamma for each weighted map F (each is a block of the weighted closed loop), so
    # sigma_max(F) <= gamma sigma_max(W^-1) at every frequency for diagonal SISO weights of equal form.
    _, _, ev = hover_evaluation
    for role in ("S", "KS"):
        p = ev.panel(role)
        assert np.all(p.sigma <= p.gamma * p.bound * (1 + 1e-6))
        assert p.tightest_margin_scaled_db >= -1e-6
        k = p.tightest_index
        assert p.tightest_margin_db == pytest.approx(20 * np.log10(p.bound[k] / p.sigma[k]))
    assert ev.panel("T").bound is None  # S/KS: T is drawn without a bound


def test_cancelled_modes_hide_from_tracking_not_from_input_disturbances(hover_evaluation):
    # Modal residue of a map at a pole (w_i^H B)(C v_i): a mode cancelled by the controller's zeros has a
    # negligible residue in r -> y_t, and a visible one in d_u -> y_t (Skogestad & Postlethwaite Sec. 3.8).
    config, _, ev = hover_evaluation
    assert ev.poles.cancelled.sum() >= 2
    CL = closed_loop(LoopModel(plant=ev.model, controller=ev.controller, name="x"))
    tracked, controls = config.tracking.tracked, config.plant.controls
    A = np.asarray(CL.A)
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    refs = reorder(CL, [f"ref_{c}" for c in tracked], list(tracked), field_name="cl")
    dist = reorder(CL, [f"du_{c}" for c in controls], list(tracked), field_name="cl")
    for p in ev.poles.closed_loop[ev.poles.cancelled]:
        i = int(np.argmin(np.abs(lam - p)))
        r_ref = np.linalg.norm(np.asarray(refs.C) @ V[:, i]) * np.linalg.norm(W[i] @ np.asarray(refs.B))
        r_dist = np.linalg.norm(np.asarray(dist.C) @ V[:, i]) * np.linalg.norm(W[i] @ np.asarray(dist.B))
        assert r_ref < 1e-3 * r_dist


def test_disk_margins_match_the_sensitivity_peak(hover_evaluation):
    # Balanced disk margin alpha = 1 / ||S_kk - 1/2||_inf (Seiler, Packard & Gahinet 2020, Eq. 7 with skew 0),
    # S_i the input sensitivity d_u -> u_p = d_u + cmd; here from the closed loop's frequency response on a
    # dense grid instead of the Hamiltonian peak search of the margins module.
    config, _, ev = hover_evaluation
    CL = closed_loop(LoopModel(plant=ev.model, controller=ev.controller, name="x"))
    controls = config.plant.controls
    H = freqresp(reorder(CL, [f"du_{c}" for c in controls], [f"cmd_{c}" for c in controls], field_name="cl"),
                 np.logspace(-3, 3, 20_000))
    for k, m in enumerate(ev.margins):
        peak = np.max(np.abs(1.0 + H[:, k, k] - 0.5))
        assert m.channel == controls[k]
        assert m.disk_alpha == pytest.approx(1.0 / peak, rel=1e-3)


def test_steps_settle_as_the_sensitivity_bound_allows(hover_evaluation):
    # |S(0)| <= gamma A = 0.79e-3 (W1 with A = 1e-3): each tracked output ends within 0.1 % of its unit step;
    # the cross channel within the same bound.
    config, _, ev = hover_evaluation
    r = ev.responses
    for c in config.tracking.tracked:
        assert r.steps[c][c][-1] == pytest.approx(1.0, abs=2e-3)
        for o in config.tracking.tracked:
            if o != c:
                assert abs(r.steps[c][o][-1]) < 2e-3
    assert set(r.disturbances) == set(config.plant.controls)


def test_assumption_errors_are_the_design_commands():
    session = Session.open("hover")
    session.set_scheme("S/T")  # no weight on the controls
    config = session.config()
    with pytest.raises(AssumptionError) as ours:
        evaluate(config)
    with pytest.raises(AssumptionError) as cli:
        run_design(config)
    assert str(ours.value) == str(cli.value)
    assert "A2: D12 full column rank" in str(ours.value)


def test_signal_based_designs_are_drawn_against_their_error_and_control_weights():
    # forward-velocity is signal-based (robust/signal_based.py): the r -> e block of its generalized plant is
    # We S (no reference weight), so ||We S||_inf <= gamma and sigma_max(S) <= gamma / sigma_min(We) at every
    # frequency; the same for Wu K S on the controls. T carries no weight there.
    config = load_design_config("forward-velocity")
    ev = evaluate(config)
    assert ev.config.scheme == "signal-based"
    assert ev.gamma == run_design(config).gamma  # the design command's synthesis
    assert ev.generalized_plant.spec.Wr is None
    for role in ("S", "KS"):
        p = ev.panel(role)
        assert p.bound is not None and np.all(p.sigma <= p.gamma * p.bound * (1 + 1e-6))
    assert ev.panel("T").bound is None


@pytest.mark.parametrize("name", ["hover", "hover-velocity"])
def test_closed_loop_is_the_loop_models(name):
    """The studio places each new controller in the loop by matrix products (its cached wiring); the loop must be
    the one helirobust.heli.loop_model.closed_loop builds by signal names (independent construction), names and
    matrices, for a second controller of the same names too."""
    from helirobust.heli.design import synthesize
    from helirobust.studio.compute import ModelCache, _closed_loop

    config = load_design_config(name)
    G, tp = ModelCache().get(config)
    for c in (config, config.with_values({"synthesis.gamma_rel": 1.2})):
        K = synthesize(c, G).controller
        mine = _closed_loop(G, K, tp, c.name)
        ref = closed_loop(LoopModel(plant=G, controller=K, trim_point=tp, name=c.name))
        assert (list(mine.input_labels), list(mine.output_labels), list(mine.state_labels)) == (
            list(ref.input_labels), list(ref.output_labels), list(ref.state_labels))
        for M in "ABCD":
            np.testing.assert_allclose(getattr(mine, M), getattr(ref, M), rtol=0, atol=1e-12)
