"""Loop-shaping at the plant's signals (helirobust.robust.loopshaping_plant) and as a design-file scheme."""

from __future__ import annotations

import control
import numpy as np
import pytest

from helirobust.errors import ConfigError, WeightError
from helirobust.heli.design import parse_design_config, run_design
from helirobust.robust.freqresp import ss_data
from helirobust.robust.hinf import hinfsyn
from helirobust.robust.loopshaping import loopshaping_synthesis, ncf_margin
from helirobust.robust.loopshaping_plant import loopshaping_design, ncf_generalized_plant
from helirobust.robust.plant import named_ss


def _sp_example_9_3(pole: float = 1e-6):
    """Skogestad & Postlethwaite, Multivariable Feedback Control, 2nd ed., Example 9.3: G = 200/((10s+1)
    (0.05s+1)^2), W1 = (s+2)/s (its integrator moved to -pole)."""
    A, B, C, D, _ = ss_data(control.ss(control.tf(200, [10, 1]) * control.tf(1, [0.05, 1]) ** 2))
    G = named_ss(A, B, C, D, 0.0, inputs=["u"], outputs=["y"], name="G")
    return G, control.ss(control.tf([1, 2], [1, pole])), control.ss([], [], [], [[1.0]])


def test_the_plant_level_problem_is_the_shaped_plants_coprime_factor_problem():
    G, W1, W2 = _sp_example_9_3()
    res = loopshaping_design(G, ["y"], [], W1, W2, gamma_rel=1.1)
    # S&P Example 9.3: gamma_min = 2.34; the closed form of robust.loopshaping on the shaped plant
    assert res.gamma_opt == pytest.approx(2.34, abs=0.005)
    ls = loopshaping_synthesis(G, W1=W1, gamma_rel=1.1)
    assert res.gamma_opt == pytest.approx(ls.gamma_min, rel=1e-12) and res.gamma == pytest.approx(ls.gamma)
    # ||Fl(P, K)|| at the plant's signals is 1/b(Gs, Ks), b computed on the shaped loop itself (its own
    # closed-loop gang); the controller sees the error e = r - y, so K = -W1 Ks W2 on it
    b = ncf_margin(ls.shaped_plant, ls.shaped_controller)
    assert res.checks.achieved_norm == pytest.approx(1 / b, rel=1e-6)
    assert list(res.controller.input_labels) == ["e_y"] and list(res.controller.output_labels) == ["u"]
    assert np.allclose(np.asarray(res.controller.D), -np.asarray(ls.controller.D))
    assert all(a.passed for a in res.checks.assumptions)


def test_hinfsyn_on_the_plant_level_problem_finds_the_closed_form_gamma():
    # an independent method: the gamma search of hinfsyn on the same generalized plant (Riccati existence
    # tests) against the closed form sqrt(1 + rho(XZ)) of the Glover-McFarlane problem
    G, W1, W2 = _sp_example_9_3(pole=0.01)
    P = ncf_generalized_plant(G, ["y"], [], W1, W2)
    gamma_min = loopshaping_synthesis(G, W1=W1, gamma_rel=1.1).gamma_min
    assert hinfsyn(P, gamma_rel=1.1, rtol=1e-7).gamma_opt == pytest.approx(gamma_min, rel=1e-6)


def test_a_strictly_proper_shaping_weight_is_refused():
    G, _, W2 = _sp_example_9_3()
    with pytest.raises(WeightError, match="biproper"):
        ncf_generalized_plant(G, ["y"], [], control.ss(control.tf([2.0], [1.0, 0.01])), W2)


_HOVER = {"name": "hover-ls", "plant": {"airframe": "xcell60", "speed": 0.0, "subsystem": "lat-long"},
          "tracking": {"tracked": ["theta", "phi"], "measurements": ["q", "p"]},
          "weights": {"pre": {"form": "paper", "M": 0.5, "w0": 2.0, "A": 1e-3}},
          "synthesis": {"scheme": "loop-shaping", "gamma_rel": 1.1}}


def test_a_loop_shaping_design_file(tmp_path):
    import copy

    config = parse_design_config(copy.deepcopy(_HOVER))
    assert config.scheme == "loop-shaping" and config.S is None and config.pre is not None
    res = run_design(config)
    # the closed form on the shaped plant W2 G W1 (W1: paper Eq. 33 (s/M + w0)/(s + w0 A) on each control,
    # W2 = I), computed here without the design layer
    from helirobust.robust.plant import reorder
    from helirobust.robust.weights import diagonal_weight, performance_weight

    Gy = reorder(res.model, list(res.model.input_labels), ["theta", "phi", "q", "p"], field_name="G")
    W1 = diagonal_weight(performance_weight(0.5, 2.0, 1e-3), n=2)
    assert res.gamma_opt == pytest.approx(loopshaping_synthesis(Gy, W1=W1, gamma_rel=1.1).gamma_min, rel=1e-9)
    assert res.closed_loop_stable and res.conditions.closed_loop_stable
    # what a loop-shaping file may not have, each named
    for change, field in ((("tracking", "noise", 1e-3), "tracking.noise"),
                          (("synthesis", "sample_time_s", 0.01), "synthesis.sample_time_s"),
                          (("weights", "S", {"form": "paper", "M": 2.0, "w0": 3.0, "A": 1e-3}), "weights.S"),
                          (("synthesis", "gamma_rel", 1.0), "synthesis.gamma_rel")):
        bad = copy.deepcopy(_HOVER)
        bad[change[0]][change[1]] = change[2]
        with pytest.raises(ConfigError) as exc:
            parse_design_config(bad)
        assert exc.value.field == field
    bad = copy.deepcopy(_HOVER)
    del bad["weights"]["pre"]
    bad["weights"]["post"] = {"form": "constant", "gain": 1.0}
    with pytest.raises(ConfigError, match="pre"):
        parse_design_config(bad)
