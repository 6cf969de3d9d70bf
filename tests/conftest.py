"""Fixtures shared by the whole suite: the X-Cell 60 in hover, the textbook S&P Example 2.11 plant, the shipped
hover design and a quick synthesis of it.

Session-scoped, so each trim, linearization and synthesis runs once per test run. Every object is frozen or a
folder the tests only read: a test that needs to change one makes its own copy. A fixture that a single
module builds on top of these stays in that module, under a name that says what it is.
"""

from __future__ import annotations

from pathlib import Path

import control
import pytest

import design_helpers
from helirobust.heli.airframe import Airframe, load_airframe
from helirobust.heli.design import load_design_config, run_design
from helirobust.heli.linearize import Linearization, linearize
from helirobust.heli.trim import TrimPoint, trim


@pytest.fixture(scope="session")
def xcell60() -> Airframe:
    """The MIT X-Cell 60 airframe of the reference paper (heli/airframes/xcell60.toml)."""
    return load_airframe("xcell60")


@pytest.fixture(scope="session")
def hover_trim(xcell60) -> TrimPoint:
    """The X-Cell 60's hover trim."""
    return trim(xcell60)


@pytest.fixture(scope="session")
def hover_lin(xcell60, hover_trim) -> Linearization:
    """The X-Cell 60 linearized about its hover trim (the 10-state paper model in ``.sys``)."""
    return linearize(xcell60, hover_trim)


@pytest.fixture(scope="session")
def sp_2_11_plant() -> control.StateSpace:
    """Skogestad & Postlethwaite, Multivariable Feedback Control, 2nd ed., Example 2.11 (gamma = 1.37)."""
    return design_helpers.sp_2_11()


@pytest.fixture(scope="session")
def hover_result():
    """The shipped hover design (heli/designs/hover.toml) synthesized as ``helirobust design`` does: a
    DesignResult."""
    return run_design(load_design_config("hover"))


@pytest.fixture(scope="session")
def hover_design_folder(hover_result, tmp_path_factory) -> Path:
    """The folder of the shipped hover design (continuous and 100 Hz discrete), as ``helirobust design --out``
    writes it."""
    from helirobust.heli.design import write_design
    return write_design(hover_result, tmp_path_factory.mktemp("hover-design") / "hover")


@pytest.fixture(scope="session")
def quick_hover_design(tmp_path_factory) -> Path:
    """The folder of the shipped hover design, continuous only and with a coarse gamma search (a quick
    synthesis), as ``helirobust design --out`` writes it."""
    return design_helpers.quick_hover_design(tmp_path_factory.mktemp("quick-hover") / "hover")


@pytest.fixture(scope="session")
def three_point_schedule(tmp_path_factory) -> Path:
    """The `scheduled` preset built on three of its points (0, 4 and 8 m/s), written as a schedule folder (the
    exports' tests: its scheduling, the Octave loader, the scheduled controller's code)."""
    import copy

    from helirobust.heli.design import DESIGN_DIR, parse_design_config
    from helirobust.heli.schedule import build_schedule, write_schedule
    raw = copy.deepcopy(load_design_config("scheduled").raw)
    raw["schedule"]["speeds"] = [0.0, 4.0, 8.0]
    cfg = parse_design_config(raw, source=str(DESIGN_DIR / "scheduled.toml"), base_dir=DESIGN_DIR,
                              default_name="scheduled")
    return write_schedule(build_schedule(cfg), tmp_path_factory.mktemp("schedule") / "three")


@pytest.fixture(scope="session")
def hover_evaluation():
    """The studio's evaluation of the shipped hover design: ``(config, model cache, Evaluation)``."""
    from helirobust.studio.compute import ModelCache, evaluate
    config = load_design_config("hover")
    models = ModelCache()
    return config, models, evaluate(config, models)
