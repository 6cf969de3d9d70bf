"""The studio's session (design edits, undo and redo, schemes, the link) and its job runner."""

from __future__ import annotations

import threading
import time
from urllib.parse import parse_qs

import pytest

from helirobust.errors import ConfigError
from helirobust.heli.design import WEIGHT_FORMS, load_design_config
from helirobust.studio.jobs import JobRunner
from helirobust.studio.session import (Session, apply_query, default_weight, link_query, parameter_kind,
                                      parameter_range, schemes, starting_forms, weight_forms)


@pytest.fixture
def session():
    return Session.open("hover")


def test_edits_validate_like_the_design_file(session):
    session.edit({"weights.S.w0": 2.5, "weights.KS.channels.delta_c.M": 5.0})
    cfg = session.config()
    assert cfg.S.default.param("w0") == 2.5
    assert cfg.KS.for_channel("delta_c").param("M") == 5.0 and cfg.KS.for_channel("delta_a").param("M") == 10.0
    session.edit({"weights.S.A": 0.0})
    with pytest.raises(ConfigError, match=r"weights\.S\.A: must be positive"):
        session.config()
    with pytest.raises(ConfigError, match="must be finite"):
        session.edit({"weights.S.M": float("nan")})


def test_undo_redo_and_no_op_edits(session):
    w0 = session.get("weights.S.w0")
    session.edit({"weights.S.w0": w0})  # no change: no step
    assert not session.can_undo
    session.edit({"weights.S.w0": 4.0})
    session.edit({"weights.S.M": 3.0})
    assert session.undo()["weights"]["S"]["M"] == 2.0
    assert session.undo()["weights"]["S"]["w0"] == w0 and not session.can_undo
    assert session.redo()["weights"]["S"]["w0"] == 4.0
    session.edit({"weights.S.A": 1e-4})  # a new edit drops the redo branch
    assert not session.can_redo and session.get("weights.S.M") == 2.0


def test_a_dragged_slider_is_one_step(session):
    for v in (3.1, 3.2, 3.3):
        session.edit({"weights.S.w0": v}, merge=True)
    session.edit({"weights.S.M": 2.5}, merge=True)
    assert session.get("weights.S.w0") == 3.3
    assert session.undo()["weights"]["S"]["M"] == 2.0
    assert session.undo()["weights"]["S"]["w0"] == 3.0 and not session.can_undo
    session.redo()
    session.edit({"weights.S.w0": 3.4}, merge=True)  # after undo/redo a drag starts a new step
    assert session.undo()["weights"]["S"]["w0"] == 3.3


def test_schemes_switch_the_weight_tables(session):
    names = [s.name for s in schemes()]
    assert names[:2] == ["S/KS", "S/T"] and "S/KS/T" in names
    assert session.scheme == "S/KS"
    session.set_scheme("S/KS/T")
    assert session.config().scheme == "S/KS/T" and session.get("weights.T") == default_weight("T")
    session.set_scheme("S/T")
    assert session.config().scheme == "S/T" and session.get("weights.KS") is None
    with pytest.raises(ConfigError, match="unknown scheme"):
        session.set_scheme("H2")
    session.undo()
    session.undo()
    assert session.scheme == "S/KS"


def test_weight_forms_come_from_the_design_layer():
    assert weight_forms() == dict(WEIGHT_FORMS)
    base = load_design_config("hover")
    for role in ("S", "KS"):
        # every form the design layer has a starting point for is offered (and validates, below)
        assert {"paper", "makeweight", "constant"} <= set(starting_forms(role)) <= set(weight_forms())
        for form in weight_forms():
            table = default_weight(role, form)
            required, optional = weight_forms()[form]
            assert table["form"] == form and set(table) == {"form", *required, *optional}
            for p, v in table.items():
                if p != "form" and parameter_kind(form, p, v) != "list":
                    lo, hi = parameter_range(p)
                    assert lo <= v <= hi
            if form in starting_forms(role):
                cfg = base.with_values({f"weights.{role}": table})  # the starting points validate
                assert getattr(cfg, role).default.form == form


def test_list_and_order_parameters_are_edited_as_such():
    assert parameter_kind("tf", "num") == "list" and parameter_kind("zpk", "zeros", []) == "list"
    assert parameter_kind("makeweight", "order", 2) == "int" and parameter_kind("paper", "w0", 3.0) == "number"
    design = {"weights": {"S": {"form": "tf", "num": [0.5, 3.0], "den": [1.0, 0.003]},
                          "KS": {"form": "makeweight", "dc": 0.1, "freq": 10.0, "hf": 10.0, "order": 2}}}
    query = parse_qs(link_query(design, {"config": "hover"}))
    assert query["w.S.num"] == ["[0.5, 3.0]"] and query["w.KS.order"] == ["2"]
    assert apply_query({"weights": {}}, query)["weights"] == design["weights"]


def test_link_restores_the_weights_exactly(session):
    session.edit({"weights.S.w0": 0.1 + 0.2, "weights.KS.channels.delta_c.A": 1 / 3, "synthesis.gamma_rel": 1.1})
    query = parse_qs(session.link_query())
    assert query["config"] == ["hover"] and query["w.S.w0"] == [repr(0.1 + 0.2)]
    back = apply_query(Session.open("hover").design, query)
    assert back["weights"] == session.design["weights"]  # floats written with repr: bit for bit
    assert back["synthesis"]["gamma_rel"] == 1.1
    with pytest.raises(ConfigError, match="malformed weight key"):
        apply_query(session.design, {"w.S": "1"})
    with pytest.raises(ConfigError, match="non-finite"):
        apply_query(session.design, {"w.S.M": "inf"})


def test_job_runner_reports_progress_and_cancels_at_the_next_step():
    events, gate = [], threading.Event()
    runner = JobRunner(lambda job: events.append((job.state, job.fraction)))

    def long(report):
        for i in range(100):
            report(i / 100, f"step {i}")
            gate.wait(0.02)
        return "finished"

    job = runner.start("long", long)
    while not events:
        time.sleep(0.01)
    assert runner.cancel()
    for _ in range(500):
        if job.finished:
            break
        time.sleep(0.01)
    assert job.state == "cancelled" and events[-1][0] == "cancelled"
    assert job.fraction < 1.0

    done = runner.start("short", lambda report: (report(0.5, "half"), 42)[1])
    for _ in range(500):
        if done.finished:
            break
        time.sleep(0.01)
    assert done.state == "done" and done.result == 42 and not runner.cancel()

    def bad(report):
        raise ConfigError("x", "deliberately wrong")

    failed = runner.start("bad", bad)
    for _ in range(500):
        if failed.finished:
            break
        time.sleep(0.01)
    assert failed.state == "failed" and failed.text == "x: deliberately wrong"


def test_signal_based_scheme_round_trips_through_a_saved_toml(tmp_path):
    from helirobust.heli.design import run_design
    from helirobust.studio.export import save_toml

    assert "signal-based" in [s.name for s in schemes()]
    flight = Session.open("forward-velocity")
    assert flight.scheme == "signal-based"
    flight.edit({"weights.S.w0": 1.2})
    path = save_toml(flight.config(), tmp_path / "hv.toml")
    again = load_design_config(path)
    assert again.scheme == "signal-based" and again.S.default.param("w0") == 1.2
    assert run_design(again).gamma == pytest.approx(run_design(flight.config()).gamma, rel=1e-6, abs=0)
    # leaving the scheme drops what only it has; the design is a valid mixed-sensitivity one
    flight.set_scheme("S/KS")
    d = flight.design
    assert flight.scheme == "S/KS" and "scheme" not in d["synthesis"]
    assert sorted(d["weights"]) == ["KS", "S"] and "performance" not in d["tracking"]
    assert flight.config().scheme == "S/KS"
    flight.undo()
    assert flight.scheme == "signal-based"
    hover = Session.open("hover")
    hover.set_scheme("signal-based")
    assert hover.config().scheme == "signal-based" and "T" not in hover.design["weights"]


def test_signal_based_weights_are_edited_like_the_others_and_travel_in_the_link():
    from helirobust.studio.compute import ModelCache, evaluate

    hover = Session.open("hover")
    with pytest.raises(ConfigError, match="signal-based"):
        hover.set_performance(["p"])
    hover.set_scheme("signal-based")
    # the scheme starts with a disturbance on each control (the forward-velocity preset's default 0.02)
    assert hover.design["weights"]["disturbance"] == {"form": "constant", "gain": 0.02}
    models = ModelCache()
    g0 = evaluate(hover.config(), models).gamma
    hover.edit({"weights.disturbance.gain": 0.05})
    g1 = evaluate(hover.config(), models).gamma
    assert g1 != g0  # a larger disturbance to reject: another design (regression check: 0.78702 -> 0.78829)
    hover.set_performance(["p", "q"])
    d = hover.design
    assert d["tracking"]["performance"] == ["p", "q"] and d["weights"]["performance"] == {"form": "constant",
                                                                                           "gain": 1.0}
    hover.edit({"weights.performance.channels.q.gain": 0.5})
    hover.set_performance(["p"])  # q's own value goes with q
    assert hover.design["weights"]["performance"] == {"form": "constant", "gain": 1.0}
    assert hover.config().tracking.performance == ("p",)
    # the link carries the scheme and the weighted outputs: opened on the S/KS preset, it is this design
    back = apply_query(Session.open("hover").design, parse_qs(hover.link_query()))
    assert back["synthesis"]["scheme"] == "signal-based" and back["tracking"]["performance"] == ["p"]
    assert back["weights"] == hover.design["weights"]
    hover.set_performance([])
    assert "performance" not in hover.design["weights"] and "performance" not in hover.design["tracking"]
    # and a mixed-sensitivity link opened on a signal-based preset drops what only that scheme has
    mixed = Session.open("hover")
    again = apply_query(Session.open("forward-velocity").design, parse_qs(mixed.link_query()))
    assert "scheme" not in again["synthesis"] and "performance" not in again["tracking"]


def test_loop_shaping_in_the_page_saves_what_helirobust_design_makes(tmp_path):
    from helirobust.heli.design import run_design
    from helirobust.studio.compute import ModelCache, evaluate
    from helirobust.studio.export import save_toml

    assert "loop-shaping" in [s.name for s in schemes()]
    hover = Session.open("hover")
    hover.set_scheme("loop-shaping")
    d = hover.design
    # the mixed-sensitivity weights give way to a precompensator; no noise weights, no sample time
    assert sorted(d["weights"]) == ["pre"] and "noise" not in d["tracking"]
    assert "sample_time_s" not in d["synthesis"] and hover.scheme == "loop-shaping"
    hover.edit({"weights.pre.w0": 3.0})
    ev = evaluate(hover.config(), ModelCache())
    eps_max, eps = ev.epsilon
    assert eps_max == pytest.approx(1 / ev.gamma_opt) and eps >= 1 / ev.gamma * (1 - 1e-6)
    assert all(p.bound is None for p in ev.sigma)
    again = run_design(load_design_config(save_toml(hover.config(), tmp_path / "ls.toml")))
    assert again.gamma == pytest.approx(ev.gamma, rel=1e-6, abs=0)
    assert again.gamma_opt == pytest.approx(ev.gamma_opt, rel=1e-6, abs=0)
    # the link reopens it on the S/KS preset (no noise, no sample time there), and the preset's link it
    back = apply_query(Session.open("hover").design, parse_qs(hover.link_query()))
    assert Session(back).design == hover.design
    mixed = apply_query(hover.design, parse_qs(Session.open("hover").link_query()))
    assert Session(mixed).config().scheme == "S/KS"
    # back to S/KS: a valid design again, with a noise weight on each measurement
    hover.set_scheme("S/KS")
    assert hover.config().scheme == "S/KS" and "pre" not in hover.design["weights"]
